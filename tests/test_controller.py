"""Posture correction, slip and TC Time."""

import numpy as np
import pytest

from stbphd_cli.registry import CONTROLLERS
from stbphd_cli.scoring import grasp
from stbphd_cli.sim.controller import Command
from stbphd_cli.sim.scenario import setup, trial_rngs
from stbphd_cli.trial import run_trial


def loop(cfg, estimate_of):
    """Point-mass grasp under posture control fed estimate_of(true CoG): the moment series."""
    meat, plan, be = setup(cfg, trial_rngs(0, 0))
    ctrl = CONTROLLERS.get("posture").build(cfg.controller, float(cfg.tau))
    s, cmd, moments, offsets = be.init(plan), Command(np.zeros(2), np.zeros(2)), [], []
    for k in range(plan.t.size - 1):
        s = be.step(s, plan, cmd.tilt)
        cmd = ctrl.step(cmd.tilt, estimate_of(s.r), plan.p[k + 1])
        moments.append(grasp.moment_imbalance(s.r[None], plan.p[k + 1][None], meat.mass)[0])
        offsets.append(s.r - plan.p[k + 1])
    return np.array(moments), np.array(offsets), meat


@pytest.fixture
def calm(make_cfg):
    return make_cfg("controller=posture", "dynamics.disturbance_rel=0", "T=10")


def test_true_cog_drives_the_moment_below_threshold_in_bounded_time(calm):
    moments, _, meat = loop(calm, lambda r: r)
    thr = meat.mass * 9.81 * 0.002  # a 2 mm offset, far below the 1.4 cm it starts from
    assert moments[0] > 5 * thr
    k = np.flatnonzero(moments < thr)[0]
    assert k * 0.05 < 2.0 and (moments[k:] < thr).all()


def test_a_biased_estimate_leaves_a_moment_that_follows_from_the_bias(calm):
    bias = np.array([0.0, -0.006, 0.0])  # needs ~13 deg of tilt, within the 30 deg limit
    moments, offsets, meat = loop(calm, lambda r: r + bias)
    # The controller zeroes the estimated offset, so the true offset settles at -bias:
    np.testing.assert_allclose(offsets[-20:, :2].mean(axis=0), -bias[:2], atol=3e-4)
    assert moments[-1] == pytest.approx(meat.mass * 9.81 * 0.006, rel=0.05)
    # ... and settles later than with the truth (it has to swing past the balance point).
    t_true = np.flatnonzero(loop(calm, lambda r: r)[0] < meat.mass * 9.81 * 0.01)[0]
    t_bias = np.flatnonzero(moments < meat.mass * 9.81 * 0.01)[0]
    assert t_bias >= t_true
    # A bias beyond the threshold never settles.
    big, _, _ = loop(calm, lambda r: r - np.array([0.0, 0.02, 0.0]))
    assert (big[-40:] > meat.mass * 9.81 * 0.01).all()


def test_slip_criterion_by_hand():
    claws = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.0, 0.2, 0.05]])
    # T_f = mu N sum rho = 0.08 * 50 * (0.1 + 0.1 + 0.2) = 1.6 N m
    assert grasp.friction_capacity(0.08, 50.0, claws, np.zeros(3)) == pytest.approx(1.6)
    cog = np.array([[0.0, 0.0, -0.03], [0.004, 0.003, -0.03]])
    m = grasp.moment_imbalance(cog, np.zeros((2, 3)), 20.0)
    assert m == pytest.approx([0.0, 20 * 9.81 * 0.005])
    t = np.arange(6) * 0.05
    moment = np.array([0.5, 0.2, 0.1, 0.1, 0.1, 0.1])
    assert grasp.tc_time(t, moment, np.zeros(6), None, 0.15, 1.0, 3) == pytest.approx(0.1)
    assert np.isnan(grasp.tc_time(t, moment, np.zeros(6), 1, 0.15, 1.0, 3))  # slipped at step 1


def test_correction_uses_only_the_estimate_and_the_gripper_pose(make_cfg):
    """Replaying the controller on the logged estimates and gripper positions alone gives
    exactly the logged commands: nothing else (no truth) entered them."""
    cfg = make_cfg("controller=posture", "loss=0.1")
    truth, meas, trace, summary, per_step = run_trial(cfg, 0)
    ctrl = CONTROLLERS.get("posture").build(cfg.controller, float(cfg.tau))
    tilt = np.zeros(2)
    for k in range(meas.available.size):
        est = trace.first[k] if trace.n_est[k] else None
        tilt = ctrl.step(tilt, est, truth.grip[k + 1]).tilt
        np.testing.assert_array_equal(
            np.degrees(tilt), [per_step["tilt_x_deg"][k], per_step["tilt_y_deg"][k]]
        )


def test_closed_loop_with_no_correction_is_the_open_loop_run(make_cfg):
    """The closed-loop driver with `none` reproduces the one-way pipeline exactly."""
    from stbphd_cli.filters import collect
    from stbphd_cli.sim.closed_loop import run_closed_loop
    from stbphd_cli.sim.controller import NoCorrection
    from stbphd_cli.trial import build_filter, prior_at

    cfg = make_cfg("loss=0.1", "sensor.clutter_rate=0.5")
    a = run_trial(cfg, 2)
    rngs = trial_rngs(0, 2)
    filt, model = build_filter(cfg, a[0].mass)
    truth, meas, outs, _, _, _ = run_closed_loop(
        cfg,
        rngs,
        filt,
        model.mass,
        NoCorrection(),
        lambda r, v: prior_at(cfg, r, v, rngs["filter"]),
    )
    trace = collect(outs)
    np.testing.assert_array_equal(truth.cog, a[0].cog)
    np.testing.assert_array_equal(np.nan_to_num(trace.est), np.nan_to_num(a[2].est))


def test_posture_correction_improves_the_grasp(make_cfg):
    none = [run_trial(make_cfg("controller=none"), t)[3] for t in range(8)]
    on = [run_trial(make_cfg("controller=posture"), t)[3] for t in range(8)]
    assert np.mean([s["success"] for s in on]) > np.mean([s["success"] for s in none])
    assert all(s["correction_effort_deg"] == 0 for s in none)
    assert all(s["correction_effort_deg"] > 0 for s in on)
