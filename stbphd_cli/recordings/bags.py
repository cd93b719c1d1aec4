"""ROS 2 bags as recordings (the pure-Python `rosbags`, optional extra `[ros]`), the way a
cell records them: every topic at its own rate and stamps, joined by time onto the
wrench's header stamps (docs/recordings.md, "ROS 2 bags").

Topics: `recording.wrench_topic` (geometry_msgs/msg/WrenchStamped, the table's rows),
`recording.cog_topic` and `recording.truth_topic` (geometry_msgs/msg/PointStamped, a value
where one is within `recording.max_skew_s` of the stamp, else none), `recording.pose_topic`
(geometry_msgs/msg/PoseStamped: the sensor's orientation, and its position as the gripper
position grip_*, needed at every wrench stamp). `recording.sync=nearest` takes the message
nearest the stamp; `interpolate` the linear blend (slerp for the orientation) of the two
messages around it, where the nearer of them is within max_skew_s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from stbphd_cli.recordings.errors import RecordingError
from stbphd_cli.recordings.orientation import UNIT_TOL
from stbphd_cli.recordings.schema import COG, FORCE, GRIP, QUAT, TORQUE, TRUE

TYPES = {
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "cog": "geometry_msgs/msg/PointStamped",
    "truth": "geometry_msgs/msg/PointStamped",
    "pose": "geometry_msgs/msg/PoseStamped",
}
COLUMNS = {"wrench": FORCE + TORQUE, "cog": COG, "truth": TRUE, "pose": GRIP + QUAT}


def values_of(kind: str, msg) -> list[float]:
    """A message's numbers in the order of COLUMNS[kind]."""
    if kind == "wrench":
        f, tq = msg.wrench.force, msg.wrench.torque
        return [f.x, f.y, f.z, tq.x, tq.y, tq.z]
    if kind == "pose":
        p, q = msg.pose.position, msg.pose.orientation
        return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    return [msg.point.x, msg.point.y, msg.point.z]


def seconds(ns: np.ndarray) -> np.ndarray:
    """Header stamps (int ns) as float seconds, sec + nanosec 1e-9."""
    return (ns // 10**9).astype(float) + (ns % 10**9) * 1e-9


def read_messages(path: Path, topics: dict[str, str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per kind of the named topics: header stamps (M,) int ns, sorted, and values (M, C)."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise RecordingError(
            f"{path}: reading ROS 2 bags needs the optional extra: pip install 'stbphd[ros]'"
        ) from None
    bag = path if path.is_dir() else path.parent  # a bag is a folder; a file inside names it too
    raw: dict[str, tuple[list, list]] = {k: ([], []) for k in topics}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for kind, topic in topics.items():
            if topic not in types:
                have = ", ".join(sorted(types))
                raise RecordingError(
                    f"{path}: topic {topic!r} ({kind}) is not in the bag; it has: {have}"
                )
            if types[topic] != TYPES[kind]:
                raise RecordingError(
                    f"{path}: topic {topic!r} is {types[topic]}; recording.{kind}_topic needs "
                    f"{TYPES[kind]}"
                )
        kinds = {t: k for k, t in topics.items()}
        conns = [c for c in reader.connections if c.topic in kinds]
        for conn, _, data in reader.messages(connections=conns):
            msg = reader.deserialize(data, conn.msgtype)
            stamps, values = raw[kinds[conn.topic]]
            stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            values.append(values_of(kinds[conn.topic], msg))
    out = {}
    for kind, (stamps, values) in raw.items():
        ns = np.asarray(stamps, dtype=np.int64)
        v = np.asarray(values, dtype=float).reshape(len(stamps), len(COLUMNS[kind]))
        order = np.argsort(ns, kind="stable")
        ns, v = ns[order], v[order]
        if ns.size == 0:
            raise RecordingError(f"{path}: topic {topics[kind]!r} ({kind}) has no messages")
        same = np.flatnonzero(np.diff(ns) == 0)
        if same.size:
            raise RecordingError(
                f"{path}: two {topics[kind]} messages with the header stamp "
                f"{seconds(ns[same[:1]])[0]:.6f} s: every message needs its own stamp"
            )
        out[kind] = (ns, v)
    return out


def join(
    base: np.ndarray,
    stamps: np.ndarray,
    values: np.ndarray,
    sync: str,
    max_skew_ns: int,
    quat: slice | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A topic's values (M, C) at its stamps (M,) (int ns, increasing) joined onto the base
    stamps (N,): (N, C), NaN where no message is within max_skew_ns; and the distance (N,)
    ns to the nearest message. sync="nearest": that message (the earlier on a tie);
    "interpolate": between the messages s_lo < b < s_hi around a base stamp b,
    (1 - a) v_lo + a v_hi with a = (b - s_lo) / (s_hi - s_lo), and the columns `quat`
    (x, y, z, w) by slerp; outside the topic's span, or on a stamp, the nearest."""
    M = stamps.size
    j = np.searchsorted(stamps, base)  # stamps[j - 1] < b <= stamps[j]
    lo, hi = np.clip(j - 1, 0, M - 1), np.clip(j, 0, M - 1)
    d_lo, d_hi = np.abs(base - stamps[lo]), np.abs(stamps[hi] - base)
    near = np.where(d_hi < d_lo, hi, lo)
    skew = np.minimum(d_lo, d_hi)
    ok = skew <= max_skew_ns
    out = np.full((base.size, values.shape[1]), np.nan)
    out[ok] = values[near[ok]]
    if sync == "interpolate":
        inner = ok & (j > 0) & (j < M) & (skew > 0)
        lo, hi, b = lo[inner], hi[inner], base[inner]
        a = ((b - stamps[lo]) / (stamps[hi] - stamps[lo]))[:, None]
        mixed = (1 - a) * values[lo] + a * values[hi]
        if quat is not None and inner.any():
            from scipy.spatial.transform import Rotation

            r0, r1 = Rotation.from_quat(values[lo, quat]), Rotation.from_quat(values[hi, quat])
            mixed[:, quat] = (r0 * Rotation.from_rotvec(a * (r0.inv() * r1).as_rotvec())).as_quat()
        out[inner] = mixed
    return out, skew


def read_bag(path: Path, rc) -> pd.DataFrame:
    """The recording table of a bag on the wrench's header stamps (module docstring):
    time, fx..tz, and cog_*, true_*, grip_* with qx..qw for the topics named. Wrench
    samples before the first or after the last pose message (farther than max_skew_s) are
    left out: the recording starts when both topics are there; a pose missing inside is
    refused, naming the topics and the stamp."""
    names = {"wrench": rc.wrench_topic, "cog": rc.cog_topic, "truth": rc.truth_topic}
    names["pose"] = rc.pose_topic
    topics = {k: str(t) for k, t in names.items() if t}
    msgs = read_messages(path, topics)
    base, wrench = msgs.pop("wrench")
    skew_ns = int(round(float(rc.max_skew_s) * 1e9))
    limit = f"recording.max_skew_s={float(rc.max_skew_s):g} s"
    parts = {}
    for kind in sorted(msgs, key=lambda k: k != "pose"):  # the pose first: it trims the rows
        stamps, values = msgs[kind]
        if kind == "pose":
            norm = np.linalg.norm(values[:, 3:], axis=1)
            off = np.flatnonzero(np.abs(norm - 1.0) > UNIT_TOL)
            if off.size:
                raise RecordingError(
                    f"{path}: non-unit quaternion in {topics['pose']} at stamp "
                    f"{seconds(stamps[off[:1]])[0]:.6f} s (|q| = {norm[off[0]]:.6g}; allowed "
                    f"1 +- {UNIT_TOL:g})"
                )
            inside = (base >= stamps[0] - skew_ns) & (base <= stamps[-1] + skew_ns)
            base, wrench = base[inside], wrench[inside]
        quat = slice(3, 7) if kind == "pose" else None
        v, skew = join(base, stamps, values, str(rc.sync), skew_ns, quat)
        miss = np.flatnonzero(skew > skew_ns)
        if miss.size == base.size:
            raise RecordingError(
                f"{path}: no {topics[kind]} message within {limit} of a {topics['wrench']} "
                f"stamp (the closest is {float(skew.min()) * 1e-6 if skew.size else np.inf:.4g} ms "
                "away): raise "
                "recording.max_skew_s"
            )
        if kind == "pose" and miss.size:
            i = miss[0]
            raise RecordingError(
                f"{path}: no {topics['pose']} message within {limit} of the "
                f"{topics['wrench']} stamp {seconds(base[i : i + 1])[0]:.6f} s (the nearest is "
                f"{skew[i] * 1e-6:.4g} ms away): every wrench sample needs the sensor's pose; "
                "raise recording.max_skew_s"
            )
        parts[kind] = v
    cols = {"time": seconds(base)}
    for kind, v in [("wrench", wrench), *parts.items()]:
        cols.update({c: v[:, i] for i, c in enumerate(COLUMNS[kind])})
    return pd.DataFrame(cols)
