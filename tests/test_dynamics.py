"""Physics invariants of the point-mass scenario and the paper's discretisation."""

import numpy as np
import pytest

from stbphd_cli.meat import GRAVITY, build_meat, cell_centres, density_field, mass_and_volume
from stbphd_cli.scenario import simulate, trial_rngs


def test_transition_by_hand(make_cfg):
    """r_{t+1} = r_t + tau v_t + tau^2/(2M) (F + M g), v_{t+1} = v_t + tau/M (F + M g)."""
    cfg = make_cfg("trials=1")
    truth = simulate(cfg, trial_rngs(0, 0))
    M, tau = truth.meat.mass, 0.05
    for k in (0, 1, 50, 98):
        a = (truth.force[k] + M * GRAVITY) / M
        np.testing.assert_allclose(truth.vel[k + 1], truth.vel[k] + tau * a, atol=1e-14)
        np.testing.assert_allclose(truth.cog[k + 1], truth.cog[k] + tau * truth.vel[k] + tau**2 / 2 * a, atol=1e-14)
    # Hand-computed step for a 2 kg mass held with F = (1, 0, 2 g) N from rest:
    F, M = np.array([1.0, 0.0, 2 * 9.81]), 2.0
    a = (F + M * GRAVITY) / M
    assert a == pytest.approx([0.5, 0.0, 0.0])
    assert (0.5 * tau**2 * a)[0] == pytest.approx(0.000625)


def test_momentum_balance_over_the_trajectory(make_cfg):
    """Total impulse of (F + M g) equals the change of momentum M (v_N - v_0)."""
    truth = simulate(make_cfg(), trial_rngs(3, 1))
    M, tau = truth.meat.mass, 0.05
    impulse = tau * (truth.force + M * GRAVITY).sum(axis=0)
    np.testing.assert_allclose(impulse, M * (truth.vel[-1] - truth.vel[0]), atol=1e-10)


def test_trajectory_shape_like_table3(make_cfg):
    """Over T = 5 s the CoG rises ~17 cm and drifts a few cm sideways."""
    truth = simulate(make_cfg(), trial_rngs(0, 0))
    d = (truth.cog[-1] - truth.cog[0]) * 100
    assert 15 < d[2] < 19
    assert 0.3 < np.hypot(d[0], d[1]) < 5


def test_density_perturbation_is_zero_sum_and_mass_is_preserved(make_cfg):
    cfg = make_cfg()
    rng = np.random.default_rng(0)
    dims = np.array([0.3, 0.2, 0.1])
    pts = cell_centres(dims, 9)
    rel = density_field(pts, dims, 0.05, 6, rng)
    assert abs(rel.sum()) < 1e-12
    assert rel.std() == pytest.approx(0.05)
    M, V = mass_and_volume(cfg.meat)
    assert M == pytest.approx(975 * 0.03) and V == 0.03
    meat = build_meat(cfg.meat, rng)
    assert meat.mass == M
    assert 0 < np.linalg.norm(meat.density_offset) < 0.02


def test_mass_override_resizes_the_cut(make_cfg):
    M, V = mass_and_volume(make_cfg("mass=5.74").meat)
    assert M == 5.74 and V == pytest.approx(5.74 / 975)
    assert mass_and_volume(make_cfg("meat=pork_5_42").meat)[0] == 5.42


def test_same_truth_whatever_the_filter_or_loss(make_cfg):
    a = simulate(make_cfg(), trial_rngs(0, 2))
    b = simulate(make_cfg("loss=0.15", "filter=gm_phd", "sensor.force_std=1.0"), trial_rngs(0, 2))
    np.testing.assert_array_equal(a.cog, b.cog)
