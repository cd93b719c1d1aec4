"""Benchmark: STB-PHD predict+update time per step and the wall time of one default trial.

Targets (issue 2): <= 50 us per step, <= 50 ms per 100-step trial with metrics (interpreter
start and config composition excluded). Prints medians of several repeats.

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
from stbphd_cli.sim.scenario import simulate, trial_rngs
from stbphd_cli.sim.sensors import sense
from stbphd_cli.trial import build_filter, prior, run_trial


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    register_configs()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose("config", overrides=args.overrides)
    rngs = trial_rngs(0, 0)
    truth = simulate(cfg, rngs)
    meas = sense(truth, cfg.sensor, cfg.dropout, rngs)
    filt, model = build_filter(cfg, truth.mass)
    m0, P0 = prior(cfg, truth, rngs["filter"])
    n = meas.available.size
    warm_up(cfg)  # loads the compiled kernels
    step_us, trial_ms = [], []
    for r in range(args.repeats):
        trace = run_filter(filt, model, meas, m0, P0)
        step_us.append(trace.seconds / n * 1e6)
        t0 = time.perf_counter()
        run_trial(cfg, r)
        trial_ms.append((time.perf_counter() - t0) * 1e3)
    print(f"filter={cfg.filter.name} steps={n} repeats={args.repeats}")
    print(
        f"predict+update per step: median {statistics.median(step_us):.1f} us "
        f"(min {min(step_us):.1f}, max {max(step_us):.1f})   target <= 50 us"
    )
    print(
        f"full trial with metrics: median {statistics.median(trial_ms):.1f} ms "
        f"(min {min(trial_ms):.1f}, max {max(trial_ms):.1f})   target <= 50 ms"
    )


if __name__ == "__main__":
    # One BLAS thread: these are 3x3 and 6x6 matrices, threads only add contention.
    with threadpool_limits(1):
        main()
