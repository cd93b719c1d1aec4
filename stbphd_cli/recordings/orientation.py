"""The F/T sensor's orientation in a recording: per sample (a moving wrist) or fixed.

Per-sample columns: a unit quaternion qx, qy, qz, qw (ROS order, the sensor frame's
orientation in the world, R_ws), or roll, pitch, yaw in degrees (extrinsic x-y-z, as
`recording.sensor_rotation_rpy_deg`); without them the fixed rotation
`recording.sensor_rotation_rpy_deg`. The wrench columns are in the sensor's axes
(`recording.wrench_frame=sensor`, what a sensor gives) or already in the world's
(`wrench_frame=world`). docs/recordings.md has the conventions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from stbphd_cli.recordings.checks import ROWS, Where
from stbphd_cli.recordings.errors import RecordingError

QUAT = ["qx", "qy", "qz", "qw"]
RPY = ["roll", "pitch", "yaw"]
UNIT_TOL = 1e-3  # |q| may differ from 1 by this much (rounding in a CSV), no more


def sensor_orientation(path: Path, df: pd.DataFrame, rc, at: Where = ROWS) -> np.ndarray:
    """R_ws (N, 3, 3) for every row of the table, validated: a RecordingError names the
    file, the problem and the place (`at`, a checks.Where: the row, or a bag's topic and
    stamp)."""
    from scipy.spatial.transform import Rotation

    have_q = [c for c in QUAT if c in df.columns]
    have_e = [c for c in RPY if c in df.columns]
    for have, group in ((have_q, QUAT), (have_e, RPY)):
        if have and len(have) != len(group):
            raise RecordingError(
                f"{path}: incomplete orientation columns {', '.join(have)}: give all of "
                f"{', '.join(group)}"
            )
    fixed = any(float(a) != 0.0 for a in rc.sensor_rotation_rpy_deg)
    if have_q and have_e:
        raise RecordingError(f"{path}: give the orientation as qx..qw or roll/pitch/yaw, not both")
    cols = QUAT if have_q else RPY if have_e else None
    if cols is None:
        R = Rotation.from_euler("xyz", list(rc.sensor_rotation_rpy_deg), degrees=True).as_matrix()
        return np.broadcast_to(R, (len(df), 3, 3))
    if fixed:
        raise RecordingError(
            f"{path}: the file has orientation columns ({', '.join(cols)}) and "
            "recording.sensor_rotation_rpy_deg is set: give one"
        )
    for c in cols:
        if not pd.api.types.is_numeric_dtype(df[c]):
            raise RecordingError(f"{path}: column {c!r} is not numeric")
    v = df[cols].to_numpy(dtype=float)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise RecordingError(
            f"{path}: missing orientation ({', '.join(cols)}) {at(i, cols[0])}: every sample "
            "needs it"
        )
    if cols is RPY:
        return Rotation.from_euler("xyz", v, degrees=True).as_matrix()
    norm = np.linalg.norm(v, axis=1)
    off = np.abs(norm - 1.0) > UNIT_TOL
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise RecordingError(
            f"{path}: non-unit quaternion {at(i, 'qx')} (|q| = {norm[i]:.6g}; allowed "
            f"1 +- {UNIT_TOL:g}): normalise qx, qy, qz, qw"
        )
    return Rotation.from_quat(v / norm[:, None]).as_matrix()


def wrench_in_world(
    F: np.ndarray, tq: np.ndarray, R_ws: np.ndarray, rc
) -> tuple[np.ndarray, np.ndarray]:
    """The force on the cut and the torque about the sensor origin in world axes (N, 3):
    the columns times force_sign, the sensor-frame bias (recording.force_bias_n,
    torque_bias_nm, e.g. from `stbphd identify`) removed, rotated by R_ws where the columns
    are in the sensor's axes."""
    sign = float(rc.force_sign)
    bF, bT = np.asarray(rc.force_bias_n, float), np.asarray(rc.torque_bias_nm, float)
    if str(rc.wrench_frame) == "sensor":
        return rotate(R_ws, sign * F - bF), rotate(R_ws, sign * tq - bT)
    return sign * F - rotate(R_ws, np.broadcast_to(bF, F.shape)), sign * tq - rotate(
        R_ws, np.broadcast_to(bT, tq.shape)
    )


def rotate(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R_k x_k for R (N, 3, 3), x (N, 3); a fixed rotation (one matrix broadcast) as the
    one product x R^T."""
    if R.strides[0] == 0:
        return x @ R[0].T
    return np.einsum("nij,nj->ni", R, x)


def wrench_in_sensor(
    F: np.ndarray, tq: np.ndarray, R_ws: np.ndarray, rc
) -> tuple[np.ndarray, np.ndarray]:
    """The columns times force_sign in the sensor's axes (bias not removed): what
    identification regresses."""
    sign = float(rc.force_sign)
    if str(rc.wrench_frame) == "sensor":
        return sign * F, sign * tq
    return np.einsum("nji,nj->ni", R_ws, sign * F), np.einsum("nji,nj->ni", R_ws, sign * tq)
