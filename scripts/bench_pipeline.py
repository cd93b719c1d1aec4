"""Benchmark the one pipeline (issue 24) end to end: the runs of its targets as fresh
processes, start-up and the first run's compilation. Prints Markdown tables (medians of
--repeats runs). The kernels alone: scripts/bench_kernels.py.

    .venv/bin/python scripts/bench_pipeline.py [--repeats 3] [--trials 10000] [--cold] [--quick]

- end to end: `stbphd run trials=N progress=false` as a fresh process, wall time;
- the targets: 2,000 trials of each filter, Table 4 at 100 trials, the mismatch map at 30;
- start-up: `import stbphd_cli.cli`; `stbphd run trials=1`; its parts in one process
  (composition + validation, the job's set-up, the warm-up trial);
- --cold: `stbphd run trials=1` with an empty numba cache minus the same run warm;
- --ratio: end to end against the kernel alone (issue 24: within 2x), side by side: in turn,
  `stbphd run trials=N` as a fresh process and STB-PHD's chunk kernel alone over the same
  number of trials (scripts/bench_kernels.py, its own fresh process), trial-steps/s of each;
- --bounds: the same, with parts of the run made to cost nothing, one more each row (the step
  table; then the scoring; then the normal draws at a uniform's cost): how near the kernel
  alone the run could come without them. A measurement of what each part costs, never a
  result: those runs' files and numbers are wrong (bench_pipeline.py --variant).
Targets: 10,000 trials <= 2.5 s; each filter x 2,000 <= 6 s (SMC-PHD <= 30 s); Table 4 x 100
<= 60 s; mismatch x 30 <= 120 s; import <= 0.3 s; first-run compilation <= 15 s.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

STBPHD = [sys.executable, "-m", "stbphd_cli"]
# (command, target seconds) of issue 24, each timed as a fresh process after one warm run
TARGETS = [
    *((f"run filter={f} trials=2000", 6) for f in ("stb_phd", "lmb", "tpmbm", "phd_ha", "ukf")),
    ("run filter=smc_phd trials=2000", 30),
    ("run -m experiment=table4 trials=100", 60),
    ("run -m experiment=mismatch trials=30", 120),
]


def wall(cmd: list[str], env: dict | None = None) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t


def run_cmd(trials: int, out: str) -> list[str]:
    """`stbphd run trials=N` into a fresh directory under `out` (a run directory holds one
    config, and a complete run there is not computed again)."""
    d = tempfile.mkdtemp(dir=out)
    return [*STBPHD, "run", f"trials={trials}", "progress=false", f"hydra.run.dir={d}"]


def compose(*overrides: str):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from stbphd_cli.cli import config_dir
    from stbphd_cli.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        return hydra_compose("config", overrides=list(overrides))


def startup_parts() -> None:
    """Seconds of a run's start-up parts in this fresh process, as JSON on stdout: the
    imports, the composition and validation, the job's set-up, the warm-up (loading
    the cached kernels)."""
    import json

    t0 = time.perf_counter()
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from stbphd_cli import pipeline, results
    from stbphd_cli.cli import config_dir
    from stbphd_cli.config import register_configs, validate

    register_configs()
    t1 = time.perf_counter()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = hydra_compose("config", overrides=["trials=1"], return_hydra_config=True)
    validate(cfg)
    t2 = time.perf_counter()
    spec = pipeline.resolve(cfg)
    job = pipeline.prepare(spec)
    t3 = time.perf_counter()
    results.score(pipeline.run_chunk(job, np.array([0])), spec.tau, spec.metrics, spec.grasp)
    t4 = time.perf_counter()
    names = ("imports", "compose + validate", "job set-up", "warm-up (kernels load)")
    print(json.dumps(dict(zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True))))


def kernel_rate(trials: int) -> float:
    """STB-PHD's chunk kernel alone over `trials` trials (bench_kernels.py in a fresh
    process, the median of 3): trial-steps/s of wall time."""
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench_kernels.py")
    cmd = [sys.executable, script, "--filters", "stb_phd", "--trials", str(trials)]
    cmd += ["--repeats", "3"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    row = [r for r in out.splitlines() if r.startswith("| stb_phd |")][0]
    return float(row.split("|")[5])


# --bounds's rows: the parts made to cost nothing, cumulatively (_free)
BOUNDS = ("", "steps", "steps,score", "steps,score,normals")


def _free(parts: str) -> None:
    """Make `parts` of a run cost (nearly) nothing, in this process, before it runs: "steps"
    the step table (one column, the trial, a row a trial); "score" the scoring (the first
    chunk scored, every later one given zeros of the same columns); "normals" the normal
    draws (draws.normal), uniform draws scaled to unit variance instead (6.5 against 25 ns)."""
    from stbphd_cli import draws, results

    if "steps" in parts:
        results.step_columns = lambda a, per_step: {"trial": a.trial}
    if "score" in parts:
        real, first = results.score, {}

        def score(a, tau, mc, gc):
            if not first:
                first["summary"] = real(a, tau, mc, gc)[0]
            return {k: np.zeros(a.size, v.dtype) for k, v in first["summary"].items()}, {}

        results.score = score
    if "normals" in parts:
        uniform = draws.uniform
        draws.normal = lambda seed, trials, name, shape=(): (
            (uniform(seed, trials, name, shape) - 0.5) * np.sqrt(12.0)
        )


def variant(parts: str, trials: int, out: str) -> None:
    """`stbphd run trials=N` in this process with `parts` free (_free). Its caller sets
    OPENBLAS_NUM_THREADS as cli.main does (this script has loaded numpy already)."""
    _free(parts)
    from stbphd_cli.cli import main

    main(["run", f"trials={trials}", "progress=false", f"hydra.run.dir={out}"])


def in_turn(trials: int, repeats: int, out: str, rows=("",)) -> tuple[dict, list]:
    """Each row's end to end trial-steps/s and the kernel alone's, in turn, `repeats` times,
    each a fresh process: row "" is `stbphd run` itself, any other `--variant` with those
    parts free (BOUNDS)."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")}
    rates, kern = {r: [] for r in rows}, []
    for _ in range(repeats):
        for r in rows:
            d = tempfile.mkdtemp(dir=out)
            cmd = run_cmd(trials, d)
            if r:
                cmd = [sys.executable, __file__, "--variant", r, "--trials", str(trials)]
                cmd += ["--out", tempfile.mkdtemp(dir=d)]
            rates[r].append(trials * 100 / wall(cmd, env))
            shutil.rmtree(d, ignore_errors=True)  # ~280 bytes a trial-step: 2.8 GB at 100,000
        kern.append(kernel_rate(min(trials, 10000)))
    return rates, kern


def bounds(trials: int, repeats: int, out: str) -> None:
    """The --bounds table: each BOUNDS row and the kernel alone, in turn, medians."""
    rates, kern = in_turn(trials, repeats, out, BOUNDS)
    med = statistics.median
    k = med(kern)
    print(f"## What the run would cost without its parts ({trials} trials, median of "
          f"{repeats}, in turn; kernel alone {k / 1e6:.3f} M trial-steps/s)\n")  # fmt: skip
    print("| parts that cost nothing | end to end trial-steps/s | ratio to the kernel alone |")
    print("|---|---|---|")
    for b in BOUNDS:
        print(f"| {b.replace(',', ', ') or 'none (the run)'} | {med(rates[b]) / 1e6:.3f} M | "
              f"{k / med(rates[b]):.2f}x |")  # fmt: skip


def ratio(trials: int, repeats: int, out: str) -> None:
    """The --ratio table: end to end and the kernel alone, in turn, medians."""
    rates, kern = in_turn(trials, repeats, out)
    e2e, med = rates[""], statistics.median
    print(f"## End to end against the kernel alone (median of {repeats}, in turn)\n")
    print("| trials | end to end trial-steps/s | kernel alone | ratio | target |")
    print("|---|---|---|---|---|")
    each = ", ".join(f"{k / e:.2f}" for k, e in zip(kern, e2e, strict=True))
    print(f"| {trials} | {med(e2e) / 1e6:.3f} M | {med(kern) / 1e6:.3f} M | "
          f"{med(kern) / med(e2e):.2f}x (each: {each}) | <= 2x |")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trials", type=int, default=10000)
    ap.add_argument("--cold", action="store_true", help="also time a first run (~30 s)")
    ap.add_argument("--parts", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="skip the sweeps and the filters")
    ap.add_argument("--ratio", action="store_true", help="only end to end vs the kernel alone")
    ap.add_argument("--bounds", action="store_true", help="--ratio with parts made free")
    ap.add_argument("--variant", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.parts:
        return startup_parts()
    if args.variant:
        return variant(args.variant, args.trials, args.out)
    out = tempfile.mkdtemp(prefix="bench_pipeline_")
    if args.ratio or args.bounds:
        wall(run_cmd(1, out))  # a warm cache
        (bounds if args.bounds else ratio)(args.trials, args.repeats, out)
        return shutil.rmtree(out, ignore_errors=True)

    wall(run_cmd(1, out))  # a warm cache for what follows
    e2e = [wall(run_cmd(args.trials, out)) for _ in range(args.repeats)]
    one = [wall(run_cmd(1, out)) for _ in range(args.repeats)]
    imp = [wall([sys.executable, "-c", "import stbphd_cli.cli"]) for _ in range(args.repeats)]
    py = [wall([sys.executable, "-c", "pass"]) for _ in range(args.repeats)]
    med = statistics.median
    print(f"## End to end ({time.strftime('%Y-%m-%d')}, median of {args.repeats})\n")
    print("| what | seconds | target |\n|---|---|---|")
    rate = args.trials * 100 / med(e2e)
    print(
        f"| `stbphd run trials={args.trials} progress=false` | {med(e2e):.2f} "
        f"(range {min(e2e):.2f}-{max(e2e):.2f}; {rate / 1e3:.0f} k trial-steps/s) | <= 2.5 |"
    )
    print(f"| `stbphd run trials=1` | {med(one):.2f} | |")
    print(f"| `import stbphd_cli.cli` | {med(imp) - med(py):.3f} (interpreter excluded) | <= 0.3 |")
    parts = [
        json.loads(
            subprocess.run(
                [sys.executable, __file__, "--parts"], check=True, capture_output=True, text=True
            ).stdout
        )
        for _ in range(args.repeats)
    ]
    for k in parts[0]:
        v = med(p[k] for p in parts)
        print(f"| `stbphd run` start-up: {k} | {v:.3f} | {'' if k == 'imports' else 'sum <= 1'} |")

    print(f"\n## Issue 24's end-to-end targets (median of {args.repeats})\n")
    print("| run | seconds | target |\n|---|---|---|")
    for cmd, target in [] if args.quick else TARGETS:
        full = [*STBPHD, *cmd.split(), "progress=false", f"hydra.run.dir={out}/r",
                f"hydra.sweep.dir={out}/s"]  # fmt: skip
        wall(full)  # warm: compiled kernels, caches
        times = [wall(full) for _ in range(args.repeats)]
        print(f"| `stbphd {cmd}` | {med(times):.2f} (range {min(times):.2f}-{max(times):.2f}) "
              f"| <= {target} |")  # fmt: skip
        shutil.rmtree(f"{out}/s", ignore_errors=True)

    if args.cold:
        cold, warm = [], []
        for _ in range(args.repeats):
            cache = tempfile.mkdtemp(prefix="bench_cache_")
            env = {**os.environ, "XDG_CACHE_HOME": cache}
            env.pop("NUMBA_CACHE_DIR", None)
            cold.append(wall(run_cmd(1, out), env))
            warm.append(wall(run_cmd(1, out), env))
        print("\n## First run on an empty numba cache\n")
        each = ", ".join(f"{c - w:.1f}" for c, w in zip(cold, warm, strict=True))
        print(
            f"cold {med(cold):.1f} s, warm {med(warm):.1f} s: compilation "
            f"{med(cold) - med(warm):.1f} s (each run {each}; target <= 15)"
        )
    shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
