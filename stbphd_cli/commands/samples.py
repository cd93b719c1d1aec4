"""`stbphd samples --out DIR`: the sample recordings, a sample ROS 2 bag and a load file
fitting the grasp sample, written flat into DIR (recordings/samples.py)."""

from __future__ import annotations

from pathlib import Path

from stbphd_cli.commands import fail


def main(argv: list[str]) -> int:
    import argparse

    from stbphd_cli.recordings.errors import RecordingError
    from stbphd_cli.recordings.samples import write_samples

    ap = argparse.ArgumentParser(
        prog="stbphd samples",
        description="Write the SYNTHETIC sample recordings shipped with stbphd (CSV, "
        "Parquet, a ROS 2 bag, a static-pose recording for `stbphd identify`, and "
        "load.yaml, the load identified from it) into a folder.",
    )
    ap.add_argument("--out", type=Path, required=True, help="the folder to write (made)")
    ap.add_argument(
        "--force", action="store_true", help="write into a non-empty folder (same names replaced)"
    )
    args = ap.parse_args(argv)
    try:
        names = write_samples(args.out, args.force)
    except RecordingError as e:
        return fail(str(e))
    except OSError as e:
        return fail(f"--out {args.out}: {e.strerror or e}")
    d = args.out
    print(f"wrote {d}: {', '.join(names)}")
    print("try:")
    for line in (
        f"stbphd run source=recording recording.path={d / 'synthetic_grasp.csv'} "
        f"load={d / 'load.yaml'}",
        f"stbphd identify {d / 'synthetic_poses.csv'} --out load.yaml",
        f"stbphd run source=recording recording.path={d / 'synthetic_grasp_bag'} "
        f"$(cat {d / 'synthetic_grasp_bag.overrides'})",
    ):
        print(f"  {line}")
    return 0
