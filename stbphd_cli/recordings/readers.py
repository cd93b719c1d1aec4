"""Recorded force/torque (and optional CoG and ground-truth) logs as a measurement source.

Formats: CSV, Parquet (columns below) and ROS 2 bags (the `rosbags` package, optional extra
`[ros]`): geometry_msgs/WrenchStamped and geometry_msgs/PointStamped topics named in the
config. The column schema (SI units, world axes unless a sensor rotation is configured)
is documented in docs/recordings.md: time (s); fx, fy, fz (N, the force the gripper applies
to the cut; `force_sign: -1` for a raw reading); tx, ty, tz (N m, about the sensor origin);
grip_x/y/z (m, the sensor position, for the wrench-derived CoG, needed without cog_*);
cog_x/y/z (m, a CoG observation, empty = none at that step); true_x/y/z (m, ground
truth); prior_t, prior_x ... prior_vz (s, m, m/s, the initial state on the first row).

Row k at time t_k carries the F/T sample received at t_k (the force over the interval that
ends there) and the observations at t_k. Validation failures raise RecordingError with
"FILE: problem (where)"; the CLI prints it as one line and exits 2.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np
import pandas as pd

from stbphd_cli.fields import param
from stbphd_cli.recordings.errors import RecordingError
from stbphd_cli.streams import Measurements
from stbphd_cli.units import GRAVITY, from_cm

XYZ = ("x", "y", "z")
FORCE, TORQUE = ["fx", "fy", "fz"], ["tx", "ty", "tz"]
GRIP, COG, TRUE = [f"grip_{a}" for a in XYZ], [f"cog_{a}" for a in XYZ], [f"true_{a}" for a in XYZ]
PRIOR = ["prior_t"] + [f"prior_{a}" for a in XYZ] + [f"prior_v{a}" for a in XYZ]
QUAT = ["qx", "qy", "qz", "qw"]  # recordings/orientation.py
BAG_SUFFIXES = (".mcap", ".db3")


@dataclass
class RecordingParams:
    """A recorded log (the column schema above; docs/recordings.md)."""

    path: Optional[str] = None
    format: str = param("auto", choices=("auto", "csv", "parquet", "rosbag"))
    wrench_topic: str = "/ft_sensor/wrench"  # geometry_msgs/WrenchStamped (bags)
    cog_topic: Optional[str] = None  # geometry_msgs/PointStamped; null = CoG from the wrench
    truth_topic: Optional[str] = None  # geometry_msgs/PointStamped ground truth
    force_sign: float = param(
        1.0,
        choices=(1.0, -1.0),
        allowed="1 or -1",
        doc="+1: columns are the force on the cut; -1: raw sensor reading",
    )
    sensor_rotation_rpy_deg: List[float] = param(
        [0.0, 0.0, 0.0], length=3, allowed="3 angles", unit="deg"
    )
    wrench_frame: str = param(
        "sensor",
        choices=("sensor", "world"),
        doc="the axes of the wrench columns: the sensor's (rotated by the orientation) or "
        "the world's",
    )
    pose_topic: Optional[str] = None  # geometry_msgs/PoseStamped: the sensor's orientation (bags)
    force_bias_n: List[float] = param(
        [0.0, 0.0, 0.0], length=3, allowed="3 values", unit="N", doc="sensor-frame bias removed"
    )
    torque_bias_nm: List[float] = param(
        [0.0, 0.0, 0.0], length=3, allowed="3 values", unit="N m", doc="sensor-frame bias removed"
    )
    sensor_offset_cm: List[float] = param(
        [0.0, 0.0, 0.0], length=3, allowed="3 coordinates", unit="cm", doc="from grip_*"
    )
    cog_along_force_cm: float = param(0.0, unit="cm", doc="unobservable CoG offset along the force")
    tare_s: float = param(
        0.0, ge=0, unit="s", doc="> 0: the first tare_s seconds are the unloaded gripper"
    )
    resample: bool = False  # interpolate irregular samples onto the tau grid instead of refusing
    max_gap_s: float = param(
        10.0, gt=0, unit="s", doc="a longer gap between two samples is refused (not allocated)"
    )
    # Initial state [x, y, z, vx, vy, vz] (m, m/s) at prior_t (s), if the file has no prior_*
    # columns (e.g. a bag); null = start from the first row's CoG and the lift speed.
    prior_state: Optional[List[float]] = param(
        None, nullable=True, length=6, allowed="6 values (or null)"
    )
    prior_t: Optional[float] = param(None, nullable=True, unit="s")


@dataclass(frozen=True)
class Recording:
    """A validated recording on the tau grid: Measurements (N steps), truth (N, 3) or None,
    prior (6,) or None, the grid times (N,), and the path it came from."""

    path: Path
    t: np.ndarray
    meas: Measurements
    truth: np.ndarray | None
    prior: np.ndarray | None


def detect_format(path: Path, fmt: str) -> str:
    if fmt != "auto":
        return fmt
    if path.suffix.lower() == ".csv":
        return "csv"
    if path.suffix.lower() in (".parquet", ".pq"):
        return "parquet"
    if path.is_dir() or path.suffix.lower() in BAG_SUFFIXES:
        return "rosbag"
    raise RecordingError(
        f"{path}: unknown recording format {path.suffix!r}; use .csv, .parquet, "
        f"a ROS 2 bag (.mcap, .db3 or its folder) or set recording.format"
    )


def read_table(path: Path, rc: RecordingParams) -> pd.DataFrame:
    """The raw table of a recording, before validation."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    fmt = detect_format(path, str(rc.format))
    try:
        if fmt == "csv":
            df = pd.read_csv(path)
        elif fmt == "parquet":
            df = pd.read_parquet(path)
        else:
            df = read_bag(path, rc)
    except RecordingError:
        raise
    except pd.errors.EmptyDataError:
        raise RecordingError(f"{path}: the file is empty") from None
    except Exception as e:  # a parser's own message, on one line
        raise RecordingError(f"{path}: cannot read as {fmt}: {' '.join(str(e).split())}") from None
    if df.empty:
        raise RecordingError(f"{path}: the file has no rows")
    return df


def read_bag(path: Path, rc: RecordingParams) -> pd.DataFrame:
    """WrenchStamped (wrench topic) and PointStamped (CoG / truth topics) messages joined on
    their header stamps."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise RecordingError(
            f"{path}: reading ROS 2 bags needs the optional extra: pip install 'stbphd[ros]'"
        ) from None
    bag = path if path.is_dir() else path.parent  # a bag is a folder; a file inside names it too
    topics = {
        "wrench": rc.wrench_topic,
        "cog": rc.cog_topic,
        "truth": rc.truth_topic,
        "pose": rc.pose_topic,
    }
    rows: dict[str, dict[float, list[float]]] = {k: {} for k in topics}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        names = {c.topic for c in reader.connections}
        for key, topic in topics.items():
            if topic and topic not in names:
                have = ", ".join(sorted(names))
                raise RecordingError(
                    f"{path}: topic {topic!r} ({key}) is not in the bag; it has: {have}"
                )
        wanted = {t: k for k, t in topics.items() if t}
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if wanted[conn.topic] == "wrench":
                f, tq = msg.wrench.force, msg.wrench.torque
                rows["wrench"][stamp] = [f.x, f.y, f.z, tq.x, tq.y, tq.z]
            elif wanted[conn.topic] == "pose":
                q = msg.pose.orientation
                rows["pose"][stamp] = [q.x, q.y, q.z, q.w]
            else:
                p = msg.point
                rows[wanted[conn.topic]][stamp] = [p.x, p.y, p.z]
    df = pd.DataFrame(
        [[t, *v] for t, v in sorted(rows["wrench"].items())], columns=["time", *FORCE, *TORQUE]
    )
    for key, cols in (("cog", COG), ("truth", TRUE), ("pose", QUAT)):
        if rows[key]:
            side = pd.DataFrame(
                [[t, *v] for t, v in sorted(rows[key].items())], columns=["time", *cols]
            )
            df = df.merge(side, on="time", how="left")
    return df


def check_columns(path: Path, df: pd.DataFrame) -> None:
    missing = [c for c in ["time", *FORCE, *TORQUE] if c not in df.columns]
    if missing:
        found = ", ".join(map(str, df.columns))
        raise RecordingError(f"{path}: missing column(s) {', '.join(missing)} (found: {found})")
    for group in (GRIP, COG, TRUE, PRIOR):
        have = [c for c in group if c in df.columns]
        if have and len(have) != len(group):
            raise RecordingError(
                f"{path}: incomplete column group {', '.join(have)}: give all of {', '.join(group)}"
            )
    if not set(COG) <= set(df.columns) and not set(GRIP) <= set(df.columns):
        raise RecordingError(
            f"{path}: no CoG observation: give cog_x/y/z, or grip_x/y/z for the CoG from the wrench"
        )
    for c in df.columns:
        if c in [
            "time",
            *FORCE,
            *TORQUE,
            *GRIP,
            *COG,
            *TRUE,
            *PRIOR,
        ] and not pd.api.types.is_numeric_dtype(df[c]):
            raise RecordingError(f"{path}: column {c!r} is not numeric")


OVERFLOW = 1e9  # |value| in SI units beyond which a number is a corrupt or unit-less one


def check_values(path: Path, df: pd.DataFrame) -> None:
    """Required columns finite; optional ones finite or empty; no inf anywhere; no value
    beyond OVERFLOW (e.g. 1e300, which overflows the wrench's products); a CoG source."""
    for c in ["time", *FORCE, *TORQUE, *(GRIP if GRIP[0] in df else [])]:
        bad = ~np.isfinite(df[c].to_numpy(dtype=float))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise RecordingError(
                f"{path}: non-finite value {df[c].iloc[i]} in column {c!r} at row {i + 1}"
            )
    for c in [*COG, *TRUE]:
        if c in df and np.isinf(df[c].to_numpy(dtype=float)).any():
            i = int(np.flatnonzero(np.isinf(df[c].to_numpy(dtype=float)))[0])
            raise RecordingError(f"{path}: infinite value in column {c!r} at row {i + 1}")
    for c in [*FORCE, *TORQUE, *GRIP, *COG, *TRUE, *PRIOR]:
        if c in df and c != "prior_t":
            v = np.abs(df[c].to_numpy(dtype=float))
            big = v > OVERFLOW
            if big.any():
                i = int(np.flatnonzero(big)[0])
                raise RecordingError(
                    f"{path}: value {df[c].iloc[i]:.6g} in column {c!r} at row {i + 1} is beyond "
                    f"{OVERFLOW:g} (SI units): a corrupt number"
                )
    if set(COG) <= set(df.columns) and not set(GRIP) <= set(df.columns):
        if not np.isfinite(df[COG].to_numpy(dtype=float)).all(axis=1).any():
            raise RecordingError(
                f"{path}: cog_x/y/z are empty on every row and there is no grip_x/y/z for the "
                "CoG from the wrench: no CoG observation at all"
            )


def check_time(
    path: Path, t: np.ndarray, tau: float, resample: bool, max_gap_s: float = 10.0
) -> None:
    """Increasing, in seconds, without gaps longer than max_gap_s, on the tau grid (unless
    resampled); checked before any grid is allocated."""
    dt = np.diff(t)
    if (dt < 0).any():
        i = int(np.flatnonzero(dt < 0)[0])
        raise RecordingError(
            f"{path}: time goes backwards at row {i + 2} ({t[i + 1]:.6g} s after {t[i]:.6g} s)"
        )
    if (dt == 0).any():
        i = int(np.flatnonzero(dt == 0)[0])
        raise RecordingError(
            f"{path}: duplicate timestamp {t[i]:.6g} s at rows {i + 1} and {i + 2}"
        )
    med = float(np.median(dt)) if dt.size else tau
    if med > 100 * tau:
        raise RecordingError(
            f"{path}: time looks like milliseconds (median step {med:.6g} for tau = {tau} s): "
            "give the time column in seconds"
        )
    if dt.size and dt.max() > max_gap_s:
        i = int(np.argmax(dt))
        raise RecordingError(
            f"{path}: gap of {dt[i]:.6g} s at row {i + 2} (after {t[i]:.6g} s); at most "
            f"recording.max_gap_s={max_gap_s:g} s: split the file, or raise max_gap_s"
        )
    steps = dt / tau
    off = np.abs(steps - np.round(steps)) > 0.1
    if off.any() and not resample:
        i = int(np.flatnonzero(off)[0])
        raise RecordingError(
            f"{path}: irregular sampling at row {i + 2} (dt = {dt[i]:.6g} s, tau = {tau} s); "
            "set recording.resample=true to interpolate onto the tau grid"
        )


def check_static_force(path: Path, F: np.ndarray, mass: float) -> None:
    """The first samples hold the cut: |F| should be close to M |g| (catches mN / kN)."""
    mg = mass * float(np.linalg.norm(GRAVITY))
    ratio = float(np.median(np.linalg.norm(F[:10], axis=1))) / mg
    if 0.5 <= ratio <= 2.0:
        return
    hint = (
        " (looks like mN: divide by 1000)"
        if 300 < ratio < 3000
        else (" (looks like kN: multiply by 1000)" if 3e-4 < ratio < 3e-3 else "")
    )
    raise RecordingError(
        f"{path}: static force check failed: median |F| of the first samples is "
        f"{ratio * mg:.4g} N but M g = {mg:.4g} N for mass {mass} kg{hint}"
    )


def check_force_units(path: Path, F: np.ndarray) -> None:
    """Every row's |F| within a factor 50 of the median of the first 10 rows (those the
    static check reads; a held cut's force varies by its acceleration, not by 50x):
    catches a unit change mid-file, with its row."""
    norm = np.linalg.norm(F, axis=1)
    med = float(np.median(norm[:10]))
    if not med > 0:
        return
    ratio = norm / med
    bad = (ratio > 50) | (ratio < 1 / 50)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        hint = " (looks like mN)" if 300 < ratio[i] < 3000 else ""
        hint = " (looks like kN)" if 3e-4 < ratio[i] < 3e-3 else hint
        raise RecordingError(
            f"{path}: |F| = {norm[i]:.4g} N at row {i + 1} is {ratio[i]:.3g} times that of the "
            f"first rows ({med:.4g} N): a unit change mid-file?{hint}"
        )


def to_grid(
    t: np.ndarray, values: np.ndarray, tau: float, resample: bool, t0: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place rows on the grid t0 + k tau, k >= 1: (grid times (N,), values (N, C) NaN where
    lost, available (N,)). With `resample`, grid points between two rows less than 1.5 tau
    apart are linearly interpolated; wider gaps stay lost (no fabricated samples)."""
    k = np.round((t - t0) / tau).astype(int) - 1
    n = int(k[-1]) + 1
    grid = t0 + (np.arange(n) + 1) * tau
    out = np.full((n, values.shape[1]), np.nan)
    avail = np.zeros(n, dtype=bool)
    if not resample:
        out[k], avail[k] = values, True
        return grid, out, avail
    for j in range(n):
        i = int(np.searchsorted(t, grid[j]))
        if i < t.size and abs(t[i] - grid[j]) < 1e-9:
            out[j], avail[j] = values[i], True
        elif 0 < i < t.size and t[i] - t[i - 1] < 1.5 * tau:
            a = (grid[j] - t[i - 1]) / (t[i] - t[i - 1])
            out[j], avail[j] = (1 - a) * values[i - 1] + a * values[i], True
    return grid, out, avail


def wrench_cog(F: np.ndarray, tq: np.ndarray, grip: np.ndarray, along_m: float) -> np.ndarray:
    """CoG from the wrench of a held load (docs/method.md): tau = d x F with d = r_c - p_s
    gives the part of d perpendicular to F, d_perp = (F x tau) / |F|^2; the part along F is
    unobservable and taken from the config (`along_m` along the unit force direction)."""
    F2 = np.einsum("ni,ni->n", F, F)[:, None]
    d_perp = np.cross(F, tq) / F2
    return grip + d_perp + along_m * F / np.sqrt(F2)


def load(
    rc: RecordingParams, tau: float, mass: float | None, initial_speed_cm_s: float
) -> Recording:
    """Read, validate and grid a recording: the measurement stream and what truth it has.
    tau (s): the sampling period; mass (kg): the cut's, for the static force check (None:
    not known, mass=auto);
    initial_speed_cm_s: the lift speed the prior starts from when the file has none."""
    from stbphd_cli.recordings.orientation import sensor_orientation, wrench_in_world

    path = Path(str(rc.path)).expanduser()
    tau = float(tau)
    df = read_table(path, rc)
    check_columns(path, df)
    check_values(path, df)
    t = df["time"].to_numpy(dtype=float)
    check_time(path, t, tau, bool(rc.resample), float(rc.max_gap_s))
    R = sensor_orientation(path, df, rc)
    F, tq = wrench_in_world(
        df[FORCE].to_numpy(dtype=float), df[TORQUE].to_numpy(dtype=float), R, rc
    )
    if float(rc.tare_s) > 0:
        unloaded = t < t[0] + float(rc.tare_s)
        if unloaded.all() or not unloaded.any():
            raise RecordingError(
                f"{path}: recording.tare_s={rc.tare_s} leaves no tare or no data rows"
            )
        F, tq = F - F[unloaded].mean(axis=0), tq - tq[unloaded].mean(axis=0)
        df, F, tq, t = (
            df[~unloaded].reset_index(drop=True),
            F[~unloaded],
            tq[~unloaded],
            t[~unloaded],
        )
    if mass is not None:  # mass=auto: nothing to check against
        check_static_force(path, F, mass)
    check_force_units(path, F)
    offset = from_cm(rc.sensor_offset_cm)
    if set(COG) <= set(df.columns):
        obs = df[COG].to_numpy(dtype=float)
    else:
        obs = wrench_cog(
            F, tq, df[GRIP].to_numpy(dtype=float) + offset, from_cm(float(rc.cog_along_force_cm))
        )
    truth = df[TRUE].to_numpy(dtype=float) if set(TRUE) <= set(df.columns) else None
    prior, t0 = None, t[0] - tau
    if set(PRIOR) <= set(df.columns) and np.isfinite(df[PRIOR].iloc[0].to_numpy(dtype=float)).all():
        prior, t0 = df[PRIOR[1:]].iloc[0].to_numpy(dtype=float), float(df["prior_t"].iloc[0])
    elif rc.prior_state is not None:
        if len(rc.prior_state) != 6 or rc.prior_t is None:
            raise RecordingError(
                f"{path}: recording.prior_state needs 6 values and recording.prior_t a time"
            )
        prior, t0 = np.asarray(rc.prior_state, dtype=float), float(rc.prior_t)
    if t[0] <= t0:
        raise RecordingError(f"{path}: prior time {t0} s is not before the first sample ({t[0]} s)")
    cols = [F, tq, obs] + ([truth] if truth is not None else [])
    grid, vals, avail = to_grid(t, np.hstack(cols), tau, bool(rc.resample), t0)
    if prior is None:  # the first row only initialises: its observation and the lift speed
        first_obs = vals[0, 6:9]
        if not np.isfinite(first_obs).all():
            raise RecordingError(
                f"{path}: no prior_* columns and no CoG observation on the first row to start from"
            )
        prior = np.concatenate([first_obs, [0.0, 0.0, from_cm(float(initial_speed_cm_s))]])
        grid, vals, avail = grid[1:], vals[1:], avail[1:]
    F_g, tq_g, obs_g = vals[:, 0:3], vals[:, 3:6], vals[:, 6:9]
    has_obs = avail & np.isfinite(obs_g).all(axis=1)
    meas = Measurements(
        force=np.where(avail[:, None], F_g, np.nan),
        torque=np.where(avail[:, None], tq_g, np.nan),
        obs=np.where(has_obs[:, None], obs_g, np.nan)[:, None, :],
        n_obs=has_obs.astype(int),
        available=avail,
        detected=has_obs,
    )
    return Recording(path, grid, meas, vals[:, 9:12] if truth is not None else None, prior)
