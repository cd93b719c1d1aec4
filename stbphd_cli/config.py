"""The run's structured config (Hydra ConfigStore) and its validation.

Each section's schema lives with the code that uses it (sim/meat.py MeatParams, a filter's
Params, ...), its ranges next to its fields (fields.param). Types are checked by OmegaConf
when Hydra composes the config; ranges by `validate`, which the CLI runs for every job of a
sweep before the first job starts (cli.py). `resolve_section` turns a composed section into
its typed Params at the edge (trial.py), so the stages never see a DictConfig.
"""

from __future__ import annotations

import math
import secrets
from dataclasses import dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from stbphd_cli.fields import param, ranges
from stbphd_cli.plugins import load_plugins
from stbphd_cli.recordings.schema import RecordingParams
from stbphd_cli.registry import CONTROLLERS, DYNAMICS, FILTERS
from stbphd_cli.scoring.grasp import GraspParams
from stbphd_cli.scoring.metrics import MetricsParams
from stbphd_cli.sim.controller import ControllerParams
from stbphd_cli.sim.dropout import DropoutParams
from stbphd_cli.sim.gripper import GripperParams
from stbphd_cli.sim.meat import MeatParams
from stbphd_cli.sim.sensors import SensorParams
from stbphd_cli.sim.world import WorldParams

MAX_SEED = 2**63 - 1  # the summary's seed column is int64 (draws.key takes < 2^64)
AUTO = "auto"  # mass=auto: the filters are not told the mass (trial.online_mass)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def cut_mass(shorthand: Any, preset: Any = None) -> Any:
    """The cut's mass a meat preset interpolates: the `mass` shorthand, or with mass=auto
    (which only hides the mass from the filters) the preset's own (null: from its volume)."""
    return preset if shorthand == AUTO else shorthand


OmegaConf.register_new_resolver("cut_mass", cut_mass, replace=True)


def unique() -> str:
    """6 random hex digits, the same within one composed config (cached): the default run
    and sweep directories end in it, so two runs or sweeps started in the same second
    (on one host or on a cluster's shared disk) never share a directory."""
    return secrets.token_hex(3)


OmegaConf.register_new_resolver("stbphd.unique", unique, use_cache=True, replace=True)


@dataclass
class SourceParams:
    """Where the measurements come from."""

    name: str = param("simulator", choices=("simulator", "recording"))


@dataclass
class RunSchema:
    meat: MeatParams = field(default_factory=MeatParams)
    dynamics: Any = None
    filter: Any = None
    dropout: DropoutParams = field(default_factory=DropoutParams)
    world: WorldParams = field(default_factory=WorldParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    gripper: GripperParams = field(default_factory=GripperParams)
    metrics: MetricsParams = field(default_factory=MetricsParams)
    source: SourceParams = field(default_factory=SourceParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    grasp: GraspParams = field(default_factory=GraspParams)
    recording: RecordingParams = field(default_factory=RecordingParams)
    # Shorthands interpolated into the groups.
    loss: float = param(0.05, ge=0, lt=1, doc="F/T data-loss rate")
    mass: Any = param(
        None,
        nullable=True,
        rule=lambda v: v == AUTO or (_number(v) and 0.01 <= v <= 1000),
        unit="kg",
        allowed="in [0.01, 1000], null (the preset's mass, or rho0 * volume) or auto (the "
        "filters estimate it online from the wrench)",
    )
    load: Optional[str] = param(
        None,
        nullable=True,
        allowed="a load file of stbphd identify --out (or null)",
        doc="the held load: its mass_kg sets the cut's mass; a recording's F/T bias is removed",
    )
    gamma: float = param(0.7, ge=0, le=1, doc="STB-PHD error-compensation weight")
    seed: int = param(
        0,
        ge=0,
        le=MAX_SEED,
        allowed="an integer in [0, 2^63 - 1]",
        doc="the run's seed: the key of every draw (draws.py takes 64 bits; the summary's seed "
        "column is int64, so 2^63 - 1 at most)",
    )
    trials: int = param(
        20, ge=1, le=2**32, allowed="an integer in [1, 2^32]", doc="trials 0 .. trials-1"
    )
    T: float = param(
        5.0, gt=0, le=3600, unit="s", doc="tracking duration (T / tau steps: 2 .. MAX_STEPS)"
    )
    tau: float = param(
        0.05,
        ge=1e-4,
        le=1,
        unit="s",
        doc="sampling period (an F/T sensor or a camera streams at 1 Hz to 10 kHz)",
    )
    progress: bool = True
    tag: Optional[str] = None  # the paper table a run belongs to (experiment configs set it)
    knob: Optional[str] = None  # the world knob a run varies, "name=value" (conf/mismatch/)
    chunk: int = param(
        1024, ge=1, le=65536, doc="trials a chunk (the same numbers for any chunk; memory)"
    )
    force: bool = False  # re-run complete jobs; replace a run directory of another config
    time_limit_h: float = param(
        24.0,
        gt=0,
        le=10000,
        unit="h",
        doc="a job the preflight estimates longer than this is refused (preflight.py)",
    )
    fail_fast: bool = False  # stop a sweep at its first failed job
    time_runs: int = param(
        1,
        ge=1,
        le=100,
        doc="runs of each chunk's filter from its priors, back to back: a trial's time is its"
        " fastest, its numbers the first run's (timing experiments)",
    )
    repeat: int = param(
        0, ge=0, le=10000, doc="an independent re-run of the same job (timing experiments)"
    )


# Sections whose schema is a plugin's Params (looked up by the section's `name`).
PLUGIN_SECTIONS = {"filter": FILTERS, "dynamics": DYNAMICS, "controller": CONTROLLERS}


def register_configs() -> None:
    """Store the schemas: the top-level one and one per registered filter / backend."""
    load_plugins()
    cs = ConfigStore.instance()
    cs.store(name="run_schema", node=RunSchema)
    for name in FILTERS.names():
        cs.store(name=f"filter_{name}_schema", node=FILTERS.get(name).Params)
    for name in DYNAMICS.names():
        cs.store(name=f"dynamics_{name}_schema", node=DYNAMICS.get(name).Params)


def section_schema(cfg: DictConfig, key: str) -> type:
    """The Params dataclass of a config section: a plugin's, or RunSchema's field type."""
    if key in PLUGIN_SECTIONS:
        return PLUGIN_SECTIONS[key].get(cfg[key].name).Params
    return RunSchema.__dataclass_fields__[key].default_factory


def resolve_section(cfg: DictConfig, key: str) -> Any:
    """The section as an instance of its Params (values resolved, lists plain)."""
    return section_schema(cfg, key)(**OmegaConf.to_container(cfg[key], resolve=True))


def _plain(v: Any) -> Any:
    return OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v


def _fmt(v: Any) -> str:
    return str(v) if isinstance(v, (list, dict)) else repr(v)


MAX_STEPS = 1_000_000  # steps of tau a trial may have (T / tau)
# Windows counted in steps: each must fit in the trial's T / tau steps (a longer one never
# fills, and its metric or covariance is silently NaN or never used).
WINDOWS = (("metrics", "atcd_window"), ("filter", "window"))


def steps_of(cfg: DictConfig) -> int:
    return int(round(float(cfg.T) / float(cfg.tau)))


def derived_checks(cfg: DictConfig) -> list[str]:
    """What no single field says: tau < T, 2 <= T / tau <= MAX_STEPS, and every window in
    steps (WINDOWS) at most the trial's steps. The run's time and memory: preflight.py."""
    T, tau = float(cfg.T), float(cfg.tau)
    if not tau < T:
        return [f"tau={tau}: must be < T={T}"]
    n = steps_of(cfg)
    if n < 2:
        return [f"T={T}: must give at least 2 steps of tau={tau} (T / tau = {T / tau:.3g})"]
    if n > MAX_STEPS:
        return [f"T={T}: gives {n:,} steps of tau={tau}; at most {MAX_STEPS:,} (lower T)"]
    errors = []
    for section, name in WINDOWS:
        w = cfg[section].get(name)
        if _number(w) and w > n:
            errors.append(
                f"{section}.{name}={w}: must be at most the trial's {n} steps (T / tau = "
                f"{T:g} / {tau:g}): a window longer than the trial never fills"
            )
    return errors


def validate(cfg: DictConfig) -> list[str]:
    """Every range violation in a composed config, as 'key=value: must be ...' lines."""
    errors: list[str] = []
    # The run's own sections first, then the plugins' (whose values often derive from them).
    sections = [("", RunSchema)] + [
        (f.name, None)
        for f in RunSchema.__dataclass_fields__.values()
        if f.name not in PLUGIN_SECTIONS and callable(f.default_factory)
    ]
    sections += [(key, None) for key in PLUGIN_SECTIONS]
    for key, schema in sections:
        node = cfg if not key else cfg[key]
        schema = schema or section_schema(cfg, key)
        prefix = f"{key}." if key else ""
        for name, rng in ranges(schema):
            value = _plain(OmegaConf.select(node, name, throw_on_missing=True))
            if not rng.accepts(value):
                errors.append(f"{prefix}{name}={_fmt(value)}: must be {rng.describe()}")
        rules = PLUGIN_SECTIONS[key].get(node.name).CHECKS if key in PLUGIN_SECTIONS else ()
        for name, allowed, rule in rules:  # cross-field rules of a plugin
            if not rule(node):
                errors.append(f"{prefix}{name}={_fmt(_plain(node[name]))}: must be {allowed}")
        if not key and errors:  # a bad shorthand: the sections it feeds would only repeat it
            return errors
    errors += derived_checks(cfg)
    if cfg.source.name == "recording" and cfg.world.name != "ideal":
        errors.append(
            f"world={cfg.world.name}: a recording is its own world; the world knobs "
            "apply to the simulator (use world=ideal with source=recording)"
        )
    if cfg.source.name == "recording" and not cfg.recording.path:
        errors.append("recording.path=None: must name a recording file (CSV, Parquet or ROS 2 bag)")
    if cfg.source.name != "recording":  # recording.* keys the simulator would ignore
        for k, v in vars(RecordingParams()).items():
            said = any(e.startswith(f"recording.{k}=") for e in errors)
            if _plain(cfg.recording[k]) != v and not said:
                given = _fmt(_plain(cfg.recording[k]))
                errors.append(
                    f"recording.{k}={given}: needs source=recording (else the simulator runs)"
                )
    if cfg.dynamics.get("mode") == "reduced" and cfg.controller.name != "none":
        errors.append(
            f"dynamics.mode=reduced: a translating gripper only; with "
            f"controller={cfg.controller.name} (it tilts the gripper) use dynamics.mode=full"
        )
    if cfg.mass == AUTO and cfg.controller.name != "none":
        errors.append(
            f"mass=auto: the open loop only (with controller={cfg.controller.name} give the mass)"
        )
    if cfg.get("load") and cfg.mass == AUTO:
        errors.append(f"load={cfg.load}: gives the mass; drop mass=auto (or the load)")
    elif cfg.get("load") and cfg.mass is not None:
        errors.append(f"load={cfg.load}: gives the mass; drop mass={cfg.mass} (or the load)")
    angles = cfg.meat.claw_angles_deg
    if angles is not None and len(angles) != cfg.meat.claws:
        errors.append(
            f"meat.claw_angles_deg={_fmt(_plain(angles))}: must have meat.claws={cfg.meat.claws} "
            "angles (or be null)"
        )
    return errors
