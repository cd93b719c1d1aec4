"""`stbphd export`: one trial of a run, written

- as a recording (CSV, Parquet or a ROS 2 bag) in the schema of readers.py, so that
  simulate -> export -> run as recording can be checked and users see the schema by
  example. Lost steps are left out (a missing row is data loss); the simulated prior goes on
  the first row (prior_* columns) of CSV and Parquet; a bag has no place for it, so
  `bag_overrides` gives it as recording.prior_* settings. Simulated runs only.
- for viewers, with the run's outputs beside its inputs: the bag's topics (export_ros.py)
  also in one MCAP file, and a rerun recording (export_rerun.py). Any run.

Nothing the user did not ask for is replaced: an existing output is refused unless `force`
(a file by a file; a folder only by a bag over a bag), and every output is written into a
temporary sibling and renamed into place, so a failed export leaves nothing behind.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from stbphd_cli.recordings.export_ros import TOPICS, write_bag  # noqa: F401 (re-exported)
from stbphd_cli.recordings.output import put, staging
from stbphd_cli.recordings.readers import (
    COG,
    FORCE,
    GRIP,
    PRIOR,
    TORQUE,
    TRUE,
    XYZ,
    RecordingError,
)
from stbphd_cli.recordings.run_trial import Box, RunTrial, read_trial

RECORDING_FORMATS = ("csv", "parquet", "rosbag")
FORMATS = (*RECORDING_FORMATS, "mcap", "rerun")
FOLDER_FORMATS = ("rosbag",)  # written as a folder; every other format is one file
EXTRA = {"rosbag": "ros", "mcap": "ros", "rerun": "rerun"}  # optional extra of a format


def recording_frame(run: RunTrial) -> pd.DataFrame:
    """The recording table of a simulated trial (the schema of readers.py)."""
    if run.summary["source"] != "simulator":
        raise RecordingError(
            f"{run.run_dir}: not a simulated run; only simulated runs can be exported as a "
            f"recording ({', '.join(RECORDING_FORMATS)}); mcap and rerun take any run"
        )
    st = run.steps[run.steps["available"]].reset_index(drop=True)
    out = pd.DataFrame({"time": st["t"]})
    for cols, src in (
        (FORCE, "force_{}_n"),
        (TORQUE, "torque_{}_nm"),
        (GRIP, "grip_{}_m"),
        (COG, "obs_{}_m"),
        (TRUE, "true_{}_m"),
    ):
        for c, a in zip(cols, XYZ, strict=True):
            out[c] = st[src.format(a)].to_numpy()
    for c, v in zip(PRIOR, prior_of(run.steps, run.summary), strict=True):
        out[c] = np.nan
        out.loc[0, c] = v
    return out


def prior_of(steps: pd.DataFrame, row: pd.Series) -> list[float]:
    """[prior_t, x, y, z, vx, vy, vz] of a simulated trial: its state estimate at grasp, one
    step before the first sample."""
    t = np.sort(steps["t"].unique())
    t0 = float(t[0] - (t[1] - t[0]))
    return [t0] + [
        float(row[f"prior_{k}"]) for k in ("x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s")
    ]


def bag_overrides(run_dir: Path, trial: int) -> list[str]:
    """The `stbphd run` overrides that give a bag export its prior and topics."""
    run = read_trial(run_dir, trial)
    p = prior_of(run.steps, run.summary)
    state = ",".join(f"{v:.17g}" for v in p[1:])
    return [
        f"recording.prior_t={p[0]:.17g}",
        f"recording.prior_state=[{state}]",
        f"recording.cog_topic={TOPICS['cog']}",
        f"recording.truth_topic={TOPICS['truth']}",
    ]


def check_out(out: Path, folder: bool, force: bool) -> None:
    """Refuse an --out that exists, unless `force` and it is of the same kind: a file for a
    file, a ROS 2 bag (a folder with metadata.yaml) for a bag. An empty folder is taken."""
    if not (out.exists() or out.is_symlink()):
        return
    if out.is_dir() and not out.is_symlink():
        if not folder:
            raise RecordingError(f"--out {out}: is a folder; name the file to write")
        if not any(out.iterdir()):
            return
        if not (out / "metadata.yaml").is_file():
            raise RecordingError(f"--out {out}: a non-empty folder that is not a ROS 2 bag")
        if not force:
            raise RecordingError(f"--out {out}: exists; pass --force to replace it")
        return
    if folder:
        raise RecordingError(f"--out {out}: is a file; a bag is a folder: name a new one")
    if not force:
        raise RecordingError(f"--out {out}: exists; pass --force to replace it")


def write_atomically(out: Path, folder: bool, force: bool, write: Callable[[Path], None]) -> Path:
    """check_out, then write(target) on a path in a temporary sibling of `out`, renamed to
    `out` (recordings/output.py: a failure leaves nothing behind)."""
    out = Path(out)
    check_out(out, folder, force)
    with staging(out) as tmp:
        write(tmp / out.name)
        put(tmp / out.name, out, tmp / ".replaced")
    return out


def require_extra(fmt: str) -> None:
    """RecordingError naming the extra to install when `fmt`'s library is missing."""
    import importlib.util

    module = {"ros": "rosbags", "rerun": "rerun"}.get(EXTRA.get(fmt, ""))
    if module and importlib.util.find_spec(module) is None:
        raise RecordingError(
            f"--format {fmt} needs the optional extra: pip install 'stbphd[{EXTRA[fmt]}]'"
        )


def export(
    run_dir: Path,
    trial: int,
    fmt: str,
    out: Path,
    force: bool = False,
    box: Box | None = None,
) -> Path:
    """Write trial `trial` of `run_dir` as `fmt` to `out` (see the module docstring)."""
    if fmt not in FORMATS:
        raise RecordingError(f"--format {fmt}: must be one of {', '.join(FORMATS)}")
    run = read_trial(Path(run_dir), trial, box)
    if fmt in RECORDING_FORMATS:
        df = recording_frame(run)
    check_out(Path(out), fmt in FOLDER_FORMATS, force)
    require_extra(fmt)
    if fmt == "csv":
        write = lambda p: df.to_csv(p, index=False, float_format="%.17g")  # noqa: E731
    elif fmt == "parquet":
        write = lambda p: df.to_parquet(p, index=False)  # noqa: E731
    elif fmt == "rosbag":
        from stbphd_cli.recordings.export_ros import write_trial_bag

        write = lambda p: write_trial_bag(run, p)  # noqa: E731
    elif fmt == "mcap":
        from stbphd_cli.recordings.export_ros import write_trial_mcap

        write = lambda p: write_trial_mcap(run, p)  # noqa: E731
    else:
        from stbphd_cli.recordings.export_rerun import write_trial_rrd

        write = lambda p: write_trial_rrd(run, p)  # noqa: E731
    return write_atomically(Path(out), fmt in FOLDER_FORMATS, force, write)
