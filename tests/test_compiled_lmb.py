"""The compiled LMB chunk kernel (filters/compiled/lmb.py) against its Python reference
(lmb.LmbReference, the recursion stepped in Python), and the properties a chunk kernel keeps.

Tolerance. The kernel does the reference's operations in the reference's order (the compiled
Gaussian helpers are the same arithmetic; scipy's logsumexp and numpy's pairwise sums are
reproduced step for step), so where numpy's exp / log / log1p loops are the libm calls the
kernel makes -- no AVX-512 dispatch of them, checked by `elementary.numpy_is_libm` -- every
number is equal bit for bit. Where numpy dispatches them to AVX-512, the reference
comparison runs in a child process with that dispatch turned off (NPY_DISABLE_CPU_FEATURES),
bit for bit there: a near tie between two tracks' weights (an extraction at its threshold,
the order of two estimates) goes whichever way the last bit says, so no tolerance holds
across it.
Elsewhere those loops may round differently by an ulp or two: a relative
1e-16 in a weight, or, through an exponent ln w of magnitude up to ~700 (ln kappa without
clutter is -700), 700 eps = 1.6e-13 in exp(ln w); the golden runs' bound for a contracting
filter (50 eps a step, a contraction factor 10, a safety factor 10: 1.1e-12) times that
amplification's 1e2 gives RTOL = 1e-10 of each quantity's scale.

Streams: synthetic, so that every path is exercised -- losses (Bernoulli and bursts),
missed detections, dense clutter around the target (several gated observations), tracks
lost and re-acquired by birth (several tracks at once), the heavy-tailed noise mixture, the
kinematic prediction, the capacities.
"""

import os
import subprocess
import sys
from dataclasses import fields

import numpy as np
import pytest
from elementary import avx512_targets, numpy_is_libm

from stbphd_cli.filters import lmb as lmb_module
from stbphd_cli.filters.common import prior_cov
from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs, advance
from stbphd_cli.filters.compiled.lmb import lmb_advance
from stbphd_cli.filters.gaussian import GaussianMixture
from stbphd_cli.filters.lmb import LmbReference, LmbState, Track, gated_observations
from stbphd_cli.pipeline import build_filter

RTOL = 1e-10


EXACT = numpy_is_libm("exp", "log", "log1p")
AVX512 = avx512_targets()
# compared in a child without numpy's AVX-512 loops (test_..._without_numpys_avx512)
IN_CHILD = not EXACT and AVX512 and not os.environ.get("NPY_DISABLE_CPU_FEATURES")


def assert_close(got, want, what=""):
    """Bit for bit where the arithmetic is the same, else within RTOL of the scale."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    if EXACT:
        np.testing.assert_array_equal(got, want, err_msg=what)
    else:
        scale = np.nanmax(np.abs(want), initial=1e-300)
        np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * scale, err_msg=what)


def make_filter(make_cfg, *ov):
    cfg = make_cfg("filter=lmb", *ov)
    return build_filter(cfg, 5.0)[0], prior_cov(cfg.filter)


def reference(filt) -> LmbReference:
    """The Python reference with the filter's own constants."""
    return LmbReference(*[getattr(filt, f.name) for f in fields(LmbReference)])


def streams(filt, B, T, seed, loss=0.1, burst=False, p_d=0.9, clutter=2.0, box=0.04):
    """B synthetic streams of T steps: a CoG accelerating at random (the control u = its
    acceleration plus noise), the observation H x + N(0, R) with probability p_d, Poisson
    clutter uniform in a box of half-width `box` (m) around it, observations in random order;
    lost steps (probability `loss`, or Markov bursts of mean length 10) carry none. Returns
    ChunkInputs and the priors m0 (B, 6)."""
    rng = np.random.default_rng(seed)
    mdl = filt.model
    x = np.zeros((B, 6))
    x[:, :3] = 0.25
    x[:, 3:] = rng.normal(0.0, 0.02, (B, 3))
    m0 = x + rng.normal(0.0, 0.005, (B, 6))
    LR = np.linalg.cholesky(mdl.R)
    u, avail = np.zeros((B, T, 3)), np.zeros((B, T), dtype=bool)
    obs, off = [], np.zeros((B, T + 1), dtype=np.int64)
    lost = np.zeros(B, dtype=bool)
    n = 0
    for b in range(B):
        off[b, 0] = n
        for t in range(T):
            a = rng.normal(0.0, 0.5, 3)
            x[b] = mdl.F @ x[b] + mdl.G @ a
            if burst:
                lost[b] = rng.random() < (0.9 if lost[b] else loss / 9)
            else:
                lost[b] = rng.random() < loss
            avail[b, t] = not lost[b]
            u[b, t] = a + rng.normal(0.0, 0.05, 3)
            if avail[b, t]:
                Z = [x[b, :3] + LR @ rng.normal(size=3)] if rng.random() < p_d else []
                Z += list(x[b, :3] + rng.uniform(-box, box, (rng.poisson(clutter), 3)))
                rng.shuffle(Z)
                obs += Z
                n += len(Z)
            off[b, t + 1] = n
    obs = np.array(obs, dtype=float).reshape(-1, 3)
    return ChunkInputs(u, avail, obs, off, filt.noise(B), np.zeros(B, dtype=np.uint64)), m0


def run_kernel(filt, inp, m0, P0, slots=None):
    """The kernel over whole streams from the priors: (outputs, final state)."""
    B, T = inp.avail.shape
    st = filt.initial_state(m0, P0)
    out = ChunkOutputs.empty(B, T, slots or filt.cap)
    advance(filt.KERNEL, filt.model.tau, st, inp, filt.constants(), out)
    return out, st


def step_reference(ref, inp, b, m0, P0):
    """Trial b stepped by the reference: (its per-step outputs, final state)."""
    s, outs = ref.init(m0[b], P0), []
    for t in range(inp.avail.shape[1]):
        have = inp.avail[b, t]
        Z = inp.obs[inp.off[b, t] : inp.off[b, t + 1]]
        s, o = ref.step(s, inp.u[b, t] if have else None, Z)
        outs.append((o, len(s.tracks)))
    return outs, s


def assert_same_state(got: LmbState, want: LmbState, what=""):
    assert [t.label for t in got.tracks] == [t.label for t in want.tracks], what
    assert got.next_label == want.next_label, what
    for a, b in zip(got.tracks, want.tracks, strict=True):
        assert a.gm.size == b.gm.size, what
        assert_close(a.r, b.r, what)
        for x, y in ((a.gm.weights, b.gm.weights), (a.gm.means, b.gm.means)):
            assert_close(x, y, what)
        assert_close(a.gm.covs, b.gm.covs, what)
    assert_close(got.anchor, want.anchor, what)
    np.testing.assert_array_equal(got.last_u, want.last_u)


CASES = {
    "clutter": (("sensor.clutter_rate=1", "filter.p_survival=0.9"), dict(p_d=0.7, clutter=4)),
    "heavy_tail": (
        (
            "sensor.clutter_rate=1",
            "filter.noise_scales=[1,10]",
            "filter.noise_weights=[0.8,0.2]",
            "filter.p_survival=0.95",
        ),
        dict(burst=True, loss=0.3, clutter=3),
    ),
    "kinematic": (("filter.prediction=kinematic", "sensor.clutter_rate=0.5"), dict(loss=0.3)),
    "capacity": (
        (
            "sensor.clutter_rate=2",
            "filter.p_survival=0.8",
            "filter.max_tracks=2",
            "filter.max_gated=1",
        ),
        dict(p_d=0.6, clutter=6),
    ),  # fmt: skip
    "clean": (("sensor.clutter_rate=0", "sensor.p_detect=0.98"), dict(clutter=0.0)),
}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("case", sorted(CASES))
def test_kernel_equals_the_python_reference(make_cfg, monkeypatch, case, seed):
    """Every output of every step and every trial's final state (labels, existences,
    mixtures, anchor) equal the reference's; the streams reach what they are there for
    (several tracks, births, several hypotheses a step)."""
    if IN_CHILD:
        pytest.skip("numpy's AVX-512 exp/log here: compared by the child process of the next test")
    ov, kw = CASES[case]
    filt, P0 = make_filter(make_cfg, *ov)
    inp, m0 = streams(filt, 6, 50, seed, **kw)
    out, st = run_kernel(filt, inp, m0, P0)
    ref = reference(filt)
    hyps = []
    options = lmb_module.bernoulli_options

    def counted(n_tracks, gated):
        hyps.append(options(n_tracks, gated))
        return hyps[-1]

    monkeypatch.setattr(lmb_module, "bernoulli_options", counted)
    most = 0
    for b in range(inp.avail.shape[0]):
        outs, s = step_reference(ref, inp, b, m0, P0)
        for t, (o, n_tracks) in enumerate(outs):
            n = o.est.shape[0]
            assert out.n_est[b, t] == n, (b, t)
            assert_close(out.est[b, t, :n], o.est, f"est {b} {t}")
            assert np.isnan(out.est[b, t, n:]).all()
            assert_close(out.est_cov[b, t], o.est_cov, f"est_cov {b} {t}")
            most = max(most, n_tracks)
        assert_same_state(filt.from_kernel(st, b), s, f"trial {b}")
    assert np.isnan(out.kl).all() and not out.fired.any() and np.isnan(out.refs).all()
    if case in ("clutter", "heavy_tail", "kinematic"):  # births, several confirmed, gated
        assert most >= 2 and out.n_est.max() >= 2 and max(len(h) for h in hyps) > 15
    if case == "capacity":
        assert most == 2


def test_the_reference_comparison_without_numpys_avx512():
    """Where numpy dispatches exp / log / log1p to AVX-512 (they then round differently from
    the libm calls the kernel makes), the comparison above runs in a child process with that
    dispatch off, where they are libm's: every case and seed passes there, bit for bit."""
    if not IN_CHILD:
        pytest.skip("numpy's elementary functions are compared in this process")
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(AVX512)}
    test = f"{__file__}::test_kernel_equals_the_python_reference"
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", test],
        env=env, capture_output=True, text=True, timeout=1200,
    )  # fmt: skip
    last = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-2000:]
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert f"{len(CASES) * 3} passed" in last and "skipped" not in last, last


def test_a_crowded_step_grows_the_hypothesis_buffer(make_cfg):
    """Four tracks at one place and five observations around it: 6^4 = 1296 joint
    hypotheses (more than the kernel's first buffer of 64), then the kernel's step equals
    the reference's."""
    filt, P0 = make_filter(make_cfg, "sensor.clutter_rate=1", "filter.max_gated=4")
    m = np.array([0.25, 0.25, 0.2, 0.0, 0.0, 0.01])
    rng = np.random.default_rng(3)
    tracks = tuple(
        Track(i, r, GaussianMixture(np.ones(1), (m + 1e-3 * i)[None], P0[None]))
        for i, r in enumerate([0.9, 0.5, 0.3, 0.2])
    )
    s = LmbState(tracks, 4, np.zeros(3), m.copy())
    Z = m[:3] + rng.normal(0, 0.004, (5, 3))
    u = np.array([0.0, 0.0, 0.1])
    ref = reference(filt)
    gated = [
        gated_observations(Z, t.gm.means[0], t.gm.covs[0], filt.model.H, filt.model.R, filt.gate, 4)
        for t in ref.predict(s, u).tracks
    ]  # fmt: skip
    assert [len(g) for g in gated] == [4, 4, 4, 4]
    got, out = filt.step(s, u, Z)
    want, o = ref.step(s, u, Z)
    assert_same_state(got, want)
    assert_close(out.est, o.est)
    assert_close(out.est_cov, o.est_cov)
    assert len(got.tracks) == 4


def test_no_birth_at_the_track_capacity(make_cfg):
    """max_tracks tracks, none confirmed: neither kernel nor reference adds a birth; one
    fewer: both add it."""
    filt, P0 = make_filter(make_cfg, "filter.max_tracks=2")
    m = np.array([0.25, 0.25, 0.2, 0.0, 0.0, 0.0])
    gm = GaussianMixture(np.ones(1), m[None], P0[None])
    for n, births in ((2, 0), (1, 1)):
        s = LmbState(tuple(Track(i, 0.2, gm) for i in range(n)), n, np.zeros(3), m)
        got, _ = filt.step(s, None, np.zeros((0, 3)))
        want, _ = reference(filt).step(s, None, np.zeros((0, 3)))
        assert len(got.tracks) == len(want.tracks) == n + births
        assert_same_state(got, want)


def test_gate_keeps_the_nearest_observations_in_index_order():
    """d2 = |z|^2 for S = I: of the five inside the gate (d2 = 4, 1, 9, 1, 0.25; one at 25
    outside) the three nearest are 4, 1, 1 by distance and ties by index: indices 1, 3, 4,
    returned in index order."""
    Z = np.array([[2.0, 0, 0], [1, 0, 0], [0, 3, 0], [0, 0, 1], [0.5, 0, 0], [5, 0, 0]])
    H, R = np.hstack([np.eye(3), np.zeros((3, 3))]), np.eye(3)
    P = np.diag([0.0, 0, 0, 1, 1, 1]) + 1e-300 * np.eye(6)
    assert gated_observations(Z, np.zeros(6), P, H, R, 10.0, 8) == [0, 1, 2, 3, 4]
    assert gated_observations(Z, np.zeros(6), P, H, R, 10.0, 3) == [1, 3, 4]
    assert gated_observations(Z, np.zeros(6), P, H, R, 10.0, 1) == [4]


def test_invariants_every_step(make_cfg):
    """Stepping the kernel through a cluttered stream with losses: existences in [0, 1],
    each track's weights heaviest first and summing to 1 up to what pruning removed (each
    dropped component weighs < 1e-5; an update restores the missed part's share: the deficit
    stays ~4e-5 here, 1e-3 would be a mixture left unnormalised), exactly symmetric positive
    definite covariances, at most max_tracks tracks of at most max_components components."""
    filt, P0 = make_filter(make_cfg, "sensor.clutter_rate=1", "filter.p_survival=0.9")
    inp, m0 = streams(filt, 1, 80, 4, p_d=0.7, clutter=4)
    s = filt.init(m0[0], P0)
    for t in range(80):
        Z = inp.obs[inp.off[0, t] : inp.off[0, t + 1]]
        s, _ = filt.step(s, inp.u[0, t] if inp.avail[0, t] else None, Z)
        assert len(s.tracks) <= filt.max_tracks
        for tr in s.tracks:
            w, P = tr.gm.weights, tr.gm.covs
            assert 0.0 <= tr.r <= 1.0
            assert 0 < w.size <= filt.max_components and (np.diff(w) <= 0).all()
            assert 1 - 1e-3 <= w.sum() <= 1 + 1e-12
            np.testing.assert_array_equal(P, np.swapaxes(P, 1, 2))
            assert (np.linalg.eigvalsh(P) > 0).all()


def test_a_trial_does_not_depend_on_its_chunk_or_threads(make_cfg):
    """Trial 3 alone, inside a chunk of 8 on threads, and in the chunk cut into two blocks
    on one thread: the same numbers exactly."""
    filt, P0 = make_filter(make_cfg, "sensor.clutter_rate=1", "filter.p_survival=0.9")
    inp, m0 = streams(filt, 8, 60, 5, p_d=0.7, clutter=4)
    whole, st = run_kernel(filt, inp, m0, P0)
    alone, st3 = run_kernel(filt, inp.rows(np.array([3])), m0[[3]], P0)
    blocks = ChunkOutputs.empty(8, 60, filt.cap)
    st2 = filt.initial_state(m0, P0)
    for b0, b1 in ((0, 3), (3, 8)):
        lmb_advance(b0, b1, filt.model.tau, st2, inp, filt.constants(), blocks)
    for x, y, z in zip(whole.numbers(), alone.numbers(), blocks.numbers(), strict=True):
        np.testing.assert_array_equal(x[3], y[0])
        np.testing.assert_array_equal(x, z)
    for x, y, z in zip(st, st3, st2, strict=True):
        np.testing.assert_array_equal(x[3], y[0])
        np.testing.assert_array_equal(x, z)


def test_one_call_over_n_steps_equals_n_calls_of_one_step(make_cfg):
    filt, P0 = make_filter(make_cfg, "sensor.clutter_rate=1", "filter.prediction=kinematic")
    inp, m0 = streams(filt, 4, 40, 6, burst=True, loss=0.3, clutter=3)
    whole, st = run_kernel(filt, inp, m0, P0)
    st1 = filt.initial_state(m0, P0)
    for t in range(40):
        one = ChunkInputs(
            inp.u[:, t : t + 1], inp.avail[:, t : t + 1], inp.obs, inp.off[:, t : t + 2],
            inp.noise, inp.seeds,
        )  # fmt: skip
        out = ChunkOutputs.empty(4, 1, filt.cap)
        advance(filt.KERNEL, filt.model.tau, st1, one, filt.constants(), out)
        for x, y in zip(whole.numbers(), out.numbers(), strict=True):
            np.testing.assert_array_equal(x[:, t], y[:, 0])
    for x, y in zip(st, st1, strict=True):
        np.testing.assert_array_equal(x, y)


def test_fewer_estimate_slots_rerun_the_trials_that_need_more(make_cfg):
    """run_chunk with one slot a step: the trials extracting more run again with max_tracks
    slots, and every estimate is there as with max_tracks slots from the start."""
    filt, P0 = make_filter(make_cfg, "sensor.clutter_rate=1", "filter.p_survival=0.9")
    inp, m0 = streams(filt, 8, 60, 5, p_d=0.7, clutter=4)
    full, _ = filt.run_chunk(inp, m0, P0, slots=filt.cap)
    one, _ = filt.run_chunk(inp, m0, P0, slots=1)
    assert full.n_est.max() >= 2
    for x, y in zip(full.numbers(), one.numbers(), strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_covariance_not_positive_definite_is_refused_as_the_reference_refuses_it(make_cfg):
    filt, P0 = make_filter(make_cfg)
    inp, m0 = streams(filt, 1, 5, 7, loss=0.0)
    with pytest.raises(np.linalg.LinAlgError):
        step_reference(reference(filt), inp, 0, m0, -P0)
    with pytest.raises(np.linalg.LinAlgError):
        run_kernel(filt, inp, m0, -P0)
