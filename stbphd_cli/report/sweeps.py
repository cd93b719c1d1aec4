"""Tables of any runs: the runs of one directory (a Hydra sweep's jobs) -> one row per
setting of the key columns that vary across them -> each metric under its Parquet name with
its mean, sd, the 95 % percentile-bootstrap interval of the mean and N (tables.interval).
Also what titles and legends say about a set of runs (describe, setting_label)."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from stbphd_cli.report.labels import (
    KEYS,
    TITLE_KEYS,
    blank,
    fmt_key,
    key_title,
    metric_values,
    missing_reason,
)
from stbphd_cli.report.tables import fmt_interval, interval, reading_label, stat_columns

NUMERIC_KEYS = ("loss", "mass", "gamma")  # keys a metric is drawn against on a numeric axis
# A sweep table's metrics (CSV: all; Markdown: the first eight).
SWEEP_METRICS = (
    "ospa_pct",
    "atcd_pct",
    "mean_error_cm",
    "rmse_cm",
    "track_loss",
    "nees",
    "comp_time_s",
    "success",
    "ospa_cm",
    "atcd_cm",
    "set_distance_pct",
    "gospa_cm",
    "loss_fraction",
    "compensated_fraction",
    "ref_error_cm",
    "obs_error_cm",
    "comp_time_per_step_us",
    "cog_time_s",
    "tc_time_s",
    "peak_moment_nm",
)
SWEEP_SHOWN = SWEEP_METRICS[:8]


def with_reading(df: pd.DataFrame) -> pd.DataFrame:
    """The summary with its `reading` column (tables.reading_label) if it has none yet."""
    return df if "reading" in df or df.empty else df.assign(reading=reading_label(df))


def describe(df: pd.DataFrame, keys=TITLE_KEYS, skip=()) -> list[str]:
    """`key=value` for each of `keys` that every row shares (unless blank or in `skip`)."""
    shared = {
        k: df[k].iloc[0]
        for k in keys
        if k in df and not df.empty and df[k].astype(str).nunique() == 1
    }
    return key_title(shared, keys, skip)


def varying(df: pd.DataFrame, keys=KEYS) -> list[str]:
    """The key columns with more than one value across the rows (NaN a value like any)."""
    return [k for k in keys if k in df and df[k].astype(str).nunique() > 1]


def settings(df: pd.DataFrame, keys: list[str]) -> list[tuple[dict, pd.DataFrame]]:
    """The rows of each combination of `keys` that occurs, in sorted order."""
    if not keys:
        return [({}, df)]
    out = []
    for vals, g in df.groupby(list(keys), dropna=False, sort=True):
        vals = vals if isinstance(vals, tuple) else (vals,)
        out.append((dict(zip(keys, vals, strict=True)), g))
    return out


def setting_label(setting: dict) -> str:
    """A setting as a legend shows it: `key=value` joined by commas (blank keys left out)."""
    text = ", ".join(f"{k}={fmt_key(k, v)}" for k, v in setting.items() if not blank(v))
    return text or "all runs"


def sweep_groups(df: pd.DataFrame, roots: list[Path]) -> list[tuple[str, pd.DataFrame]]:
    """The runs of each directory holding run directories (a Hydra sweep's directory holds
    its jobs), named by its path below the root it was found under (the root's own name for
    the root; a run given as a root by its own name), in file-name-safe characters."""
    roots = [Path(r).resolve() for r in roots]
    parents = df["run_dir"].map(lambda d: str(Path(d).resolve().parent))
    out, seen = [], set()
    for parent, g in df.groupby(parents, sort=True):
        p = Path(parent)
        root = next((r for r in roots if p == r or r in p.parents), None)
        if root is not None:
            parts = p.relative_to(root).parts or (root.name,)
        else:  # runs given themselves as roots: one is named by its own directory
            parts = (Path(g["run_dir"].iloc[0]).name if g["run_dir"].nunique() == 1 else p.name,)
        name = re.sub(r"[^A-Za-z0-9.=-]+", "_", "_".join(parts)).strip("_") or "runs"
        base, i = name, 2
        while name in seen:
            name, i = f"{base}_{i}", i + 1
        seen.add(name)
        out.append((name, g))
    return out


def sweep_table(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, list[str]]:
    """One row per setting of the key columns that vary across the runs (`filter` if none
    does), sorted by them: Markdown (SWEEP_SHOWN as mean [interval] (N)) and CSV (the
    varying keys, `trials`, SWEEP_METRICS' stat_columns, then the keys every row shares);
    and the varying keys."""
    df = with_reading(df)
    keys = varying(df) or ["filter"]
    fixed = [k for k in KEYS if k in df and k not in keys]
    md, csv = [], []
    for setting, g in settings(df, keys):
        m_row = {k: fmt_key(k, v) for k, v in setting.items()} | {"trials": len(g)}
        c_row = dict(setting) | {"trials": len(g)}
        for metric in SWEEP_METRICS:
            if metric not in g:
                continue
            iv = interval(metric_values(g, metric))
            c_row.update(stat_columns(metric, iv))
            if metric in SWEEP_SHOWN:
                m_row[metric] = fmt_interval(iv, missing_reason(g, metric))
        md.append(m_row)
        csv.append(c_row | {k: g[k].iloc[0] for k in fixed})
    return pd.DataFrame(md), pd.DataFrame(csv), keys
