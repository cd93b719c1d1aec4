"""`stbphd export`: one trial of a run as a recording (CSV, Parquet, a ROS 2 bag), an MCAP
file or a rerun recording (recordings/export.py; docs/recordings.md, "Export and view")."""

from __future__ import annotations

from pathlib import Path

from stbphd_cli.commands import fail


def export_run(run_dir: Path, trial: int, fmt: str, out: Path, force: bool = False) -> Path:
    """recordings.export.export with the cut's box from its volume and aspect (sim.meat)."""
    from stbphd_cli.recordings.export import export
    from stbphd_cli.sim.meat import box_dims

    return export(run_dir, trial, fmt, out, force, box=box_dims)


def main(argv: list[str]) -> int:
    import argparse

    from stbphd_cli.recordings.export import FORMATS, bag_overrides
    from stbphd_cli.recordings.readers import RecordingError

    ap = argparse.ArgumentParser(
        prog="stbphd export",
        description="Write one trial of a run: as a recording (csv, parquet, rosbag: "
        "simulated runs; schema in docs/recordings.md), or its inputs and outputs for a "
        "viewer (mcap: ROS 2 messages for Foxglove and ROS tools; rerun: a .rrd file). "
        "The rosbag carries the mcap topics too.",
    )
    ap.add_argument(
        "run_dir", type=Path, help="a run directory holding trials.parquet and summary.parquet"
    )
    ap.add_argument("--trial", type=int, default=0, help="the trial to write (default 0)")
    ap.add_argument("--format", choices=FORMATS, default="csv")
    ap.add_argument("--out", type=Path, required=True, help="output file (a bag: a folder)")
    ap.add_argument(
        "--force", action="store_true", help="replace an existing output (a file, or a bag)"
    )
    args = ap.parse_args(argv)
    try:
        out = export_run(args.run_dir, args.trial, args.format, args.out, args.force)
    except RecordingError as e:
        return fail(str(e))
    except OSError as e:  # no space, no permission: nothing was left behind
        return fail(f"--out {args.out}: {e.strerror or e}")
    print(f"wrote {out}")
    if args.format == "rosbag":
        print(
            "run it with: stbphd run source=recording recording.path="
            + str(out)
            + " "
            + " ".join(bag_overrides(args.run_dir, args.trial))
        )
    elif args.format == "rerun":
        print(f"open it with: rerun {out}")
    return 0
