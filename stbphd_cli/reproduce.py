"""`stbphd reproduce`: the experiments of Tables 3-7, with trial counts that decide the
main claims, then the report.

1. A pilot: every experiment at its own trial count (conf/experiment/*.yaml; `--quick`
   stops here, the few-minute run).
2. The claims of the pilot (report/claims.py). For each experiment with a main claim that
   is still undecided -- Table 4's OSPA comparisons of STB-PHD with the paper's baselines,
   Table 5's interior optimum, Table 7's loss-versus-mass model -- the trial count its
   power calculation asks for (n_to_decide), at most --max-trials, within what is left of
   the --budget-min time budget (extrapolated from the pilot's own seconds per trial).
3. The extension runs (open loop: the claims are decided on tracking, the closed-loop
   TC-Time columns keep the pilot's count) into <experiment>_n<N>/; the report keeps, of
   runs that differ only in their trial count, the one with most trials.
Re-running resumes: finished jobs are kept.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

EXPERIMENTS = ("table3", "table4", "table5", "table7")
ROOT = Path("outputs/reproduce")
# Per experiment: which claim families are its main claims, and what the extension runs.
MAIN = {
    "table4": (
        lambda f: f.startswith("table4/") and f.endswith("/ospa_pct"),
        ["controller=none"],
        0.5,
    ),
    "table5": (
        lambda f: f.startswith("table5/") and ("/ours" in f or "/the paper's" in f),
        [],
        1.0,
    ),
    "table7": (
        lambda f: f.startswith("table7/") and not f.endswith("/time"),
        ["controller=none"],
        0.5,
    ),
}


def pilot_trials(name: str) -> int:
    """The experiment's own trial count (its YAML)."""
    from importlib.resources import files

    import yaml

    text = files("stbphd_cli.conf").joinpath("experiment", f"{name}.yaml").read_text()
    return int(yaml.safe_load(text)["trials"])


def run_experiment(name: str, args: list[str], launcher: list[str]) -> float:
    """Run one experiment sweep in a subprocess; its wall time in seconds."""
    cmd = [
        sys.executable,
        "-m",
        "stbphd_cli",
        "run",
        "-m",
        f"experiment={name}",
        "progress=false",
        *launcher,
        *args,
    ]
    print(f"stbphd reproduce: {name} {' '.join(args)}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    rc = subprocess.call(cmd)
    if rc:
        raise RuntimeError(
            f"experiment {name} failed (exit {rc}); fix it and re-run: finished jobs are kept"
        )
    return time.perf_counter() - t0


def plan_extensions(
    claims, seconds: dict[str, float], budget_s: float, max_trials: int
) -> dict[str, int]:
    """Trial counts for the experiments whose main claims the pilot left undecided, the
    cheapest first, each scaled down to what the remaining budget affords."""
    want = {}
    for name, (is_main, _, share) in MAIN.items():
        need = [
            c.n_to_decide
            for c in claims
            if is_main(c.family) and c.verdict == "undecided" and math.isfinite(c.n_to_decide)
        ]
        n0 = pilot_trials(name)
        if need and max(need) > n0:
            want[name] = (min(max_trials, int(max(need))), seconds[name] / n0 * share)
    plan, left = {}, budget_s
    for name, (n, per_trial) in sorted(want.items(), key=lambda kv: kv[1][0] * kv[1][1]):
        n = min(n, int(left / per_trial)) if per_trial > 0 else n
        if n > pilot_trials(name):
            plan[name] = n
            left -= n * per_trial
    return plan


def reproduce(
    quick: bool,
    budget_min: float,
    max_trials: int,
    launcher: list[str],
    extra: list[str],
    trials: int | None,
) -> list[str]:
    """Run everything; returns the lines to print about the main claims."""
    from stbphd_cli.report.claims import all_claims, with_settings
    from stbphd_cli.report.tables import discover, load_summaries

    t0 = time.perf_counter()
    counts = [f"trials={trials}"] if trials else []
    seconds = {name: run_experiment(name, [*counts, *extra], launcher) for name in EXPERIMENTS}
    lines = [f"pilot: {', '.join(f'{k} {v:.0f} s' for k, v in seconds.items())}"]
    if quick or trials:
        return lines
    claims = all_claims(with_settings(load_summaries(discover([ROOT]))))
    budget = budget_min * 60 - (time.perf_counter() - t0)
    plan = plan_extensions(claims, seconds, budget, max_trials)
    for name, n in plan.items():
        _, args, _ = MAIN[name]
        run_experiment(
            name,
            [f"trials={n}", *args, f"hydra.sweep.dir={ROOT / f'{name}_n{n}'}", *extra],
            launcher,
        )
    lines.append(
        "extended: "
        + (
            ", ".join(f"{k} to {v} trials" for k, v in plan.items())
            or "nothing (the pilot decided the main claims, or none could be decided in the budget)"
        )
    )
    claims = all_claims(with_settings(load_summaries(discover([ROOT]))))
    main = [c for c in claims if any(m[0](c.family) for m in MAIN.values())]
    verdicts = {
        v: sum(c.verdict == v for c in main) for v in ("supported", "contradicted", "undecided")
    }
    lines.append(
        f"main claims: {len(main)} rows: "
        + ", ".join(f"{k} {v}" for k, v in verdicts.items())
        + f"; {time.perf_counter() - t0:.0f} s in all"
    )
    return lines
