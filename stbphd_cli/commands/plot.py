"""`stbphd plot`: figures of runs -- error vs time, trajectories, a metric against a key."""

from __future__ import annotations

from pathlib import Path

from stbphd_cli.commands import fail
from stbphd_cli.commands.report import figure_options, parse_figure_options

KINDS = ("error", "trajectories", "metric")


def main(argv: list[str]) -> int:
    import argparse
    import logging

    ap = argparse.ArgumentParser(
        prog="stbphd plot",
        description="Figures of runs (run directories, or folders holding them such as a "
        "sweep's): the position error against time, the 3-D trajectories of one trial, and "
        "metrics against a key column. One curve per setting of the key columns that vary, "
        "a panel per world; titles name what every curve shares and N.",
    )
    ap.add_argument("runs", nargs="+", type=Path, help="run directories or folders of runs")
    ap.add_argument("--out", type=Path, default=Path("outputs/plots"), help="default: %(default)s")
    ap.add_argument(
        "--kind",
        default=",".join(KINDS),
        help=f"comma-separated, of {', '.join(KINDS)} (default: all)",
    )
    ap.add_argument(
        "--key",
        help="the key column of the metric figure (default: the swept key: loss, "
        "mass or gamma if one varies, else the first key that varies)",
    )
    ap.add_argument(
        "--metric",
        default="ospa_pct,atcd_pct,mean_error_cm",
        help="summary columns of the metric figure, comma-separated (default: %(default)s)",
    )
    figure_options(ap, "png,pdf")
    args = ap.parse_args(argv)
    options = parse_figure_options(args)
    if isinstance(options, str):
        return fail(options)
    kinds = [k.strip() for k in args.kind.split(",") if k.strip()]
    if not kinds or any(k not in KINDS for k in kinds):
        return fail(f"--kind {args.kind}: allowed: a comma-separated list of {', '.join(KINDS)}")
    for d in args.runs:
        if not d.exists():
            return fail(f"{d}: no such directory")
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")

    from stbphd_cli.report import figures
    from stbphd_cli.report.labels import KEYS
    from stbphd_cli.report.write import load

    try:
        _, df = load(args.runs)
    except FileNotFoundError as e:
        return fail(str(e))
    metrics = tuple(m.strip() for m in args.metric.split(",") if m.strip())
    bad = [m for m in metrics if m not in df or df[m].dtype == object or m in KEYS]
    if bad or not metrics:
        numeric = [c for c in df.columns if c not in KEYS and df[c].dtype != object]
        return fail(
            f"--metric {args.metric}: allowed: summary columns, e.g. {', '.join(numeric[:8])}"
        )
    if args.key is not None and args.key not in KEYS:
        return fail(f"--key {args.key}: not a key column; allowed: {', '.join(KEYS)}")
    out = figures.Output(args.out, *options)
    written = []
    if "error" in kinds:
        written += figures.error_vs_time(df, out)
    if "trajectories" in kinds:
        written += figures.trajectories(df, out)
    if "metric" in kinds:
        keys = [args.key] if args.key else figures.sweep_keys(df)
        if not keys:
            print("no metric figure: no key column varies across these runs (pass --key)")
        for key in keys:
            written += figures.metric_vs_key(df, key, out, metrics=metrics)
    for p in written:
        print(f"wrote {p}")
    return 0
