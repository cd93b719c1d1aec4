"""Benchmark every registered filter on one measurement stream, and our GM-PHD / STB-PHD
against Stone Soup's GM-PHD measured in the same run.

Prints a Markdown table: median filter time per step on a loss-free stream (of --repeats runs
of the whole 100-step stream, timed round-robin across the filters; kernels warmed up first),
without clutter and with 3 clutter points per scan. Targets (issue 4): ours <= 1/50 of Stone
Soup's time without clutter, <= 1/20 with.

    .venv/bin/python scripts/bench_filters.py [--repeats 7]
Stone Soup comes from the test-only extra: pip install -e '.[crosscheck]'.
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
from stbphd_cli.pipeline.single import trial_inputs
from stbphd_cli.registry import FILTERS


def stream(clutter: float, name: str):
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose(
            "config", overrides=[f"filter={name}", f"sensor.clutter_rate={clutter}", "loss=0"]
        )
    i = trial_inputs(cfg, 0)
    return cfg, i.filt, i.model, i.meas, i.m0, i.P0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    register_configs()
    try:
        from stbphd_cli.crosscheck import stonesoup_gm_phd
    except ImportError:
        stonesoup_gm_phd = None
    results: dict[str, dict[float, float]] = {}
    for clutter in (0.0, 3.0):
        runs = {}
        for name in FILTERS.names():
            cfg, filt, model, meas, m0, P0 = stream(clutter, name)
            runs[name] = (
                lambda f=filt, mo=model, me=meas, a=m0, b=P0: run_filter(f, mo, me, a, b),
                meas.available.size,
            )
        if stonesoup_gm_phd is not None:
            cfg, filt, model, meas, m0, P0 = stream(clutter, "gm_phd")
            runs["stonesoup_gm_phd"] = (
                lambda f=filt, mo=model, me=meas, a=m0, b=P0: stonesoup_gm_phd(
                    mo,
                    me,
                    a,
                    b,
                    f.p_detect,
                    f.kappa,
                    f.merge_threshold,
                    f.max_components,
                    f.prune_threshold,
                ),
                meas.available.size,
            )
        for fn, _ in runs.values():
            fn()
        # Round-robin: every filter (and Stone Soup) is timed once per round, so a change of
        # the machine's load during the run hits all of them alike.
        times: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(args.repeats):
            for name, (fn, n) in runs.items():
                t0 = time.perf_counter()
                fn()
                times[name].append((time.perf_counter() - t0) / n * 1e6)
        for name, ts in times.items():
            results.setdefault(name, {})[clutter] = statistics.median(ts)
    ss = results.get("stonesoup_gm_phd")
    print(f"median time per step, us ({args.repeats} repeats of a 100-step stream)\n")
    print("| filter | no clutter | 3 clutter/scan | Stone Soup / ours, no clutter | with clutter |")
    print("|---|---|---|---|---|")
    for name, r in results.items():
        ratio = ("", "")
        if ss and name in ("gm_phd", "stb_phd"):
            ratio = (f"{ss[0.0] / r[0.0]:.0f}x", f"{ss[3.0] / r[3.0]:.0f}x")
        print(f"| {name} | {r[0.0]:.1f} | {r[3.0]:.1f} | {ratio[0]} | {ratio[1]} |")


if __name__ == "__main__":
    with threadpool_limits(1):
        main()
