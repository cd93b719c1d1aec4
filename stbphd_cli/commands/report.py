"""`stbphd report`: tables (Markdown, CSV), figures and claims from runs."""

from __future__ import annotations

from pathlib import Path

from stbphd_cli.commands import fail


def main(argv: list[str]) -> int:
    import argparse
    import logging

    from stbphd_cli.report.write import write_report

    ap = argparse.ArgumentParser(
        prog="stbphd report",
        description="Our numbers beside the paper's: "
        "Tables 3, 4, 5 and 7 as Markdown and CSV, figures, and report.md.",
    )
    ap.add_argument(
        "run_dirs",
        nargs="*",
        type=Path,
        default=[Path("outputs")],
        help="where to look for runs (default: outputs/)",
    )
    ap.add_argument("--out", type=Path, default=Path("outputs/report"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    for d in args.run_dirs:
        if not d.exists():
            return fail(f"{d}: no such directory")
    try:
        written = write_report(args.run_dirs, args.out)
    except FileNotFoundError as e:
        return fail(str(e))
    print(f"wrote {len(written)} files to {args.out}: {args.out / 'report.md'}")
    return 0
