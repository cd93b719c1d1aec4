"""What a recording must satisfy before it is filtered: nothing a real cell could not
produce (docs/recordings.md, "Validation"). Every check raises RecordingError with one line
"FILE: problem (where)"; `Where` names the place as a table's row or a bag's topic and stamp.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from stbphd_cli.recordings.errors import RecordingError
from stbphd_cli.recordings.schema import COG, FORCE, GRIP, NUMERIC, PRIOR, TORQUE, TRUE
from stbphd_cli.units import GRAVITY

MIN_SAMPLES = 3  # F/T samples, raw and on the filter's grid: the prior's row and two steps
OVERFLOW = 1e9  # |value| in SI units beyond which a number is a corrupt or unit-less one
MAX_POSITION_M = 10.0  # a cell's workspace is a few metres: farther is another unit
MAX_RATE_HZ = 50e3  # F/T sensors stream at up to a few kHz: far faster is not seconds
SLOW_STEPS = 100  # a median step over 100 tau is not seconds
# A unit change mid-file: the level of |F| (|position|) steps by at least this factor at
# one row and keeps it over the next SCALE_WINDOW rows. A held cut's |F| is M |g - a|, which
# no lift changes twofold within a sample; length units differ by 10x or more.
SCALE_WINDOW = 5
FORCE_STEP, POSITION_STEP = 2.0, 5.0
FORCE_FLOOR_N, POSITION_FLOOR_M = 0.1, 0.05  # below these levels a ratio is noise
FORCE_UNITS = (("mN", 1e3), ("kN", 1e-3), ("lbf", 1 / 4.4482216), ("kgf", 1 / 9.80665))
LENGTH_UNITS = (("cm", 1e2), ("mm", 1e3), ("in", 1 / 0.0254))
TIME_UNITS = (("milliseconds", 1e-3), ("microseconds", 1e-6), ("nanoseconds", 1e-9))


@dataclass(frozen=True)
class Where:
    """A problem's place: a table's row (data rows counted from 1), or in a bag the topic a
    column came from and the wrench stamp (s) of the sample. `offset`: rows dropped before
    (the tare), so that the place is the file's."""

    stamps: np.ndarray | None = None
    topics: Mapping[str, str] = field(default_factory=dict)
    offset: int = 0

    @property
    def bag(self) -> bool:
        return self.stamps is not None

    def __call__(self, i: int, column: str = "time") -> str:
        j = int(i) + self.offset
        if self.stamps is None:
            return f"at row {j + 1}"
        return f"in {self.topics.get(column, self.topics['time'])} at stamp {self.stamps[j]:.6f} s"

    def span(self, a: int, b: int) -> str:
        """Rows a .. b-1 (b > a)."""
        if self.stamps is None:
            return f"rows {a + self.offset + 1}-{b + self.offset}"
        s = self.stamps
        return f"stamps {s[a + self.offset]:.6f}-{s[b - 1 + self.offset]:.6f} s"

    def after(self, n: int) -> Where:
        return replace(self, offset=self.offset + int(n))


ROWS = Where()


def unit_hint(ratio: float, units, tol: float) -> str:
    """' (looks like UNIT: divide by k)' when `ratio` (the values over their SI ones) is
    within a factor tol of a unit's, else ''."""
    for name, k in units:
        if abs(np.log(ratio / k)) < np.log(tol):
            verb = "divide by" if k > 1 else "multiply by"
            return f" (looks like {name}: {verb} {max(k, 1 / k):.4g})"
    return ""


def check_columns(path: Path, df: pd.DataFrame, at: Where = ROWS) -> None:
    dup = df.columns[df.columns.duplicated()]
    if len(dup):
        raise RecordingError(f"{path}: duplicated column {dup[0]!r}: give each column once")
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
        how = (
            "set recording.cog_topic (geometry_msgs/PointStamped), or recording.pose_topic "
            "(geometry_msgs/PoseStamped) for the CoG from the wrench"
            if at.bag
            else "give cog_x/y/z, or grip_x/y/z for the CoG from the wrench"
        )
        raise RecordingError(f"{path}: no CoG observation: {how}")
    for c in df.columns:
        if c in NUMERIC and not pd.api.types.is_numeric_dtype(df[c]):
            raise RecordingError(f"{path}: column {c!r} is not numeric")


def check_values(path: Path, df: pd.DataFrame, at: Where = ROWS) -> None:
    """Required columns finite; optional ones finite or empty; no inf anywhere; no value
    beyond OVERFLOW (e.g. 1e300, which overflows the wrench's products); a CoG source."""
    for c in ["time", *FORCE, *TORQUE, *(GRIP if GRIP[0] in df else [])]:
        bad = ~np.isfinite(df[c].to_numpy(dtype=float))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise RecordingError(
                f"{path}: non-finite value {df[c].iloc[i]} in column {c!r} {at(i, c)}"
            )
    for c in [*COG, *TRUE]:
        if c in df and np.isinf(df[c].to_numpy(dtype=float)).any():
            i = int(np.flatnonzero(np.isinf(df[c].to_numpy(dtype=float)))[0])
            raise RecordingError(f"{path}: infinite value in column {c!r} {at(i, c)}")
    for c in [*FORCE, *TORQUE, *GRIP, *COG, *TRUE, *PRIOR]:
        if c in df and c != "prior_t":
            v = np.abs(df[c].to_numpy(dtype=float))
            big = v > OVERFLOW
            if big.any():
                i = int(np.flatnonzero(big)[0])
                raise RecordingError(
                    f"{path}: value {df[c].iloc[i]:.6g} in column {c!r} {at(i, c)} is beyond "
                    f"{OVERFLOW:g} (SI units): a corrupt number"
                )
    if set(COG) <= set(df.columns) and not set(GRIP) <= set(df.columns):
        if not np.isfinite(df[COG].to_numpy(dtype=float)).all(axis=1).any():
            raise RecordingError(
                f"{path}: cog_x/y/z are empty on every row and there is no grip_x/y/z for the "
                "CoG from the wrench: no CoG observation at all"
            )


def check_order(path: Path, t: np.ndarray, at: Where = ROWS) -> None:
    """At least MIN_SAMPLES samples; time from 0 or later, strictly increasing."""
    if t.size < MIN_SAMPLES:
        what = "message" if at.bag else "row"
        raise RecordingError(
            f"{path}: {t.size} {what}{'s' * (t.size != 1)}: a recording needs at least "
            f"{MIN_SAMPLES} F/T samples (the first initialises the filter)"
        )
    if t[0] < 0:
        raise RecordingError(
            f"{path}: time starts at {t[0]:.6g} s {at(0)}: give the time from the start of "
            "the log (0 or later), in seconds"
        )
    dt = np.diff(t)
    if (dt < 0).any():
        i = int(np.flatnonzero(dt < 0)[0])
        raise RecordingError(
            f"{path}: time goes backwards {at(i + 1)} ({t[i + 1]:.6g} s after {t[i]:.6g} s)"
        )
    if (dt == 0).any():
        i = int(np.flatnonzero(dt == 0)[0])
        where = at(i) if at.bag else f"at rows {i + at.offset + 1} and {i + at.offset + 2}"
        raise RecordingError(f"{path}: duplicate timestamp {t[i]:.6g} s {where}")


def sample_period(path: Path, t: np.ndarray, tau: float) -> float:
    """The median sample period (s), refused when it fits no F/T sensor in seconds: slower
    than SLOW_STEPS tau (the time in ms, µs or ns) or faster than MAX_RATE_HZ (the time in
    minutes or hours), naming the rate found."""
    med = float(np.median(np.diff(t)))
    rate = 1.0 / med
    if med > SLOW_STEPS * tau:
        unit = next((n for n, k in TIME_UNITS if med * k <= SLOW_STEPS * tau), TIME_UNITS[-1][0])
        raise RecordingError(
            f"{path}: time looks like {unit} (median step {med:.6g}, a rate of {rate:.3g} Hz "
            f"in seconds, for tau = {tau} s): give the time column in seconds"
        )
    if rate > MAX_RATE_HZ:
        raise RecordingError(
            f"{path}: a sample rate of {rate:.4g} Hz (median step {med:.3g} s) fits no F/T "
            f"sensor (at most {MAX_RATE_HZ:g} Hz): time in minutes ({rate / 60:.4g} Hz) or "
            "hours? give the time column in seconds"
        )
    return med


def check_sampling(
    path: Path, t: np.ndarray, tau: float, resample: bool, max_gap_s: float, at: Where = ROWS
) -> None:
    """No gap longer than max_gap_s (checked before any grid is allocated); on the tau grid
    unless resampled."""
    dt = np.diff(t)
    if dt.max() > max_gap_s:
        i = int(np.argmax(dt))
        raise RecordingError(
            f"{path}: gap of {dt[i]:.6g} s {at(i + 1)} (after {t[i]:.6g} s); at most "
            f"recording.max_gap_s={max_gap_s:g} s: split the file, or raise max_gap_s"
        )
    if resample:
        return
    steps = dt / tau
    off = np.abs(steps - np.round(steps)) > 0.1
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise RecordingError(
            f"{path}: irregular sampling {at(i + 1)} (dt = {dt[i]:.6g} s, tau = {tau} s); "
            "set recording.resample=true to interpolate onto the tau grid"
        )


def check_grid_length(path: Path, n_grid: int, t: np.ndarray, period: float, tau: float) -> None:
    """At least MIN_SAMPLES steps of tau once on the filter's grid: many fast rows that
    span a step or two are a time column in another unit (e.g. minutes), not a recording."""
    if n_grid >= MIN_SAMPLES:
        return
    rate = 1.0 / period
    raise RecordingError(
        f"{path}: {t.size} samples at {rate:.4g} Hz span {t[-1] - t[0]:.4g} s, {n_grid} "
        f"step(s) of tau = {tau} s (at least {MIN_SAMPLES}): a rate that fits no recording "
        f"in seconds (in minutes it would be {rate / 60:.4g} Hz over {60 * (t[-1] - t[0]):.4g} "
        "s): give the time column in seconds"
    )


def check_static_force(path: Path, F: np.ndarray, mass: float | None, sign: float) -> None:
    """The first samples hold the cut (world axes, the force on the cut): |F| close to
    M |g| (catches mN, kN, lbf; skipped without a mass) and F pointing up, against gravity
    (catches the raw reading, the cut's force on the sensor, and a wrong orientation)."""
    head = F[:10]
    g = float(np.linalg.norm(GRAVITY))
    if mass is not None:
        mg = mass * g
        ratio = float(np.median(np.linalg.norm(head, axis=1))) / mg
        if not 0.5 <= ratio <= 2.0:
            hint = unit_hint(ratio, FORCE_UNITS, 1.5) if ratio > 0 else ""
            raise RecordingError(
                f"{path}: static force check failed: median |F| of the first samples is "
                f"{ratio * mg:.4g} N but M g = {mg:.4g} N for mass {mass} kg{hint}"
            )
    f0 = np.median(head, axis=0)
    n0 = float(np.linalg.norm(f0))
    cos = float(f0 @ (-GRAVITY / g)) / n0 if n0 > 0 else float("nan")
    if cos >= 0.5:
        return
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1))) if n0 > 0 else float("nan")
    what = (
        f"points {angle:.0f} deg from up (median F of the first samples ({f0[0]:.4g}, "
        f"{f0[1]:.4g}, {f0[2]:.4g}) N, world axes), but the gripper holds the cut up"
    )
    if cos < 0:
        fix = (
            "this looks like the raw sensor reading (the cut's force on the sensor): set "
            f"recording.force_sign={-sign:g} (or give the sensor's orientation)"
        )
    else:
        fix = (
            "give the sensor's orientation (qx..qw or roll/pitch/yaw columns, or "
            "recording.sensor_rotation_rpy_deg) or recording.wrench_frame"
        )
    raise RecordingError(f"{path}: the static force {what}: {fix}")


def scale_step(
    s: np.ndarray, factor: float, floor: float, w: int = SCALE_WINDOW
) -> tuple[int, float] | None:
    """The first row k where the level of s (N,) >= 0 steps by `factor` or more: s_k /
    s_(k-1) and median(s_k .. s_(k+w-1)) / median(s_(k-w) .. s_(k-1)) both beyond it
    (either way), the larger level at least `floor`. (k, the ratio of the medians) or None."""
    with np.errstate(divide="ignore", invalid="ignore"):
        jump = s[1:] / s[:-1]
    for k in np.flatnonzero((jump > factor) | (jump < 1 / factor)) + 1:
        before, after = np.median(s[max(0, k - w) : k]), np.median(s[k : k + w])
        if max(before, after) < floor or not (before > 0 and after > 0):
            continue
        r = after / before
        if r > factor or r < 1 / factor:
            return int(k), float(r)
    return None


def check_units(
    path: Path, F: np.ndarray, positions: Mapping[str, np.ndarray], at: Where = ROWS
) -> None:
    """One unit over the whole file: no step in the level of |F| (N, 3) (world axes) or of
    a position group's |r| (`positions`: its first column's name -> (N, 3), NaN rows
    skipped) at one row that then persists (scale_step); the message names the columns,
    the row, the levels on either side and the unit the new one looks like. Then no
    position beyond MAX_POSITION_M (a whole file in cm or mm)."""
    groups = [(FORCE, F, FORCE_STEP, FORCE_FLOOR_N, FORCE_UNITS, "N")]
    for first, v in positions.items():
        cols = [first[:-1] + a for a in "xyz"]
        groups.append((cols, v, POSITION_STEP, POSITION_FLOOR_M, LENGTH_UNITS, "m"))
    for cols, v, factor, floor, units, unit in groups:
        rows = np.flatnonzero(np.isfinite(v).all(axis=1))
        s = np.linalg.norm(v[rows], axis=1)
        hit = scale_step(s, factor, floor)
        if hit is None:
            continue
        k, r = hit
        a, b = max(0, k - SCALE_WINDOW), min(s.size, k + SCALE_WINDOW)
        before, after = np.median(s[a:k]), np.median(s[k:b])
        raise RecordingError(
            f"{path}: {', '.join(cols)} change scale {at(rows[k], cols[0])}: the norm goes "
            f"from {before:.4g} {unit} ({at.span(rows[a], rows[k - 1] + 1)}) to {after:.4g} "
            f"{unit} ({at.span(rows[k], rows[b - 1] + 1)}), {r:.4g} times: a unit change "
            f"mid-file{unit_hint(r, units, 1.15)}; give every row in {unit}"
        )
    for first, v in positions.items():  # one unit throughout, but not metres
        far = np.abs(np.nan_to_num(v)) > MAX_POSITION_M
        if far.any():
            i, j = np.argwhere(far)[0]
            raise RecordingError(
                f"{path}: position {v[i, j]:.6g} in column {first[:-1] + 'xyz'[j]!r} "
                f"{at(i, first)} is more than {MAX_POSITION_M:g} m from the origin: give "
                f"positions in metres{unit_hint(abs(v[i, j]) / 0.5, LENGTH_UNITS, 3.0)}"
            )  # a cell's positions are ~0.5 m from its origin
