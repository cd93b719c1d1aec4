"""Scenario: ground truth from a dynamics backend (the simulator's driver).

spec -> (meat, gripper plan, dynamics backend) -> streams.Truth; sensors.py turns it into
the measurement stream. The truth is integrated on tau / world.substeps (the paper world's
force varies within a filter step) and read out every tau. Every stage draws from its own
generator so that, for a given (seed, trial), the true trajectory is the same whatever the
filter, sensor noise or loss.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stbphd_cli.dynamics import Trajectory
from stbphd_cli.registry import DYNAMICS
from stbphd_cli.sim.dropout import DropoutParams
from stbphd_cli.sim.gripper import GripperParams, GripperPlan, build_plan
from stbphd_cli.sim.meat import MeatCut, MeatParams, build_meat
from stbphd_cli.sim.sensors import SensorParams
from stbphd_cli.sim.world import WorldParams
from stbphd_cli.streams import Truth
from stbphd_cli.units import from_cm

STREAMS = ("meat", "dynamics", "sensor", "dropout", "filter", "particles", "world")


@dataclass(frozen=True)
class SimSpec:
    """What the simulator needs, resolved from the config at the edge (trial.py): the cut,
    the gripper plan, the registered dynamics backend's Params, the sensors, the data loss,
    the world, the duration T and the sampling period tau (s). (A composed config has the
    same attributes, so it can stand in for a SimSpec.)"""

    meat: MeatParams
    gripper: GripperParams
    dynamics: Any
    sensor: SensorParams
    dropout: DropoutParams
    world: WorldParams
    T: float
    tau: float


def trial_rngs(seed: int, trial: int) -> dict[str, np.random.Generator]:
    """One independent generator per stage from SeedSequence([seed, trial]) (a stage added
    at the end leaves the others' numbers unchanged)."""
    children = np.random.SeedSequence([int(seed), int(trial)]).spawn(len(STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, children, strict=True)}


def substeps(spec: SimSpec) -> int:
    return int(spec.world.substeps)


def setup(
    spec: SimSpec, rngs: dict[str, np.random.Generator]
) -> tuple[MeatCut, GripperPlan, object]:
    """The trial's meat cut, the gripper plan on the fine grid tau / substeps, and the
    dynamics backend built for that step."""
    meat = build_meat(spec.meat, rngs["meat"])
    lift = from_cm(float(spec.meat.initial_speed_cm_s))
    dt = float(spec.tau) / substeps(spec)
    plan = build_plan(spec.gripper, meat.grip_centre0, lift, float(spec.T), dt)
    backend = DYNAMICS.get(spec.dynamics.name).build(
        spec.dynamics, meat, plan, dt, rngs["dynamics"]
    )
    return meat, plan, backend


def simulate(spec: SimSpec, rngs: dict[str, np.random.Generator]) -> Truth:
    """The open-loop true trajectory (the gripper follows its plan)."""
    return simulate_with_backend(spec, rngs)[0]


def simulate_with_backend(
    spec: SimSpec, rngs: dict[str, np.random.Generator]
) -> tuple[Truth, object]:
    """simulate, and the dynamics backend it ran on."""
    meat, plan, backend = setup(spec, rngs)
    return read_out(meat, plan, backend.integrate(plan), substeps(spec), float(spec.tau)), backend


def integrate(backend, plan: GripperPlan, meat: MeatCut) -> Truth:
    """The trajectory of `backend` along `plan`, one step per plan sample (no substeps)."""
    from stbphd_cli.dynamics import step_through

    return read_out(meat, plan, step_through(backend, plan), 1, float(plan.t[1] - plan.t[0]))


def read_out(meat: MeatCut, plan: GripperPlan, tr: Trajectory, s: int, tau: float) -> Truth:
    """The Truth every tau from a trajectory on the fine grid of s samples per step: states
    at the step boundaries, the claw wrench over the first fine step of each step (what an
    F/T sample at the step's start sees), and the fine force and gripper acceleration."""
    n = (plan.t.size - 1) // s
    t = plan.t if s == 1 else np.arange(n + 1) * tau
    return Truth(
        t,
        tr.cog[::s],
        tr.vel[::s],
        tr.force[::s],
        tr.torque[::s],
        plan.p[::s],
        plan.v[::s],
        meat.mass,
        meat.volume,
        meat.claws,
        tr.centroid[::s],
        tr.force,
        plan.a[:-1],
        s,
    )
