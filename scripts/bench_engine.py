"""Benchmark the batched engine (issue 16): end to end, the filter kernel alone, start-up
and the first run's compilation. Prints Markdown tables (medians of --repeats runs).

    .venv/bin/python scripts/bench_engine.py [--repeats 3] [--trials 10000] [--cold]

- end to end: `stbphd run trials=N progress=false` as a fresh process, wall time;
- kernel: the filter stage alone (engine.filter_stage on threads) over a chunk of B real
  measurement streams, trial-steps per second, without clutter and with 3 clutter points a
  scan, for stb_phd, gm_phd and kf, side by side in one run;
- start-up: `import stbphd_cli.cli`; `stbphd run trials=1`; its parts in one process
  (composition + validation, engine set-up, the warm-up trial);
- --cold: `stbphd run trials=1` with an empty numba cache minus the same run warm.
Targets: 10,000 trials <= 10 s; kernel >= 1e6 trial-steps/s, 3 clutter points within 2x;
import <= 0.3 s; fixed cost <= 1 s; first-run compilation <= 15 s.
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


def wall(cmd: list[str], env: dict | None = None) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t


def run_cmd(trials: int, out: str) -> list[str]:
    return [*STBPHD, "run", f"trials={trials}", "progress=false", f"hydra.run.dir={out}"]


def compose(*overrides: str):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from stbphd_cli.cli import config_dir
    from stbphd_cli.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        return hydra_compose("config", overrides=list(overrides))


def kernel_rate(name: str, clutter: float, B: int, repeats: int) -> tuple[float, float]:
    """Median trial-steps/s of the filter stage over B streams, and observations a scan."""
    from stbphd_cli import engine
    from stbphd_cli.trial import resolve

    spec = resolve(compose(f"filter={name}", f"sensor.clutter_rate={clutter}"))
    job = engine.prepare(spec)
    got = []

    def capture(job, meas, m0, fmass):
        got.append((meas, m0, fmass))
        return engine.no_filter(job, meas, m0, fmass)

    engine.run_chunk(job, np.arange(B), capture)
    meas, m0, fmass = got[0]
    engine.filter_stage(job, meas, m0, fmass)  # warm
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        engine.filter_stage(job, meas, m0, fmass)
        times.append(time.perf_counter() - t)
    n = meas.available.size
    return n / statistics.median(times), meas.obs.shape[0] / n


def startup_parts() -> None:
    """Seconds of a run's start-up parts in this fresh process, as JSON on stdout: the
    imports, the composition and validation, the engine's set-up, the warm-up (loading
    the cached kernels)."""
    import json

    t0 = time.perf_counter()
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from stbphd_cli import engine, results
    from stbphd_cli.cli import config_dir
    from stbphd_cli.config import register_configs, validate
    from stbphd_cli.trial import resolve

    register_configs()
    t1 = time.perf_counter()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = hydra_compose("config", overrides=["trials=1"], return_hydra_config=True)
    validate(cfg)
    t2 = time.perf_counter()
    spec = resolve(cfg)
    job = engine.prepare(spec)
    t3 = time.perf_counter()
    results.score(engine.run_chunk(job, np.array([0])), spec.tau, spec.metrics, spec.grasp)
    t4 = time.perf_counter()
    names = ("imports", "compose + validate", "engine set-up", "warm-up (kernels load)")
    print(json.dumps(dict(zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trials", type=int, default=10000)
    ap.add_argument("--batch", type=int, default=2048, help="streams in the kernel benchmark")
    ap.add_argument("--cold", action="store_true", help="also time a first run (~30 s)")
    ap.add_argument("--parts", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.parts:
        return startup_parts()
    out = tempfile.mkdtemp(prefix="bench_engine_")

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
        f"(range {min(e2e):.2f}-{max(e2e):.2f}; {rate / 1e3:.0f} k trial-steps/s) | <= 10 |"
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

    print(f"\n## Filter kernel alone (B = {args.batch} streams of 100 steps, 2 threads)\n")
    print("| filter | no clutter, M trial-steps/s | 3 clutter, M trial-steps/s | ratio |")
    print("|---|---|---|---|")
    for name in ("stb_phd", "gm_phd", "kf"):
        clean, _ = kernel_rate(name, 0.0, args.batch, args.repeats)
        busy, obs = kernel_rate(name, 3.0, args.batch, args.repeats)
        print(
            f"| {name} | {clean / 1e6:.2f} | {busy / 1e6:.2f} ({obs:.1f} obs/scan) | "
            f"{clean / busy:.2f}x |"
        )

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
