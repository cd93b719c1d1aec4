"""Posture correction, slip and TC Time."""

import numpy as np
import pytest

from stbphd_cli.pipeline import prepare, resolve
from stbphd_cli.pipeline.single import run_trial
from stbphd_cli.pipeline.truth import bodies
from stbphd_cli.registry import CONTROLLERS
from stbphd_cli.scoring import grasp
from stbphd_cli.sim.controller import Command


def loop(cfg, estimate_of):
    """Point-mass grasp under posture control fed estimate_of(true CoG): the moment series."""
    job = prepare(resolve(cfg))
    b = bodies(job, np.array([0]))
    body, plan, meat = b.body, b.plan, b.cuts[0]
    ctrl = CONTROLLERS.get("posture").build(cfg.controller, float(cfg.tau))
    fine, extra = body.fine_arrays("cog")
    state = body.start()
    cmd, moments, offsets = Command(np.zeros(2), np.zeros(2)), [], []
    for k in range(plan.t.size - 1):
        body.advance(state, fine, extra, k, k + 1, cmd.tilt[None], "cog")
        r, p = state[0][0], plan.p[0, k + 1]
        cmd = ctrl.step(cmd.tilt, estimate_of(r), p)
        moments.append(grasp.moment_imbalance(r[None], p[None], meat.mass)[0])
        offsets.append(r - p)
    return np.array(moments), np.array(offsets), meat


@pytest.fixture
def calm(make_cfg):
    return make_cfg("controller=posture", "dynamics.disturbance_rel=0", "T=10")


def test_true_cog_drives_the_moment_below_threshold_in_bounded_time(calm):
    moments, _, meat = loop(calm, lambda r: r)
    thr = meat.mass * 9.81 * 0.001  # a 1 mm offset, far below the ~6 mm it starts from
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
    tilt = prev = np.zeros(2)
    for k in range(meas.available.size):
        est = trace.first[k] if trace.n_est[k] else None
        tilt = ctrl.step(tilt, est, truth.grip[k + 1]).tilt
        e = np.full((1, 3), np.nan) if est is None else est[None]
        batch = ctrl.step_batch(prev[None], e, truth.grip[k + 1][None])
        np.testing.assert_array_equal(batch.tilt[0], tilt)  # the chunk's controller is step's
        prev = tilt
        np.testing.assert_array_equal(
            np.degrees(tilt), [per_step["tilt_x_deg"][k], per_step["tilt_y_deg"][k]]
        )


def test_posture_correction_improves_the_grasp(make_cfg):
    none = [run_trial(make_cfg("controller=none"), t)[3] for t in range(8)]
    on = [run_trial(make_cfg("controller=posture"), t)[3] for t in range(8)]
    assert np.mean([s["success"] for s in on]) > np.mean([s["success"] for s in none])
    assert all(s["correction_effort_deg"] == 0 for s in none)
    assert all(s["correction_effort_deg"] > 0 for s in on)
