"""Benchmark the filters' compiled chunk kernels (issue 24: each >= 0.2 M trial-steps/s).

Per filter: B real measurement streams of the default job (5 % loss, no clutter unless
--clutter), drawn by the batched engine, then the filter's chunk kernel alone over them
(`run_chunk`, on the job's threads), kernels warmed first. Prints a Markdown table of
medians over --repeats runs: wall time, CPU time (time.process_time: the machine is shared,
so wall time alone may show another process's load) and trial-steps per second of wall time.

    .venv/bin/python scripts/bench_kernels.py [--trials 2000] [--repeats 5] [--clutter 0]
        [--filters lmb,gm_phd]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

FILTERS = ("gm_phd", "stb_phd", "kf", "lmb")  # one entry per filter with a chunk kernel
TARGET = 2e5  # trial-steps/s


def compose(*overrides: str):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from stbphd_cli.cli import config_dir
    from stbphd_cli.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        return hydra_compose("config", overrides=list(overrides))


def streams(name: str, B: int, clutter: float):
    """The job's engine, its filter and the chunk inputs of B trials' measurements."""
    from stbphd_cli import engine
    from stbphd_cli.filters.compiled import ChunkInputs
    from stbphd_cli.streams import control_input
    from stbphd_cli.trial import resolve

    job = engine.prepare(resolve(compose(f"filter={name}", f"sensor.clutter_rate={clutter}")))
    got = []

    def capture(job, meas, m0, fmass):
        got.append((meas, m0, fmass))
        return engine.no_filter(job, meas, m0, fmass)

    engine.run_chunk(job, np.arange(B), capture)
    meas, m0, fmass = got[0]
    u = control_input(meas.force, fmass[:, None, None])
    noise = engine.noise_per_trial(job, fmass)
    inp = ChunkInputs(u, meas.available, meas.obs, meas.off, noise, np.zeros(B, dtype=np.uint64))
    return job, inp, m0


def measure(name: str, B: int, clutter: float, repeats: int) -> tuple[float, float, int]:
    """Median wall and CPU seconds of the kernel over the B streams, and the trial-steps."""
    from stbphd_cli.filters import ChunkFilter

    job, inp, m0 = streams(name, B, clutter)
    if not isinstance(job.filt, ChunkFilter):
        raise SystemExit(f"filter={name} has no chunk kernel")
    job.filt.run_chunk(inp, m0, job.P0, slots=4)  # warm (compile or load the cache)
    walls, cpus = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        job.filt.run_chunk(inp, m0, job.P0, slots=4)
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), inp.avail.size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--clutter", type=float, default=0.0, help="clutter points a scan")
    ap.add_argument("--filters", default=",".join(FILTERS))
    args = ap.parse_args()
    print(f"{args.trials} trials, clutter {args.clutter}, median of {args.repeats} runs\n")
    print("| filter | trial-steps | wall s | CPU s | trial-steps/s (wall) | >= 0.2 M |")
    print("|---|---|---|---|---|---|")
    for name in args.filters.split(","):
        wall, cpu, n = measure(name, args.trials, args.clutter, args.repeats)
        rate = n / wall
        ok = "yes" if rate >= TARGET else "no"
        print(f"| {name} | {n} | {wall:.3f} | {cpu:.3f} | {rate / 1e6:.3f} M | {ok} |")


if __name__ == "__main__":
    main()
