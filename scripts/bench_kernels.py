"""Throughput of the filters' compiled chunk kernels (issue 24: >= 0.2 M trial-steps/s each;
SMC-PHD at its default 2,000 particles: `stbphd run filter=smc_phd trials=2000` <= 30 s end to
end, i.e. ~4e8 particle-steps).

    .venv/bin/python scripts/bench_kernels.py [--filters lmb,smc_phd] [--trials N]
        [--repeats 5] [--clutter 0]

Per filter: the default job's measurement streams (5 % loss, no clutter unless --clutter) of
N trials drawn by the pipeline, then the filter's chunk kernel alone over them (`run_chunk`,
on the job's threads), timed `repeats` times after a warm-up. Prints a Markdown table of
medians: wall time, CPU time (time.process_time, all threads: on a shared machine wall time
alone may show another process's load), trial-steps/s by both, and for a particle filter
particle-steps/s.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from hydra import compose, initialize_config_dir

from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.pipeline import filtering, prepare, resolve, sensing
from stbphd_cli.pipeline.chunk import given_mass, prior
from stbphd_cli.pipeline.truth import simulate

# filter: trials a run (SMC-PHD's 2,000 particles a trial make it ~1000x the others' work)
ENTRIES = {
    "stb_phd": 2000,
    "gm_phd": 2000,
    "kf": 2000,
    "ukf": 2000,
    "phd_ha": 2000,
    "lmb": 2000,
    "tpmbm": 2000,
    "smc_phd": 200,
    "starting_point": 2000,
}


def streams(name: str, trials: int, clutter: float):
    """The job of filter `name` and its chunk inputs and priors for `trials` trials."""
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose("config", overrides=[f"filter={name}", f"sensor.clutter_rate={clutter}"])
    job = prepare(resolve(cfg))
    tr = np.arange(trials)
    truth, _ = simulate(job, tr)
    sn = sensing.sensors(job.spec, 0, tr, job.s, truth.mass)
    meas = sensing.step_range(
        sn, 0, job.spec.steps, truth.fine.force, truth.acc, truth.torque, truth.target
    )
    mass = given_mass(job, sn, tr, truth.mass)
    m0 = prior(job, sn, tr, truth.cog[:, 0], truth.vel[:, 0], truth.target[:, 0])
    return job, filtering.inputs(job, meas, mass, tr), m0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--filters", default=",".join(ENTRIES))
    ap.add_argument("--trials", type=int, default=None, help="overrides each entry's count")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--clutter", type=float, default=0.0)
    args = ap.parse_args()
    register_configs()
    print(
        "| filter | trials | wall s | CPU s | trial-steps/s (wall) | per CPU-s | particle-steps/s |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in args.filters.split(","):
        B = args.trials or ENTRIES[name]
        job, inp, m0 = streams(name, B, args.clutter)
        job.filt.run_chunk(inp.rows(np.arange(2)), m0[:2], job.P0)  # compile / load
        wall, cpu = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            job.filt.run_chunk(inp, m0, job.P0)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        w, c = statistics.median(wall), statistics.median(cpu)
        steps = B * job.spec.steps
        particles = getattr(job.spec.filter, "particles", None)
        ps = f"{steps * particles / w:.3g}" if particles else ""
        print(f"| {name} | {B} | {w:.3f} | {c:.3f} | {steps / w:.3g} | {steps / c:.3g} | {ps} |",
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
