"""The true grasps of a chunk: its cuts, their gripper plans and bodies, and the trajectories on
the fine grid (dt = tau / s) read out every tau."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stbphd_cli.dynamics import Fine
from stbphd_cli.pipeline.job import Job
from stbphd_cli.sim.gripper import GripperPlan, place_plan
from stbphd_cli.sim.meat import MeatCut, build_cuts


@dataclass(frozen=True)
class Truth:
    """B true grasps of N steps: t (N + 1,); cog, vel, grip (B, N + 1, 3) at the step
    boundaries, grip_vel (N + 1, 3); force, torque (B, N, 3) the claw wrench over each
    step's first fine step (what an F/T sample at the step's start sees); mass, volume (B,),
    claws (B, n, 3) at grasp; on the fine grid: fine (the CoG, its velocity, the claw force),
    the camera's target (B, N s + 1, 3), the plan's acceleration (N s + 1, 3); and the time
    a per-element CoG computation takes (B,) s."""

    t: np.ndarray
    cog: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    grip: np.ndarray
    grip_vel: np.ndarray
    mass: np.ndarray
    volume: np.ndarray
    claws: np.ndarray
    fine: Fine
    target: np.ndarray
    acc: np.ndarray
    cog_seconds: np.ndarray


@dataclass(frozen=True)
class Bodies:
    """A chunk's cuts, their claws at grasp (B, n, 3), plans (p (B, Nf + 1, 3); t, v, a
    shared) and dynamics backend."""

    cuts: list[MeatCut]
    claws: np.ndarray
    plan: GripperPlan
    body: object


def bodies(job: Job, trials: np.ndarray) -> Bodies:
    """The chunk's cuts (from (seed, trial)), each gripper plan from its cut's grasp centre,
    and the backend's bodies on them."""
    spec = job.spec
    cuts = build_cuts(spec.meat, spec.seed, trials)
    claws = np.stack([c.claws for c in cuts])
    # each cut's grip_centre0 (its claws' mean), for the chunk at once: numpy adds the claws
    # in the same order along either axis
    plan = place_plan(job.profile, claws.mean(axis=1))
    body = job.backend.chunk(spec.dynamics, cuts, plan, job.dt, spec.seed, trials)
    return Bodies(cuts, claws, plan, body)


def read_out(job: Job, b: Bodies, fine: Fine, torque: np.ndarray, target: np.ndarray) -> Truth:
    """The Truth every tau from the fine trajectory (s fine samples a step)."""
    s, p = job.s, b.plan
    cuts = b.cuts
    return Truth(
        p.t[::s],
        fine.cog[:, ::s],
        fine.vel[:, ::s],
        fine.force[:, ::s],
        torque[:, ::s],
        p.p[:, ::s],
        p.v[::s],
        np.array([c.mass for c in cuts]),
        np.array([c.volume for c in cuts]),
        b.claws,
        fine,
        target,
        p.a,
        b.body.cog_seconds(job.spec.steps),
    )


def simulate(job: Job, trials: np.ndarray) -> tuple[Truth, Bodies]:
    """The open-loop true grasps of the trials (the gripper follows its plan)."""
    b = bodies(job, trials)
    fine, extra = b.body.integrate(job.spec.world.camera_sees)
    return read_out(job, b, fine, extra["torque"], extra["target"]), b
