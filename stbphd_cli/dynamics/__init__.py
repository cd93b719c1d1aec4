"""Dynamics backends (registry.DYNAMICS): point_mass, fem, lattice. Each is a frozen
dataclass with `Params` (its config schema) and
    build(params, meat, plan, tau, rng) -> backend
    init(plan) -> state                 the grasp at rest relative to the gripper
    step(state, plan, tilt=None) -> state
    integrate(plan) -> Trajectory       the open-loop run (step_through, or a compiled loop)
    centroid(state, tilt=None) -> (3,)  the cut's geometric centroid (what a camera sees)
and every state exposes the CoG r (3,), its velocity v (3,), and the claw wrench force,
torque (3,) applied over the step that led to it. Uses sim.meat and sim.gripper, nothing
else of the simulator."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Trajectory(NamedTuple):
    """A backend's open-loop trajectory over N steps: cog, vel (N+1, 3); the claw force and
    torque over each step (N, 3); the geometric centroid of the cut (N+1, 3)."""

    cog: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    centroid: np.ndarray


def step_through(backend, plan) -> Trajectory:
    """The generic open-loop integration: init, then `step` along the plan."""
    n = plan.t.size - 1
    s = backend.init(plan)
    cog, vel, cen = np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty((n + 1, 3))
    force, torque = np.empty((n, 3)), np.empty((n, 3))
    cog[0], vel[0], cen[0] = s.r, s.v, backend.centroid(s)
    for k in range(n):
        s = backend.step(s, plan)
        cog[k + 1], vel[k + 1], force[k], torque[k] = s.r, s.v, s.force, s.torque
        cen[k + 1] = backend.centroid(s)
    return Trajectory(cog, vel, force, torque, cen)
