"""PHD-HA's compiled chunk kernel (filters/compiled/phd_ha.py) against its Python oracle
(phd_ha.PhdHa.reference_step: numpy's eigh for the projection), and the properties every
chunk kernel keeps.

Tolerance. The kernel's mixture arithmetic is GM-PHD's (compiled/phd.py, bit for bit with
the generic kernels the oracle calls); what differs is the Sage-Husa step: the projection
onto eigenvalues >= r_floor by Jacobi rotations instead of LAPACK's eigh (the two agree to
PROJ_EPS eps ||A||: test_psd_floor_is_numpys_eigh_projection), the gate's Mahalanobis
distance by Cholesky instead of LU (a decision, the same unless a distance lies within
~eps of the gate or of another's). R_k = (1 - d_k) R_{k-1} + d_k (...) remembers a step's
difference with weight (1 - d_k) ~ b, i.e. over 1 / (1 - b) steps, so the adapted R's
relative deviation is at most RTOL = PROJ_EPS eps / (1 - b) (2.4e-13 at b = 0.97); the
GM-PHD update is Lipschitz in R with a relative constant <= 1 (K = P S^-1, S = H P H^T + R),
so one step's estimates and covariances get the same bound -- and the covariance carries a
difference on through its Riccati recursion, which contracts it by rho^2 a step (rho ~ 0.9,
the spectral radius of (I - K H) F), so it settles at RTOL / (1 - rho^2) = 5.3 RTOL: the
covariances' bound (outages, where P grows and R's weight in the update falls, reach it).
Observed: R within 53 eps, estimates within 160 eps, covariances within 1,740 eps (RTOL is
1,070 eps, the covariances' bound 5,600 eps).
"""

import numpy as np
import pytest
from chunk_oracle import (
    assert_independent_of_chunk_and_threads,
    assert_stream_equals_steps,
    chunk,
    oracle,
    run_kernel,
    step_slice,
)
from numba import njit

from stbphd_cli.filters.compiled import ChunkOutputs, advance
from stbphd_cli.filters.compiled.phd_ha import jacobi3, psd_floor
from stbphd_cli.filters.phd_ha import psd_floor as numpy_psd_floor

EPS = np.finfo(float).eps
PROJ_EPS = 32  # the projection's agreement with numpy's, in eps ||A|| (the two errors' sum)
B = 8

STREAMS = {
    "default": (),
    "loss-clutter": ("loss=0.2", "sensor.clutter_rate=1.0"),
    "missed-detections": ("sensor.p_detect=0.7", "sensor.clutter_rate=0.5"),
    "outages": ("dropout=burst", "loss=0.5"),  # lost-track recovery: re-acquisition birth
    "kinematic": ("filter.prediction=kinematic",),
    "paper-world": ("world=paper",),
    "at-capacity": ("sensor.clutter_rate=3", "filter.max_components=2"),
}


@njit(cache=True)
def project(A, floor):
    out, V, lam = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    psd_floor(A.copy(), floor, out, V, lam)
    return out


@njit(cache=True)
def decompose(A):
    V, lam = np.empty((3, 3)), np.empty(3)
    jacobi3(A.copy(), V, lam)
    return V, lam


def symmetric(rng, kind):
    """A random symmetric 3x3 of a kind that stresses an eigensolver: generic, a repeated
    eigenvalue, eigenvalues over 12 decades of both signs, a near-repeated pair."""
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    lam = {
        0: lambda: rng.standard_normal(3),
        1: lambda: np.array([1.0, 1.0, rng.standard_normal()]),
        2: lambda: 10.0 ** rng.uniform(-12, 0, 3) * rng.choice([-1.0, 1.0], 3),
        3: lambda: np.array([1.0, 1.0 + 1e-14, -1.0]),
    }[kind]()
    A = (Q * lam) @ Q.T
    return 0.5 * (A + A.T) * 1e-5, np.abs(lam).max() * 1e-5  # R's scale (m^2)


def test_psd_floor_is_numpys_eigh_projection():
    """Jacobi's decomposition reconstructs A within 8 eps ||A|| with V orthogonal within 16
    eps; the projection agrees with numpy's eigh projection within PROJ_EPS eps of the
    larger of ||A|| and the floor, is exactly symmetric, and has eigenvalues >= floor."""
    rng = np.random.default_rng(7)
    for i in range(2000):
        A, scale = symmetric(rng, i % 4)
        V, lam = decompose(A)
        nA = np.linalg.norm(A)
        assert np.linalg.norm((V * lam) @ V.T - A) <= 8 * EPS * nA
        assert np.linalg.norm(V.T @ V - np.eye(3)) <= 16 * EPS
        floor = rng.uniform(0, 2) * scale
        got = project(A, floor)
        assert np.array_equal(got, got.T)
        assert np.linalg.norm(got - numpy_psd_floor(A, floor)) <= PROJ_EPS * EPS * max(nA, floor)
        assert np.linalg.eigvalsh(got).min() >= floor - PROJ_EPS * EPS * max(nA, floor)


def test_psd_floor_by_hand():
    """A diagonal matrix needs no rotation: the negative eigenvalue is raised to the floor
    exactly, the others stay; a 2x2 block [[a, c], [c, a]] has eigenvalues a +- c along
    (1, +-1) / sqrt(2)."""
    np.testing.assert_array_equal(project(np.diag([-1.0, 2.0, 3.0]), 0.5), np.diag([0.5, 2.0, 3.0]))
    A = np.array([[1.0, 3.0, 0.0], [3.0, 1.0, 0.0], [0.0, 0.0, 2.0]])  # eigenvalues 4, -2, 2
    want = 4 * np.outer([1, 1], [1, 1]) / 2 + 0.5 * np.outer([1, -1], [1, -1]) / 2
    np.testing.assert_allclose(project(A, 0.5)[:2, :2], want, rtol=0, atol=8 * EPS * 4)
    assert project(A, 0.5)[2, 2] == 2.0


@pytest.mark.parametrize("ov", list(STREAMS.values()), ids=list(STREAMS))
def test_kernel_equals_python_oracle(make_cfg, ov):
    """Eight trials in one chunk against each trial's Python stepping: the same estimate
    counts and adaptation steps exactly, estimates, covariances and the final adapted R
    within RTOL (module docstring); at capacity at most max_components components, as in
    the oracle."""
    c = chunk(make_cfg, "phd_ha", ov, range(B))
    rtol = PROJ_EPS * EPS / (1 - c.filt.b)
    st, out = run_kernel(c)
    for b in range(B):
        trace, s = oracle(c, b)
        np.testing.assert_array_equal(out.n_est[b], trace.n_est)
        kk = trace.est.shape[1]
        assert np.isnan(out.est[b, :, kk:]).all()
        np.testing.assert_allclose(out.est[b, :, :kk], trace.est, rtol=rtol, atol=0)
        have = trace.n_est > 0
        scale = np.abs(trace.est_cov[have]).max(axis=(1, 2))[:, None, None]
        riccati = rtol / (1 - 0.9**2)
        assert (np.abs(out.est_cov[b][have] - trace.est_cov[have]) <= riccati * scale).all()
        assert np.isnan(out.est_cov[b][~have]).all()
        assert st.k[b] == s.k == np.count_nonzero(c.inp.avail[b])
        assert st.J[b] == s.phd.gm.size <= c.filt.phd.max_components
        assert (np.abs(st.R[b] - s.R) <= rtol * np.abs(s.R).max()).all()
    assert np.isnan(out.kl).all() and not out.fired.any() and np.isnan(out.refs).all()


def test_without_adaptation_the_kernel_is_the_oracle_bit_for_bit(make_cfg):
    """A gate no observation enters (probability 1e-12) leaves R = the model's: the kernel
    is then GM-PHD's arithmetic throughout and equals the oracle exactly, so the tolerance
    above is the Sage-Husa step's alone."""
    c = chunk(make_cfg, "phd_ha", (*STREAMS["loss-clutter"], "filter.gate_prob=1e-12"), range(4))
    st, out = run_kernel(c)
    for b in range(4):
        trace, s = oracle(c, b)
        kk = trace.est.shape[1]
        np.testing.assert_array_equal(out.est[b, :, :kk], trace.est)
        np.testing.assert_array_equal(out.est_cov[b], trace.est_cov)
        np.testing.assert_array_equal(st.R[b], s.R)
        np.testing.assert_array_equal(s.R, c.filt.model.R)


def test_a_trial_does_not_depend_on_its_chunk_or_the_threads(make_cfg):
    """Trial 3 alone, inside a chunk of 8 on threads, inside it on one thread, and the
    chunk split in two calls: the same numbers exactly."""
    assert_independent_of_chunk_and_threads(
        chunk(make_cfg, "phd_ha", STREAMS["loss-clutter"], range(8))
    )


def test_one_call_over_the_stream_equals_a_call_per_step(make_cfg):
    """The kernel over 100 steps and 100 one-step calls carrying the state (the closed
    loop's use): the same outputs and final states exactly."""
    assert_stream_equals_steps(chunk(make_cfg, "phd_ha", STREAMS["outages"], range(4)))


def test_state_stays_valid_at_every_step(make_cfg):
    """Stepping the kernel (one step a call): weights >= 0, heaviest first, at most cap;
    every covariance exactly symmetric and positive definite; the adapted R exactly
    symmetric with eigenvalues >= r_floor (to the projection's rounding); k counts the
    steps whose F/T sample arrived."""
    c = chunk(make_cfg, "phd_ha", STREAMS["missed-detections"], range(4))
    f = c.filt
    st = f.initial_state(c.m0, c.P0)
    for t in range(c.inp.avail.shape[1]):
        advance(f.KERNEL, f.model.tau, st, step_slice(c.inp, t), f.constants(),
                ChunkOutputs.empty(4, 1, f.cap))  # fmt: skip
        for b in range(4):
            J = st.J[b]
            w, P = st.w[b, :J], st.P[b, :J]
            assert 0 < J <= f.cap and (w >= 0).all() and (np.diff(w) <= 0).all()
            np.testing.assert_array_equal(P, np.swapaxes(P, 1, 2))
            assert (np.linalg.eigvalsh(P) > 0).all()
            R = st.R[b]
            np.testing.assert_array_equal(R, R.T)
            assert np.linalg.eigvalsh(R).min() >= f.floor - PROJ_EPS * EPS * np.linalg.norm(R)
        np.testing.assert_array_equal(st.k, c.inp.avail[:, : t + 1].sum(axis=1))
