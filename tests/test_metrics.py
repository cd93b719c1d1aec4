"""Metrics against brute force and hand-computed values."""

import itertools

import numpy as np
import pytest
from elementary import numpy_is_libm
from hypothesis import given, settings
from hypothesis import strategies as st

from stbphd_cli.scoring.metrics import atcd, nees, ospa, set_distance


def ospa_brute(X, Y, c, p):
    m, n = len(X), len(Y)
    if m == 0 and n == 0:
        return 0.0
    if m > n:
        X, Y, m, n = Y, X, n, m
    best = min(
        sum(min(c, np.linalg.norm(X[i] - Y[pi[i]])) ** p for i in range(m))
        for pi in itertools.permutations(range(n))
    )
    return ((best + c**p * (n - m)) / n) ** (1 / p)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 5),
    st.integers(0, 5),
    st.floats(0.1, 3.0),
    st.sampled_from([1.0, 2.0, 3.0]),
    st.integers(0, 10_000),
)
def test_ospa_equals_brute_force(m, n, c, p, seed):
    rng = np.random.default_rng(seed)
    X, Y = rng.normal(size=(m, 3)), rng.normal(size=(n, 3))
    assert ospa(X, Y, c, p) == pytest.approx(ospa_brute(X, Y, c, p), rel=1e-12, abs=1e-12)


def test_ospa_special_cases():
    x = np.zeros((1, 3))
    assert ospa(x, np.array([[0.03, 0.04, 0.0]]), c=1.0) == pytest.approx(0.05)
    assert ospa(x, np.array([[3.0, 4.0, 0.0]]), c=1.0) == 1.0
    assert ospa(np.zeros((0, 3)), x, c=0.05) == 0.05
    assert ospa(np.zeros((0, 3)), np.zeros((0, 3)), c=0.05) == 0.0


def test_set_distance_by_hand():
    A = np.array([[0.0, 0.0], [1.0, 0.0]])
    B = np.array([[0.0, 1.0]])
    # d(a1,B)=1, d(a2,B)=sqrt2; d(b,A)=1 -> ((1+2)/2 + 1)^(1/2)
    assert set_distance(A, B, 2.0) == pytest.approx(np.sqrt(2.5))
    assert np.isnan(set_distance(np.zeros((0, 2)), B))


def test_atcd_ignores_constant_offset_and_sees_drift():
    t = np.linspace(0, 1, 50)[:, None]
    truth = np.hstack([t, 0 * t, t**2])
    assert atcd(truth + 0.01, truth, 5) == pytest.approx(0.0, abs=1e-15)
    drift = truth + np.hstack([0.1 * t, 0 * t, 0 * t])
    assert atcd(drift, truth, 5) == pytest.approx(0.1 * (t[5, 0] - t[0, 0]))


def test_nees_of_a_consistent_estimator_is_the_dimension():
    rng = np.random.default_rng(0)
    P = np.diag([1.0, 2.0, 0.5])
    truth = np.zeros((100_000, 3))
    est = rng.multivariate_normal(np.zeros(3), P, size=truth.shape[0])
    assert nees(est, np.broadcast_to(P, (truth.shape[0], 3, 3)), truth) == pytest.approx(
        3.0, rel=0.02
    )


def test_nees_batch_equals_solve_and_leaves_out_what_is_not_positive_definite():
    """trial_nees's Cholesky form against numpy's solve, step by step; a step whose
    covariance is singular, indefinite or NaN, or whose estimate or truth is NaN, is left
    out; a trial with none left is NaN."""
    from stbphd_cli.scoring.metrics import nees_batch

    rng = np.random.default_rng(3)
    B, N = 4, 50
    A = rng.normal(size=(B, N, 3, 3))
    cov = A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(3)
    first, truth = rng.normal(size=(B, N, 3)), rng.normal(size=(B, N, 3))
    cov[0, 3] = np.diag([1.0, 0.0, 1.0])  # singular
    cov[0, 4] = np.diag([1.0, -2.0, 1.0])  # indefinite
    cov[0, 5, 2, 2] = np.nan
    first[1, 7] = np.nan
    truth[2, 9, 1] = np.nan
    first[3] = np.nan  # no estimate at all
    want = np.full(B, np.nan)
    for b in range(B):
        r = []
        for t in range(N):
            if not (np.isfinite(first[b, t]).all() and np.isfinite(truth[b, t]).all()):
                continue
            if not (np.isfinite(cov[b, t]).all() and np.linalg.eigvalsh(cov[b, t]).min() > 0):
                continue
            e = first[b, t] - truth[b, t]
            r.append(e @ np.linalg.solve(cov[b, t], e))
        want[b] = np.mean(r) if r else np.nan
    got = nees_batch(first, cov, truth)
    assert np.isnan(got[3]) and np.isnan(want[3])
    np.testing.assert_allclose(got[:3], want[:3], rtol=1e-12)
    # each trial's number is its own: the same alone as in the batch
    assert nees_batch(first[1:2], cov[1:2], truth[1:2])[0] == got[1]


SAME_POWER = numpy_is_libm("pow", "cbrt")


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 60),
    st.integers(1, 3),
    st.sampled_from(["lift", "line", "ties", "cloud"]),
    st.sampled_from([1.0, 2.0, 3.0]),
    st.integers(0, 10_000),
)
def test_batched_set_distance_equals_the_formula_bit_for_bit(N, K, shape, p, seed):
    """The kernel's nearest-point search (kernels._nearest: sorted along one axis, pruned)
    gives the set distance of metrics.set_distance, the full distance matrix, exactly: on a
    lift, on points all on the search axis, with repeated points, and on a cloud. Exactly
    where numpy's power is the libm pow the kernel calls; where numpy dispatches it to
    AVX-512 (p = 3: d^3 and the cube root), to within 8 eps of the value (each power there
    is within an ulp or two of libm's)."""
    from stbphd_cli.scoring.metrics import summarize_batch
    from stbphd_cli.units import to_cm

    rng = np.random.default_rng(seed)
    B = 3
    t = np.linspace(0, 1, N)
    truth = np.zeros((B, N, 3))
    if shape == "lift":
        truth[:, :, 2] = 0.1 * t**2
        truth[:, :, :2] = 1e-3 * rng.normal(size=(B, N, 2))
    elif shape == "line":
        truth[:, :, 2] = t
    elif shape == "ties":
        truth[:, :, 2] = np.round(3 * t) / 3  # many points at the same place
    else:
        truth = rng.normal(size=(B, N, 3))
    truth[:, rng.random(N) < 0.1] = np.nan  # steps without a truth are not scored
    est = truth[:, :, None, :] + 0.01 * rng.normal(size=(B, N, K, 3))
    if shape in ("line", "ties"):
        est[..., :2] = 0.0  # every estimate on the search axis too
        est[..., 2] = np.round(est[..., 2], 2)  # and some at equal distances
    n_est = rng.integers(0, K + 1, size=(B, N))
    est[np.arange(K)[None, None, :] >= n_est[..., None]] = np.nan
    cov = np.broadcast_to(np.eye(3), (B, N, 3, 3))
    sd = summarize_batch(est, n_est, cov, truth, 0.05, p, 5)[0]["set_distance_cm"]
    for b in range(B):
        ok = np.isfinite(truth[b]).all(axis=1)
        A = est[b][ok].reshape(-1, 3)
        A = A[np.isfinite(A).all(axis=1)]
        want = to_cm(set_distance(A, truth[b][ok], p))
        if np.isnan(want):
            assert np.isnan(sd[b])
        elif p in (1.0, 2.0) or SAME_POWER:  # x^1, x^2 and x^0.5 are exact everywhere
            assert sd[b] == want
        else:
            assert abs(sd[b] - want) <= 8 * np.finfo(float).eps * abs(want)
