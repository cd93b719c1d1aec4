"""The recording's column schema and options (docs/recordings.md), shared by the readers
(readers.py, bags.py), the checks (checks.py), the grid (grid.py) and the export.

Columns, SI units: time (s); fx, fy, fz (N, the force the gripper applies to the cut;
`force_sign: -1` for a raw reading); tx, ty, tz (N m, about the sensor origin); grip_x/y/z
(m, the sensor position, for the wrench-derived CoG, needed without cog_*); cog_x/y/z (m, a
CoG observation, empty = none at that sample); true_x/y/z (m, ground truth); prior_t,
prior_x ... prior_vz (s, m, m/s, the initial state on the first row); qx..qw or
roll/pitch/yaw (the sensor's orientation, orientation.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.streams import Measurements

XYZ = ("x", "y", "z")
FORCE, TORQUE = ["fx", "fy", "fz"], ["tx", "ty", "tz"]
GRIP, COG, TRUE = [f"grip_{a}" for a in XYZ], [f"cog_{a}" for a in XYZ], [f"true_{a}" for a in XYZ]
PRIOR = ["prior_t"] + [f"prior_{a}" for a in XYZ] + [f"prior_v{a}" for a in XYZ]
QUAT = ["qx", "qy", "qz", "qw"]  # recordings/orientation.py
NUMERIC = ["time", *FORCE, *TORQUE, *GRIP, *COG, *TRUE, *PRIOR]


@dataclass
class RecordingParams:
    """A recorded log (the column schema above; docs/recordings.md)."""

    path: Optional[str] = None
    format: str = param("auto", choices=("auto", "csv", "parquet", "rosbag"))
    wrench_topic: str = "/ft_sensor/wrench"  # geometry_msgs/WrenchStamped (bags)
    cog_topic: Optional[str] = None  # geometry_msgs/PointStamped; null = CoG from the wrench
    truth_topic: Optional[str] = None  # geometry_msgs/PointStamped ground truth
    # geometry_msgs/PoseStamped: the sensor's orientation and position (the gripper's) (bags)
    pose_topic: Optional[str] = None
    sync: str = param(
        "nearest",
        choices=("nearest", "interpolate"),
        doc="how a bag's other topics join the wrench's stamps: the nearest message, or "
        "linear (slerp for the orientation) between the two around the stamp",
    )
    max_skew_s: float = param(
        0.01,
        ge=0,
        le=1,
        unit="s",
        doc="a bag's message further than this from a wrench stamp is not joined to it",
    )
    decimate: str = param(
        "mean",
        choices=("mean", "last"),
        doc="samples faster than tau: the mean over each step (as an F/T driver averages) "
        "or its last sample",
    )
    force_sign: float = param(
        1.0,
        choices=(1.0, -1.0),
        allowed="1 or -1",
        doc="+1: columns are the force on the cut; -1: raw sensor reading",
    )
    sensor_rotation_rpy_deg: List[float] = param(
        [0.0, 0.0, 0.0], length=3, ge=-360, le=360, allowed="3 angles in [-360, 360]", unit="deg"
    )
    wrench_frame: str = param(
        "sensor",
        choices=("sensor", "world"),
        doc="the axes of the wrench columns: the sensor's (rotated by the orientation) or "
        "the world's",
    )
    force_bias_n: List[float] = param(
        [0.0, 0.0, 0.0],
        length=3,
        ge=-1000,
        le=1000,
        allowed="3 values in [-1000, 1000] N (an F/T sensor's range)",
        unit="N",
        doc="sensor-frame bias removed",
    )
    torque_bias_nm: List[float] = param(
        [0.0, 0.0, 0.0],
        length=3,
        ge=-100,
        le=100,
        allowed="3 values in [-100, 100] N m (an F/T sensor's range)",
        unit="N m",
        doc="sensor-frame bias removed",
    )
    sensor_offset_cm: List[float] = param(
        [0.0, 0.0, 0.0],
        length=3,
        ge=-100,
        le=100,
        allowed="3 coordinates in [-100, 100] cm",
        unit="cm",
        doc="from grip_*",
    )
    cog_along_force_cm: float = param(
        0.0, ge=-100, le=100, unit="cm", doc="unobservable CoG offset along the force"
    )
    tare_s: float = param(
        0.0, ge=0, le=3600, unit="s", doc="> 0: the first tare_s seconds are the unloaded gripper"
    )
    resample: bool = False  # interpolate irregular samples onto the tau grid instead of refusing
    max_gap_s: float = param(
        10.0,
        gt=0,
        le=3600,
        unit="s",
        doc="a longer gap between two samples is refused (not allocated)",
    )
    # Initial state [x, y, z, vx, vy, vz] (m, m/s) at prior_t (s), if the file has no prior_*
    # columns (e.g. a bag); null = start from the first row's CoG and the lift speed.
    prior_state: Optional[List[float]] = param(
        None,
        nullable=True,
        length=6,
        ge=-1000,
        le=1000,
        allowed="6 values in [-1000, 1000] (m, m/s; or null)",
    )
    prior_t: Optional[float] = param(None, nullable=True, ge=0, le=1e6, unit="s")


@dataclass(frozen=True)
class Recording:
    """A validated recording on the tau grid: Measurements (N steps), truth (N, 3) or None,
    prior (6,) or None, the grid times (N,), and the path it came from."""

    path: Path
    t: np.ndarray
    meas: Measurements
    truth: np.ndarray | None
    prior: np.ndarray | None
