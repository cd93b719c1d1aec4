"""What the world knobs cost: the simulator and the sensors of a trial (truth, world draws,
the F/T chain, the camera, detection) in world=paper against world=ideal, beside the whole
default trial, median of --repeats runs of --trials trials each, interleaved so that a change
of machine load hits both alike. Target (issue 14): the knobs cost <= 20 % of a default
trial's time.

    .venv/bin/python scripts/bench_world.py [--trials 50] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from hydra import compose, initialize_config_dir

from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.scenario import simulate, trial_rngs
from stbphd_cli.sim.sensors import sense
from stbphd_cli.trial import resolve, run_trial


def spec_of(*overrides: str):
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        return resolve(compose("config", overrides=list(overrides)))


def sim_and_sense(spec, trials: int) -> float:
    """Seconds per trial of simulate + draw_world + sense."""
    n = int(round(spec.T / spec.tau))
    t0 = time.perf_counter()
    for i in range(trials):
        rngs = trial_rngs(0, i)
        ideal = worlds.is_ideal(spec.world)
        draws = None if ideal else worlds.draw_world(spec.world, n, spec.tau, rngs["world"])
        truth = simulate(spec, rngs)
        sense(truth, spec.sensor, spec.dropout, rngs, spec.world, draws, spec.tau)
    return (time.perf_counter() - t0) / trials


def whole_trial(spec, trials: int) -> float:
    t0 = time.perf_counter()
    for i in range(trials):
        run_trial(spec, i)
    return (time.perf_counter() - t0) / trials


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    register_configs()
    ideal, paper = spec_of(), spec_of("world=paper")
    run_trial(ideal, 0)
    run_trial(paper, 0)  # warm: compiled kernels, scipy.signal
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
