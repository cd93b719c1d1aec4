"""Structured-config schema (Hydra ConfigStore) and the range checks of every run.

Types are checked by OmegaConf when Hydra composes the config against these dataclasses;
ranges are checked by `validate`, which the CLI runs for every job of a sweep before the
first job starts (see cli.py). Units are in the field names where they are not SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from stbphd_cli.controller import ControllerParams
from stbphd_cli.registry import CONTROLLERS, DYNAMICS, FILTERS, load_plugins


@dataclass
class MeatSchema:
    """A meat cut (paper Table 1). Give `mass` or `volume`; the other is rho0 times/over it.

    If `mass` is set it wins and the volume is mass / rho0 (so `mass=5.74` on any preset
    resizes the cut); otherwise mass = rho0 * volume.
    """

    name: str = "sim_cut"
    mass: Optional[float] = None  # kg
    volume: Optional[float] = None  # m^3
    rho0: float = 975.0  # kg/m^3, mean density
    aspect: List[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])  # box side ratios x:y:z
    shape: str = "box"  # box, or blob: a seeded smooth irregular cut of the same volume
    blob_roughness: float = 0.15  # relative radius modulation of the blob
    blob_modes: int = 4
    density_amplitude: float = 0.04  # std of delta_rho / rho0 (zero-sum perturbation)
    density_modes: int = 6  # number of smooth random Fourier modes in delta_rho
    E: float = 3.0e6  # Pa, Young's modulus
    nu: float = 0.45  # Poisson's ratio
    claws: int = 6
    claw_angles_deg: Optional[List[float]] = None  # around the vertical axis; None = even
    claw_jitter_deg: float = 12.0  # seeded asymmetry added to each claw angle
    claw_height_frac: float = 0.6  # claw contact height as a fraction of the box height
    initial_cog_cm: List[float] = field(default_factory=lambda: [24.97, 20.01, 7.49])
    initial_speed_cm_s: float = 2.0  # initial lift speed


@dataclass
class SensorSchema:
    """Force/torque sensor and CoG observation, both sampled every tau (paper Table 2)."""

    name: str = "ft_camera"
    force_std: float = 0.2  # N, white noise per axis on the F/T force
    force_bias_std: float = 0.0  # N, per-trial constant bias per axis
    torque_std: float = 0.01  # N m, white noise per axis on the F/T torque
    obs_var_cm2: List[float] = field(default_factory=lambda: [3.0, 3.0, 1.0])  # R diagonal
    outlier_rate: float = 0.0  # fraction of CoG observations with a gross error
    outlier_std_cm: float = 5.0  # std of that gross error per axis
    p_detect: float = 0.98  # probability a CoG observation is produced at an F/T step
    clutter_rate: float = 0.0  # mean Poisson number of false CoG observations per step
    workspace_cm: List[float] = field(default_factory=lambda: [0.0, 50.0, 0.0, 50.0, 0.0, 50.0])


@dataclass
class DropoutSchema:
    """F/T data loss. A lost step loses the force sample and the CoG observation."""

    name: str = "bernoulli"
    rate: float = 0.05  # long-run fraction of lost steps
    burst_len: float = 4.0  # mean burst length in steps (burst only)


@dataclass
class GripperSchema:
    """Gripper motion plan: lift with constant vertical acceleration from the initial speed,
    while the grasp centre follows a clamped cubic spline through lateral waypoints spaced
    evenly in time over [0, T]."""

    lift_accel_cm_s2: float = 0.56
    waypoints_cm: List[List[float]] = field(
        default_factory=lambda: [[0.0, 0.0], [0.4, 0.9], [-0.2, 1.8], [-0.6, 1.9]]
    )


@dataclass
class SourceSchema:
    """Where the measurements come from: `simulator` or `recording`."""

    name: str = "simulator"


@dataclass
class RecordingSchema:
    """A recorded log (stbphd_cli/recording.py has the column schema)."""

    path: Optional[str] = None
    format: str = "auto"  # auto (by extension), csv, parquet, rosbag
    wrench_topic: str = "/ft_sensor/wrench"  # geometry_msgs/WrenchStamped (bags)
    cog_topic: Optional[str] = None  # geometry_msgs/PointStamped; null = CoG from the wrench
    truth_topic: Optional[str] = None  # geometry_msgs/PointStamped ground truth
    force_sign: float = 1.0  # +1: columns are the force on the cut; -1: raw sensor reading
    sensor_rotation_rpy_deg: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    sensor_offset_cm: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # from grip_*
    cog_along_force_cm: float = 0.0  # unobservable CoG offset along the force (wrench CoG)
    tare_s: float = 0.0  # > 0: the first tare_s seconds are the unloaded gripper (bias)
    resample: bool = False  # interpolate irregular samples onto the tau grid instead of refusing
    # Initial state [x, y, z, vx, vy, vz] (m, m/s) at prior_t (s), if the file has no prior_*
    # columns (e.g. a bag); null = start from the first row's CoG and the lift speed.
    prior_state: Optional[List[float]] = None
    prior_t: Optional[float] = None


@dataclass
class GraspSchema:
    """When the grasp slips and when it counts as stable (stbphd_cli/grasp.py)."""

    friction_mu: float = 0.08  # claw friction coefficient (paper: 0.05-0.1)
    claw_normal_force_n: float = 80.0  # normal force of each claw
    moment_threshold_cm: float = 1.0  # stable: moment below M g times this lateral offset
    speed_threshold_cm_s: float = 1.0  # ... and CoG speed relative to the gripper below this
    dwell_s: float = 0.5  # ... for this long


@dataclass
class MetricsSchema:
    ospa_c_cm: float = 5.0  # OSPA cut-off c; percentages are of c
    ospa_p: float = 2.0  # OSPA order p
    atcd_window: int = 10  # ATCD interval (steps)


@dataclass
class RunSchema:
    meat: MeatSchema = field(default_factory=MeatSchema)
    dynamics: Any = None
    filter: Any = None
    dropout: DropoutSchema = field(default_factory=DropoutSchema)
    sensor: SensorSchema = field(default_factory=SensorSchema)
    gripper: GripperSchema = field(default_factory=GripperSchema)
    metrics: MetricsSchema = field(default_factory=MetricsSchema)
    source: SourceSchema = field(default_factory=SourceSchema)
    controller: ControllerParams = field(default_factory=ControllerParams)
    grasp: GraspSchema = field(default_factory=GraspSchema)
    recording: RecordingSchema = field(default_factory=RecordingSchema)
    # Shorthands interpolated into the groups.
    loss: float = 0.05
    mass: Optional[float] = None
    gamma: float = 0.7
    seed: int = 0
    trials: int = 20
    T: float = 5.0  # s, tracking duration
    tau: float = 0.05  # s, sampling period
    progress: bool = True
    tag: Optional[str] = None  # the paper table a run belongs to (experiment configs set it)
    force: bool = False  # re-run sweep jobs that are already complete
    fail_fast: bool = False  # stop a sweep at its first failed job


def register_configs() -> None:
    """Store the schemas: the top-level one and one per registered filter / backend."""
    load_plugins()
    cs = ConfigStore.instance()
    cs.store(name="run_schema", node=RunSchema)
    for name in FILTERS.names():
        cs.store(name=f"filter_{name}_schema", node=FILTERS.get(name).Params)
    for name in DYNAMICS.names():
        cs.store(name=f"dynamics_{name}_schema", node=DYNAMICS.get(name).Params)


# --- range checks -----------------------------------------------------------------------

Check = tuple[str, Callable[[Any], bool], str]

_pos = (lambda v: v > 0, "> 0")
_nonneg = (lambda v: v >= 0, ">= 0")
_unit = (lambda v: 0 <= v <= 1, "in [0, 1]")

CHECKS: list[Check] = [
    ("loss", lambda v: 0 <= v < 1, "in [0, 1)"),
    ("mass", lambda v: v is None or v > 0, "> 0 (or null to derive it from the volume)"),
    ("gamma", *_unit),
    ("trials", lambda v: v >= 1, ">= 1"),
    ("T", *_pos),
    ("tau", *_pos),
    ("meat.mass", lambda v: v is None or v > 0, "> 0 (or null)"),
    ("meat.volume", lambda v: v is None or v > 0, "> 0 (or null)"),
    ("meat.rho0", *_pos),
    ("meat.E", *_pos),
    ("meat.nu", lambda v: 0 < v < 0.5, "in (0, 0.5)"),
    ("meat.claws", lambda v: v >= 1, ">= 1"),
    ("meat.density_amplitude", lambda v: 0 <= v < 1, "in [0, 1)"),
    ("meat.density_modes", lambda v: v >= 1, ">= 1"),
    ("meat.shape", lambda v: v in ("box", "blob"), "box or blob"),
    ("meat.blob_roughness", lambda v: 0 <= v < 0.5, "in [0, 0.5)"),
    ("meat.blob_modes", lambda v: v >= 1, ">= 1"),
    ("meat.claw_height_frac", lambda v: 0 < v < 1, "in (0, 1)"),
    ("meat.initial_speed_cm_s", *_nonneg),
    ("meat.aspect", lambda v: len(v) == 3 and all(x > 0 for x in v), "3 positive ratios"),
    ("meat.initial_cog_cm", lambda v: len(v) == 3, "3 coordinates"),
    ("sensor.force_std", *_nonneg),
    ("sensor.force_bias_std", *_nonneg),
    ("sensor.torque_std", *_nonneg),
    ("sensor.obs_var_cm2", lambda v: len(v) == 3 and all(x > 0 for x in v), "3 variances > 0"),
    ("sensor.outlier_rate", *_unit),
    ("sensor.outlier_std_cm", *_nonneg),
    ("sensor.p_detect", lambda v: 0 < v <= 1, "in (0, 1]"),
    ("sensor.clutter_rate", *_nonneg),
    (
        "sensor.workspace_cm",
        lambda v: len(v) == 6 and all(v[2 * i] < v[2 * i + 1] for i in range(3)),
        "[x0, x1, y0, y1, z0, z1] with x0 < x1 etc.",
    ),
    ("dropout.rate", lambda v: 0 <= v < 1, "in [0, 1)"),
    ("dropout.burst_len", lambda v: v >= 1, ">= 1 (steps)"),
    ("gripper.waypoints_cm", lambda v: len(v) >= 2 and all(len(p) == 2 for p in v), ">= 2 [x, y] points"),
    ("source.name", lambda v: v in ("simulator", "recording"), "simulator or recording"),
    ("recording.format", lambda v: v in ("auto", "csv", "parquet", "rosbag"), "auto, csv, parquet or rosbag"),
    ("recording.force_sign", lambda v: v in (1.0, -1.0), "1 or -1"),
    ("recording.sensor_rotation_rpy_deg", lambda v: len(v) == 3, "3 angles"),
    ("recording.sensor_offset_cm", lambda v: len(v) == 3, "3 coordinates"),
    ("recording.tare_s", *_nonneg),
    ("grasp.friction_mu", *_nonneg),
    ("grasp.claw_normal_force_n", *_nonneg),
    ("grasp.moment_threshold_cm", *_pos),
    ("grasp.speed_threshold_cm_s", *_pos),
    ("grasp.dwell_s", *_pos),
    ("metrics.ospa_c_cm", *_pos),
    ("metrics.ospa_p", lambda v: v >= 1, ">= 1"),
    ("metrics.atcd_window", lambda v: v >= 1, ">= 1"),
]


def _get(cfg: DictConfig, key: str) -> Any:
    return OmegaConf.select(cfg, key, throw_on_missing=True)


def _fmt(v: Any) -> str:
    return str(OmegaConf.to_container(v)) if OmegaConf.is_config(v) else repr(v)


def validate(cfg: DictConfig) -> list[str]:
    """Every range violation in a composed config, as 'key=value: allowed ...' lines."""
    errors: list[str] = []
    checks = list(CHECKS)
    checks += [(f"filter.{k}", f, a) for k, f, a in FILTERS.get(cfg.filter.name).CHECKS]
    checks += [(f"dynamics.{k}", f, a) for k, f, a in DYNAMICS.get(cfg.dynamics.name).CHECKS]
    checks += [(f"controller.{k}", f, a) for k, f, a in CONTROLLERS.get(cfg.controller.name).CHECKS]
    for key, ok, allowed in checks:
        value = _get(cfg, key)
        try:
            good = bool(ok(value))
            if isinstance(value, float) and not math.isfinite(value):
                good = False
        except TypeError:
            good = False
        if not good:
            errors.append(f"{key}={_fmt(value)}: must be {allowed}")
    if cfg.source.name == "recording" and not cfg.recording.path:
        errors.append("recording.path=None: must name a recording file (CSV, Parquet or ROS 2 bag)")
    if cfg.dynamics.get("mode") == "reduced" and cfg.controller.name != "none":
        errors.append(f"dynamics.mode=reduced: a translating gripper only; with controller={cfg.controller.name} "
                      "(it tilts the gripper) use dynamics.mode=full")
    angles = cfg.meat.claw_angles_deg
    if angles is not None and len(angles) != cfg.meat.claws:
        errors.append(f"meat.claw_angles_deg={_fmt(angles)}: must have meat.claws={cfg.meat.claws} angles (or be null)")
    return errors
