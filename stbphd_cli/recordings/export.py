"""`stbphd export`: write one trial of a simulated run as a recording (CSV, Parquet or a
ROS 2 bag), in the schema of recording.py, so that simulate -> export -> run as recording
can be checked and users see the schema by example. Lost steps are left out (a missing row is
data loss); the simulated prior goes on the first row (prior_* columns) of CSV and Parquet;
a bag has no place for it, so `bag_overrides` gives it as recording.prior_* settings."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from stbphd_cli.recordings.readers import (
    COG,
    FORCE,
    GRIP,
    PRIOR,
    QUAT,
    TORQUE,
    TRUE,
    XYZ,
    RecordingError,
)

FORMATS = ("csv", "parquet", "rosbag")
TOPICS = {
    "wrench": "/ft_sensor/wrench",
    "cog": "/cog",
    "truth": "/cog_truth",
    "pose": "/ft_sensor/pose",
}


def recording_frame(run_dir: Path, trial: int) -> pd.DataFrame:
    """The recording table of `trial` from a run directory's Parquet files."""
    steps_path, summary_path = run_dir / "trials.parquet", run_dir / "summary.parquet"
    for p in (steps_path, summary_path):
        if not p.is_file():
            raise RecordingError(f"{p}: not found (is {run_dir} a completed stbphd run directory?)")
    steps = pd.read_parquet(steps_path)
    summary = pd.read_parquet(summary_path)
    if trial not in set(summary["trial"]):
        raise RecordingError(
            f"{run_dir}: no trial {trial} (trials: {sorted(set(summary['trial']))})"
        )
    if (summary["source"] != "simulator").any():
        raise RecordingError(f"{run_dir}: not a simulated run; only simulated runs can be exported")
    st = steps[(steps["trial"] == trial) & steps["available"]].reset_index(drop=True)
    row = summary[summary["trial"] == trial].iloc[0]
    out = pd.DataFrame({"time": st["t"]})
    for cols, src in (
        (FORCE, "force_{}_n"),
        (TORQUE, "torque_{}_nm"),
        (GRIP, "grip_{}_m"),
        (COG, "obs_{}_m"),
        (TRUE, "true_{}_m"),
    ):
        for c, a in zip(cols, XYZ, strict=True):
            out[c] = st[src.format(a)].to_numpy()
    for c, v in zip(PRIOR, prior_of(steps, row), strict=True):
        out[c] = np.nan
        out.loc[0, c] = v
    return out


def prior_of(steps: pd.DataFrame, row: pd.Series) -> list[float]:
    """[prior_t, x, y, z, vx, vy, vz] of a simulated trial: its state estimate at grasp, one
    step before the first sample."""
    t = np.sort(steps["t"].unique())
    t0 = float(t[0] - (t[1] - t[0]))
    return [t0] + [
        float(row[f"prior_{k}"]) for k in ("x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s")
    ]


def write_bag(df: pd.DataFrame, path: Path) -> None:
    """WrenchStamped on /ft_sensor/wrench, PointStamped on /cog and /cog_truth (where the
    table has those columns), PoseStamped on /ft_sensor/pose (the sensor's orientation,
    where it has qx..qw)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    Vec, Point = ts.types["geometry_msgs/msg/Vector3"], ts.types["geometry_msgs/msg/Point"]
    Wrench, WS = ts.types["geometry_msgs/msg/Wrench"], ts.types["geometry_msgs/msg/WrenchStamped"]
    PS, Pose = ts.types["geometry_msgs/msg/PointStamped"], ts.types["geometry_msgs/msg/Pose"]
    Quat, PoseS = (
        ts.types["geometry_msgs/msg/Quaternion"],
        ts.types["geometry_msgs/msg/PoseStamped"],
    )
    points = [(k, cols) for k, cols in (("cog", COG), ("truth", TRUE)) if set(cols) <= set(df)]
    posed = set(QUAT) <= set(df)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {"wrench": w.add_connection(TOPICS["wrench"], WS.__msgtype__, typestore=ts)}
        for k, _ in points:
            conns[k] = w.add_connection(TOPICS[k], PS.__msgtype__, typestore=ts)
        if posed:
            conns["pose"] = w.add_connection(TOPICS["pose"], PoseS.__msgtype__, typestore=ts)
        for r in df.itertuples(index=False):
            ns = int(round(r.time * 1e9))
            hdr = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="world")
            msg = WS(
                header=hdr,
                wrench=Wrench(
                    force=Vec(x=r.fx, y=r.fy, z=r.fz), torque=Vec(x=r.tx, y=r.ty, z=r.tz)
                ),
            )
            w.write(conns["wrench"], ns, ts.serialize_cdr(msg, WS.__msgtype__))
            for key, cols in points:
                p = [getattr(r, c) for c in cols]
                if np.isfinite(p).all():
                    m = PS(header=hdr, point=Point(x=p[0], y=p[1], z=p[2]))
                    w.write(conns[key], ns, ts.serialize_cdr(m, PS.__msgtype__))
            if posed:
                pose = Pose(
                    position=Point(x=0.0, y=0.0, z=0.0),
                    orientation=Quat(x=r.qx, y=r.qy, z=r.qz, w=r.qw),
                )
                m = PoseS(header=hdr, pose=pose)
                w.write(conns["pose"], ns, ts.serialize_cdr(m, PoseS.__msgtype__))


def bag_overrides(run_dir: Path, trial: int) -> list[str]:
    """The `stbphd run` overrides that give a bag export its prior and topics."""
    df = recording_frame(run_dir, trial)
    p = df.loc[0, PRIOR].to_numpy(dtype=float)
    state = ",".join(f"{v:.17g}" for v in p[1:])
    return [
        f"recording.prior_t={p[0]:.17g}",
        f"recording.prior_state=[{state}]",
        f"recording.cog_topic={TOPICS['cog']}",
        f"recording.truth_topic={TOPICS['truth']}",
    ]


def export(run_dir: Path, trial: int, fmt: str, out: Path) -> Path:
    """Write the recording atomically (a temporary sibling, then a rename)."""
    if fmt not in FORMATS:
        raise RecordingError(f"--format {fmt}: must be one of {', '.join(FORMATS)}")
    df = recording_frame(run_dir, trial)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        target = tmp / out.name
        if fmt == "csv":
            df.to_csv(target, index=False, float_format="%.17g")
        elif fmt == "parquet":
            df.to_parquet(target, index=False)
        else:
            write_bag(df.drop(columns=PRIOR), target)
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        os.replace(target, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
