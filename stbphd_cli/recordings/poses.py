"""Synthetic multi-pose recordings with a known load: the truth identification is tested
against (tests/test_identify.py) and the sample in data/recordings/ is made from
(scripts/make_sample_recordings.py).

The wrist holds the load still at each pose for `hold` samples and turns to the next one
over `move` samples (slerp); the sensor reads, in its own axes, the force on the load
F = -m g_s + b_F and the torque tau = [g_s]_x (m c) + b_tau (recordings/identify.py), with
white noise -- while turning too (a slow turn: the inertial terms are neglected, which is
why identification keeps the static stretches only).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from stbphd_cli.recordings.identify import gravity_in_sensor, skew


def pose_recording(
    mass: float,
    cog: np.ndarray,
    force_bias: np.ndarray,
    torque_bias: np.ndarray,
    quats: np.ndarray,
    rng: np.random.Generator,
    hold: int = 40,
    move: int = 20,
    dt: float = 0.05,
    force_std: float = 0.05,
    torque_std: float = 0.002,
    grip=(0.0, 0.0, 0.5),
) -> pd.DataFrame:
    """A recording table (time, fx..tz in the sensor frame, qx..qw, grip_*, static) of
    the poses `quats` (P, 4) (x, y, z, w), each held `hold` samples, `move` samples of
    slerp between them; `static` marks the held samples (the truth of the static rule)."""
    from scipy.spatial.transform import Rotation, Slerp

    rots = Rotation.from_quat(quats)
    parts, static = [], []
    for i in range(len(rots)):
        parts.append(Rotation.from_quat(np.repeat(quats[i : i + 1], hold, axis=0)))
        static.append(np.ones(hold, bool))
        if i + 1 < len(rots) and move:
            s = Slerp([0.0, 1.0], Rotation.from_quat(quats[i : i + 2]))
            parts.append(s(np.arange(1, move + 1) / (move + 1)))
            static.append(np.zeros(move, bool))
    R = Rotation.concatenate(parts)
    n = len(R)
    g_s = gravity_in_sensor(R.as_matrix())
    F = -mass * g_s + force_bias + rng.normal(0.0, force_std, (n, 3))
    T = np.einsum("nij,j->ni", skew(g_s), mass * np.asarray(cog)) + torque_bias
    T = T + rng.normal(0.0, torque_std, (n, 3))
    q = R.as_quat()
    cols = {"time": np.arange(n) * dt}
    cols.update({k: F[:, i] for i, k in enumerate(("fx", "fy", "fz"))})
    cols.update({k: T[:, i] for i, k in enumerate(("tx", "ty", "tz"))})
    cols.update({k: q[:, i] for i, k in enumerate(("qx", "qy", "qz", "qw"))})
    cols.update({f"grip_{a}": np.full(n, float(v)) for a, v in zip("xyz", grip, strict=True)})
    cols["static"] = np.concatenate(static).astype(int)
    return pd.DataFrame(cols)


def random_quats(n: int, rng: np.random.Generator) -> np.ndarray:
    """n uniformly random orientations (x, y, z, w)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def about_axis(axis, angles_deg: np.ndarray) -> np.ndarray:
    """Orientations turned about one axis by the angles: (n, 4) (x, y, z, w)."""
    from scipy.spatial.transform import Rotation

    a = np.asarray(axis, float)
    return Rotation.from_rotvec(np.radians(angles_deg)[:, None] * a / np.linalg.norm(a)).as_quat()
