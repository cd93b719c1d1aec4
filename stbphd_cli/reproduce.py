"""`stbphd reproduce`: run the pre-registered design of conf/claims.yaml, then the report.

Modes (report/design.py; docs/metrics.md, "Deciding a claim"):

- `design` (the default): every experiment at its `design` trial count on the design's seed,
  the timing experiments with their `repeats` (outputs/reproduce/). Nothing looks at a claim
  before the last trial has run: no extension, no stopping, so the verdicts and numbers are
  the same on any machine for the same seed (run times aside: wall clocks); a slow machine
  only takes longer, and says its ETA.
- `quick`: the labelled smoke design, `quick` trials and repeats on the same seed
  (outputs/quick/): every claim in both worlds, few trials, mostly undecided.
- `pilot` (`--plan`): the pilot design on `pilot_seed` (outputs/pilot/), then the a priori
  power analysis: the N each claim needs (stats.planned_n), written to outputs/pilot/plan.yaml
  for the design file; the confirmatory run never reuses these seeds.
- `smoke` (`--trials N`): every experiment at N trials (outputs/smoke/), outside the design.

The timing experiments always run in one process (a parallel job would share the cores being
timed), their jobs taking turns trial by trial (hydra/launcher=interleaved, their experiment
files' default: stbphd_cli/hydra_plugin/interleaved_launcher.py). Re-running resumes: finished
jobs are kept.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

EXPERIMENTS = (
    "table3",
    "table4",
    "table5",
    "table7",
    "mismatch",
    "timing_table4",
    "timing_table5",
    "timing_table7",
)
ROOTS = {
    "design": "outputs/reproduce",
    "quick": "outputs/quick",
    "pilot": "outputs/pilot",
    "smoke": "outputs/smoke",
}
# Seconds per job and per trial of a job on the 2-core development machine, nothing else
# running (2026-12-24): table4 and mismatch fitted to a quick run and the pipeline check's
# table4 x100 (53 s) and mismatch x30 (109 s), the others scaled to a quick run. The ETA's
# model, corrected as the run goes by the ratio of measured to predicted time.
COST = {
    "table3": (0.44, 0.076),
    "table4": (0.45, 0.0029),
    "table5": (0.49, 0.0023),
    "table7": (0.44, 0.0012),
    "mismatch": (0.30, 0.0011),
    "timing_table4": (0.23, 0.038),
    "timing_table5": (0.18, 0.022),
    "timing_table7": (0.33, 0.015),
}


def sweep_params(name: str) -> dict[str, list[str]]:
    """The experiment's sweeper params (conf/experiment/NAME.yaml): key -> values."""
    from importlib.resources import files

    import yaml

    text = files("stbphd_cli.conf").joinpath("experiment", f"{name}.yaml").read_text()
    params = yaml.safe_load(text)["hydra"]["sweeper"]["params"]
    return {k: str(v).split(",") for k, v in params.items()}


def plan_runs(design, mode: str, trials: int | None = None) -> list[tuple[str, int, int]]:
    """(experiment, trials, repeats) of each experiment in the mode (repeats 0: not timed)."""
    out = []
    for name in EXPERIMENTS:
        exp = design.experiments[name]
        n = trials if mode == "smoke" else exp.trials(mode)
        reps = (2 if mode == "smoke" else exp.repeats[mode]) if exp.repeats else 0
        out.append((name, int(n), reps))
    return out


def jobs_of(name: str, repeats: int) -> int:
    params = sweep_params(name)
    if repeats:
        params["repeat"] = [str(r) for r in range(repeats)]
    return math.prod(len(v) for v in params.values())


def predicted(name: str, trials: int, repeats: int) -> float:
    per_job, per_trial = COST[name]
    return jobs_of(name, repeats) * (per_job + per_trial * trials)


def run_experiment(
    name: str,
    trials: int,
    repeats: int,
    seed: int,
    root: Path,
    launcher: list[str],
    extra: list[str],
) -> float:
    """One experiment sweep in a subprocess; its wall time in seconds."""
    args = [f"trials={trials}", f"seed={seed}", f"hydra.sweep.dir={root / name}"]
    if repeats:  # timed: in turns in one process (the experiment's launcher), repeats in order
        args.append("repeat=" + ",".join(str(r) for r in range(repeats)))
        launcher = []
    cmd = [sys.executable, "-m", "stbphd_cli", "run", "-m", f"experiment={name}"]
    cmd += ["progress=false", *launcher, *args, *extra]
    t0 = time.perf_counter()
    rc = subprocess.call(cmd)
    if rc:
        raise RuntimeError(
            f"experiment {name} failed (exit {rc}); fix it and re-run: finished jobs are kept"
        )
    return time.perf_counter() - t0


def say(line: str) -> None:
    print(f"stbphd reproduce: {line}", file=sys.stderr, flush=True)


def run_design(mode: str, launcher: list[str], extra: list[str], trials: int | None = None):
    """Run every experiment of the mode, printing the ETA as it goes; returns the design and
    the root of the runs."""
    from stbphd_cli.report.design import load_design

    design = load_design()
    seed = design.pilot_seed if mode == "pilot" else design.seed
    root = Path(ROOTS[mode])
    runs = plan_runs(design, mode, trials)
    left = {name: predicted(name, n, r) for name, n, r in runs}
    label = {"design": "the pre-registered design", "quick": "the quick smoke design"}
    label |= {"pilot": "the pilot design", "smoke": f"a smoke run at {trials} trials"}
    say(
        f"{label[mode]} (conf/claims.yaml, seed {seed}) into {root}/: "
        + ", ".join(f"{n} {t} trials" + (f" x {r} runs" if r else "") for n, t, r in runs)
        + f"; ETA {sum(left.values()) / 60:.1f} min (a 2-core machine today)"
    )
    ratio, done_pred, done_real = 1.0, 0.0, 0.0
    for name, n, reps in runs:
        real = run_experiment(name, n, reps, seed, root, launcher, extra)
        done_pred += left.pop(name)
        done_real += real
        ratio = done_real / max(done_pred, 1e-9)
        say(f"{name}: {real:.0f} s; ETA {ratio * sum(left.values()) / 60:.1f} min for the rest")
    return design, root


def plan(design, root: Path) -> list[str]:
    """The a priori power analysis on the pilot's runs: each claim's N (stats.planned_n,
    the largest over its rows), and each experiment's design trial count (the largest N of
    its claims); written to root/plan.yaml and returned as lines."""
    import numpy as np
    import yaml

    from stbphd_cli.io import atomic_write_text
    from stbphd_cli.report import stats
    from stbphd_cli.report.claims import all_claims, with_settings
    from stbphd_cli.report.tables import discover, load_summaries

    rows, _ = all_claims(with_settings(load_summaries(discover([root]))), design)
    need: dict[str, int] = {}
    for spec in design.claims:
        cap = design.experiments[spec.experiment].cap
        ns = []
        for r in (r for r in rows if r.id == spec.id):
            k = r.per_trial  # units per trial index (Table 3: one per volume)
            units = stats.planned_n(
                np.asarray(r.units), spec.sesoi, r.m, spec.estimand, n_min=10 * k, n_max=cap * k
            )
            ns.append(math.ceil(units / k))
        need[spec.id] = max(ns) if ns else cap
    trials = {}
    for spec in design.claims:
        trials[spec.experiment] = max(trials.get(spec.experiment, 0), need[spec.id])
    atomic_write_text(
        root / "plan.yaml",
        yaml.safe_dump({"claims": need, "experiments": trials}, sort_keys=False),
    )
    lines = [f"planned N ({root / 'plan.yaml'}): " + ", ".join(f"{k} {v}" for k, v in need.items())]
    lines.append("design trials: " + ", ".join(f"{k} {v}" for k, v in trials.items()))
    return lines
