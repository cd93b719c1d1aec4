"""`stbphd report`: tables (Markdown, CSV), figures and claims from runs."""

from __future__ import annotations

from pathlib import Path

from stbphd_cli.commands import fail


def figure_options(ap, formats: str) -> None:
    """--dpi and --format, shared by `report` and `plot`."""
    ap.add_argument("--dpi", type=int, default=200, help="PNG resolution (default: 200)")
    ap.add_argument(
        "--format",
        default=formats,
        help=f"figure formats, comma-separated, of png, pdf, svg (default: {formats})",
    )


def parse_figure_options(args) -> tuple[tuple[str, ...], int] | str:
    """(formats, dpi), or the one-line problem."""
    from stbphd_cli.report.figures import FORMATS

    formats = tuple(f.strip().lower() for f in args.format.split(",") if f.strip())
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        return f"--format {args.format}: allowed: a comma-separated list of {', '.join(FORMATS)}"
    if not 50 <= args.dpi <= 1200:
        return f"--dpi {args.dpi}: allowed: 50 to 1200"
    return tuple(dict.fromkeys(formats)), args.dpi


def main(argv: list[str]) -> int:
    import argparse
    import logging

    ap = argparse.ArgumentParser(
        prog="stbphd report",
        description="A table and figures per sweep of any runs (the key columns that vary, "
        "each metric with its interval and N); where runs carry experiment tags, our numbers "
        "beside the paper's (Tables 3, 4, 5 and 7), its figures and claims; report.md links all.",
    )
    ap.add_argument(
        "run_dirs",
        nargs="*",
        type=Path,
        default=[Path("outputs")],
        help="where to look for runs (default: outputs/)",
    )
    ap.add_argument("--out", type=Path, default=Path("outputs/report"))
    figure_options(ap, "png,pdf")
    args = ap.parse_args(argv)
    options = parse_figure_options(args)
    if isinstance(options, str):
        return fail(options)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    for d in args.run_dirs:
        if not d.exists():
            return fail(f"{d}: no such directory")
    from stbphd_cli.report.write import write_report

    try:
        written = write_report(args.run_dirs, args.out, *options)
    except FileNotFoundError as e:
        return fail(str(e))
    print(f"wrote {len(written)} files to {args.out}: {args.out / 'report.md'}")
    return 0
