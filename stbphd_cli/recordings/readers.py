"""Recorded force/torque (and optional CoG and ground-truth) logs as a measurement source.

Formats: CSV, Parquet (the columns of schema.py) and ROS 2 bags (bags.py, optional extra
`[ros]`). `load` reads, checks (checks.py: nothing a real cell could not produce) and grids
(grid.py: decimated when sampled faster than tau) a recording; docs/recordings.md has the
schema and the rules.

Row k at time t_k carries the F/T sample received at t_k (the force over the interval that
ends there) and the observations at t_k. Validation failures raise RecordingError with
"FILE: problem (where)"; the CLI prints it as one line and exits 2.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pandas as pd

from stbphd_cli.recordings.bags import read_bag
from stbphd_cli.recordings.checks import (
    ROWS,
    Where,
    check_columns,
    check_grid_length,
    check_order,
    check_sampling,
    check_static_force,
    check_units,
    check_values,
    sample_period,
)
from stbphd_cli.recordings.errors import RecordingError
from stbphd_cli.recordings.grid import FAST, decimate, to_grid
from stbphd_cli.recordings.schema import (
    COG,
    FORCE,
    GRIP,
    PRIOR,
    QUAT,
    TORQUE,
    TRUE,
    XYZ,
    Recording,
    RecordingParams,
)
from stbphd_cli.streams import Measurements
from stbphd_cli.units import from_cm

__all__ = [  # the schema, re-exported for the callers that read it from here
    "COG",
    "FORCE",
    "GRIP",
    "PRIOR",
    "QUAT",
    "TORQUE",
    "TRUE",
    "XYZ",
    "Recording",
    "RecordingError",
    "RecordingParams",
    "check_values",
    "load",
    "read",
    "read_bag",
    "read_table",
    "wrench_cog",
]
BAG_SUFFIXES = (".mcap", ".db3")


def detect_format(path: Path, fmt: str) -> str:
    if fmt != "auto":
        return fmt
    if path.suffix.lower() == ".csv":
        return "csv"
    if path.suffix.lower() in (".parquet", ".pq"):
        return "parquet"
    if path.is_dir() or path.suffix.lower() in BAG_SUFFIXES:
        return "rosbag"
    raise RecordingError(
        f"{path}: unknown recording format {path.suffix!r}; use .csv, .parquet, "
        f"a ROS 2 bag (.mcap, .db3 or its folder) or set recording.format"
    )


def csv_header(path: Path) -> list[str]:
    """The header row of a CSV file as written (pandas renames a repeated name to 'fz.1')."""
    with open(path, newline="", errors="replace") as f:
        return next(csv.reader(f), [])


def read_table(path: Path, rc: RecordingParams) -> pd.DataFrame:
    """The raw table of a recording, before validation."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    fmt = detect_format(path, str(rc.format))
    try:
        if fmt == "csv":
            header = csv_header(path)
            twice = [c for i, c in enumerate(header) if c in header[:i]]
            if twice:
                cols = [str(i + 1) for i, c in enumerate(header) if c == twice[0]]
                raise RecordingError(
                    f"{path}: column {twice[0]!r} appears twice in the header (columns "
                    f"{' and '.join(cols)}): give each column once"
                )
            df = pd.read_csv(path)
        elif fmt == "parquet":
            df = pd.read_parquet(path)
        else:
            df = read_bag(path, rc)
    except RecordingError:
        raise
    except pd.errors.EmptyDataError:
        raise RecordingError(f"{path}: the file is empty") from None
    except Exception as e:  # a parser's own message, on one line
        raise RecordingError(f"{path}: cannot read as {fmt}: {' '.join(str(e).split())}") from None
    if df.empty:
        raise RecordingError(f"{path}: the file has no rows")
    return df


def read(path: Path, rc: RecordingParams) -> tuple[pd.DataFrame, Where]:
    """The raw table and how its places are named: rows, or for a bag the topic of each
    column and the wrench stamps."""
    df = read_table(path, rc)
    if detect_format(path, str(rc.format)) != "rosbag":
        return df, ROWS
    topics = {c: rc.wrench_topic for c in ["time", *FORCE, *TORQUE]}
    for cols, topic in ((COG, rc.cog_topic), (TRUE, rc.truth_topic), (GRIP + QUAT, rc.pose_topic)):
        topics.update({c: str(topic) for c in cols})
    return df, Where(df["time"].to_numpy(dtype=float), topics)


def wrench_cog(F: np.ndarray, tq: np.ndarray, grip: np.ndarray, along_m: float) -> np.ndarray:
    """CoG from the wrench of a held load (docs/method.md): tau = d x F with d = r_c - p_s
    gives the part of d perpendicular to F, d_perp = (F x tau) / |F|^2; the part along F is
    unobservable and taken from the config (`along_m` along the unit force direction)."""
    F2 = np.einsum("ni,ni->n", F, F)[:, None]
    d_perp = np.cross(F, tq) / F2
    return grip + d_perp + along_m * F / np.sqrt(F2)


def columns(df: pd.DataFrame, cols: list[str]) -> np.ndarray | None:
    """df[cols] as floats (N, len(cols)), or None without them."""
    return df[cols].to_numpy(dtype=float) if set(cols) <= set(df.columns) else None


def initial_state(path: Path, df: pd.DataFrame, rc: RecordingParams):
    """The prior state (6,) and its time from the prior_* columns of the first row or the
    config, or (None, None)."""
    if set(PRIOR) <= set(df.columns) and np.isfinite(df[PRIOR].iloc[0].to_numpy(dtype=float)).all():
        return df[PRIOR[1:]].iloc[0].to_numpy(dtype=float), float(df["prior_t"].iloc[0])
    if rc.prior_state is not None:
        if len(rc.prior_state) != 6 or rc.prior_t is None:
            raise RecordingError(
                f"{path}: recording.prior_state needs 6 values and recording.prior_t a time"
            )
        return np.asarray(rc.prior_state, dtype=float), float(rc.prior_t)
    return None, None


def load(
    rc: RecordingParams, tau: float, mass: float | None, initial_speed_cm_s: float
) -> Recording:
    """Read, validate and grid a recording: the measurement stream and what truth it has.
    tau (s): the filter's step; mass (kg): the cut's, for the static force check (None:
    not known, mass=auto); initial_speed_cm_s: the lift speed the prior starts from when
    the file has none. Samples faster than tau are decimated (recording.decimate: the
    mean over each step, or its last sample; the truth: the last)."""
    from stbphd_cli.recordings.orientation import sensor_orientation, wrench_in_world

    path = Path(str(rc.path)).expanduser()
    tau = float(tau)
    df, at = read(path, rc)
    check_columns(path, df, at)
    check_values(path, df, at)
    t = df["time"].to_numpy(dtype=float)
    check_order(path, t, at)
    period = sample_period(path, t, tau)
    fast = period < FAST * tau
    check_sampling(path, t, tau, bool(rc.resample) or fast, float(rc.max_gap_s), at)
    R = sensor_orientation(path, df, rc, at)
    F, tq = wrench_in_world(
        df[FORCE].to_numpy(dtype=float), df[TORQUE].to_numpy(dtype=float), R, rc
    )
    if float(rc.tare_s) > 0:
        unloaded = t < t[0] + float(rc.tare_s)
        if unloaded.all() or not unloaded.any():
            raise RecordingError(
                f"{path}: recording.tare_s={rc.tare_s} leaves no tare or no data rows"
            )
        F, tq = F - F[unloaded].mean(axis=0), tq - tq[unloaded].mean(axis=0)
        df, F, tq, t = (
            df[~unloaded].reset_index(drop=True),
            F[~unloaded],
            tq[~unloaded],
            t[~unloaded],
        )
        at = at.after(int(unloaded.sum()))
        check_order(path, t, at)
    check_static_force(path, F, mass, float(rc.force_sign))
    grip, cog, truth = columns(df, GRIP), columns(df, COG), columns(df, TRUE)
    named = {"grip_x": grip, "cog_x": cog, "true_x": truth}
    check_units(path, F, {k: v for k, v in named.items() if v is not None}, at)
    prior, t0 = initial_state(path, df, rc)
    if prior is None:  # the first sample (step) only initialises
        t0 = t[0] - (period if fast else tau)
    if t[0] <= t0:
        raise RecordingError(f"{path}: prior time {t0} s is not before the first sample ({t[0]} s)")
    nan3 = np.full((t.size, 3), np.nan)
    offset = from_cm(rc.sensor_offset_cm)
    block = np.hstack(
        [F, tq, nan3 if grip is None else grip + offset, nan3 if cog is None else cog]
    )
    if fast:
        grid, vals, avail = decimate(t, block, tau, t0, str(rc.decimate))
        truth_g = None if truth is None else decimate(t, truth, tau, t0, "last")[1]
    else:
        grid, vals, avail = to_grid(
            t, block if truth is None else np.hstack([block, truth]), tau, bool(rc.resample), t0
        )
        truth_g = None if truth is None else vals[:, 12:15]
    check_grid_length(path, grid.size, t, period, tau)
    F_g, tq_g = vals[:, 0:3], vals[:, 3:6]
    if cog is not None:
        obs_g = vals[:, 9:12]
    else:
        with np.errstate(invalid="ignore", divide="ignore"):  # lost steps: NaN
            obs_g = wrench_cog(F_g, tq_g, vals[:, 6:9], from_cm(float(rc.cog_along_force_cm)))
    if prior is None:
        first_obs = obs_g[0]
        if not np.isfinite(first_obs).all():
            raise RecordingError(
                f"{path}: no prior_* columns and no CoG observation on the first row to start from"
            )
        prior = np.concatenate([first_obs, [0.0, 0.0, from_cm(float(initial_speed_cm_s))]])
        grid, F_g, tq_g, obs_g, avail = grid[1:], F_g[1:], tq_g[1:], obs_g[1:], avail[1:]
        truth_g = None if truth_g is None else truth_g[1:]
    has_obs = avail & np.isfinite(obs_g).all(axis=1)
    meas = Measurements(
        force=np.where(avail[:, None], F_g, np.nan),
        torque=np.where(avail[:, None], tq_g, np.nan),
        obs=np.where(has_obs[:, None], obs_g, np.nan)[:, None, :],
        n_obs=has_obs.astype(int),
        available=avail,
        detected=has_obs,
    )
    return Recording(path, grid, meas, truth_g, prior)
