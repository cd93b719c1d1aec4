"""`stbphd view RUN`: one trial of a run in the rerun viewer (needs [rerun]). Writes the
trial's rerun recording (`stbphd export --format rerun`; RUN/trial_N.rrd unless --out), then
starts the viewer on it, detached, where there is a display to show it; elsewhere (a
headless session, ssh without X) it says how to open the file. It never waits for the
viewer."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from stbphd_cli.commands import fail

STARTUP_S = 2.0  # a viewer that cannot open a window exits within this (measured: ~0.1 s)


def display() -> str | None:
    """Why no viewer can be shown here, or None: on Linux a window needs X or Wayland."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def viewer() -> list[str]:
    """The command that starts the rerun viewer of the installed rerun-sdk."""
    import shutil

    exe = Path(sys.executable).with_name("rerun")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun"]


def open_viewer(path: Path) -> str | None:
    """Start the viewer on `path`, detached; None when it is up after STARTUP_S, else why
    not (its exit code)."""
    import subprocess

    p = subprocess.Popen(
        [*viewer(), str(path)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # outlives this command; a Ctrl-C here does not close it
    )
    try:
        code = p.wait(timeout=STARTUP_S)
    except subprocess.TimeoutExpired:
        return None
    return f"the rerun viewer exited with code {code}"


def main(argv: list[str]) -> int:
    import argparse

    from stbphd_cli.commands.export import export_run
    from stbphd_cli.recordings.readers import RecordingError

    ap = argparse.ArgumentParser(
        prog="stbphd view",
        description="Show one trial of a run in the rerun viewer (pip install "
        "'stbphd[rerun]'): trajectories of the truth, the estimate (with its 95 %% "
        "ellipsoids) and the reference, the measurements, and error, KL and compensation "
        "over time. Without a display it writes the .rrd and says how to open it.",
    )
    ap.add_argument("run_dir", type=Path, help="a run directory (trials.parquet, summary.parquet)")
    ap.add_argument("--trial", type=int, default=0, help="the trial to show (default 0)")
    ap.add_argument("--out", type=Path, help="the .rrd to write (default RUN/trial_N.rrd)")
    ap.add_argument("--force", action="store_true", help="rewrite an existing .rrd")
    ap.add_argument("--no-viewer", action="store_true", help="write the .rrd only")
    args = ap.parse_args(argv)
    out = args.out or args.run_dir / f"trial_{args.trial}.rrd"
    try:
        if args.out is None and out.is_file() and not args.force:
            # a completed run does not change: its recording is reused (--force rewrites it)
            print(f"using {out} (written before; --force rewrites it)")
        else:
            export_run(args.run_dir, args.trial, "rerun", out, args.force)
            print(f"wrote {out}")
    except RecordingError as e:
        return fail(str(e))
    except OSError as e:
        return fail(f"{out}: {e.strerror or e}")
    why = "--no-viewer" if args.no_viewer else display()
    if why is None:
        why = open_viewer(out)
        if why is None:
            print(f"opened the rerun viewer on {out}")
            return 0
    print(f"not opening the viewer: {why}; open the recording with: rerun {out}")
    return 0
