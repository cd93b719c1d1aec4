"""One trial of a run on standard ROS 2 message types, written with `rosbags` (extra [ros])
as a ROS 2 bag (a folder: metadata.yaml + MCAP storage) or as one MCAP file; ROS tools,
Foxglove and the `mcap` readers decode both without plugins (the schemas are in the file).

Topics (docs/recordings.md, "Export and view"); every message is stamped with the step's
time t (header stamp = log time, ns), frame `world` unless said otherwise:

- /ft_sensor/wrench (geometry_msgs/msg/WrenchStamped): the F/T sample in world axes, on
  the steps it was received;
- /ft_sensor/pose (geometry_msgs/msg/PoseStamped): the gripper (= F/T sensor) position and
  tilt; /tf (tf2_msgs/msg/TFMessage): the same as the transform world -> gripper;
- /cog, /cog_truth, /cog_reference (geometry_msgs/msg/PointStamped): the CoG observation
  (where there is one), the true CoG (where known) and the physics-only reference r_ref;
- /cog_estimate (geometry_msgs/msg/PoseWithCovarianceStamped): the filter's estimate and
  its covariance; /cog_error_cm (std_msgs/msg/Float64): its distance to the truth, cm;
- /stb_phd/kl (std_msgs/msg/Float64), /stb_phd/compensated (std_msgs/msg/Bool): STB-PHD's
  D = KL(G_pre || N(r_ref, R)) and whether D > delta_th ran the compensation (the steps
  where D is defined);
- /cut (visualization_msgs/msg/Marker): the cut, a box (a sphere for a blob) of its size at
  the CoG, tilted with the gripper.

The estimate's covariance is the 6x6 row-major pose covariance of ROS: its position block is
the estimate's (est_cov_*_m2); the orientation is not estimated (identity, zero block).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

import numpy as np
import pandas as pd

from stbphd_cli.recordings.readers import COG, FORCE, GRIP, QUAT, TORQUE, TRUE, XYZ

if TYPE_CHECKING:
    from stbphd_cli.recordings.run_trial import RunTrial

TOPICS = {
    "wrench": "/ft_sensor/wrench",
    "pose": "/ft_sensor/pose",
    "tf": "/tf",
    "cog": "/cog",
    "truth": "/cog_truth",
    "reference": "/cog_reference",
    "estimate": "/cog_estimate",
    "error": "/cog_error_cm",
    "kl": "/stb_phd/kl",
    "compensated": "/stb_phd/compensated",
    "cut": "/cut",
}
FRAME, GRIPPER_FRAME = "world", "gripper"
CUT_RGBA = (0.85, 0.45, 0.45, 0.35)
# est_cov_* columns in the order of the upper triangle of the 3x3 position block
COV = ("xx", "xy", "xz", "yy", "yz", "zz")

WRENCH, POSE, TF = (
    "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/PoseStamped",
    "tf2_msgs/msg/TFMessage",
)
POINT, POSE_COV = "geometry_msgs/msg/PointStamped", "geometry_msgs/msg/PoseWithCovarianceStamped"
FLOAT, BOOL, MARKER = "std_msgs/msg/Float64", "std_msgs/msg/Bool", "visualization_msgs/msg/Marker"
# (topic, msgtype, [(stamp ns, message), ...])
Topic = tuple[str, str, list]


class Messages:
    """Constructors of the message types above from numbers (one typestore, ROS 2 Humble)."""

    def __init__(self):
        from rosbags.typesys import Stores, get_typestore

        self.ts = get_typestore(Stores.ROS2_HUMBLE)
        self.T = self.ts.types

    def header(self, ns: int, frame: str = FRAME):
        T = self.T
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def vec(self, v):
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def point(self, p):
        return self.T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2]))

    def quat(self, q):
        x, y, z, w = (float(c) for c in q)
        return self.T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def pose(self, p, q):
        return self.T["geometry_msgs/msg/Pose"](position=self.point(p), orientation=self.quat(q))

    def wrench(self, ns: int, f, tq):
        T = self.T
        w = T["geometry_msgs/msg/Wrench"](force=self.vec(f), torque=self.vec(tq))
        return T["geometry_msgs/msg/WrenchStamped"](header=self.header(ns), wrench=w)

    def point_stamped(self, ns: int, p):
        return self.T["geometry_msgs/msg/PointStamped"](header=self.header(ns), point=self.point(p))

    def pose_stamped(self, ns: int, p, q):
        return self.T["geometry_msgs/msg/PoseStamped"](header=self.header(ns), pose=self.pose(p, q))

    def pose_cov(self, ns: int, p, cov3: np.ndarray):
        """PoseWithCovarianceStamped: position p, identity orientation, the 6x6 row-major
        covariance with cov3 (3, 3) as its position block."""
        T = self.T
        cov = np.zeros((6, 6))
        cov[:3, :3] = cov3
        pwc = T["geometry_msgs/msg/PoseWithCovariance"](
            pose=self.pose(p, (0.0, 0.0, 0.0, 1.0)), covariance=cov.ravel()
        )
        return T["geometry_msgs/msg/PoseWithCovarianceStamped"](header=self.header(ns), pose=pwc)

    def tf(self, ns: int, p, q, child: str = GRIPPER_FRAME):
        T = self.T
        tr = T["geometry_msgs/msg/Transform"](translation=self.vec(p), rotation=self.quat(q))
        ts = T["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns), child_frame_id=child, transform=tr
        )
        return T["tf2_msgs/msg/TFMessage"](transforms=[ts])

    def float64(self, v: float):
        return self.T["std_msgs/msg/Float64"](data=float(v))

    def bool(self, v: bool):
        return self.T["std_msgs/msg/Bool"](data=bool(v))

    def marker(self, ns: int, p, q, size_m, sphere: bool):
        """The cut as one Marker (ns `cut`, id 0, replaced every step)."""
        T = self.T
        M = T["visualization_msgs/msg/Marker"]
        r, g, b, a = CUT_RGBA
        return M(
            header=self.header(ns),
            ns="cut",
            id=0,
            type=M.SPHERE if sphere else M.CUBE,
            action=M.ADD,
            pose=self.pose(p, q),
            scale=self.vec(size_m),
            color=T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a),
            lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False,
            points=[],
            colors=[],
            texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=self.header(ns), format="", data=np.zeros(0, dtype=np.uint8)
            ),
            uv_coordinates=[],
            text="",
            mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](
                filename="", data=np.zeros(0, dtype=np.uint8)
            ),
            mesh_use_embedded_materials=False,
        )


def stamps_ns(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def finite_rows(a: np.ndarray) -> np.ndarray:
    return np.isfinite(a).all(axis=1) if a.ndim == 2 else np.isfinite(a)


def tilt_quaternions(tilt_deg: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions (x, y, z, w) of the gripper tilt (N, 2) deg: R = R_x(a) R_y(b), as
    dynamics.tilt_matrix (intrinsic x-y angles)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("XY", np.nan_to_num(tilt_deg), degrees=True).as_quat()


def cut_center(steps: pd.DataFrame) -> np.ndarray:
    """(N, 3) where the cut is drawn: the true CoG, else the estimate, else the gripper."""
    out = steps[[f"grip_{a}_m" for a in XYZ]].to_numpy(dtype=float)
    for col in ("est", "true"):
        p = steps[[f"{col}_{a}_m" for a in XYZ]].to_numpy(dtype=float)
        out = np.where(finite_rows(p)[:, None], p, out)
    return out


def est_covariances(steps: pd.DataFrame) -> np.ndarray:
    """(N, 3, 3) symmetric position covariances from the est_cov_* columns (m^2)."""
    upper = np.stack([steps[f"est_cov_{c}_m2"].to_numpy(dtype=float) for c in COV], -1)
    return upper[:, [[0, 1, 2], [1, 3, 4], [2, 4, 5]]]


def trial_topics(m: Messages, trial: RunTrial) -> list[Topic]:
    """The messages of one trial (table above); a topic with no message is left out."""
    s = trial.steps
    ns = stamps_ns(s["t"])
    xyz = lambda name: s[[f"{name}_{a}_m" for a in XYZ]].to_numpy(dtype=float)  # noqa: E731
    grip, q = xyz("grip"), tilt_quaternions(s[["tilt_x_deg", "tilt_y_deg"]].to_numpy(float))
    F = s[[f"force_{a}_n" for a in XYZ]].to_numpy(dtype=float)
    tq = s[[f"torque_{a}_nm" for a in XYZ]].to_numpy(dtype=float)
    avail = s["available"].to_numpy(dtype=bool) & finite_rows(F) & finite_rows(tq)
    est, cov = xyz("est"), est_covariances(s)
    err, kl = s["error_cm"].to_numpy(dtype=float), s["kl"].to_numpy(dtype=float)
    comp = s["compensated"].to_numpy(dtype=bool)
    each = lambda mask, make: [(ns[k], make(k)) for k in np.flatnonzero(mask)]  # noqa: E731
    posed = finite_rows(grip)
    out: list[Topic] = [
        ("wrench", WRENCH, each(avail, lambda k: m.wrench(ns[k], F[k], tq[k]))),
        ("pose", POSE, each(posed, lambda k: m.pose_stamped(ns[k], grip[k], q[k]))),
        ("tf", TF, each(posed, lambda k: m.tf(ns[k], grip[k], q[k]))),
    ]
    for key, col in (("cog", "obs"), ("truth", "true"), ("reference", "ref")):
        p = xyz(col)
        out.append((key, POINT, each(finite_rows(p), lambda k, p=p: m.point_stamped(ns[k], p[k]))))
    good = finite_rows(est) & np.isfinite(cov).all(axis=(1, 2))
    centre, sphere = cut_center(s), trial.cut_shape == "blob"
    size = trial.cut_size_m
    out += [
        ("estimate", POSE_COV, each(good, lambda k: m.pose_cov(ns[k], est[k], cov[k]))),
        ("error", FLOAT, each(np.isfinite(err), lambda k: m.float64(err[k]))),
        ("kl", FLOAT, each(np.isfinite(kl), lambda k: m.float64(kl[k]))),
        ("compensated", BOOL, each(np.isfinite(kl), lambda k: m.bool(comp[k]))),
        (
            "cut",
            MARKER,
            each(finite_rows(centre), lambda k: m.marker(ns[k], centre[k], q[k], size, sphere)),
        ),
    ]
    return [(TOPICS[k], typ, msgs) for k, typ, msgs in out if msgs]


def table_topics(m: Messages, df: pd.DataFrame) -> list[Topic]:
    """A recording table (readers' schema) as topics: the wrench, the CoG observation and
    truth where the table has them, the sensor pose where it has qx..qw (its position from
    grip_*, else the origin)."""
    ns = stamps_ns(df["time"])
    each = lambda mask, make: [(ns[k], make(k)) for k in np.flatnonzero(mask)]  # noqa: E731
    every = np.ones(len(df), dtype=bool)
    F, tq = df[FORCE].to_numpy(dtype=float), df[TORQUE].to_numpy(dtype=float)
    out: list[Topic] = [
        (TOPICS["wrench"], WRENCH, each(every, lambda k: m.wrench(ns[k], F[k], tq[k])))
    ]
    for key, cols in (("cog", COG), ("truth", TRUE)):
        if set(cols) <= set(df):
            p = df[cols].to_numpy(dtype=float)
            make = lambda k, p=p: m.point_stamped(ns[k], p[k])  # noqa: E731
            out.append((TOPICS[key], POINT, each(finite_rows(p), make)))
    if set(QUAT) <= set(df):
        q = df[QUAT].to_numpy(dtype=float)
        p = df[GRIP].to_numpy(dtype=float) if set(GRIP) <= set(df) else np.zeros((len(df), 3))
        out.append((TOPICS["pose"], POSE, each(every, lambda k: m.pose_stamped(ns[k], p[k], q[k]))))
    return out


def write_topics(m: Messages, topics: Iterable[Topic], path: Path) -> None:
    """A ROS 2 bag folder at `path` (rosbag2 version 9, MCAP storage), messages in time
    order (ties in the order of `topics`)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    topics = list(topics)
    queue = sorted(
        (ns, i, j) for i, (_, _, msgs) in enumerate(topics) for j, (ns, _) in enumerate(msgs)
    )
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = [w.add_connection(name, typ, typestore=m.ts) for name, typ, _ in topics]
        for ns, i, j in queue:
            typ, msg = topics[i][1], topics[i][2][j][1]
            w.write(conns[i], int(ns), m.ts.serialize_cdr(msg, typ))


def write_bag(df: pd.DataFrame, path: Path) -> None:
    """A recording table (readers' schema, no prior columns) as a ROS 2 bag."""
    m = Messages()
    write_topics(m, table_topics(m, df), path)


def write_trial_bag(trial: RunTrial, path: Path) -> None:
    """One trial of a run as a ROS 2 bag folder (the topics above)."""
    m = Messages()
    write_topics(m, trial_topics(m, trial), path)


def write_trial_mcap(trial: RunTrial, path: Path) -> None:
    """One trial of a run as one MCAP file: the bag's storage file, without its folder."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        write_trial_bag(trial, tmp / "bag")
        os.replace(tmp / "bag" / "bag.mcap", path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
