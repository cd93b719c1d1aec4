"""Scenario: ground truth from a dynamics backend (the simulator's driver).

spec -> (meat, gripper plan, dynamics backend) -> streams.Truth; sensors.py turns it into
the measurement stream. Every stage draws from its own generator so that, for a given
(seed, trial), the true trajectory is the same whatever the filter, sensor noise or loss.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stbphd_cli.registry import DYNAMICS
from stbphd_cli.sim.dropout import DropoutParams
from stbphd_cli.sim.gripper import GripperParams, GripperPlan, build_plan
from stbphd_cli.sim.meat import MeatCut, MeatParams, build_meat
from stbphd_cli.sim.sensors import SensorParams
from stbphd_cli.streams import Truth
from stbphd_cli.units import from_cm

STREAMS = ("meat", "dynamics", "sensor", "dropout", "filter", "particles")


@dataclass(frozen=True)
class SimSpec:
    """What the simulator needs, resolved from the config at the edge (trial.py): the cut,
    the gripper plan, the registered dynamics backend's Params, the sensors, the data loss,
    the duration T and the sampling period tau (s). (A composed config has the same
    attributes, so it can stand in for a SimSpec.)"""

    meat: MeatParams
    gripper: GripperParams
    dynamics: Any
    sensor: SensorParams
    dropout: DropoutParams
    T: float
    tau: float


def trial_rngs(seed: int, trial: int) -> dict[str, np.random.Generator]:
    """One independent generator per stage from SeedSequence([seed, trial])."""
    children = np.random.SeedSequence([int(seed), int(trial)]).spawn(len(STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, children, strict=True)}


def setup(
    spec: SimSpec, rngs: dict[str, np.random.Generator]
) -> tuple[MeatCut, GripperPlan, object]:
    """The trial's meat cut, gripper plan and dynamics backend."""
    meat = build_meat(spec.meat, rngs["meat"])
    lift = from_cm(float(spec.meat.initial_speed_cm_s))
    plan = build_plan(spec.gripper, meat.grip_centre0, lift, float(spec.T), float(spec.tau))
    backend = DYNAMICS.get(spec.dynamics.name).build(
        spec.dynamics, meat, plan, float(spec.tau), rngs["dynamics"]
    )
    return meat, plan, backend


def simulate(spec: SimSpec, rngs: dict[str, np.random.Generator]) -> Truth:
    """The open-loop true trajectory (the gripper follows its plan)."""
    meat, plan, backend = setup(spec, rngs)
    return integrate(backend, plan, meat)


def integrate(backend, plan: GripperPlan, meat: MeatCut) -> Truth:
    n = plan.t.size - 1
    s = backend.init(plan)
    cog, vel = np.empty((n + 1, 3)), np.empty((n + 1, 3))
    force, torque = np.empty((n, 3)), np.empty((n, 3))
    cog[0], vel[0] = s.r, s.v
    for k in range(n):
        s = backend.step(s, plan)
        cog[k + 1], vel[k + 1], force[k], torque[k] = s.r, s.v, s.force, s.torque
    return truth_of(meat, plan, cog, vel, force, torque)


def truth_of(meat: MeatCut, plan: GripperPlan, cog, vel, force, torque) -> Truth:
    """The Truth record of a simulated grasp of `meat` along `plan`."""
    return Truth(
        plan.t, cog, vel, force, torque, plan.p, plan.v, meat.mass, meat.volume, meat.claws
    )
