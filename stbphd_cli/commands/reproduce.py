"""`stbphd reproduce`: run the experiments of Tables 3-7, then the report."""

from __future__ import annotations

import sys

from stbphd_cli.commands import fail


def main(argv: list[str]) -> int:
    import argparse
    import importlib.util

    from stbphd_cli.reproduce import reproduce as run_all

    ap = argparse.ArgumentParser(
        prog="stbphd reproduce",
        description="Run experiment=table3, table4, table5 and table7 (in parallel where the "
        "joblib launcher is installed), extend the experiments whose main claims are still "
        "undecided to the trial counts a power calculation asks for, within a time budget, then "
        "`stbphd report outputs/reproduce`. Re-running resumes. Extra arguments are Hydra "
        "overrides for every experiment.",
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the pilot only: every experiment at its own trial count (a few minutes)",
    )
    ap.add_argument(
        "--budget-min",
        type=float,
        default=15.0,
        help="wall-time budget of the whole reproduction, minutes (default 15)",
    )
    ap.add_argument("--max-trials", type=int, default=400, help="cap on an extension's trial count")
    ap.add_argument(
        "--trials",
        type=int,
        default=None,
        help="run every experiment at this trial count, no extension",
    )
    ap.add_argument("--jobs", type=int, default=2, help="parallel jobs with the joblib launcher")
    args, extra = ap.parse_known_args(argv)
    for name, v in (
        ("--budget-min", args.budget_min),
        ("--max-trials", args.max_trials),
        ("--trials", args.trials or 1),
        ("--jobs", args.jobs),
    ):
        if not v > 0:
            return fail(f"{name}={v}: must be > 0")
    launcher = []
    if importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") and args.jobs > 1:
        launcher = ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.jobs}"]
    try:
        lines = run_all(args.quick, args.budget_min, args.max_trials, launcher, extra, args.trials)
    except RuntimeError as e:
        return fail(str(e))
    for line in lines:
        print(f"stbphd reproduce: {line}", file=sys.stderr)
    from stbphd_cli.commands.report import main as report

    return report(["outputs/reproduce", "--out", "outputs/report"])
