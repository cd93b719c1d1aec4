"""One trial, end to end: spec -> sim (or a recording) -> measurements -> filter -> scoring.

The edge where the config is resolved: `resolve` turns a composed DictConfig into a
TrialSpec of typed Params, once per job; every stage below takes its own section. Returns
plain arrays and dicts; run.py turns them into Parquet.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from omegaconf import DictConfig

from stbphd_cli import results
from stbphd_cli.config import SourceParams, resolve_section
from stbphd_cli.filters import Trace, collect, run_filter
from stbphd_cli.filters.common import prior_cov
from stbphd_cli.filters.model import LinearModel, cog_model
from stbphd_cli.plugins import load_plugins
from stbphd_cli.recordings import readers
from stbphd_cli.recordings.readers import RecordingParams
from stbphd_cli.registry import CONTROLLERS, FILTERS
from stbphd_cli.results import TrialArrays
from stbphd_cli.scoring.grasp import GraspParams
from stbphd_cli.scoring.metrics import MetricsParams
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.closed_loop import run_closed_loop
from stbphd_cli.sim.controller import ControllerParams
from stbphd_cli.sim.gripper import build_plan
from stbphd_cli.sim.meat import build_meat, mass_and_volume
from stbphd_cli.sim.scenario import SimSpec, simulate_with_backend, trial_rngs
from stbphd_cli.sim.sensors import obs_covariance, sense
from stbphd_cli.streams import Measurements, Truth, control_input
from stbphd_cli.units import GRAVITY, from_cm

load_plugins()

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
class TrialSpec(SimSpec):
    """The resolved config of a job: the simulator's sections (SimSpec, with the world) plus
    the filter's Params, the controller, the grasp and metric settings, the source, the
    recording and the seed. Same attribute names as the composed config."""

    filter: Any
    controller: ControllerParams
    grasp: GraspParams
    metrics: MetricsParams
    source: SourceParams
    recording: RecordingParams
    seed: int
    online_mass: bool = False  # mass=auto: the filters estimate the mass (run_online_mass)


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
    )


def plan_accel_scale(spec: TrialSpec) -> float:
    """The lift plan's peak acceleration |a_p| (m/s^2): the default white-acceleration std
    of a kinematic model -- the motion a generic tracker is told to expect, not tuned."""
    lift = from_cm(float(spec.meat.initial_speed_cm_s))
    plan = build_plan(spec.gripper, np.zeros(3), lift, float(spec.T), float(spec.tau))
    return float(np.linalg.norm(plan.a, axis=1).max())


def known_start(spec: TrialSpec) -> np.ndarray:
    """The initial state the task gives (6,): Table 3's initial CoG and Table 1's lift speed."""
    speed = from_cm(float(spec.meat.initial_speed_cm_s))
    return np.concatenate([from_cm(spec.meat.initial_cog_cm), [0.0, 0.0, speed]])


def build_filter(
    spec: DictConfig | TrialSpec, mass: float, x0_known: np.ndarray | None = None
) -> tuple[Any, LinearModel]:
    """The registered filter named by spec.filter, on the shared CoG model for `mass` (the
    mass the filter is given), force-driven or kinematic as the filter's `prediction` says."""
    spec = resolve(spec)
    fc = spec.filter
    kin = None
    if getattr(fc, "prediction", "force") == "kinematic":
        kin = fc.kinematic_accel_std
        kin = plan_accel_scale(spec) if kin is None else float(kin)
    model = cog_model(
        float(spec.tau),
        mass,
        float(spec.sensor.force_std),
        float(getattr(fc, "accel_std", 0.0)),
        obs_covariance(spec.sensor),
        kinematic_accel_std=kin,
        x0_known=x0_known,
    )
    return FILTERS.get(fc.name).build(fc, model), model


def prior_at(
    spec: DictConfig | TrialSpec, cog0: np.ndarray, vel0: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The filter's prior N(m0, P0) at grasp: the state (cog0, vel0) plus a draw from P0, so
    the prior is exactly as good as it claims to be."""
    P0 = prior_cov(resolve(spec).filter)
    return np.concatenate([cog0, vel0]) + rng.multivariate_normal(np.zeros(6), P0), P0


def prior(spec: DictConfig | TrialSpec, truth: Truth, rng: np.random.Generator):
    """prior_at the true initial state."""
    return prior_at(spec, truth.cog[0], truth.vel[0], rng)


def recorded_scenario(spec: TrialSpec, rngs) -> tuple[Truth, Measurements, np.ndarray]:
    """Truth (NaN where the recording has none), measurements and prior mean."""
    mass = None if spec.online_mass else mass_and_volume(spec.meat)[0]
    rec = readers.load(spec.recording, spec.tau, mass, spec.meat.initial_speed_cm_s)
    n = rec.t.size
    nan = np.full((n + 1, 3), np.nan)
    cog = nan.copy()
    cog[0] = rec.prior[:3]
    if rec.truth is not None:
        cog[1:] = rec.truth
    t = np.concatenate([[rec.t[0] - float(spec.tau)], rec.t])
    meat = build_meat(spec.meat, rngs["meat"])
    truth = Truth(
        t,
        cog,
        nan.copy(),
        nan[1:],
        nan[1:],
        nan.copy(),
        nan.copy(),
        meat.mass,
        meat.volume,
        meat.claws,
        nan.copy(),
    )
    return truth, rec.meas, rec.prior


def trial_arrays(
    spec: DictConfig | TrialSpec, trial: int
) -> tuple[TrialArrays, Truth, Measurements, Trace]:
    """Trial `trial` run one at a time: its outputs as TrialArrays of one (results.py), and
    the truth, the measurements and the filter trace."""
    spec = resolve(spec)
    rngs = trial_rngs(spec.seed, trial)
    tau = float(spec.tau)
    n_steps = int(round(float(spec.T) / tau))
    mass = mass_and_volume(spec.meat)[0]
    tilts = rates = np.zeros((n_steps, 2))
    cog_seconds = float("nan")  # measured for the open-loop simulator only
    if spec.source.name == "recording":
        truth, meas, m0 = recorded_scenario(spec, rngs)
        P0 = prior_cov(spec.filter)
        if spec.online_mass:  # quasi-static: the apparent gravity is g
            g_app = np.broadcast_to(GRAVITY, meas.force.shape)
            trace, model = run_online_mass(spec, meas, g_app, m0, P0, m0, rngs["particles"])
        else:
            filt, model = build_filter(spec, mass, x0_known=m0)
            trace = run_filter(filt, model, meas, m0, P0, rngs["particles"])
        tilts = rates = np.full((meas.available.size, 2), np.nan)
    else:
        world = spec.world
        draws = (
            None
            if worlds.is_ideal(world)
            else worlds.draw_world(world, n_steps, tau, rngs["world"])
        )
        fmass = mass if draws is None else worlds.filter_mass(world, draws, mass)
        if spec.controller.name != "none":
            filt, model = build_filter(spec, fmass, x0_known=known_start(spec))
            ctrl = CONTROLLERS.get(spec.controller.name).build(spec.controller, tau)
            priors: list = []

            def prior_fn(r, v):
                priors.append(prior_at(spec, r, v, rngs["filter"]))
                return priors[-1]

            truth, meas, outs, seconds, tilts, rates = run_closed_loop(
                spec, rngs, filt, model.mass, ctrl, prior_fn, draws
            )
            trace = collect(outs, seconds)
            m0 = priors[0][0]
        else:
            truth, backend = simulate_with_backend(spec, rngs)
            cog_seconds = backend.cog_seconds(n_steps)
            meas = sense(truth, spec.sensor, spec.dropout, rngs, world, draws, tau)
            m0, P0 = prior(spec, truth, rngs["filter"])
            if spec.online_mass:  # the plan's acceleration over each step is known
                g_app = GRAVITY - np.diff(truth.grip_vel, axis=0) / tau
                x0 = known_start(spec)
                trace, model = run_online_mass(spec, meas, g_app, m0, P0, x0, rngs["particles"])
            else:
                filt, model = build_filter(spec, fmass, x0_known=known_start(spec))
                trace = run_filter(filt, model, meas, m0, P0, rngs["particles"])
    graded = spec.source.name == "simulator"
    arrays = results.from_trial(
        trial, truth, meas, trace, m0, model.mass, cog_seconds, tilts, rates, graded
    )
    return arrays, truth, meas, trace


def run_online_mass(
    spec: TrialSpec,
    meas: Measurements,
    g_app: np.ndarray,
    m0: np.ndarray,
    P0: np.ndarray,
    x0_known: np.ndarray,
    rng: np.random.Generator,
) -> tuple[Trace, Any]:
    """mass=auto: the filter is not told the mass. It is estimated step by step from the
    wrench (recordings/identify.track_mass over the force samples with the apparent gravity
    g_app = g - a (N, 3) of each step, with the force bias); step k's control input is
    u_k = (F_k - b_k) / M_k + g, and the mass estimate's error enters the process noise as
    force noise: the filter's force_std^2 becomes force_std^2 + mean_k |F_k|^2 (se_k /
    M_k)^2 (u's error -F dM / M^2, per axis, bounded by the force's norm). The model
    carries the last estimate."""
    from stbphd_cli.recordings.identify import track_mass

    sc = spec.sensor
    M, se, bias = track_mass(meas.force, g_app, float(sc.force_std), float(sc.force_bias_std))
    ok = np.isfinite(meas.force).all(axis=1)
    extra = np.mean(np.sum(meas.force[ok] ** 2, axis=1) * (se[ok] / M[ok]) ** 2)
    noisy = replace(spec, sensor=replace(sc, force_std=float(np.sqrt(sc.force_std**2 + extra))))
    filt, model = build_filter(noisy, float(M[-1]), x0_known=x0_known)
    u = control_input(meas.force - bias, M[:, None])
    return run_filter(filt, model, meas, m0, P0, rng, u=u), model


def run_trial(
    spec: DictConfig | TrialSpec, trial: int
) -> tuple[Truth, Measurements, Trace, dict, dict]:
    """Returns the truth, the measurements, the filter trace, the summary metrics and the
    per-step metrics of trial `trial` (results.score of the trial alone)."""
    spec = resolve(spec)
    arrays, truth, meas, trace = trial_arrays(spec, trial)
    summary, per_step = results.score(arrays, float(spec.tau), spec.metrics, spec.grasp)
    return (
        truth,
        meas,
        trace,
        {k: v[0].item() for k, v in summary.items()},
        {k: v[0] for k, v in per_step.items()},
    )
