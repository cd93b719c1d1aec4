"""`stbphd identify`: the held load (mass, CoG, F/T bias) from a recording's static poses."""

from __future__ import annotations

import sys
from pathlib import Path

from stbphd_cli.commands import fail


def main(argv: list[str]) -> int:
    import argparse

    import numpy as np
    import yaml
    from rich.console import Console

    from stbphd_cli.identify import identify_recording, pose_table, recording_params, table
    from stbphd_cli.io import atomic_write_text
    from stbphd_cli.recordings.identify import StaticRule

    ap = argparse.ArgumentParser(
        prog="stbphd identify",
        description="Mass, CoG (sensor frame) and F/T bias of the held load from the static "
        "stretches of a recording (least squares; docs/recordings.md). Recording options "
        "as overrides after the path, e.g. recording.wrench_frame=world.",
    )
    ap.add_argument("recording", help="a CSV, Parquet or ROS 2 bag recording")
    ap.add_argument("overrides", nargs="*", help="recording.KEY=VALUE")
    ap.add_argument("--out", type=Path, help="write the load as YAML (stbphd run load=PATH)")
    rule = StaticRule()
    ap.add_argument("--static-column", help="a 0/1 column marking the static samples")
    ap.add_argument("--force-rate", type=float, default=rule.force_rate_n_s, help="N/s")
    ap.add_argument("--angular-rate", type=float, default=rule.angular_rate_deg_s, help="deg/s")
    ap.add_argument("--window", type=int, default=rule.window, help="samples")
    ap.add_argument("--min-samples", type=int, default=rule.min_samples)
    ap.add_argument("--max-condition", type=float, default=30.0)
    ap.add_argument(
        "--allow-degenerate",
        action="store_true",
        help="write the load even when the poses do not determine every parameter",
    )
    args = ap.parse_args(argv)
    for name, v in (
        ("--force-rate", args.force_rate),
        ("--angular-rate", args.angular_rate),
        ("--window", args.window),
        ("--min-samples", args.min_samples),
        ("--max-condition", args.max_condition),
    ):
        if not (np.isfinite(v) and v > 0):
            return fail(f"{name}={v}: must be > 0")
    try:
        rc = recording_params(args.recording, args.overrides)
        est = identify_recording(
            rc,
            StaticRule(args.force_rate, args.angular_rate, args.window, args.min_samples),
            args.static_column,
            args.max_condition,
        )
    except ValueError as e:  # RecordingError included
        return fail(str(e))
    console = Console()
    console.print(table(est, f"load identified from {args.recording}"))
    console.print(pose_table(est))
    if est.warnings and not args.allow_degenerate:  # the table shows what is undetermined
        return fail(
            f"{args.recording}: not identifiable: {'; '.join(est.warnings)} (--allow-degenerate "
            "writes the load anyway)"
        )
    for w in est.warnings:
        print(f"stbphd identify: warning: {w}", file=sys.stderr)
    if args.out:
        atomic_write_text(args.out, yaml.safe_dump(est.as_dict(), sort_keys=False))
        print(f"wrote {args.out} (stbphd run load={args.out})")
    return 0
