"""What an update is given, checked (ValueError naming the argument), and the late-frame
buffer: the inputs of the last `buffer_s` seconds and snapshots of the state.

The state is packed into one byte buffer (`pack`: every array of the kernel's state a view
of it), so a snapshot or a restore is one copy."""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from stbphd_cli.online.kernels import UNIT_TOL

SNAPSHOT_EVERY = 16  # updates between snapshots: a late frame replays at most this + its age
MAX_OBS = 16  # camera observations one update may carry (frames joined to one step included)


def pack(st) -> tuple[np.ndarray, Any]:
    """A kernel state (a NamedTuple of arrays) as views of one byte buffer: (buffer, the
    same NamedTuple type over the views, holding the same values)."""
    offsets, total = [], 0
    for a in st:
        total = -(-total // 64) * 64  # each array 64-byte aligned
        offsets.append(total)
        total += a.nbytes
    buf = np.zeros(max(total, 8), dtype=np.uint8)
    views = []
    for a, o in zip(st, offsets, strict=True):
        v = buf[o : o + a.nbytes].view(a.dtype).reshape(a.shape)
        v[...] = a
        views.append(v)
    return buf, type(st)(*views)


def _shape(x: Any) -> Any:
    if hasattr(x, "shape"):
        return tuple(x.shape)
    return f"{len(x)} values" if hasattr(x, "__len__") else type(x).__name__


def vec3(x: Any, name: str, finite: bool = True) -> tuple[float, float, float]:
    """Three floats from a (3,) array, list or tuple; ValueError naming `name` otherwise
    (finite: NaN and inf refused too)."""
    try:
        if isinstance(x, np.ndarray) and x.shape != (3,):
            raise ValueError
        a, b, c = x.tolist() if isinstance(x, np.ndarray) else x
        a, b, c = float(a), float(b), float(c)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected 3 numbers, shape (3,); got {_shape(x)}") from None
    if finite and not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ValueError(f"{name}={[a, b, c]}: must be finite")
    return a, b, c


def observations(x: Any) -> tuple[tuple[float, float, float], ...]:
    """cog_m as a tuple of finite (x, y, z): shape (3,), one observation, or (M, 3), M
    observations of one frame (M = 0: a frame that saw nothing, a missed detection)."""
    if type(x) is np.ndarray and x.shape == (3,) and x.dtype.kind == "f":  # the fast path
        a, b, c = x.tolist()
        if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
            return ((a, b, c),)
    a = x if isinstance(x, np.ndarray) else np.asarray(x, dtype=object)
    if a.ndim == 2 and a.shape[0] == 0 or (a.ndim == 1 and a.size == 0):
        a = np.zeros((0, 3)) if a.ndim == 1 else a
    if a.ndim != 2:
        return (vec3(x, "cog_m"),)
    if a.shape[1] != 3 or not 0 <= a.shape[0] <= MAX_OBS:
        raise ValueError(
            f"cog_m: expected shape (3,) or (M, 3), 0 <= M <= {MAX_OBS}; got {a.shape}"
        )
    return tuple(vec3(r, "cog_m") for r in a.tolist())


def quaternion(x: Any) -> tuple[float, float, float, float]:
    """A unit quaternion (qx, qy, qz, qw), ROS order; ValueError naming orientation_xyzw."""
    try:
        if isinstance(x, np.ndarray) and x.shape != (4,):
            raise ValueError
        a, b, c, d = x.tolist() if isinstance(x, np.ndarray) else x
        a, b, c, d = float(a), float(b), float(c), float(d)
    except (TypeError, ValueError):
        raise ValueError(
            f"orientation_xyzw: expected 4 numbers (qx, qy, qz, qw); got {_shape(x)}"
        ) from None
    n = math.sqrt(a * a + b * b + c * c + d * d)
    if not abs(n - 1.0) <= UNIT_TOL:
        raise ValueError(
            f"orientation_xyzw={[a, b, c, d]}: |q| = {n:.6g}; allowed 1 +- {UNIT_TOL:g}"
        )
    return a, b, c, d


class History:
    """The updates since the oldest snapshot a frame within buffer_s can need, and the
    snapshots of the packed state `buf` (taken every SNAPSHOT_EVERY updates).

    records: (t, force, quaternion, observations) per update, oldest first; snaps: (t, the
    number of records ever added before it, the state's bytes) -- the state after the update
    at t. `dropped` records were ever dropped from the left."""

    def __init__(self, buf: np.ndarray, buffer_s: float) -> None:
        self.buf, self.buffer_s = buf, buffer_s
        self.spare: list[np.ndarray] = []
        self.clear()

    def clear(self) -> None:
        self.records: deque = deque()
        self.snaps: deque = deque()
        self.dropped = 0
        self.oldest = 0  # records ever added before the oldest snapshot
        self.count = 0

    def add(self, rec: tuple) -> None:
        """An update done (the state now at rec[0]). The records before the oldest snapshot
        go two a call, not all at once: a steady cost per update, no spike."""
        self.records.append(rec)
        self.count += 1
        if self.count % SNAPSHOT_EVERY == 0:
            self.snapshot(rec[0])
        if self.dropped < self.oldest:
            self.records.popleft()
            self.dropped += 1
            if self.dropped < self.oldest:
                self.records.popleft()
                self.dropped += 1

    def snapshot(self, t: float) -> None:
        """Keep the state at t; drop the snapshots no frame within buffer_s of t can need."""
        arr = self.spare.pop() if self.spare else np.empty_like(self.buf)
        np.copyto(arr, self.buf)
        self.snaps.append((t, self.dropped + len(self.records), arr))
        horizon = t - self.buffer_s
        while len(self.snaps) > 1 and self.snaps[1][0] < horizon:
            self.spare.append(self.snaps.popleft()[2])
        self.oldest = self.snaps[0][1]  # records before it are dropped, two an update

    def rewind(self, t: float) -> tuple[float, list]:
        """Restore the newest snapshot before t into buf: (its time, the records after it,
        now removed). ValueError if none is that old."""
        i = len(self.snaps) - 1
        while i >= 0 and not self.snaps[i][0] < t:
            i -= 1
        if i < 0:
            start = self.snaps[0][0] if self.snaps else math.nan
            raise ValueError(
                f"t_s={t!r}: the camera frame is not after the stream's start ({start!r} s)"
            )
        for _ in range(len(self.snaps) - i - 1):
            self.spare.append(self.snaps.pop()[2])
        t_snap, n_before, arr = self.snaps[-1]
        keep = n_before - self.dropped  # >= 0: nothing after the oldest snapshot is dropped
        replay = [self.records.pop() for _ in range(len(self.records) - keep)][::-1]
        np.copyto(self.buf, arr)
        self.count = 0
        return t_snap, replay

    def save(self) -> tuple:
        snaps = [(t, n, a.copy()) for t, n, a in self.snaps]
        return self.buf.copy(), list(self.records), snaps, self.dropped, self.count

    def restore(self, saved: tuple) -> None:
        buf, records, snaps, self.dropped, self.count = saved
        np.copyto(self.buf, buf)
        self.records, self.snaps = deque(records), deque(snaps)
        self.oldest = self.snaps[0][1] if self.snaps else 0
