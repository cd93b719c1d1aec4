"""The closed loop: dynamics -> sensors -> filter -> controller -> gripper pose -> dynamics,
step by step, so that the correction changes the true CoG trajectory and the F/T sensor sees
the result. Uses the same sensor noise draws as the open-loop pipeline (sensors.draw_noise),
so with the `none` controller it reproduces the open-loop run exactly.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from stbphd_cli.sim.controller import Command
from stbphd_cli.sim.scenario import SimSpec, setup, truth_of
from stbphd_cli.sim.sensors import draw_noise, measure
from stbphd_cli.streams import Measurements, Truth, control_input


def run_closed_loop(
    spec: SimSpec, rngs, filt, mass: float, controller, prior_fn: Callable
) -> tuple[Truth, Measurements, list, float, np.ndarray, np.ndarray]:
    """Returns (truth, measurements, the filter's per-step outputs, its time in s, tilt
    (N, 2) rad, tilt rate (N, 2) rad/s). `filt` is any filter (filters.Filter: init, step),
    `mass` its model mass; prior_fn(cog0, vel0) -> (m0, P0) its prior at grasp."""
    meat, plan, backend = setup(spec, rngs)
    n = plan.t.size - 1
    noise = draw_noise(spec.sensor, spec.dropout, n, rngs)
    s = backend.init(plan)
    cog, vel = np.empty((n + 1, 3)), np.empty((n + 1, 3))
    force, torque = np.empty((n, 3)), np.empty((n, 3))
    cog[0], vel[0] = s.r, s.v
    m0, P0 = prior_fn(cog[0], vel[0])
    fstate = filt.init(m0, P0, rngs["particles"])
    cmd = Command(np.zeros(2), np.zeros(2))
    tilts, rates, rows, outs = np.empty((n, 2)), np.empty((n, 2)), [], []
    seconds = 0.0
    for k in range(n):
        s = backend.step(s, plan, cmd.tilt)
        cog[k + 1], vel[k + 1], force[k], torque[k] = s.r, s.v, s.force, s.torque
        mk = measure(s.r[None], s.force[None], s.torque[None], noise.step(k))
        u = control_input(mk.force[0], mass) if mk.available[0] else None
        t0 = time.perf_counter()
        fstate, out = filt.step(fstate, u, mk.observations(0))
        seconds += time.perf_counter() - t0
        # The controller sees the estimate and the gripper's own pose, never the truth.
        cmd = controller.step(cmd.tilt, out.est[0] if out.est.shape[0] else None, plan.p[k + 1])
        tilts[k], rates[k] = cmd.tilt, cmd.rate
        rows.append(mk)
        outs.append(out)
    meas = stack(rows)
    return truth_of(meat, plan, cog, vel, force, torque), meas, outs, seconds, tilts, rates


def stack(rows: list[Measurements]) -> Measurements:
    """Concatenate one-step Measurements, padding the observation sets."""
    m = max(r.obs.shape[1] for r in rows)
    obs = np.full((len(rows), m, 3), np.nan)
    for i, r in enumerate(rows):
        obs[i, : r.obs.shape[1]] = r.obs[0]

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(r, name) for r in rows])

    return Measurements(
        cat("force"), cat("torque"), obs, cat("n_obs"), cat("available"), cat("detected")
    )
