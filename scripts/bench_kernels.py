"""Throughput of the filters' compiled chunk kernels (issue 24: >= 0.2 M trial-steps/s each;
SMC-PHD at its default 2,000 particles: `stbphd run filter=smc_phd trials=2000` <= 30 s end to
end, i.e. ~4e8 particle-steps).

    .venv/bin/python scripts/bench_kernels.py [--filters smc_phd ...] [--trials N] [--repeats 5]

Per filter: the default config's streams (5 % loss, no clutter): DISTINCT simulated trials
tiled to the entry's trial count, each trial its own seed; `run_chunk` (the kernel on the
job's threads) timed `repeats` times after a warm-up. Prints the median wall time and CPU
time (time.process_time, all threads: the machine is shared, so wall time alone says little)
and trial-steps/s by both; a particle filter also particle-steps/s (its `particles`).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from hydra import compose, initialize_config_dir

from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.filters.compiled import ChunkInputs
from stbphd_cli.plugins import load_plugins
from stbphd_cli.sim.scenario import simulate, trial_rngs
from stbphd_cli.sim.sensors import sense
from stbphd_cli.streams import MeasurementBatch, control_input
from stbphd_cli.trial import build_filter, prior

DISTINCT = 16
# filter: (trials a run, config overrides, particles a trial-step (particle filters) or 0).
# One line per filter.
ENTRIES = {
    "smc_phd": (200, (), lambda filt: filt.particles),
}


def chunk(name: str, trials: int, overrides: tuple):
    """The filter and B = trials streams of the default scenario as chunk inputs."""
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose("config", overrides=[f"filter={name}", *overrides])
    batches, m0s, us = [], [], []
    for t in range(DISTINCT):
        rngs = trial_rngs(0, t)
        truth = simulate(cfg, rngs)
        meas = sense(truth, cfg.sensor, cfg.dropout, rngs)
        filt, model = build_filter(cfg, truth.mass)
        m0, P0 = prior(cfg, truth, rngs["filter"])
        batches.append(MeasurementBatch.of(meas))
        m0s.append(m0)
        us.append(control_input(meas.force, model.mass))
    rows = np.arange(trials) % DISTINCT
    batch = MeasurementBatch.concat([batches[i] for i in rows])
    inp = ChunkInputs(
        np.stack([us[i] for i in rows]),
        batch.available,
        batch.obs,
        batch.off,
        filt.noise(trials),
        np.arange(1, trials + 1, dtype=np.uint64),
    )
    return filt, inp, np.stack([m0s[i] for i in rows]), P0


def bench(name: str, trials: int, overrides: tuple, particles, repeats: int) -> None:
    filt, inp, m0, P0 = chunk(name, trials, overrides)
    small = inp.rows(np.arange(min(2, trials)))
    filt.run_chunk(small, m0[:2], P0)  # compile / load the kernel
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        filt.run_chunk(inp, m0, P0)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    wall, cpu = statistics.median(walls), statistics.median(cpus)
    steps = inp.avail.size
    line = (
        f"{name:16s} {trials:6d} trials x {inp.avail.shape[1]} steps: wall {wall:7.3f} s "
        f"({steps / wall / 1e6:6.3f} M trial-steps/s), cpu {cpu:7.3f} s "
        f"({steps / cpu / 1e6:6.3f} M trial-steps/cpu-s)"
    )
    if particles:
        ps = steps * particles(filt)
        line += f"; {ps / wall / 1e6:6.1f} M particle-steps/s, {cpu / ps * 1e9:5.1f} cpu-ns each"
    print(line, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--filters", nargs="*", default=list(ENTRIES))
    ap.add_argument("--trials", type=int, default=None, help="override every entry's count")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    register_configs()
    load_plugins()
    for name in args.filters:
        trials, overrides, particles = ENTRIES[name]
        bench(name, args.trials or trials, overrides, particles, args.repeats)


if __name__ == "__main__":
    main()
