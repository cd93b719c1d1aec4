"""What the world knobs cost: the simulator and the sensors of a trial (truth, world draws,
the F/T chain, the camera, detection) in world=paper against world=ideal, beside the whole
default trial, median of --repeats chunks of --trials trials each, interleaved so that a change
of machine load hits both alike. Target (issue 14): the knobs cost <= 20 % of a default
trial's time.

    .venv/bin/python scripts/bench_world.py [--trials 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from hydra import compose, initialize_config_dir

import stbphd_cli.pipeline.sensing as sensing
from stbphd_cli import pipeline
from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.pipeline.truth import simulate


def job_of(*overrides: str):
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        return pipeline.prepare(pipeline.resolve(compose("config", overrides=list(overrides))))


def sim_and_sense(job, trials: int) -> float:
    """Seconds per trial of the truth and the world's sensors (a chunk of `trials`)."""
    spec, rows = job.spec, np.arange(trials)
    t0 = time.perf_counter()
    truth, _ = simulate(job, rows)
    sn = sensing.sensors(spec, spec.seed, rows, job.s, truth.mass)
    sensing.step_range(sn, 0, spec.steps, truth.fine.force, truth.acc, truth.torque, truth.target)
    return (time.perf_counter() - t0) / trials


def whole_trial(job, trials: int) -> float:
    t0 = time.perf_counter()
    pipeline.run_chunk(job, np.arange(trials))
    return (time.perf_counter() - t0) / trials


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    register_configs()
    ideal, paper = job_of(), job_of("world=paper")
    for j in (ideal, paper):  # warm: compiled kernels
        whole_trial(j, 2)
        sim_and_sense(j, 2)
    t = {"ideal sim+sense": [], "paper sim+sense": [], "default trial": []}
    for _ in range(args.repeats):
        t["ideal sim+sense"].append(sim_and_sense(ideal, args.trials))
        t["paper sim+sense"].append(sim_and_sense(paper, args.trials))
        t["default trial"].append(whole_trial(ideal, args.trials))
    med = {k: statistics.median(v) * 1e3 for k, v in t.items()}
    cost = med["paper sim+sense"] - med["ideal sim+sense"]
    print("| what | ms per trial (median) |\n|---|---|")
    for k, v in med.items():
        print(f"| {k} | {v:.3f} |")
    print(
        f"| world knobs' cost | {cost:.3f} ({cost / med['default trial'] * 100:.1f} % of a default "
        "trial; target <= 20 %) |"
    )


if __name__ == "__main__":
    main()
