"""`stbphd export`: write one trial of a simulated run as a recording."""

from __future__ import annotations

from pathlib import Path

from stbphd_cli.commands import fail


def main(argv: list[str]) -> int:
    import argparse

    from stbphd_cli.recordings.export import FORMATS, bag_overrides
    from stbphd_cli.recordings.export import export as write
    from stbphd_cli.recordings.readers import RecordingError

    ap = argparse.ArgumentParser(
        prog="stbphd export",
        description="Write one trial of a simulated "
        "run as a recording (schema: docs/recordings.md).",
    )
    ap.add_argument(
        "run_dir", type=Path, help="a run directory holding trials.parquet and summary.parquet"
    )
    ap.add_argument("--trial", type=int, default=0)
    ap.add_argument("--format", choices=FORMATS, default="csv")
    ap.add_argument("--out", type=Path, required=True, help="output file (a bag: a folder)")
    args = ap.parse_args(argv)
    try:
        out = write(args.run_dir, args.trial, args.format, args.out)
        print(f"wrote {out}")
        if args.format == "rosbag":
            print(
                "run it with: stbphd run source=recording recording.path="
                + str(out)
                + " "
                + " ".join(bag_overrides(args.run_dir, args.trial))
            )
    except RecordingError as e:
        return fail(str(e))
    except ImportError:
        return fail("--format rosbag needs the optional extra: pip install 'stbphd[ros]'")
    return 0
