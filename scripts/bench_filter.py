"""Benchmark: STB-PHD time per step (the compiled stream loop run_filter uses, and the
Python `step` the closed loop uses) and the wall time of one default trial, for every
reading of Algorithm 1 (conf/reading/) in the ideal and the paper world.

Targets (issues 2 and 14): <= 50 us per step for any reading, <= 50 ms per 100-step trial
with metrics (interpreter start and config composition excluded). Medians of --repeats.

    .venv/bin/python scripts/bench_filter.py [--repeats 7] [HYDRA OVERRIDES...]
"""

from __future__ import annotations

import argparse
import statistics
import time

from hydra import compose, initialize_config_dir
from threadpoolctl import threadpool_limits

from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.filters import run_filter
from stbphd_cli.run import warm_up
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.scenario import simulate, trial_rngs
from stbphd_cli.sim.sensors import sense
from stbphd_cli.streams import control_input
from stbphd_cli.trial import build_filter, known_start, prior, resolve, run_trial

READINGS = ("default", "kinematic", "known", "likelihood", "both", "reweight")


def measure(overrides: list[str], repeats: int) -> tuple[float, float, float]:
    """Median us per step (stream loop, Python step) and ms per whole trial."""
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        spec = resolve(compose("config", overrides=overrides))
    rngs = trial_rngs(0, 0)
    truth = simulate(spec, rngs)
    n = truth.force.shape[0]
    draws = (
        None
        if worlds.is_ideal(spec.world)
        else worlds.draw_world(spec.world, n, spec.tau, rngs["world"])
    )
    meas = sense(truth, spec.sensor, spec.dropout, rngs, spec.world, draws, spec.tau)
    filt, model = build_filter(spec, truth.mass, known_start(spec))
    m0, P0 = prior(spec, truth, rngs["filter"])
    warm_up(spec)  # loads the compiled kernels
    u = control_input(meas.force, model.mass)
    stream, stepped, trial = [], [], []
    for r in range(repeats):
        stream.append(run_filter(filt, model, meas, m0, P0).seconds / n * 1e6)
        s = filt.init(m0, P0)
        t0 = time.perf_counter()
        for k in range(n):
            s, _ = filt.step(s, u[k] if meas.available[k] else None, meas.observations(k))
        stepped.append((time.perf_counter() - t0) / n * 1e6)
        t0 = time.perf_counter()
        run_trial(spec, r)
        trial.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(stream), statistics.median(stepped), statistics.median(trial)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    register_configs()
    print("| world | reading | stream loop us/step | Python step us/step | trial ms |")
    print("|---|---|---|---|---|")
    worst = 0.0
    for world in ("ideal", "paper"):
        for reading in READINGS:
            ov = ["filter=stb_phd", f"world={world}", f"reading={reading}", *args.overrides]
            a, b, c = measure(ov, args.repeats)
            worst = max(worst, a, b)
            print(f"| {world} | {reading} | {a:.1f} | {b:.1f} | {c:.1f} |", flush=True)
    print(f"worst per-step median {worst:.1f} us (target <= 50 us); trial target <= 50 ms")


if __name__ == "__main__":
    # One BLAS thread: these are 3x3 and 6x6 matrices, threads only add contention.
    with threadpool_limits(1):
        main()
