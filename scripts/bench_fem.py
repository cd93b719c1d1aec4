"""Benchmark the deformable backends: set-up (assembly, factorisation), cached set-up, time
per 100-step trial and peak memory, per mesh size; and the fitted growth of the per-trial
cost with element count. Each size runs in its own process (clean peak-memory figure).

    .venv/bin/python scripts/bench_fem.py [--nodes 7 9 11 16] [--backend fem lattice]
        [--mode full reduced] [--threads 1 2] [--repeats 3]
    .venv/bin/python scripts/bench_fem.py --busy [--nodes 21] [--trials 20] [--repeats 3]

--busy: `stbphd run dynamics=fem dynamics.mode=reduced trials=20` end to end (warm caches), on
an idle machine and while another process holds one core (a busy loop), medians of the
repeats side by side with their ratio (issue 23: at most 1.5).

Targets at 31^3 with CHOLMOD (issue 3): set-up <= 30 s, reduced-mode trial <= 50 ms, peak
memory <= 4 GiB. "cached set-up" is a second build in the same process: the stiffness and
reference modes come from the cache and the K + K_c factorisation from memory.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

import numpy as np

CHILD = r"""
import json, resource, sys, tempfile, time
import numpy as np
from hydra import compose, initialize_config_dir
from threadpoolctl import threadpool_limits
from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.sim.gripper import build_plan
from stbphd_cli.sim.meat import build_meat
from stbphd_cli.registry import DYNAMICS
from stbphd_cli.sim.scenario import integrate, trial_rngs

backend, nodes, cache, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
register_configs()
with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
    cfg = compose("config", overrides=[f"dynamics={backend}", f"dynamics.nodes={nodes}",
                                       f"dynamics.cache_dir={cache}", f"dynamics.mode={mode}"])
rngs = trial_rngs(0, 0)
meat = build_meat(cfg.meat, rngs["meat"])
plan = build_plan(cfg.gripper, meat.grip_centre0, 0.02, 5.0, 0.05)
cls = DYNAMICS.get(backend)
with threadpool_limits(int(sys.argv[5])):
    t0 = time.perf_counter()
    b = cls.build(cfg.dynamics, meat, plan, 0.05, rngs["dynamics"])
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    b = cls.build(cfg.dynamics, meat, plan, 0.05, rngs["dynamics"])
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    integrate(b, plan, meat)
    trial = time.perf_counter() - t0
print(json.dumps({"nodes": nodes, "elements": (nodes - 1) ** 3, "dof": 3 * nodes**3,
                  "setup_s": cold, "cached_setup_s": warm, "trial_s": trial,
                  "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def busy(nodes: int, trials: int, repeats: int) -> None:
    """End-to-end reduced FEM runs, idle and with one core held by a busy loop."""
    import os
    import time

    stbphd = os.path.join(os.path.dirname(sys.executable), "stbphd")

    def run(n: int, where: str) -> float:
        args = [stbphd, "run", "dynamics=fem", "dynamics.mode=reduced", f"dynamics.nodes={nodes}",
                f"trials={n}", "progress=false", f"hydra.run.dir={where}"]  # fmt: skip
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True)
        return time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        run(1, f"{tmp}/warm")  # caches: numba's kernels, the stiffness and the modes
        idle, loaded = [], []
        for i in range(repeats):
            idle.append(run(trials, f"{tmp}/idle{i}"))
            hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
            try:
                loaded.append(run(trials, f"{tmp}/busy{i}"))
            finally:
                hog.kill()
    a, b = float(np.median(idle)), float(np.median(loaded))
    print(f"| reduced FEM {nodes}^3, {trials} trials | idle s | one core busy s | ratio |")
    print("|---|---|---|---|")
    print(f"| median of {repeats} | {a:.1f} | {b:.1f} | x{b / a:.2f} (target <= 1.5) |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--busy", action="store_true", help="idle vs one core busy, end to end")
    ap.add_argument("--trials", type=int, default=20, help="trials of a --busy run")
    ap.add_argument("--nodes", type=int, nargs="+", default=[7, 9, 11, 16])
    ap.add_argument("--backend", nargs="+", default=["fem", "lattice"])
    ap.add_argument("--mode", nargs="+", default=["full", "reduced"])
    ap.add_argument(
        "--threads",
        type=int,
        nargs="+",
        default=[1],
        help="BLAS/CHOLMOD thread counts to measure (threadpoolctl)",
    )
    ap.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="fresh processes (and caches) per row; the table shows medians",
    )
    args = ap.parse_args()
    if args.busy:
        busy(args.nodes[0] if args.nodes != [7, 9, 11, 16] else 21, args.trials, args.repeats)
        return
    from stbphd_cli.dynamics.sparse import available

    print(f"sparse Cholesky: {available()[0]} (this install has: {', '.join(available())})\n")
    print(
        "| backend | mode | threads | nodes | elements | DOF | set-up s | cached set-up s | "
        "100-step trial ms | peak MiB |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for be in args.backend:
        for mode in args.mode:
            for th in args.threads:
                rows = []
                for n in args.nodes:
                    reps = []
                    for _ in range(args.repeats):
                        with tempfile.TemporaryDirectory() as cache:
                            out = subprocess.run(
                                [sys.executable, "-c", CHILD, be, str(n), cache, mode, str(th)],
                                capture_output=True,
                                text=True,
                                check=True,
                            ).stdout
                        reps.append(json.loads(out.strip().splitlines()[-1]))
                    r = {k: float(np.median([x[k] for x in reps])) for k in reps[0]}
                    rows.append(r)
                    spread = (
                        f" ({min(x['setup_s'] for x in reps):.1f}-"
                        f"{max(x['setup_s'] for x in reps):.1f})"
                        if len(reps) > 1
                        else ""
                    )
                    print(
                        f"| {be} | {mode} | {th} | {n}^3 | {r['elements']:.0f} | {r['dof']:.0f} | "
                        ""
                        f"{r['setup_s']:.2f}{spread} | {r['cached_setup_s']:.2f} | "
                        f"{r['trial_s'] * 1e3:.1f} | "
                        f"{r['peak_mib']:.0f} |",
                        flush=True,
                    )
                e = np.log([r["elements"] for r in rows])
                t = np.log([r["trial_s"] for r in rows])
                slope = np.polyfit(e, t, 1)[0] if len(rows) > 1 else float("nan")
                print(
                    f"| {be} | {mode} | {th} | fitted: trial time ~ elements^{slope:.2f} "
                    "| | | | | | |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
