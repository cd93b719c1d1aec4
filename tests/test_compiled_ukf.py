"""The UKF's compiled chunk kernel (filters/compiled/ukf.py) against filterpy's UKF (the
Python oracle kalman.Ukf.reference_step: MerweScaledSigmaPoints, unscented_transform) and,
the CoG model being linear, against the Kalman filter's kernel; and the properties every
chunk kernel keeps.

Tolerance. Merwe's weights at alpha = 1e-3 are ~1 / alpha^2: Wm_0 = lambda / (n + lambda)
~ -1e6 and Wm_i = 1 / (2 (n + lambda)) ~ 8e4, summing to 1, so every weighted sum of the 13
sigma points cancels ~1e6-sized terms. Rounding order (this kernel adds in index order,
filterpy in BLAS's) decides the last bits, so two UKFs (or a UKF and the KF) agree to:
- means: u_W = eps sum_i |Wm_i| max|x| per weighted sum (1.2e-10 m for a CoG 0.27 m from
  the origin); a step has two (the prediction and the predicted observation), each at most
  gamma_12 = 12 u_W by the recursive-summation bound, and the filter forgets what earlier
  steps left: we allow MEAN_TOL = 30 u_W (observed <= 3.2 u_W on these streams);
- covariances: a residual X_i - m is rounded absolutely by eps max|x| against its size
  sqrt((n + lambda) P_ii), i.e. relatively by u_P = eps max|x| / sqrt((n + lambda) min P_ii)
  (~8e-12), and P is bilinear in the residuals: we allow |dP_ac| <= COV_TOL u_P
  sqrt(P_aa P_cc), COV_TOL = 30 (observed <= 4.7 u_P).
The Kalman filter rounds at ~eps: its own share is negligible beside these. With alpha = 1
(no cancellation: u_W ~ eps |x|, 1e6 times smaller) the kernel is within 7 u_W and 2.3 u_P
of the Kalman filter: the bounds scale with the weights, as derived.
"""

import numpy as np
import pytest
from chunk_oracle import (
    assert_independent_of_chunk_and_threads,
    assert_stream_equals_steps,
    chunk,
    oracle,
    run_kernel,
)
from filterpy.kalman import MerweScaledSigmaPoints
from numba import njit

from stbphd_cli.filters.compiled.ukf import sigma_points

EPS = np.finfo(float).eps
MEAN_TOL, COV_TOL = 30, 30
B = 6

STREAMS = {
    "default": (),
    "loss-clutter": ("loss=0.2", "sensor.clutter_rate=1.0"),
    "missed-detections": ("sensor.p_detect=0.7",),
    "outages": ("dropout=burst", "loss=0.5"),
    "kinematic": ("filter.prediction=kinematic",),
    "paper-world": ("world=paper",),
}


def units(k, m, P):
    """(u_W, u_P) of the module docstring for a trial's means m (..., 6) and covariances P
    (..., 6, 6)."""
    x, p_min = np.abs(m).max(), np.diagonal(P, 0, -2, -1).min()
    return EPS * np.abs(k.Wm).sum() * x, EPS * x / np.sqrt(k.scale * p_min)


def assert_close(est, cov, est_ref, cov_ref, u_W, u_P):
    """Means within MEAN_TOL u_W (m), covariances within COV_TOL u_P sqrt(P_aa P_cc)."""
    assert np.abs(est - est_ref).max() <= MEAN_TOL * u_W
    sd = np.sqrt(np.diagonal(cov_ref, 0, -2, -1))
    scale = sd[..., :, None] * sd[..., None, :]
    assert (np.abs(cov - cov_ref) <= COV_TOL * u_P * scale).all()


@njit(cache=True)
def kernel_sigma_points(m, P, scale):
    X, L = np.empty((13, 6)), np.empty((2, 6, 6))
    ok = sigma_points(m.reshape(1, 6), P.reshape(1, 6, 6), 0, scale, X, L)
    return X, ok


def test_sigma_points_and_weights_are_filterpys():
    """The kernel's sigma points are filterpy's (m +- the Cholesky columns of (n + lambda)
    P) to the factor's rounding, and its constants are filterpy's weights and spread."""
    rng = np.random.default_rng(3)
    pts = MerweScaledSigmaPoints(6, 1e-3, 2.0, 0.0)
    scale = pts.alpha**2 * (6 + pts.kappa) - 6 + 6
    for _ in range(50):
        A = rng.standard_normal((6, 6)) * 1e-3
        P = A @ A.T + 1e-8 * np.eye(6)
        m = rng.uniform(-0.5, 0.5, 6)
        X, ok = kernel_sigma_points(m, P, scale)
        assert ok
        assert np.abs(X - pts.sigma_points(m, P)).max() <= 4 * EPS * np.abs(m).max()
    _, ok = kernel_sigma_points(np.zeros(6), -np.eye(6), scale)
    assert not ok  # not positive definite: the trial stops (scipy's cholesky raises)


@pytest.mark.parametrize("ov", list(STREAMS.values()), ids=list(STREAMS))
def test_kernel_equals_filterpy_ukf(make_cfg, ov):
    """Six trials in one chunk against each trial's filterpy UKF: estimates, their
    covariances and the final state (velocity included) within the module's bounds."""
    c = chunk(make_cfg, "ukf", ov, range(B))
    k = c.filt.constants()
    np.testing.assert_array_equal(k.Wm, c.filt.points.Wm)
    np.testing.assert_array_equal(k.Wc, c.filt.points.Wc)
    st, out = run_kernel(c)
    assert (out.n_est == 1).all()
    for b in range(B):
        trace, s = oracle(c, b)
        x = np.concatenate([trace.est.ravel(), s.m])
        u_W, u_P = units(k, x, trace.est_cov)
        assert_close(out.est[b, :, 0], out.est_cov[b], trace.est[:, 0], trace.est_cov, u_W, u_P)
        u_W, u_P = units(k, x, s.P)
        assert_close(st.m[b], st.P[b], s.m, s.P, u_W, u_P)
        np.testing.assert_array_equal(st.last_u[b], s.last_u)


UNCANCELLED = {"alpha-1": ("loss=0.2", "sensor.clutter_rate=1.0", "filter.alpha=1.0")}


@pytest.mark.parametrize(
    "ov", [*STREAMS.values(), *UNCANCELLED.values()], ids=[*STREAMS, *UNCANCELLED]
)
def test_kernel_equals_the_kalman_filter(make_cfg, ov):
    """The CoG model is linear: the UKF is the Kalman filter (kf's kernel, Joseph form) up
    to the UKF's rounding, gating included. With alpha = 1 the weights (0, 1/12, ...; Wc_0 =
    2) do not cancel and the same bounds, now ~1e6 times tighter (u_W ~ eps |x|), still
    hold: the tolerance is the weights' cancellation and nothing else."""
    c = chunk(make_cfg, "ukf", ov, range(B))
    kf = chunk(make_cfg, "kf", [o for o in ov if not o.startswith("filter.alpha")], range(B))
    st, out = run_kernel(c)
    st_kf, out_kf = run_kernel(kf)
    for b in range(B):
        x = np.concatenate([out_kf.est[b].ravel(), st_kf.m[b]])
        u_W, u_P = units(c.filt.constants(), x, out_kf.est_cov[b])
        assert_close(out.est[b], out.est_cov[b], out_kf.est[b], out_kf.est_cov[b], u_W, u_P)


def test_a_trial_does_not_depend_on_its_chunk_or_the_threads(make_cfg):
    """Trial 3 alone, inside a chunk of 8 on threads, inside it on one thread, and the
    chunk split in two calls: the same numbers exactly."""
    assert_independent_of_chunk_and_threads(
        chunk(make_cfg, "ukf", STREAMS["loss-clutter"], range(8))
    )


def test_one_call_over_the_stream_equals_a_call_per_step(make_cfg):
    """The kernel over 100 steps and 100 one-step calls carrying the state: the same
    outputs and final states exactly; every covariance exactly symmetric and positive
    definite."""
    st, out = assert_stream_equals_steps(chunk(make_cfg, "ukf", STREAMS["outages"], range(4)))
    np.testing.assert_array_equal(out.est_cov, np.swapaxes(out.est_cov, -1, -2))
    np.testing.assert_array_equal(st.P, np.swapaxes(st.P, -1, -2))
    assert (np.linalg.eigvalsh(out.est_cov) > 0).all() and (np.linalg.eigvalsh(st.P) > 0).all()
