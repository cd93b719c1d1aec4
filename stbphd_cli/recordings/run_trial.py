"""One trial of a completed run directory, as the exporters read it (recordings/export.py)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from stbphd_cli.recordings.errors import RecordingError

Box = Callable[[float, list], np.ndarray]  # (volume m^3, aspect (3,)) -> the box's sides m


@dataclass(frozen=True)
class RunTrial:
    """One trial of a run directory: its rows of trials.parquet (every step, in order), its
    row of summary.parquet, the resolved config, and the cut's size (3,) m and shape (box
    or blob) for drawing it."""

    run_dir: Path
    trial: int
    steps: pd.DataFrame
    summary: pd.Series
    config: dict
    cut_size_m: np.ndarray
    cut_shape: str


def read_run(run_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(trials.parquet, summary.parquet) of a completed run; RecordingError otherwise."""
    steps_path, summary_path = run_dir / "trials.parquet", run_dir / "summary.parquet"
    for p in (steps_path, summary_path):
        if not p.is_file():
            raise RecordingError(f"{p}: not found (is {run_dir} a completed stbphd run directory?)")
    return pd.read_parquet(steps_path), pd.read_parquet(summary_path)


def read_trial(run_dir: Path, trial: int, box: Box | None = None) -> RunTrial:
    """One trial of `run_dir` (RecordingError: not a run, no such trial). The cut's size is
    box(volume, meat.aspect) (sim.meat.box_dims, given by the caller: this layer does not
    know the cut's geometry), else a cube of the run's volume."""
    import yaml

    from stbphd_cli.io import read_metadata

    steps, summary = read_run(run_dir)
    if trial not in set(summary["trial"]):
        raise RecordingError(
            f"{run_dir}: no trial {trial} (trials: {sorted(set(summary['trial']))})"
        )
    config = yaml.safe_load(read_metadata(run_dir / "summary.parquet").get("stbphd.config", "{}"))
    row = summary[summary["trial"] == trial].iloc[0]
    st = steps[steps["trial"] == trial].sort_values("step").reset_index(drop=True)
    meat = (config or {}).get("meat") or {}
    volume = float(row["volume_m3"])
    size = (
        np.full(3, volume ** (1 / 3))
        if box is None
        else box(volume, meat.get("aspect", [1.0, 1.0, 1.0]))
    )
    shape = str(meat.get("shape", "box"))
    return RunTrial(run_dir, trial, st, row, config or {}, np.asarray(size, float), shape)
