"""The edge where a job's config is resolved: `resolve` turns a composed DictConfig into a
TrialSpec of typed Params, once per job; every stage below takes its own section."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from omegaconf import DictConfig

from stbphd_cli.config import SourceParams, resolve_section
from stbphd_cli.recordings.schema import RecordingParams
from stbphd_cli.scoring.grasp import GraspParams
from stbphd_cli.scoring.metrics import MetricsParams
from stbphd_cli.sim.controller import ControllerParams
from stbphd_cli.sim.dropout import DropoutParams
from stbphd_cli.sim.gripper import GripperParams, build_plan
from stbphd_cli.sim.meat import MeatParams
from stbphd_cli.sim.sensors import SensorParams
from stbphd_cli.sim.world import WorldParams
from stbphd_cli.units import from_cm

SECTIONS = (
    "meat",
    "gripper",
    "dynamics",
    "sensor",
    "dropout",
    "world",
    "filter",
    "controller",
    "grasp",
    "metrics",
    "source",
    "recording",
)


@dataclass(frozen=True)
class TrialSpec:
    """The resolved config of a job, section by section (the attribute names of the composed
    config), plus the duration T and step tau (s), the seed, and whether the filters estimate
    the mass online (mass=auto)."""

    meat: MeatParams
    gripper: GripperParams
    dynamics: Any  # the backend's Params (a plugin's)
    sensor: SensorParams
    dropout: DropoutParams
    world: WorldParams
    filter: Any
    controller: ControllerParams
    grasp: GraspParams
    metrics: MetricsParams
    source: SourceParams
    recording: RecordingParams
    T: float
    tau: float
    seed: int
    online_mass: bool = False
    time_runs: int = 1  # the filter's runs a chunk, its fastest timed (config.py)

    @property
    def steps(self) -> int:
        return int(round(self.T / self.tau))


def resolve(cfg: DictConfig | TrialSpec) -> TrialSpec:
    """The typed spec of a composed config (a TrialSpec is returned as it is)."""
    if isinstance(cfg, TrialSpec):
        return cfg
    return TrialSpec(
        **{k: resolve_section(cfg, k) for k in SECTIONS},
        T=float(cfg.T),
        tau=float(cfg.tau),
        seed=int(cfg.seed),
        online_mass=cfg.get("mass") == "auto",
        time_runs=int(cfg.get("time_runs", 1)),
    )


def lift_speed(spec: TrialSpec) -> float:
    """The initial lift speed (m/s): Table 1's 2 cm/s."""
    return from_cm(float(spec.meat.initial_speed_cm_s))


def known_start(spec: TrialSpec) -> np.ndarray:
    """The initial state the task gives (6,): Table 3's initial CoG and Table 1's lift speed."""
    return np.concatenate([from_cm(spec.meat.initial_cog_cm), [0.0, 0.0, lift_speed(spec)]])


def plan_accel_scale(spec: TrialSpec) -> float:
    """The lift plan's peak acceleration |a_p| (m/s^2): the default white-acceleration std
    of a kinematic model -- the motion a generic tracker is told to expect, not tuned."""
    plan = build_plan(spec.gripper, np.zeros(3), lift_speed(spec), spec.T, spec.tau)
    return float(np.linalg.norm(plan.a, axis=1).max())
