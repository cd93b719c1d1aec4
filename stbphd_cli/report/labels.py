"""What the tables and titles say, without pandas: the key columns and how their values read,
numbers to the precision of their spread, a metric's values and why it has none. Over any
mapping of column name -> 1-D values (a DataFrame, or a job's columns as numpy arrays), so
that `stbphd run` prints its summary without loading pandas (~0.2-0.4 s: docs/performance.md).
"""

from __future__ import annotations

from collections import namedtuple
from pathlib import Path
from typing import Mapping

import numpy as np

# The key columns a setting is made of (run.job_keys; `reading` is STB-PHD's reading of
# Algorithm 1 as one label, reading_of), in the order tables and titles show them.
KEYS = (
    "filter",
    "world",
    "prediction",
    "reading",
    "meat",
    "mass",
    "loss",
    "gamma",
    "source",
    "dynamics",
    "controller",
    "dropout",
    "sensor",
    "knob",
    "tag",
    "seed",
)
TITLE_KEYS = KEYS[:11]  # what a title names when it is the same for everything drawn
# Metrics that need no ground truth; those that need a judged grasp (a simulated truth).
NO_TRUTH = ("loss_fraction", "compensated_fraction", "comp_time_s", "comp_time_per_step_us")
NO_TRUTH += ("cog_time_s", "filter_mass_kg")
GRADED = ("success", "tc_time_s", "peak_moment_nm", "friction_capacity_nm", "slipped")
# STB-PHD's options whose values other than these make a reading of Algorithm 1.
STB_DEFAULTS = {
    "prediction": "force",
    "reference": "dead_reckoning",
    "reference_init": "prior",
    "compensation": "pseudo_measurement",
    "reweight": "False",
    "reference_anchor": "grasp",
    "reanchor_s": "0.0",
}


def reading_of(row) -> str:
    """STB-PHD's reading as a label: `default`, or the options that differ joined by +
    (row: a namedtuple, as DataFrame.itertuples gives)."""
    if getattr(row, "filter", "") != "stb_phd":
        return ""
    diff = [
        f"{k}={getattr(row, k)}"
        for k, v in STB_DEFAULTS.items()
        if k in row._fields and str(getattr(row, k)) not in (v, "", "nan", "None")
    ]
    return "+".join(diff) or "default"


def blank(value) -> bool:
    """A key without a value in this row (no reading for a filter without one, no gamma)."""
    if isinstance(value, (float, np.floating)):
        return not np.isfinite(value)
    return value is None or str(value) in ("", "nan", "None")


def fmt_key(key: str, value) -> str:
    """A key's value as titles and legends show it (numbers with %g, mass in kg, a recording
    by its file name)."""
    if isinstance(value, (float, np.floating)):
        return f"{value:g} kg" if key == "mass" else f"{value:g}"
    if key == "source" and value != "simulator":
        return Path(str(value)).name
    return str(value)


def key_title(values: Mapping, keys=TITLE_KEYS, skip=()) -> list[str]:
    """`key=value` for each of `keys` in `values` (one value a key), unless blank or in
    `skip`."""
    return [
        f"{k}={fmt_key(k, values[k])}"
        for k in keys
        if k in values and k not in skip and not blank(values[k])
    ]


def job_title(columns: Mapping[str, np.ndarray]) -> list[str]:
    """key_title of one job's columns (its key columns hold one value in every row), with
    its reading."""
    row = {k: v[0] for k, v in columns.items() if len(v)}
    if row:
        row["reading"] = reading_of(namedtuple("Row", row)(**row))
    return key_title(row)


def decimals(width: float) -> int | None:
    """Decimal places that show `width` with two significant digits (None: no width)."""
    if not np.isfinite(width) or width <= 0:
        return None
    return max(0, 1 - int(np.floor(np.log10(width))))


def fmt_numbers(values: list[float], width: float) -> list[str]:
    """Numbers to the precision of an interval's width or a spread (four significant
    digits without one; significant digits where fixed point would need > 6 places)."""
    d = decimals(width)
    if d is None:
        return [f"{v:.4g}" for v in values]
    if d > 6:
        return [f"{v:.3g}" for v in values]
    return [f"{v:.{d}f}" for v in values]


def fmt_spread(mean: float, sd: float) -> str:
    """`mean ± sd` to the precision of sd; `± 0` when sd is zero to rounding (identical
    values: never `± 5.6e-20`)."""
    if not np.isfinite(sd) or sd <= 1e-9 * max(abs(mean), 1e-300):
        return f"{mean:.4g} ± 0"
    m, s = fmt_numbers([mean, sd], sd)
    return f"{m} ± {s}"


def metric_values(df: Mapping, metric: str) -> np.ndarray:
    """A metric's per-trial values as floats, NaN where it is undefined: the grasp outcome
    (success, TC Time, ...) only where a grasp was judged (a simulated truth: peak moment
    defined), so a recording's `success` is n/a, not 0."""
    v = np.asarray(df[metric], dtype=float)
    if metric in GRADED and "peak_moment_nm" in df:
        v = np.where(np.isfinite(np.asarray(df["peak_moment_nm"], dtype=float)), v, np.nan)
    return v


def missing_reason(df: Mapping, metric: str) -> str:
    """Why a metric has no value in these trials."""
    if metric not in NO_TRUTH and "has_truth" in df and not np.asarray(df["has_truth"]).any():
        return "n/a (no ground truth)"
    peak = np.asarray(df["peak_moment_nm"] if "peak_moment_nm" in df else [], dtype=float)
    if metric in GRADED and not np.isfinite(peak).any():
        return "n/a (no grasp judged: a recording)"
    if metric == "tc_time_s":
        return "n/a (no successful grasp)"
    return "n/a (undefined in every trial)"
