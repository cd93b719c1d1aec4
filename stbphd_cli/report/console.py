"""The console tables of `stbphd run`: a job's summary (one row per metric, labelled by its
column in summary.parquet, as docs/metrics.md names it) titled with the job's key columns,
and at the end of a sweep one row per job (its overrides, state and main metrics). A job's
table needs no pandas (report/labels.py): `stbphd run` prints it from the job's columns."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np
from rich import box
from rich.table import Table

from stbphd_cli.report.labels import (
    TITLE_KEYS,
    fmt_spread,
    job_title,
    metric_values,
    missing_reason,
)

if TYPE_CHECKING:
    import pandas as pd

SHOWN = (  # column of summary.parquet, what it is (docs/metrics.md)
    ("ospa_pct", "OSPA, % of cut-off c"),
    ("atcd_pct", "ATCD, % of c"),
    ("mean_error_cm", "mean error d̄, cm"),
    ("rmse_cm", "RMSE, cm"),
    ("track_loss", "steps lost by the track"),
    ("loss_fraction", "F/T steps lost"),
    ("nees", "NEES (3: consistent)"),
    ("compensated_fraction", "steps compensated"),
    ("comp_time_s", "filter s per trial"),
    ("comp_time_per_step_us", "filter µs per step"),
    ("tc_time_s", "TC Time, s"),
    ("success", "grasp success rate"),
    ("peak_moment_nm", "peak moment, N m"),
)
JOB_METRICS = ("ospa_pct", "mean_error_cm", "track_loss")
CAPTION = "sd over trials (each trial's filter time is its own); columns: docs/metrics.md"


def title(df: pd.DataFrame | dict[str, np.ndarray]) -> str:
    """The job's key columns (filter, world, prediction, reading, mass, loss, source, ...):
    those every row shares (a frame's), or one job's (a dict of its columns: run.write_job)."""
    if isinstance(df, dict):
        return " · ".join(job_title(df))
    from stbphd_cli.report.sweeps import describe, with_reading

    return " · ".join(describe(with_reading(df), keys=TITLE_KEYS))


def cell(df: Mapping, column: str) -> tuple[str, int]:
    """`mean ± sd` of a column over the trials that define it, and their number; n/a and
    why (no ground truth, no grasp judged, ...) when none does."""
    v = metric_values(df, column)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return missing_reason(df, column), 0
    if v.size == 1:
        return f"{v[0]:.4g}", 1
    return fmt_spread(float(v.mean()), float(v.std(ddof=1))), v.size


def summary_table(df: pd.DataFrame | dict[str, np.ndarray]) -> Table:
    """One job's summary (a frame, or the job's columns): a row per metric of SHOWN that the
    summary has."""
    table = Table(title=title(df), caption=CAPTION)
    table.add_column("column", no_wrap=True)
    table.add_column("mean ± sd", justify="right", no_wrap=True)
    table.add_column("N", justify="right", no_wrap=True)
    table.add_column("meaning")
    for column, meaning in SHOWN:
        if column in df:
            text, n = cell(df, column)
            table.add_row(column, text, str(n), meaning)
    return table


def job_order(status: dict) -> tuple:
    """Jobs in Hydra's order (their directories are numbered)."""
    name = Path(status.get("dir", "")).name
    return (0, int(name), "") if name.isdigit() else (1, 0, name)


def swept(statuses: list[dict]) -> tuple[list[str], list[list[str]]]:
    """The overrides every job shares, and each job's others (what the sweep varies)."""
    lists = [list(s["overrides"]) for s in statuses]
    shared = [o for o in lists[0] if all(o in other for other in lists[1:])] if lists else []
    return shared, [[o for o in ov if o not in shared] for ov in lists]


def jobs_table(statuses: list[dict], sweep_dir: str = "") -> Table:
    """The end of a sweep: one row per job (statuses: `dir`, `overrides`, `state`,
    `detail`) in Hydra's order, with the overrides it does not share with every job, its
    trials and the mean of JOB_METRICS over them (n/a and why without)."""
    import pandas as pd

    statuses = sorted(statuses, key=job_order)
    counts = pd.Series([s["state"] for s in statuses]).value_counts()
    shared, own = swept(statuses)
    table = Table(
        title=f"sweep {sweep_dir}: {len(statuses)} jobs ("
        + ", ".join(f"{k} {v}" for k, v in counts.items())
        + ")"
        + (f"; every job: {' '.join(shared)}" if shared else ""),
        caption="means over each job's N trials (summary.parquet; n/a: undefined, e.g. no "
        "ground truth); columns: docs/metrics.md",
        box=box.SIMPLE_HEAD,
    )
    for name in ("job", "overrides", "state", "N", *JOB_METRICS):
        right = name in (*JOB_METRICS, "N")
        wrap = name == "overrides"
        table.add_column(
            name,
            justify="right" if right else "left",
            no_wrap=not wrap,
            min_width=16 if wrap else None,
            overflow="fold",
        )
    for s, ov in zip(statuses, own, strict=True):
        path = Path(s.get("dir", "")) / "summary.parquet"
        row = [Path(s.get("dir", "")).name, " ".join(ov) or "(defaults)", s["state"]]
        if s["state"] == "failed" or not path.is_file():
            detail = " ".join(str(s.get("detail", "")).split())[:120] or "no summary.parquet"
            row[1] += f" ({detail})"
            table.add_row(*row, *[""] * (1 + len(JOB_METRICS)))
            continue
        df = pd.read_parquet(path)
        means = []
        for column in JOB_METRICS:
            v = metric_values(df, column) if column in df else np.array([])
            v = v[np.isfinite(v)]
            means.append(f"{v.mean():.4g}" if v.size else "n/a")
        table.add_row(*row, str(len(df)), *means)
    return table
