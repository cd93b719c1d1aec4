"""Gaussian algebra against hand results, filterpy and numerical integration."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy import integrate, stats

from stbphd_cli.filters.gaussian import (
    GaussianMixture,
    gaussian_kl,
    kf_predict,
    kf_update,
    prune_merge_cap,
    spd_inv,
)


def random_spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n) * 0.1


def test_kf_matches_filterpy():
    rng = np.random.default_rng(1)
    n, d = 6, 3
    F = np.eye(n) + 0.05 * np.eye(n, k=3)
    Q, R, P = random_spd(rng, n) * 1e-3, random_spd(rng, d), random_spd(rng, n)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    B = np.vstack([np.eye(3) * 0.00125, np.eye(3) * 0.05])
    m, u, z = rng.normal(size=n), rng.normal(size=3), rng.normal(size=3)
    kf = KalmanFilter(dim_x=n, dim_z=d, dim_u=3)
    kf.x, kf.P, kf.F, kf.Q, kf.H, kf.R, kf.B = m.copy(), P.copy(), F, Q, H, R, B
    kf.predict(u=u)
    kf.update(z)
    mp, Pp = kf_predict(m[None], P[None], F, Q, B @ u)
    mu, Pu = kf_update(mp, Pp, z, H, R)
    np.testing.assert_allclose(mu[0], kf.x, atol=1e-12)
    np.testing.assert_allclose(Pu[0], kf.P, atol=1e-12)


def test_spd_inverse_and_logdet():
    A = random_spd(np.random.default_rng(2), 6)
    inv, logdet = spd_inv(A)
    np.testing.assert_allclose(inv, np.linalg.inv(A), rtol=1e-10)
    assert logdet == pytest.approx(np.linalg.slogdet(A)[1], rel=1e-12)


def test_kl_one_dimension_by_quadrature():
    m0, s0, m1, s1 = 0.3, 0.7, -0.2, 1.3
    p, q = stats.norm(m0, s0), stats.norm(m1, s1)
    numeric, _ = integrate.quad(lambda x: p.pdf(x) * (p.logpdf(x) - q.logpdf(x)), -15, 15)
    closed = gaussian_kl(np.array([m0]), np.array([[s0**2]]), np.array([m1]), np.array([[s1**2]]))
    assert closed == pytest.approx(numeric, rel=1e-8)


def test_kl_two_dimensions_by_grid_integration():
    rng = np.random.default_rng(3)
    m0, m1 = rng.normal(size=2) * 0.3, rng.normal(size=2) * 0.3
    P0, P1 = random_spd(rng, 2) * 0.3, random_spd(rng, 2) * 0.5
    p, q = stats.multivariate_normal(m0, P0), stats.multivariate_normal(m1, P1)
    x = np.linspace(-9, 9, 901)
    X = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1)
    lp, lq = p.logpdf(X), q.logpdf(X)
    numeric = integrate.simpson(integrate.simpson(np.exp(lp) * (lp - lq), x=x), x=x)
    assert gaussian_kl(m0, P0, m1, P1) == pytest.approx(numeric, rel=1e-6)


def test_kl_three_dimensions_monte_carlo_and_identities():
    rng = np.random.default_rng(4)
    m0, m1 = rng.normal(size=3), rng.normal(size=3)
    P0, P1 = random_spd(rng, 3), random_spd(rng, 3)
    x = rng.multivariate_normal(m0, P0, size=400_000)
    r = stats.multivariate_normal(m0, P0).logpdf(x) - stats.multivariate_normal(m1, P1).logpdf(x)
    se = r.std() / np.sqrt(r.size)
    assert abs(gaussian_kl(m0, P0, m1, P1) - r.mean()) < 4 * se
    assert gaussian_kl(m0, P0, m0, P0) == pytest.approx(0.0, abs=1e-12)
    assert gaussian_kl(m0, P0, m1, P1) > 0


def test_merge_moment_matches_and_keeps_far_components():
    P = np.tile(np.eye(2) * 0.01, (3, 1, 1))
    gm = GaussianMixture(
        np.array([0.6, 0.3, 0.1]), np.array([[0.0, 0.0], [0.05, 0.0], [5.0, 5.0]]), P
    )
    out = prune_merge_cap(gm, prune=1e-3, merge=4.0, cap=10)
    assert out.size == 2
    np.testing.assert_allclose(out.weights, [0.9, 0.1])
    m = (0.6 * np.zeros(2) + 0.3 * np.array([0.05, 0.0])) / 0.9
    np.testing.assert_allclose(out.means[0], m)
    spread = (0.6 * np.outer(m, m) + 0.3 * np.outer(m - [0.05, 0], m - [0.05, 0])) / 0.9
    np.testing.assert_allclose(out.covs[0], np.eye(2) * 0.01 + spread)
    assert prune_merge_cap(gm, prune=0.2, merge=0.0, cap=1).size == 1
