"""`stbphd reproduce`: run the pre-registered design (conf/claims.yaml), then the report."""

from __future__ import annotations

from stbphd_cli.commands import fail


def main(argv: list[str]) -> int:
    import argparse
    import importlib.util

    from stbphd_cli import reproduce as rp
    from stbphd_cli.report.design import DesignError

    ap = argparse.ArgumentParser(
        prog="stbphd reproduce",
        description="Run the pre-registered design of conf/claims.yaml -- Tables 3-7, the "
        "mismatch map and the timing experiments, every claim with its N, on the design's "
        "seed -- then `stbphd report` into outputs/report (claims.csv, report.md). The same "
        "command gives the same verdicts and numbers on any machine (run times aside). "
        "Re-running resumes. Extra arguments are Hydra overrides for every experiment (the "
        "design is then no longer the registered one).",
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick",
        action="store_true",
        help="the labelled smoke design: every claim in both worlds, few trials (outputs/quick)",
    )
    mode.add_argument(
        "--plan",
        action="store_true",
        help="run the pilot design (its own seed, outputs/pilot) and print the N the power "
        "analysis gives each claim (outputs/pilot/plan.yaml); conf/claims.yaml is not touched",
    )
    mode.add_argument(
        "--trials",
        type=int,
        default=None,
        help="a smoke run outside the design: every experiment at this trial count",
    )
    ap.add_argument("--jobs", type=int, default=2, help="parallel jobs with the joblib launcher")
    args, extra = ap.parse_known_args(argv)
    flags = [a for a in extra if a.startswith("-")]
    if flags:  # Hydra overrides never start with '-': a mistyped or retired option
        return fail(f"{flags[0]}: unknown option; allowed: --quick, --plan, --trials N, --jobs N")
    for name, v in (("--trials", args.trials or 2), ("--jobs", args.jobs)):
        if not v > 0 or (name == "--trials" and v < 2):
            return fail(f"{name}={v}: must be an integer >= {2 if name == '--trials' else 1}")
    launcher = []
    if importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") and args.jobs > 1:
        launcher = ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.jobs}"]
    which = (
        "quick" if args.quick else "pilot" if args.plan else "smoke" if args.trials else "design"
    )
    try:
        design, root = rp.run_design(which, launcher, extra, args.trials)
        if which == "pilot":
            for line in rp.plan(design, root):
                rp.say(line)
            return 0
    except (RuntimeError, DesignError) as e:
        return fail(str(e))
    from stbphd_cli.commands.report import main as report

    rc = report([str(root), "--out", "outputs/report"])
    if rc == 0:
        import pandas as pd

        from stbphd_cli.report.claims_text import tally

        rp.say(tally(pd.read_csv("outputs/report/claims.csv", keep_default_na=False)))
    return rc
