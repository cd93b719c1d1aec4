"""The closed loop: dynamics -> sensors -> filter -> controller -> gripper pose -> dynamics,
step by step, so that the correction changes the true CoG trajectory and the F/T sensor sees
the result. Uses the same sensor noise draws as the open-loop pipeline (sensors.draw_noise)
and the same world chain (world.py, applied causally to the history so far), so with the
`none` controller it reproduces the open-loop run exactly.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from stbphd_cli.dynamics import Trajectory
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.controller import Command
from stbphd_cli.sim.scenario import SimSpec, read_out, setup, substeps
from stbphd_cli.sim.sensors import draw_noise, measure
from stbphd_cli.sim.world import WorldDraws
from stbphd_cli.streams import Measurements, Truth, control_input


def run_closed_loop(
    spec: SimSpec,
    rngs,
    filt,
    mass: float,
    controller,
    prior_fn: Callable,
    draws: WorldDraws | None = None,
) -> tuple[Truth, Measurements, list, float, np.ndarray, np.ndarray]:
    """Returns (truth, measurements, the filter's per-step outputs, its time in s, tilt
    (N, 2) rad, tilt rate (N, 2) rad/s). `filt` is any filter (filters.Filter: init, step),
    `mass` its model mass; prior_fn(cog0, vel0) -> (m0, P0) its prior at grasp; `draws`
    the world's per-trial draws (None in the ideal world)."""
    meat, plan, backend = setup(spec, rngs)
    world, s, tau = spec.world, substeps(spec), float(spec.tau)
    ideal = worlds.is_ideal(world)
    n = (plan.t.size - 1) // s
    noise = draw_noise(spec.sensor, spec.dropout, n, rngs, None if ideal else draws)
    p_detect = float(spec.sensor.p_detect)
    st = backend.init(plan)
    cog, vel, cen = np.empty((n * s + 1, 3)), np.empty((n * s + 1, 3)), np.empty((n * s + 1, 3))
    force, torque = np.empty((n * s, 3)), np.empty((n * s, 3))
    cog[0], vel[0], cen[0] = st.r, st.v, backend.centroid(st)
    m0, P0 = prior_fn(cog[0], vel[0])
    fstate = filt.init(m0, P0, rngs["particles"])
    cmd = Command(np.zeros(2), np.zeros(2))
    tilts, rates, rows, outs = np.empty((n, 2)), np.empty((n, 2)), [], []
    seconds = 0.0
    for k in range(n):
        for j in range(k * s, (k + 1) * s):
            st = backend.step(st, plan, cmd.tilt)
            cog[j + 1], vel[j + 1], force[j], torque[j] = st.r, st.v, st.force, st.torque
            cen[j + 1] = backend.centroid(st, cmd.tilt)
        end = (k + 1) * s
        if ideal:
            target, F, p = st.r[None], st.force[None], p_detect
        else:  # the world's causal chain over the history so far; its last sample is this step's
            target = worlds.camera_target(world, cog[s : end + 1 : s], cen[s : end + 1 : s])[-1:]
            F = worlds.ft_signal(world, draws, force[:end], plan.a[:end], tau)[-1:]
            p = worlds.detect_probability(
                world, p_detect, np.array([(k + 1) * tau]), np.degrees(cmd.tilt)[None]
            )
        mk = measure(target, F, torque[k * s][None], noise.step(k), p)
        u = control_input(mk.force[0], mass) if mk.available[0] else None
        t0 = time.perf_counter()
        fstate, out = filt.step(fstate, u, mk.observations(0))
        seconds += time.perf_counter() - t0
        # The controller sees the estimate and the gripper's own pose, never the truth.
        cmd = controller.step(cmd.tilt, out.est[0] if out.est.shape[0] else None, plan.p[end])
        tilts[k], rates[k] = cmd.tilt, cmd.rate
        rows.append(mk)
        outs.append(out)
    truth = read_out(meat, plan, Trajectory(cog, vel, force, torque, cen), s, tau)
    return truth, stack(rows), outs, seconds, tilts, rates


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
