"""What every chunk of a job shares, prepared once: the spec, the world's flags, the fine grid,
the plan's profile, the filter (built for the nominal mass), its prior covariance, the
dynamics backend and the controller, and for a recording its stream."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from stbphd_cli.filters import ChunkFilter
from stbphd_cli.filters.common import prior_cov
from stbphd_cli.filters.model import LinearModel, cog_model
from stbphd_cli.pipeline.spec import TrialSpec, known_start, lift_speed, plan_accel_scale, resolve
from stbphd_cli.plugins import load_plugins
from stbphd_cli.registry import CONTROLLERS, DYNAMICS, FILTERS
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.gripper import PlanProfile, plan_profile
from stbphd_cli.sim.meat import mass_and_volume
from stbphd_cli.sim.sensors import obs_covariance

load_plugins()


@dataclass(frozen=True)
class Job:
    """A job's shared parts. ideal: the filter-model world (decided here, once); s fine
    samples a step of dt = tau / s; closed: a controller moves the gripper; filt the job's
    filter for the nominal mass; P0 the prior covariance the filters are told; backend the
    dynamics plugin class; controller an instance (or None); recording the loaded stream."""

    spec: TrialSpec
    ideal: bool
    s: int
    dt: float
    profile: PlanProfile
    mass: float
    volume: float
    filt: ChunkFilter
    P0: np.ndarray
    backend: Any
    controller: Any
    recording: Any = None

    @property
    def v0(self) -> np.ndarray:
        """The gripper's velocity at grasp (3,): the plan's (known to the controller)."""
        p = self.profile
        return np.array([p.lateral_v[0, 0], p.lateral_v[0, 1], p.vz[0]])

    @property
    def closed(self) -> bool:
        return self.controller is not None

    @property
    def simulated(self) -> bool:
        return self.spec.source.name == "simulator"

    @property
    def oracle_reference(self) -> bool:
        """Whether STB-PHD's reference starts from the true state (reference_init: known):
        an oracle, flagged in every row."""
        return getattr(self.spec.filter, "reference_init", "prior") == "known"


def filter_model(spec: TrialSpec, mass: float) -> LinearModel:
    """The CoG model the filter is given for `mass`: force-driven, or kinematic with the
    plan's peak acceleration unless kinematic_accel_std says otherwise (filters/model.py)."""
    fc = spec.filter
    kin = None
    if getattr(fc, "prediction", "force") == "kinematic":
        kin = fc.kinematic_accel_std
        kin = plan_accel_scale(spec) if kin is None else float(kin)
    return cog_model(
        spec.tau,
        mass,
        float(spec.sensor.force_std),
        float(getattr(fc, "accel_std", 0.0)),
        obs_covariance(spec.sensor),
        kinematic_accel_std=kin,
        x0_known=known_start(spec),
    )


def build_filter(spec, mass: float) -> tuple[ChunkFilter, LinearModel]:
    """The registered filter named by spec.filter (a TrialSpec, or a composed config) on the
    CoG model for `mass`."""
    spec = resolve(spec)
    model = filter_model(spec, mass)
    return FILTERS.get(spec.filter.name).build(spec.filter, model), model


def told_prior_cov(spec: TrialSpec) -> np.ndarray:
    """P0 the filters are told: their prior's (init_pos_std_cm, init_vel_std_cm_s), or, with
    the prior from the camera's first frame, the camera's R for the position."""
    P0 = prior_cov(spec.filter)
    if spec.world.prior_source == "camera":
        P0 = P0.copy()
        P0[:3, :3] = obs_covariance(spec.sensor)
    return P0


def prepare(spec: TrialSpec) -> Job:
    """The job's shared parts (module docstring)."""
    s = worlds.substeps(spec.world, spec.tau)
    dt = spec.tau / s
    mass, volume = mass_and_volume(spec.meat)
    profile = plan_profile(spec.gripper, lift_speed(spec), spec.T, dt)
    filt, _ = build_filter(spec, mass)
    ctrl = None
    if spec.controller.name != "none":
        ctrl = CONTROLLERS.get(spec.controller.name).build(spec.controller, spec.tau)
    recording = None
    if spec.source.name == "recording":
        from stbphd_cli.recordings import readers

        recording = readers.load(
            spec.recording, spec.tau, None if spec.online_mass else mass,
            float(spec.meat.initial_speed_cm_s),
        )  # fmt: skip
    return Job(
        spec,
        worlds.is_ideal(spec.world),
        s,
        dt,
        profile,
        mass,
        volume,
        filt,
        told_prior_cov(spec),
        DYNAMICS.get(spec.dynamics.name),
        ctrl,
        recording,
    )


def with_filter(spec: TrialSpec, **changes) -> TrialSpec:
    """spec with the filter's Params changed (e.g. a zero KL threshold for the warm-up)."""
    return replace(spec, filter=replace(spec.filter, **changes))
