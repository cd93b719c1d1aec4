"""The figures of docs/method.md §4a and §6 (issue 25), from runs: what each world knob does
alone on the ideal world (paired against the ideal world over the same trials), what the
paper world does, and the sensitivity of the main verdict (STB-PHD against LMB on OSPA, the
paper's Table 4 claim) over mass_source x force_uncertainty x extract in world=paper.

    .venv/bin/python scripts/world_effects.py [--trials 100] [--filter gm_phd]
        [--part knobs|verdict|all]

Each job runs in-process through the pipeline (one chunk of --trials trials). Paired
differences are per trial (the trials share their true trajectory: the same (seed, trial));
an effect is the 20 % trimmed mean of the differences with its 95 % percentile-bootstrap
interval (report/stats.py, as the claims use). Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import glob
import os
import time

import numpy as np
import yaml
from hydra import compose, initialize_config_dir

from stbphd_cli import pipeline, results
from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs, validate
from stbphd_cli.report.stats import trimmed

METRICS = ("ospa_pct", "mean_error_cm")


def scores(trials: int, *overrides: str) -> dict[str, np.ndarray]:
    """Per-trial OSPA % and d-bar cm of one job (a chunk of `trials`)."""
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose("config", overrides=[*overrides, f"trials={trials}", "progress=false"])
    validate(cfg)
    spec = pipeline.resolve(cfg)
    job = pipeline.prepare(spec)
    a = pipeline.run_chunk(job, np.arange(trials))
    summary, _ = results.score(a, spec.tau, spec.metrics, spec.grasp)
    out = {m: np.asarray(summary[m], dtype=float) for m in METRICS}
    if "world_camera_bias_cm" in a.columns:
        out["camera_bias_cm"] = np.asarray(a.columns["world_camera_bias_cm"], dtype=float)
    return out


def effect(d: np.ndarray) -> str:
    t = trimmed(d)
    lo, hi = t.interval(0.05)
    return f"{t.effect:+.2f} [{lo:+.2f}, {hi:+.2f}]"


def knob_overrides(path: str) -> list[str]:
    """A conf/mismatch preset as command-line overrides (its groups' keys)."""
    doc = yaml.safe_load(open(path))
    return [
        f"{g}.{k}={'null' if v is None else v}"
        for g, kv in doc.items()
        if isinstance(kv, dict)
        for k, v in kv.items()
    ]


def knobs(trials: int, filt: str) -> None:
    base = scores(trials, f"filter={filt}")
    print(f"\n## Each knob alone on the ideal world ({filt}, N = {trials} paired trials)\n")
    ospa, dbar = np.mean(base["ospa_pct"]), np.mean(base["mean_error_cm"])
    print(f"ideal world: OSPA {ospa:.1f} %, d̄ {dbar:.3f} cm\n")
    print("| knob | OSPA % | ΔOSPA points vs ideal | d̄ cm | Δd̄ cm vs ideal |")
    print("|---|---|---|---|---|")
    presets = sorted(glob.glob(os.path.join(config_dir(), "mismatch", "*.yaml")))
    for p in presets:
        name = os.path.basename(p)[:-5]
        if name == "none" or name.startswith("pair_"):
            continue
        doc = yaml.safe_load(open(p))
        s = scores(trials, f"filter={filt}", *knob_overrides(p))
        print(
            f"| `{doc['knob']}` | {np.mean(s['ospa_pct']):.1f} | "
            f"{effect(s['ospa_pct'] - base['ospa_pct'])} | {np.mean(s['mean_error_cm']):.3f} | "
            f"{effect(s['mean_error_cm'] - base['mean_error_cm'])} |"
        )
    s = scores(trials, f"filter={filt}", "world=paper")
    print(
        f"| **world=paper** (all) | {np.mean(s['ospa_pct']):.1f} | "
        f"{effect(s['ospa_pct'] - base['ospa_pct'])} | {np.mean(s['mean_error_cm']):.3f} | "
        f"{effect(s['mean_error_cm'] - base['mean_error_cm'])} |"
    )
    if "camera_bias_cm" in s:
        cb = s["camera_bias_cm"]
        print(f"\nworld=paper camera bias (world_camera_bias_cm): mean {cb.mean():.2f} cm, "
              f"range {cb.min():.2f}-{cb.max():.2f} cm")  # fmt: skip


def verdict(trials: int) -> None:
    print(f"\n## STB-PHD − LMB OSPA in world=paper (N = {trials} paired trials)\n")
    print("| mass_source | force_uncertainty | extract | STB-PHD OSPA % | LMB OSPA % | "
          "STB-PHD − LMB, points [95 %] |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for src in ("ft", "scale", "volume"):
        for fu in ("datasheet", "none"):
            for ex in ("max_weight", "threshold"):
                common = ("world=paper", f"world.mass_source={src}",
                          f"filter.force_uncertainty={fu}")  # fmt: skip
                s = scores(trials, "filter=stb_phd", *common, f"filter.extract={ex}")
                lmb = scores(trials, "filter=lmb", *common)
                d = s["ospa_pct"] - lmb["ospa_pct"]
                print(
                    f"| {src} | {fu} | {ex} | {np.mean(s['ospa_pct']):.1f} | "
                    f"{np.mean(lmb['ospa_pct']):.1f} | {effect(d)} |"
                )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--filter", default="gm_phd")
    ap.add_argument("--part", choices=("knobs", "verdict", "all"), default="all")
    args = ap.parse_args()
    register_configs()
    t0 = time.perf_counter()
    print(f"# World effects ({time.strftime('%Y-%m-%d')}, seed 0)")
    if args.part in ("knobs", "all"):
        knobs(args.trials, args.filter)
    if args.part in ("verdict", "all"):
        verdict(args.trials)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
