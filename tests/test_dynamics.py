"""Physics invariants of the point-mass scenario and the paper's discretisation."""

import numpy as np
import pytest

from stbphd_cli.sim.meat import build_meat, cell_centres, density_field, mass_and_volume
from stbphd_cli.sim.scenario import simulate, trial_rngs
from stbphd_cli.units import GRAVITY


def test_one_step_is_the_documented_force_law_and_exact_integration(make_cfg):
    """PointMass.step against the module's equations computed here independently: the claw
    force F = M (a_p - g) + k (p + h - r) + c (v_p - v) + F_d(t), with the disturbance
    summed by hand from its amplitudes, frequencies and phases, and the CoG advanced by the
    exact solution of M r'' = F + M g for a force held over the step (scipy's ODE solver,
    not the paper's closed form). Catches a wrong force law, sign, or an Euler step."""
    from scipy.integrate import solve_ivp

    from stbphd_cli.sim.scenario import setup

    meat, plan, be = setup(make_cfg(), trial_rngs(0, 0))
    s = be.init(plan)
    for _ in range(37):
        s = be.step(s, plan)
    k, M, tau = s.k, meat.mass, 0.05
    dist = sum(
        be.amp[j] * (np.sin(2 * np.pi * be.freq[j] * s.t + be.phase[j]) - np.sin(be.phase[j]))
        for j in range(be.freq.size)
    )
    F = (
        M * (plan.a[k] - GRAVITY)
        + be.k * (plan.p[k] + be.hold - s.r)
        + be.c * (plan.v[k] - s.v)
        + dist
    )
    nxt = be.step(s, plan)
    np.testing.assert_allclose(nxt.force, F, rtol=1e-12)
    sol = solve_ivp(
        lambda t, y: np.concatenate([y[3:], F / M + GRAVITY]),
        (0, tau),
        np.concatenate([s.r, s.v]),
        rtol=1e-12,
        atol=1e-14,
    )
    np.testing.assert_allclose(nxt.r, sol.y[:3, -1], atol=1e-12)
    np.testing.assert_allclose(nxt.v, sol.y[3:, -1], atol=1e-12)
    np.testing.assert_allclose(nxt.torque, np.cross(s.r - plan.p[k], F), rtol=1e-12)


def test_work_energy_theorem_every_step(make_cfg):
    """Delta (M |v|^2 / 2) equals the work (F + M g) . Delta r of the held force over every
    step: positions, velocities and forces of the trajectory agree with each other
    physically (an integrator that updates r and v inconsistently fails)."""
    truth = simulate(make_cfg(), trial_rngs(3, 1))
    M = truth.mass
    dke = 0.5 * M * (np.sum(truth.vel[1:] ** 2, axis=1) - np.sum(truth.vel[:-1] ** 2, axis=1))
    work = np.einsum("ni,ni->n", truth.force + M * GRAVITY, np.diff(truth.cog, axis=0))
    np.testing.assert_allclose(dke, work, rtol=1e-9, atol=1e-12)


def test_calm_claws_hold_the_cog_at_the_hold_offset(make_cfg):
    """No disturbance: the compliant claws carry the cut along the gripper plan, so after
    the transients the CoG sits at p + h (within the small lag of the spring) and the claw
    force is M (a_p - g), Newton's law for a body moving with the gripper."""
    from stbphd_cli.sim.scenario import setup

    cfg = make_cfg("dynamics.disturbance_rel=0", "T=10")
    meat, plan, be = setup(cfg, trial_rngs(0, 0))
    truth = simulate(cfg, trial_rngs(0, 0))
    late = slice(150, None)
    offset = truth.cog[late] - (plan.p[late] + be.hold)
    assert np.abs(offset).max() < 2e-3
    expected = meat.mass * (plan.a[:-1] - GRAVITY)
    np.testing.assert_allclose(truth.force[late], expected[late], atol=0.02 * meat.mass * 9.81)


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
