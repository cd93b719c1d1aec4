"""A contract every registered filter meets (new filters are picked up automatically), and
oracles between filters."""

from dataclasses import replace

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.stats import multivariate_normal

from stbphd_cli.filters import FilterBase, run_filter
from stbphd_cli.pipeline.single import trial_inputs
from stbphd_cli.plugins import load_plugins
from stbphd_cli.registry import FILTERS
from stbphd_cli.streams import control_input

load_plugins()
ALL = FILTERS.names()


def setup(make_cfg, name, *ov, trial=0):
    cfg = make_cfg(f"filter={name}", *ov)
    i = trial_inputs(cfg, trial)
    return cfg, i.truth, i.meas, i.filt, i.model, i.m0, i.P0, None


CLEAN = ("loss=0.2", "sensor.p_detect=1.0", "sensor.clutter_rate=0")
CLUTTER = ("loss=0.2", "sensor.clutter_rate=1.0")


def assert_spd(C):
    np.testing.assert_allclose(C, np.swapaxes(C, -1, -2), atol=1e-15)
    assert (np.linalg.eigvalsh(C) > 0).all()


@pytest.mark.parametrize("name", ALL)
def test_contract_estimate_at_every_step_it_is_due(make_cfg, name):
    """Without clutter and with p_D = 1 one estimate is due at every step, lost steps
    included (the prediction is carried forward): catches a filter that drops its estimate,
    reports several, or returns covariances that are not SPD. Same numbers twice
    (determinism). With clutter, an estimate at >= 95 % of the steps whose true observation
    arrived (PHD-HA's Sage-Husa R is allowed its known overconfidence, not more)."""
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name, *CLEAN)
    trace = run_filter(filt, model, meas, m0, P0, np.random.default_rng(5))
    n = meas.available.size
    assert trace.est.shape[0] == n and trace.est.shape[2] == 3
    assert trace.est_cov.shape == (n, 3, 3) and trace.ref.shape == (n, 3)
    if name == "phd_ha":
        # Sage-Husa shrinks R towards its floor; with p_D = 1 and no clutter model an
        # observation far out in that overconfident likelihood underflows every weight
        # (kappa + sum = 0) and the intensity is gone for the step until birth re-acquires
        assert (trace.n_est == 1).mean() >= 0.95 and (trace.n_est <= 1).all()
        ok = trace.n_est == 1
    else:
        assert (trace.n_est == 1).all()
        ok = slice(None)
    assert np.isfinite(trace.first[ok]).all()
    assert_spd(trace.est_cov[ok])
    err = np.linalg.norm(trace.first[ok] - truth.cog[1:][ok], axis=1)
    assert np.median(err) < 0.03  # it tracks the cut, not just any point
    again = run_filter(filt, model, meas, m0, P0, np.random.default_rng(5))
    np.testing.assert_array_equal(trace.est, again.est)
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name, *CLUTTER)
    trace = run_filter(filt, model, meas, m0, P0, np.random.default_rng(5))
    due = meas.available & meas.detected
    assert (trace.n_est[due] > 0).mean() >= 0.95
    have = trace.n_est > 0
    assert_spd(trace.est_cov[have])


def gm_invariant(filt, state, clean):
    """GM-PHD family: weights >= 0, sorted heaviest first, at most max_components; one
    target, p_D = 1, no clutter: the intensity integrates to exactly one target."""
    gm = state.phd.gm if hasattr(state, "phd") else state.gm
    phd = filt.phd if hasattr(filt, "phd") else filt
    assert (gm.weights >= 0).all() and (np.diff(gm.weights) <= 0).all()
    assert gm.size <= phd.max_components
    assert_spd(gm.covs)
    if clean:
        total = gm.weights.sum()
        if type(filt).__name__ == "PhdHa" and total == 0.0:
            return  # Sage-Husa's overconfident likelihood underflowed (contract test above)
        assert total == pytest.approx(1.0, abs=1e-12)


def lmb_invariant(filt, state, clean):
    """LMB: existence probabilities in [0, 1], each track density a normalised mixture;
    clean: the one track exists with probability 1 (no birth is added)."""
    for t in state.tracks:
        assert 0.0 <= t.r <= 1.0
        # normalised but for what pruning dropped: each pruned component weighed < prune
        lost = 1.0 - t.gm.weights.sum()
        assert -1e-12 <= lost <= filt.max_components * filt.prune + 1e-12
        assert_spd(t.gm.covs)
    if clean:
        assert [t.r for t in state.tracks] == [pytest.approx(1.0, abs=1e-12)]


def tpmbm_invariant(filt, state, clean):
    """TPMBM: global hypothesis weights sum to one, existence in [0, 1], at most
    max_hypotheses; clean: a single Bernoulli with r = 1 in the best hypothesis. The joint
    covariance of a trajectory window is only PSD (Q = q B B^T has rank 3, so consecutive
    states are exactly related in the other directions); the last state's is SPD."""
    w = np.exp([h.log_w for h in state.hyps])
    assert w.sum() == pytest.approx(1.0, abs=1e-12) and len(state.hyps) <= filt.max_hypotheses
    for h in state.hyps:
        for b in h.berns:
            assert 0.0 <= b.r <= 1.0
            np.testing.assert_array_equal(b.P, b.P.T)
            assert np.linalg.eigvalsh(b.P).min() >= -1e-12 * np.abs(b.P).max()
            assert_spd(b.P[-6:, -6:][None])
    if clean:
        assert [b.r for b in state.hyps[0].berns] == [pytest.approx(1.0, abs=1e-12)]


def smc_invariant(filt, state, clean):
    """SMC-PHD: after a resampling step the particle count is rho * max(1, round(mass)) and
    the weights are equal; clean: the mass (expected target number) is one."""
    assert (state.w >= 0).all() and state.X.shape == (state.w.size, 6)
    mass = state.w.sum()
    if np.ptp(state.w) == 0:  # resampled (to at most max_targets targets' worth)
        assert state.w.size == filt.particles * max(1, min(int(round(mass)), filt.max_targets))
    if clean:
        assert mass == pytest.approx(1.0, abs=1e-9)


def gauss_invariant(filt, state, clean):
    """Single-Gaussian filters: one SPD covariance; the velocity never jumps to NaN."""
    assert_spd(state.P[None])
    assert np.isfinite(state.m).all()


INVARIANTS = {
    "gm_phd": gm_invariant,
    "stb_phd": gm_invariant,
    "phd_ha": gm_invariant,
    "lmb": lmb_invariant,
    "tpmbm": tpmbm_invariant,
    "smc_phd": smc_invariant,
    "kf": gauss_invariant,
    "ukf": gauss_invariant,
    "starting_point": gauss_invariant,
}


def test_every_filter_has_an_invariant():
    """A new filter must say which of its own invariants the contract checks."""
    assert set(INVARIANTS) == set(ALL)


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("ov", [CLEAN, CLUTTER], ids=["clean", "clutter"])
def test_filter_specific_invariant_every_step(make_cfg, name, ov):
    """Step the filter from Python and check its own invariant after every step: catches
    negative weights, unnormalised hypotheses or existences, a wrong particle count, and a
    clean single-target intensity that does not integrate to one."""
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name, *ov)
    s = filt.init(m0, P0, np.random.default_rng(5))
    u = control_input(meas.force, model.mass)
    for k in range(60):
        s, _ = filt.step(s, u[k] if meas.available[k] else None, meas.observations(k))
        INVARIANTS[name](filt, s, ov is CLEAN)


@pytest.mark.parametrize(
    "ov",
    [
        ("loss=0.2", "sensor.clutter_rate=1.0"),
        ("loss=0.5", "filter.kl_threshold=0", "filter.reference=one_step"),
        ("loss=0.2", "filter.reference_anchor=posterior", "filter.reanchor_s=0.15"),
    ],
)
@pytest.mark.parametrize("name", [n for n in ALL if FILTERS.get(n).run is not FilterBase.run])
def test_compiled_stream_loop_equals_stepping(make_cfg, name, ov):
    """A filter's compiled whole-stream `run` (what run_filter uses) gives bit for bit the
    outputs of its Python `step` (what the closed loop uses): both call one kernel."""
    ov = [o for o in ov if name == "stb_phd" or not o.startswith("filter.")]
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name, *ov)
    fast = run_filter(filt, model, meas, m0, P0)
    u = control_input(meas.force, model.mass)
    s = filt.init(m0, P0)
    for k in range(meas.available.size):
        s, out = filt.step(s, u[k] if meas.available[k] else None, meas.observations(k))
        np.testing.assert_array_equal(fast.est[k, : fast.n_est[k]], out.est)
        np.testing.assert_array_equal(fast.est_cov[k], out.est_cov)
        np.testing.assert_array_equal([fast.kl[k], fast.compensated[k]], [out.kl, out.compensated])
        np.testing.assert_array_equal(fast.ref[k], out.ref)
    assert np.isnan(fast.est[fast.n_est == 0]).all()


@pytest.mark.parametrize("name", ALL)
def test_total_loss_for_1000_steps_keeps_the_estimate_and_grows_uncertainty(make_cfg, name):
    """1,000 lost steps in a row: the estimate is still there (one, finite), its covariance
    SPD and far wider than the prior. Catches a filter that drops its estimate during an
    outage, lets its covariance overflow to inf/NaN, or shrinks it without data."""
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name)
    s = filt.init(m0, P0, np.random.default_rng(1))
    for _ in range(1000):
        s, out = filt.step(s, None, np.zeros((0, 3)))
    assert out.est.shape == (1, 3) and np.isfinite(out.est).all()
    assert_spd(out.est_cov)
    assert np.trace(out.est_cov) > 100 * np.trace(P0[:3, :3])


@pytest.mark.parametrize("name", ALL)
def test_malformed_input_is_refused(make_cfg, name):
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name)
    force = meas.force.copy()
    force[np.flatnonzero(meas.available)[3], 1] = np.nan
    with pytest.raises(ValueError, match="force is not finite at available step"):
        run_filter(filt, model, replace(meas, force=force), m0, P0)
    with pytest.raises(ValueError, match="obs has shape"):
        run_filter(filt, model, replace(meas, obs=meas.obs[:, :, :2]), m0, P0)


ORACLE = ("sensor.p_detect=1.0", "sensor.clutter_rate=0", "loss=0", "filter.birth_weight=0")


def kalman_reference(meas, model, m0, P0):
    kf = KalmanFilter(dim_x=6, dim_z=3, dim_u=3)
    kf.x, kf.P, kf.F, kf.B, kf.Q, kf.H, kf.R = (
        m0.copy(),
        P0.copy(),
        model.F,
        model.B,
        model.Q,
        model.H,
        model.R,
    )
    u = control_input(meas.force, model.mass)
    xs, Ps = [], []
    for k in range(meas.available.size):
        kf.predict(u=u[k])
        kf.update(meas.observations(k)[0])
        xs.append(kf.x[:3].copy())
        Ps.append(kf.P[:3, :3].copy())
    return np.array(xs), np.array(Ps)


@pytest.mark.parametrize("name", ["gm_phd", "lmb", "tpmbm", "kf", "ukf"])
def test_one_target_no_clutter_filters_agree_with_kalman(make_cfg, name):
    ov = ORACLE if name not in ("kf", "ukf") else ORACLE[:3]
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name, *ov)
    trace = run_filter(filt, model, meas, m0, P0)
    x, P = kalman_reference(meas, model, m0, P0)
    tol = 1e-9 if name != "ukf" else 1e-8
    np.testing.assert_allclose(trace.est[:, 0], x, atol=tol)
    np.testing.assert_allclose(trace.est_cov, P, atol=tol)


def test_smc_phd_agrees_with_kalman_within_monte_carlo_error(make_cfg):
    """On a linear-Gaussian stream the particle PHD approximates the exact (Kalman)
    posterior: its covariance within 10 % and its mean within a small fraction of the
    posterior std. The mean's Monte Carlo error is sqrt(P / N_eff) with N_eff well below
    N = 2000 after resampling, and it persists over steps (the cloud moves as one), so its
    time average per trial is measured in posterior stds: < 0.35 on average over three
    trials (measured 0.10-0.23; a wrong model or update gives ~1)."""
    errs = []
    for trial in range(3):
        cfg, truth, meas, filt, model, m0, P0, _ = setup(make_cfg, "smc_phd", *ORACLE, trial=trial)
        trace = run_filter(filt, model, meas, m0, P0, np.random.default_rng(0))
        x, P = kalman_reference(meas, model, m0, P0)
        sd = np.sqrt(np.diagonal(P, axis1=1, axis2=2))
        errs.append(np.mean(np.abs(trace.est[:, 0] - x) / sd))
        ratio = np.sqrt(np.diagonal(trace.est_cov, axis1=1, axis2=2)) / sd
        assert 0.9 < ratio.mean() < 1.1
    assert np.mean(errs) < 0.35


def test_starting_point_is_the_section_3_1_equations(make_cfg):
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, "starting_point", "loss=0.3")
    trace = run_filter(filt, model, meas, m0, P0)
    r, v, F_last = m0[:3].copy(), m0[3:].copy(), None
    tau, M, g = 0.05, model.mass, np.array([0, 0, -9.81])
    for k in range(meas.available.size):
        if meas.available[k]:
            F_last = meas.force[k]
        a = (F_last + M * g) / M if F_last is not None else np.zeros(3)
        r, v = r + tau * v + tau**2 / 2 * a, v + tau * a
        np.testing.assert_allclose(trace.est[k, 0], r, atol=1e-12)


def test_lmb_existence_by_hand(make_cfg):
    """One track r = 0.6, p_D = 0.9, clutter kappa, one observation per step:
    r' = r L / (1 - r + r L),  L = 1 - p_D + p_D q(z) / kappa."""
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(
        make_cfg, "lmb", "filter.p_detect=0.9", "filter.clutter_rate=2.0", "filter.birth_weight=0"
    )
    from stbphd_cli.filters.lmb import LmbState, Track

    s = filt.init(m0, P0)
    s = LmbState((Track(0, 0.6, s.tracks[0].gm),), 1, s.last_u, s.anchor)
    kappa = 2.0 / 0.125
    u = control_input(meas.force, model.mass)
    r = 0.6
    for k in range(2):
        s = filt.predict(s, u[k])
        gm = s.tracks[0].gm
        z = truth.cog[k + 1][None] + 0.004
        q = multivariate_normal(
            model.H @ gm.means[0], model.H @ gm.covs[0] @ model.H.T + model.R
        ).pdf(z[0])
        L = 0.1 + 0.9 * q / kappa
        r = r * L / (1 - r + r * L)
        s = filt.update(s, z)
        assert s.tracks[0].r == pytest.approx(r, rel=1e-10)


def test_tpmbm_global_hypothesis_weights_by_hand(make_cfg):
    """A confirmed Bernoulli (r = 1) plus a PPP component of weight lam, p_D = 0.9, clutter
    kappa, two observations. Hypotheses: b takes z1 (z2 new), b takes z2 (z1 new), b missed
    (both new): weights ∝ p_D q_b(z_i) (kappa + e(z_j)) and
    (1 - p_D)(kappa + e(z1))(kappa + e(z2))."""
    from stbphd_cli.filters.gaussian import GaussianMixture
    from stbphd_cli.filters.tpmbm import Bern, Hyp, TpmbmState

    cfg, truth, meas, filt, model, m0, P0, rngs = setup(
        make_cfg,
        "tpmbm",
        "filter.p_detect=0.9",
        "filter.clutter_rate=2.0",
        "filter.birth_weight=0",
        "filter.gate_prob=0.999999999",
    )
    kappa, pd, lam = 2.0 / 0.125, 0.9, 0.05
    Pp = np.eye(6) * 1e-4
    ppp = GaussianMixture(np.array([lam]), (m0 + 0.01)[None], Pp[None])
    s = TpmbmState(ppp, (Hyp(0.0, (Bern(1.0, m0.copy(), P0.copy()),)),), np.zeros(3), m0.copy())
    Z = np.vstack([m0[:3] + [0.002, 0, 0], m0[:3] + [0.0, 0.012, 0.0]])
    qb = [multivariate_normal(m0[:3], P0[:3, :3] + model.R).pdf(z) for z in Z]
    e = [pd * lam * multivariate_normal(m0[:3] + 0.01, Pp[:3, :3] + model.R).pdf(z) for z in Z]
    w = np.array(
        [
            pd * qb[0] * (kappa + e[1]),
            pd * qb[1] * (kappa + e[0]),
            (1 - pd) * (kappa + e[0]) * (kappa + e[1]),
        ]
    )
    w /= w.sum()
    out = filt.update(s, Z)
    got = sorted(np.exp([h.log_w for h in out.hyps]))
    np.testing.assert_allclose(got, sorted(w), rtol=1e-9)
    assert out.ppp.weights[0] == pytest.approx((1 - pd) * lam)


RECOVERY = (
    "dropout=burst",
    "loss=0.5",
    "dropout.burst_len=40",
    "T=30",
    "gripper.lift_accel_cm_s2=0",
    "sensor.p_detect=1.0",
)
REACQUIRE_STEPS = 3  # docs/method.md §5: an estimate within this many steps with data
SETTLE_STEPS = 20  # ... and the error back to its no-outage level after this many


@pytest.mark.parametrize("name", ALL)
def test_every_filter_recovers_from_long_outages(make_cfg, name):
    """600 steps of Gilbert-Elliott bursts (half the steps lost, bursts of 40 on average):
    after every outage the filter has an estimate within REACQUIRE_STEPS steps with data,
    and once SETTLE_STEPS steps with data have passed its median error is within twice the
    median error of the same trial without loss. Catches a filter whose track dies in an
    outage (e.g. a particle cloud that no longer covers the cut). The starting point (dead
    reckoning, no measurement update) has nothing to recover with: only its estimate is
    checked."""
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name, *RECOVERY)
    trace = run_filter(filt, model, meas, m0, P0, np.random.default_rng(5))
    avail = meas.available
    ends = np.flatnonzero(avail[1:] & ~avail[:-1]) + 1  # first step with data after an outage
    assert ends.size >= 3
    err = np.linalg.norm(trace.first - truth.cog[1:], axis=1)
    data_steps = np.cumsum(avail)
    settled = np.zeros(avail.size, dtype=bool)
    for e in ends:
        window = np.flatnonzero(avail[e:])[:REACQUIRE_STEPS] + e
        assert (trace.n_est[window] > 0).any(), (
            f"no estimate within {REACQUIRE_STEPS} data steps after step {e}"
        )
        settled |= (data_steps - data_steps[e] >= SETTLE_STEPS) & (np.arange(avail.size) >= e)
    settled &= avail
    if name == "starting_point":
        return
    clean = setup(make_cfg, name, *RECOVERY[:-1], "dropout=none", "sensor.p_detect=1.0")
    ref = run_filter(clean[3], clean[4], clean[2], clean[5], clean[6], np.random.default_rng(5))
    base = np.nanmedian(np.linalg.norm(ref.first - clean[1].cog[1:], axis=1))
    assert np.nanmedian(err[settled]) < 2 * base + 0.002
