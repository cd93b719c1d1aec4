"""The Hydra task: all trials of one job -> trials.parquet + summary.parquet + a summary table."""

from __future__ import annotations

import dataclasses
import logging
import os
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from stbphd_cli import sweep
from stbphd_cli.config import SourceParams
from stbphd_cli.dynamics.point_mass import PointMassParams
from stbphd_cli.io import write_parquet
from stbphd_cli.sim.controller import ControllerParams
from stbphd_cli.sim.dropout import stationary_loss
from stbphd_cli.sim.meat import mass_and_volume
from stbphd_cli.trial import TrialSpec, resolve, run_trial

log = logging.getLogger("stbphd")

# STB-PHD's readings of Algorithm 1 (filters/stb_phd.py): key columns of every row.
READINGS = ("reference", "reference_init", "compensation", "reweight")
# Wall-clock columns: the only ones that differ between two runs of the same command.
TIMING_COLUMNS = ("comp_time_s", "comp_time_per_step_us", "cog_time_s")
SHOWN = (
    ("ospa_pct", "OSPA %"),
    ("atcd_pct", "ATCD %"),
    ("mean_error_cm", "d̄ cm"),
    ("rmse_cm", "RMSE cm"),
    ("track_loss", "loss frac"),
    ("nees", "NEES"),
    ("compensated_fraction", "comp frac"),
    ("comp_time_s", "time s"),
    ("tc_time_s", "TC time s"),
    ("success", "success"),
    ("peak_moment_nm", "peak moment N m"),
)


def job_keys(cfg: DictConfig, trial: int) -> dict:
    """The key columns of a trial's rows: what the run used, read from the resolved group
    configs (never from a shorthand a group-level override can bypass). loss: the dropout
    scenario's stationary loss rate (0 for `none`); gamma: the filter's own (NaN for a filter
    without one); mass: the cut's mass (the override, the preset, or rho0 * volume); world
    and the filter's prediction; STB-PHD's readings of Algorithm 1 ("" for other filters)."""
    fc = cfg.filter
    return {
        "filter": fc.name,
        "family": fc.get("family", fc.name),
        "source": cfg.source.name if cfg.source.name == "simulator" else str(cfg.recording.path),
        "dynamics": cfg.dynamics.name,
        "meat": cfg.meat.name,
        "dropout": cfg.dropout.name,
        "sensor": cfg.sensor.name,
        "controller": cfg.controller.name,
        "loss": stationary_loss(cfg.dropout),
        "mass": mass_and_volume(cfg.meat)[0],
        "gamma": float(fc.gamma) if "gamma" in fc else float("nan"),
        "seed": int(cfg.seed),
        "trial": trial,
        "tag": cfg.tag or "",
        "knob": cfg.knob or "",
        "world": cfg.world.name,
        "prediction": str(fc.get("prediction", "force")),
        **{k: str(fc.get(k, "")) for k in READINGS},
    }


def step_frame(trial: int, truth, meas, trace, per_step: dict[str, np.ndarray]) -> pd.DataFrame:
    """One row per step of one trial; positions in metres, force in N."""
    n = meas.available.size
    cols: dict[str, np.ndarray] = {
        "trial": np.full(n, trial),
        "step": np.arange(1, n + 1),
        "t": truth.t[1:],
    }
    first_obs = meas.obs[:, 0, :]
    for name, arr, unit in (
        ("true", truth.cog[1:], "m"),
        ("ref", trace.ref, "m"),
        ("obs", first_obs, "m"),
        ("est", trace.first, "m"),
        ("grip", truth.grip[1:], "m"),
        ("force", meas.force, "n"),
        ("force_true", truth.force, "n"),
        ("torque", meas.torque, "nm"),
    ):
        for i, ax in enumerate("xyz"):
            cols[f"{name}_{ax}_{unit}"] = arr[:, i]
    cols.update(
        {
            "n_obs": meas.n_obs,
            "n_est": trace.n_est,
            "available": meas.available,
            "detected": meas.detected,
            "kl": trace.kl,
            "compensated": trace.compensated,
            "cov_trace_m2": np.trace(trace.est_cov, axis1=1, axis2=2),
            **per_step,
        }
    )
    return pd.DataFrame(cols)


def warm_up(spec: TrialSpec) -> None:
    """One throw-away trial of the job's filter: it loads the compiled kernels, so that no
    timed trial includes JIT loading. It runs on the cheap point-mass simulator whatever the
    job's dynamics or source (the filter's kernels are the same), with a zero KL threshold so
    that STB-PHD's compensation path runs too."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if cache and not any(Path(cache).rglob("*.nbi")):
        log.info(
            "first use of this version: numba compiles the filter kernels (~1-2 min, cached after)"
        )
    filt = spec.filter
    if hasattr(filt, "kl_threshold"):
        filt = dataclasses.replace(filt, kl_threshold=0.0)
    run_trial(
        dataclasses.replace(
            spec,
            dynamics=PointMassParams(),
            source=SourceParams("simulator"),
            controller=ControllerParams(name="none"),
            filter=filt,
        ),
        0,
    )


def run_job(cfg: DictConfig, out_dir: Path, console: Console | None = None) -> pd.DataFrame:
    """Run cfg.trials trials and write both Parquet files into out_dir; returns the summary."""
    console = console or Console(stderr=True)
    config_yaml, digest = OmegaConf.to_yaml(cfg, resolve=True), sweep.job_hash(cfg)
    steps, rows = [], []
    spec = resolve(cfg)
    warm_up(spec)
    keys = job_keys(cfg, 0)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        disable=not cfg.progress,
        transient=True,
    ) as bar:
        task = bar.add_task(f"{cfg.filter.name} trials", total=int(cfg.trials))
        for trial in range(int(cfg.trials)):
            truth, meas, trace, summary, per_step = run_trial(spec, trial)
            steps.append(step_frame(trial, truth, meas, trace, per_step))
            rows.append({**keys, "trial": trial, **summary})
            bar.advance(task)
    summary_df = pd.DataFrame(rows)
    write_parquet(
        pd.concat(steps, ignore_index=True), out_dir / "trials.parquet", config_yaml, digest
    )
    write_parquet(summary_df, out_dir / "summary.parquet", config_yaml, digest)
    return summary_df


def summary_table(df: pd.DataFrame, title: str) -> Table:
    table = Table(title=title)
    table.add_column("metric")
    table.add_column(f"mean ± std (N={len(df)})", justify="right")
    for col, label in SHOWN:
        v = df[col].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            table.add_row(label, f"{v.mean():.4g} ± {v.std(ddof=1) if v.size > 1 else 0:.2g}")
        else:
            table.add_row(label, "n/a (no ground truth)" if not df["has_truth"].any() else "n/a")
    return table


def task(cfg: DictConfig) -> None:
    """One Hydra job. In a multirun: skip it if already complete (unless force), report
    progress, and record a failure without stopping the sweep (unless fail_fast)."""
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    overrides = list(hc.overrides.task)
    multirun = hc.mode == RunMode.MULTIRUN
    console = Console(stderr=True)
    if sweep.clean_temp(out_dir):
        log.info("removed temporary files of an earlier, interrupted run of this job")
    if multirun:
        log.info(sweep.progress_line(out_dir.parent, hc.job.num, overrides))
        if not cfg.force and sweep.is_complete(out_dir, sweep.job_hash(cfg)):
            sweep.write_status(out_dir, "skipped", overrides)
            log.info("skipped: %s is complete (force=true re-runs it)", out_dir)
            return
    try:
        df = run_job(cfg, out_dir, console)
    except Exception as e:
        if not multirun or cfg.fail_fast:
            raise
        sweep.write_status(out_dir, "failed", overrides, f"{type(e).__name__}: {e}")
        log.error("job failed (%s): %s: %s", " ".join(overrides), type(e).__name__, e)
        return
    if multirun:
        sweep.write_status(out_dir, "ran", overrides)
    keys = job_keys(cfg, 0)
    title = f"{keys['filter']} · {keys['meat']} · loss={keys['loss']:g} · gamma={keys['gamma']:g}"
    console.print(summary_table(df, title))
    log.info("wrote %s and %s", out_dir / "trials.parquet", out_dir / "summary.parquet")
