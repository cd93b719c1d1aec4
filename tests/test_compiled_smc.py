"""The SMC-PHD chunk kernel (filters/compiled/smc.py) against its numpy oracle
(SmcPhd.reference_step), and the properties the kernel must keep.

Tolerance. Kernel and oracle draw the very same random numbers (compiled.smc.smc_normals /
smc_uniform read the kernel's counter layout) and do the same arithmetic, except that numpy
forms the products (X F^T, E L^T, the quadratic forms, the moments) with BLAS / einsum, in
another order and with fused multiply-adds, and sums pairwise. So a quantity differs by a few
units in the last place of its scale per step (the positions' scale L ~ 0.3 m, ulp 5.6e-17).
Resampling is a gather (exact) and the weights are reset to mass / N every step with data, so
nothing amplifies the differences but their accumulation in each particle's own prediction:
<= T steps x ~4 ulp ~ 1.3e-13 m over the 600 steps of the longest stream here, and the
moments of N particles add <= N eps relative (2.2e-13 at N = 2,000). We allow POS_TOL = 1e-11
m on the estimates (a factor ~50 over these bounds; observed ~1e-15). The covariance's entries
are differences d = x - mean of the spread's scale s ~ 1e-3 m, so the positions' bound costs
1.3e-13 / s relative: COV_RTOL = 1e-8 relative to the step's largest entry. A discrete
decision (a resampling index, ESS / extraction thresholds, round(mass)) flips only if a value
falls within rounding of its boundary: about N_t N eps ~ 1e-9 a step, never seen here; the
counts (n_est, particle numbers) are compared exactly.
"""

import numpy as np
import pytest
from numba import njit
from scipy import stats
from scipy.special import erfc

from stbphd_cli import draws
from stbphd_cli.filters import run_filter
from stbphd_cli.filters import smc_phd as smc_module
from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs, advance
from stbphd_cli.filters.compiled.smc import (
    ZIG_F,
    ZIG_K,
    ZIG_R,
    ZIG_W,
    normal_pair,
    psd_factor,
    smc_advance,
    smc_normals,
    split,
)
from stbphd_cli.pipeline.single import trial_inputs
from stbphd_cli.plugins import load_plugins
from stbphd_cli.streams import MeasurementBatch, control_input

load_plugins()

POS_TOL = 1e-11  # m (module docstring)
COV_RTOL = 1e-8
SMALL = ("filter.particles=300", "filter.birth_particles=50")


def setup(make_cfg, *ov, trial=0):
    """A trial's stream and the filter; a later override of a key replaces an earlier one."""
    cfg = make_cfg("filter=smc_phd", *{o.split("=")[0]: o for o in ov}.values())
    i = trial_inputs(cfg, trial)
    return i.truth, i.meas, i.filt, i.model, i.m0, i.P0


def assert_close(a, r):
    """Kernel trace a against the reference trace r (tolerances: module docstring)."""
    np.testing.assert_array_equal(a.n_est, r.n_est)
    have = a.n_est > 0
    np.testing.assert_allclose(a.est[have, 0], r.est[have, 0], rtol=0, atol=POS_TOL)
    scale = np.abs(r.est_cov[have]).max(axis=(1, 2))[:, None, None]
    assert (np.abs(a.est_cov[have] - r.est_cov[have]) <= COV_RTOL * scale).all()
    assert np.isnan(a.est_cov[~have]).all() and np.isnan(r.est_cov[~have]).all()


RECOVERY = ("dropout=burst", "loss=0.5", "dropout.burst_len=40", "T=30")
WIDE = ("filter.init_pos_std_cm=8", "filter.init_vel_std_cm_s=8")  # a cloud far wider than R
SCENARIOS = {
    "default": (),
    "clutter": ("loss=0.2", "sensor.clutter_rate=3.0"),
    "missed": ("sensor.p_detect=0.6",),
    "recovery": RECOVERY,
    "kinematic": ("filter.prediction=kinematic", "loss=0.2"),
    "reseed": WIDE,
    # R of 1 mm against a cloud of 8 cm: only the 3 births near the data carry weight
    "roughen": (
        *WIDE,
        "filter.reseed_ess=0",
        "filter.birth_particles=3",
        "sensor.obs_var_cm2=[0.01,0.01,0.01]",
    ),  # fmt: skip
}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_kernel_equals_reference(make_cfg, name, seed):
    """The compiled run (what the engine runs) against reference_run, on streams with loss,
    clutter, missed detections, long outages (lost-track recovery), the kinematic
    prediction, Gaussian re-seeding and roughening; several seeds and trials."""
    truth, meas, filt, model, m0, P0 = setup(make_cfg, *SMALL, *SCENARIOS[name], trial=seed)
    u = control_input(meas.force, model.mass)
    a = run_filter(filt, model, meas, m0, P0, np.random.default_rng(seed))
    r = filt.reference().run(u, meas, m0, P0, np.random.default_rng(seed))
    assert_close(a, r)
    assert (a.n_est > 0).mean() > 0.5  # it tracks (the comparison is not of empty traces)


def test_kernel_equals_reference_at_the_default_particles(make_cfg):
    truth, meas, filt, model, m0, P0 = setup(make_cfg, "loss=0.2", "sensor.clutter_rate=1.0")
    assert filt.particles == 2000
    u = control_input(meas.force, model.mass)
    a = run_filter(filt, model, meas, m0, P0, np.random.default_rng(7))
    assert_close(a, filt.reference().run(u, meas, m0, P0, np.random.default_rng(7)))


@pytest.mark.parametrize("name", ["reseed", "roughen", "recovery"])
def test_the_scenarios_take_the_paths_they_are_named_for(make_cfg, name, monkeypatch):
    """The comparisons above cover re-seeding (the reseed stream drawn after step 0),
    roughening and birth: the reference's draws say which paths ran."""
    used = set()

    def spy(seed, use, step, n):
        used.add((use, step > 0))
        return smc_normals(seed, use, step, n)

    monkeypatch.setattr(smc_module, "smc_normals", spy)
    truth, meas, filt, model, m0, P0 = setup(make_cfg, *SMALL, *SCENARIOS[name])
    filt.reference().run(control_input(meas.force, model.mass), meas, m0, P0)
    want = {"reseed": ("reseed", True), "roughen": ("roughen", True), "recovery": ("birth", True)}
    assert want[name] in used


@pytest.mark.parametrize("name", ["clutter", "recovery"])
def test_stepping_states_agree_and_keep_the_invariants(make_cfg, name):
    """Kernel `step` and reference_step side by side: the same particle counts at every step
    (the resampling and capacity rules), the clouds within tolerance; weights in [0, 1]
    (mass / N after resampling, all equal), estimate covariances exactly symmetric and
    positive definite."""
    truth, meas, filt, model, m0, P0 = setup(make_cfg, *SMALL, *SCENARIOS[name])
    u = control_input(meas.force, model.mass)
    rng = np.random.default_rng(3)
    s, r = filt.init(m0, P0, rng), filt.reference_init(m0, P0, np.random.default_rng(3))
    np.testing.assert_allclose(s.X, r.X, rtol=0, atol=POS_TOL)
    for k in range(min(200, meas.available.size)):
        uk = u[k] if meas.available[k] else None
        s, out = filt.step(s, uk, meas.observations(k))
        r, ref = filt.reference_step(r, uk, meas.observations(k))
        assert s.w.size == r.w.size and s.k == r.k == k + 1
        np.testing.assert_allclose(s.X, r.X, rtol=0, atol=POS_TOL)
        np.testing.assert_allclose(s.w, r.w, rtol=1e-12, atol=0)
        assert ((s.w >= 0) & (s.w <= 1)).all()
        if uk is not None:
            assert s.w.size == filt.particles * max(1, min(round(s.w.sum()), filt.max_targets))
            assert np.ptp(s.w) == 0
        assert out.est.shape == ref.est.shape
        if out.est.shape[0]:
            np.testing.assert_array_equal(out.est_cov, out.est_cov.T)
            assert (np.linalg.eigvalsh(out.est_cov) > 0).all()


def chunk_inputs(make_cfg, trials, *ov):
    """Distinct trials (streams and seeds) as one chunk: the filter, inputs, m0 (B, 6), P0."""
    batches, us, m0s = [], [], []
    for t in range(trials):
        truth, meas, filt, model, m0, P0 = setup(make_cfg, *SMALL, *ov, trial=t)
        batches.append(MeasurementBatch.of(meas))
        us.append(control_input(meas.force, model.mass))
        m0s.append(m0)
    b = MeasurementBatch.concat(batches)
    seeds = np.array([11 + 2**40 * t for t in range(trials)], dtype=np.uint64)
    inp = ChunkInputs(np.stack(us), b.available, b.obs, b.off, filt.noise(trials), seeds)
    return filt, inp, np.stack(m0s), P0


def test_a_trial_alone_equals_the_trial_in_a_chunk_and_on_any_thread_split(make_cfg):
    """Trial 3 alone and inside a chunk of 8 (run_chunk on the job's threads); the chunk in
    one kernel call and split at b = 3: exactly the same numbers."""
    filt, inp, m0, P0 = chunk_inputs(make_cfg, 8, "loss=0.2", "sensor.clutter_rate=1.0")
    whole, _ = filt.run_chunk(inp, m0, P0)
    alone, _ = filt.run_chunk(inp.rows(np.array([3])), m0[3:4], P0)
    for x, y in zip(whole.numbers(), alone.numbers(), strict=True):
        np.testing.assert_array_equal(x[3], y[0])
    T = inp.avail.shape[1]
    one, two = ChunkOutputs.empty(8, T, 1), ChunkOutputs.empty(8, T, 1)
    st1, st2 = filt.initial_state(m0, P0, inp.seeds), filt.initial_state(m0, P0, inp.seeds)
    k, tau = filt.constants(), filt.model.tau
    smc_advance(0, 8, tau, st1, inp, k, one)
    smc_advance(0, 3, tau, st2, inp, k, two)
    smc_advance(3, 8, tau, st2, inp, k, two)
    for x, y in zip((*one.numbers(), *st1), (*two.numbers(), *st2), strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(one.est, whole.est[:, :, :1])


def test_one_call_over_n_steps_equals_n_calls_of_one_step(make_cfg):
    filt, inp, m0, P0 = chunk_inputs(make_cfg, 3, *RECOVERY[:3])
    T = inp.avail.shape[1]
    st, out = filt.initial_state(m0, P0, inp.seeds), ChunkOutputs.empty(3, T, 1)
    advance(smc_advance, filt.model.tau, st, inp, filt.constants(), out)
    st1, out1 = filt.initial_state(m0, P0, inp.seeds), ChunkOutputs.empty(3, T, 1)
    for t in range(T):
        step = ChunkInputs(
            inp.u[:, t : t + 1], inp.avail[:, t : t + 1], inp.obs, inp.off[:, t : t + 2],
            inp.noise, inp.seeds,
        )  # fmt: skip
        o = ChunkOutputs.empty(3, 1, 1)
        advance(smc_advance, filt.model.tau, st1, step, filt.constants(), o)
        for whole, part in zip(out1.numbers(), o.numbers(), strict=True):
            whole[:, t] = part[:, 0]
    for x, y in zip((*out.numbers(), *st), (*out1.numbers(), *st1), strict=True):
        np.testing.assert_array_equal(x, y)


def two_targets(meas, truth, offset):
    """Every step with an observation gets a second one at the truth + offset (3,)."""
    obs = np.full((meas.obs.shape[0], meas.obs.shape[1] + 1, 3), np.nan)
    obs[:, :-1] = meas.obs
    n_obs = meas.n_obs.copy()
    has = (n_obs > 0) & meas.available
    obs[has, n_obs[has]] = truth.cog[1:][has] + offset
    n_obs[has] += 1
    return obs, n_obs


@pytest.mark.parametrize("max_targets", [1, 2, 3])
def test_capacity_rules(make_cfg, max_targets):
    """A second target's observations raise the mass to about 2: the cloud is resampled to
    particles * min(2, max_targets). An outage below the extraction threshold adds birth
    particles each lost step only while they fit in particles * max_targets +
    birth_particles. The kernel and the reference apply the same rules."""
    from dataclasses import replace

    truth, meas, filt, model, m0, P0 = setup(
        make_cfg, *SMALL, "loss=0", "sensor.p_detect=1.0", "filter.p_detect=0.9",
        f"filter.max_targets={max_targets}",
    )  # fmt: skip
    obs, n_obs = two_targets(meas, truth, np.array([0.05, 0.0, 0.0]))
    meas2 = replace(meas, obs=obs, n_obs=n_obs)
    u = control_input(meas.force, model.mass)
    s, r = filt.init(m0, P0), filt.reference_init(m0, P0)
    for k in range(20):
        s, _ = filt.step(s, u[k], meas2.observations(k))
        r, _ = filt.reference_step(r, u[k], meas2.observations(k))
        assert s.w.size == r.w.size
    assert s.w.sum() == pytest.approx(2.0 / filt.k.p_detect, abs=0.05)  # 2 + (1 - p_D) mass
    assert s.w.size == filt.particles * min(2, max_targets)
    # a step with data but no observation drops the mass to (1 - p_D) mass < 0.5 ...
    s, _ = filt.step(s, u[20], np.zeros((0, 3)))
    r, _ = filt.reference_step(r, u[20], np.zeros((0, 3)))
    assert s.w.size == r.w.size == filt.particles  # ... resampled to one target's worth
    sizes = []
    for _ in range(30):  # ... then an outage: births while they fit
        s, _ = filt.step(s, None, np.zeros((0, 3)))
        r, _ = filt.reference_step(r, None, np.zeros((0, 3)))
        assert s.w.size == r.w.size
        sizes.append(s.w.size)
    C = filt.particles * max_targets + filt.birth_particles
    nb = filt.birth_particles
    want = [min(filt.particles + nb * (i + 1), filt.particles + nb * ((C - filt.particles) // nb))
            for i in range(30)]  # fmt: skip
    assert sizes == want


@njit
def _block_normals(seed, strm, blocks):
    k0, k1 = split(seed)
    out = np.empty((blocks.size, 2))
    for i in range(blocks.size):
        out[i, 0], out[i, 1] = normal_pair(k0, k1, strm, blocks[i])
    return out


def test_draw_layout():
    """Normal j of a use at step k is slot j % 2 of counter block k 2^32 + j // 2; the uses,
    steps and seeds give different numbers."""
    seed, step = 2**63 + 12345, 9
    for use in ("noise", "birth", "reseed", "roughen"):
        got = smc_normals(seed, use, step, 9)
        blocks = step * 2**32 + np.arange(5)
        want = _block_normals(np.uint64(seed), draws.STREAM[f"filter.smc.{use}"], blocks)
        np.testing.assert_array_equal(got, want.ravel()[:9])
    x = [smc_normals(seed, use, 5, 6) for use in ("noise", "birth", "reseed", "roughen")]
    x += [smc_normals(seed, "noise", 6, 6), smc_normals(seed + 1, "noise", 5, 6)]
    assert len({tuple(v) for v in x}) == len(x)


def test_ziggurat_tables():
    """Every layer of the ziggurat has the base strip's area v (rectangle x_i (f(x_{i-1}) -
    f(x_i)), x_0 = 0), so a uniform layer index is right; the tables are numpy's
    (ziggurat_constants.h: ki_double[0], ki_double[2]) to rounding."""
    x, f = ZIG_W * 2.0**52, ZIG_F
    v = x[-1] * f[-1] + np.sqrt(np.pi / 2) * erfc(x[-1] / np.sqrt(2))
    np.testing.assert_allclose(x[1:] * (f[:-1] - f[1:]), v, rtol=1e-12)
    assert ZIG_W[0] * 2.0**52 * f[-1] == pytest.approx(v, rel=1e-15)
    for i, numpy_k in ((0, 0x000EF33D8025EF6A), (2, 0x000C08BE98FBC6A8)):
        assert abs(int(ZIG_K[i]) - numpy_k) < 1e-13 * 2**52


def test_normals_are_standard_normal():
    """4 million draws: Kolmogorov-Smirnov, the tail beyond the base strip's edge r (where
    the ziggurat switches to Marsaglia's tail method) and beyond 4, within 4.5 standard
    errors of N(0, 1)'s."""
    z = np.concatenate([smc_normals(s, "noise", 3, 1_000_000) for s in range(4)])
    assert stats.kstest(z, "norm").pvalue > 1e-3
    for c in (1.0, float(ZIG_R), 4.0):
        n, e = np.count_nonzero(np.abs(z) > c), 2 * stats.norm.sf(c) * z.size
        assert abs(n - e) < 4.5 * np.sqrt(e)
    assert abs(z.mean()) < 4.5 / np.sqrt(z.size) and abs(z.var() - 1) < 4.5 * np.sqrt(2 / z.size)


def test_psd_factor():
    """L L^T = A, L lower triangular: numpy's Cholesky factor for an SPD A; for a singular
    PSD A (rank 2, as a cloud of three distinct particles has) zero columns where A spans
    nothing, and still L L^T = A."""
    rng = np.random.default_rng(0)
    V = rng.normal(size=(6, 6))
    A = V @ V.T + 1e-3 * np.eye(6)
    L = psd_factor(A)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=1e-12, atol=1e-14)
    W = rng.normal(size=(6, 2)) * 1e-3
    S = W @ W.T
    L = psd_factor(S)
    assert np.isfinite(L).all() and (np.triu(L, 1) == 0).all()
    np.testing.assert_allclose(L @ L.T, S, rtol=0, atol=1e-12 * np.abs(S).max())
    assert np.count_nonzero(np.abs(np.diag(L)) > 0) == 2
