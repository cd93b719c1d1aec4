"""A contract every registered filter meets (new filters are picked up automatically), and
oracles between filters."""

from dataclasses import replace

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.stats import multivariate_normal

from stbphd_cli.filters.base import run_filter
from stbphd_cli.registry import FILTERS, load_plugins
from stbphd_cli.scenario import control_input, sense, simulate, trial_rngs
from stbphd_cli.trial import build_filter, prior

load_plugins()
ALL = FILTERS.names()


def setup(make_cfg, name, *ov, trial=0):
    cfg = make_cfg(f"filter={name}", *ov)
    rngs = trial_rngs(0, trial)
    truth = simulate(cfg, rngs)
    meas = sense(truth, cfg, rngs)
    filt, model = build_filter(cfg, truth.meat.mass)
    m0, P0 = prior(cfg, truth, rngs["filter"])
    return cfg, truth, meas, filt, model, m0, P0, rngs


@pytest.mark.parametrize("name", ALL)
def test_contract(make_cfg, name):
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name, "loss=0.2", "sensor.clutter_rate=1.0")
    trace = run_filter(filt, model, meas, m0, P0, np.random.default_rng(5))
    n = meas.available.size
    assert trace.est.shape[0] == n and trace.est.shape[2] == 3
    assert trace.est_cov.shape == (n, 3, 3) and trace.ref.shape == (n, 3)
    have = trace.n_est > 0
    assert have.mean() > 0.5
    C = trace.est_cov[have]
    np.testing.assert_allclose(C, np.swapaxes(C, 1, 2), atol=1e-15)
    assert (np.linalg.eigvalsh(C) > 0).all()
    assert np.isfinite(trace.est[have, 0]).all()
    again = run_filter(filt, model, meas, m0, P0, np.random.default_rng(5))
    np.testing.assert_array_equal(np.nan_to_num(trace.est), np.nan_to_num(again.est))
    # Internal mixture / particle / existence weights are never negative.
    s = filt.init(m0, P0, np.random.default_rng(5))
    u = control_input(meas.force, model.mass)
    for k in range(20):
        s, _ = filt.step(s, u[k] if meas.available[k] else None, meas.observations(k))
        for w in weights_of(s):
            assert (np.asarray(w) >= 0).all()


@pytest.mark.parametrize("ov", [("loss=0.2", "sensor.clutter_rate=1.0"),
                                ("loss=0.5", "filter.kl_threshold=0", "filter.reference=one_step")])
@pytest.mark.parametrize("name", [n for n in ALL if hasattr(FILTERS.get(n), "run")])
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


def weights_of(state):
    """Every array of weights / existence probabilities a filter state holds."""
    for name in ("gm", "phd"):
        if hasattr(state, name):
            yield from weights_of(getattr(state, name))
    if hasattr(state, "weights"):
        yield state.weights
    if hasattr(state, "w"):
        yield state.w
    if hasattr(state, "tracks"):
        yield [t.r for t in state.tracks]
    if hasattr(state, "hyps"):
        yield [b.r for h in state.hyps for b in h.berns]


@pytest.mark.parametrize("name", ALL)
def test_total_loss_for_1000_steps(make_cfg, name):
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, name)
    s = filt.init(m0, P0, np.random.default_rng(1))
    out = None
    for _ in range(1000):
        s, out = filt.step(s, None, np.zeros((0, 3)))
    if out.est.shape[0]:
        assert np.isfinite(out.est).all() and np.isfinite(out.est_cov).all()
        assert (np.linalg.eigvalsh(out.est_cov) > 0).all()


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
    kf.x, kf.P, kf.F, kf.B, kf.Q, kf.H, kf.R = m0.copy(), P0.copy(), model.F, model.B, model.Q, model.H, model.R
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
    """Per step the particle mean's error against the exact (Kalman) posterior mean has std
    about sqrt(P / N_eff); with N = 2000 resampled particles we allow 6 such std on average
    (resampling makes N_eff smaller than N and errors correlate over time)."""
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, "smc_phd", *ORACLE)
    trace = run_filter(filt, model, meas, m0, P0, np.random.default_rng(0))
    x, P = kalman_reference(meas, model, m0, P0)
    z = (trace.est[:, 0] - x) / np.sqrt(np.diagonal(P, axis1=1, axis2=2) / 2000)
    assert np.mean(np.abs(z)) < 6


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
    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, "lmb", "filter.p_detect=0.9",
                                                        "filter.clutter_rate=2.0", "filter.birth_weight=0")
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
        q = multivariate_normal(model.H @ gm.means[0], model.H @ gm.covs[0] @ model.H.T + model.R).pdf(z[0])
        L = 0.1 + 0.9 * q / kappa
        r = r * L / (1 - r + r * L)
        s = filt.update(s, z)
        assert s.tracks[0].r == pytest.approx(r, rel=1e-10)


def test_tpmbm_global_hypothesis_weights_by_hand(make_cfg):
    """A confirmed Bernoulli (r = 1) plus a PPP component of weight lam, p_D = 0.9, clutter
    kappa, two observations. Hypotheses: b takes z1 (z2 new), b takes z2 (z1 new), b missed
    (both new): weights ∝ p_D q_b(z_i) (kappa + e(z_j)) and (1 - p_D)(kappa + e(z1))(kappa + e(z2))."""
    from stbphd_cli.filters.tpmbm import Bern, Hyp, TpmbmState
    from stbphd_cli.gaussian import GaussianMixture

    cfg, truth, meas, filt, model, m0, P0, rngs = setup(make_cfg, "tpmbm", "filter.p_detect=0.9",
                                                        "filter.clutter_rate=2.0", "filter.birth_weight=0",
                                                        "filter.gate_prob=0.999999999")
    kappa, pd, lam = 2.0 / 0.125, 0.9, 0.05
    Pp = np.eye(6) * 1e-4
    ppp = GaussianMixture(np.array([lam]), (m0 + 0.01)[None], Pp[None])
    s = TpmbmState(ppp, (Hyp(0.0, (Bern(1.0, m0.copy(), P0.copy()),)),), np.zeros(3), m0.copy())
    Z = np.vstack([m0[:3] + [0.002, 0, 0], m0[:3] + [0.0, 0.012, 0.0]])
    qb = [multivariate_normal(m0[:3], P0[:3, :3] + model.R).pdf(z) for z in Z]
    e = [pd * lam * multivariate_normal(m0[:3] + 0.01, Pp[:3, :3] + model.R).pdf(z) for z in Z]
    w = np.array([pd * qb[0] * (kappa + e[1]), pd * qb[1] * (kappa + e[0]),
                  (1 - pd) * (kappa + e[0]) * (kappa + e[1])])
    w /= w.sum()
    out = filt.update(s, Z)
    got = sorted(np.exp([h.log_w for h in out.hyps]))
    np.testing.assert_allclose(got, sorted(w), rtol=1e-9)
    assert out.ppp.weights[0] == pytest.approx((1 - pd) * lam)
