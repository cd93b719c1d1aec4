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

from stbphd_cli import engine, results, sweep
from stbphd_cli.config import SourceParams
from stbphd_cli.dynamics.point_mass import PointMassParams
from stbphd_cli.identify import apply_load
from stbphd_cli.io import ParquetChunks, write_parquet
from stbphd_cli.lock import Busy, DirLock
from stbphd_cli.report.console import summary_table
from stbphd_cli.sim.controller import ControllerParams
from stbphd_cli.sim.dropout import stationary_loss
from stbphd_cli.sim.meat import mass_and_volume
from stbphd_cli.threads import JOBS_ENV, cores, small_dense
from stbphd_cli.trial import TrialSpec, resolve, run_trial, trial_arrays

log = logging.getLogger("stbphd")

# STB-PHD's readings of Algorithm 1 (filters/stb_phd.py): key columns of every row.
READINGS = ("reference", "reference_init", "compensation", "reweight")
# Wall-clock columns: the only ones that differ between two runs of the same command.
TIMING_COLUMNS = ("comp_time_s", "comp_time_per_step_us", "cog_time_s")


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


def warm_up(spec: TrialSpec, job=None) -> None:
    """One throw-away trial of the job's filter, scored: it loads the compiled kernels, so
    that no timed trial includes JIT loading. It runs on the cheap point-mass simulator
    whatever the job's dynamics or source (the filter's kernels are the same), with a zero
    KL threshold so that STB-PHD's compensation path runs too; through the engine when the
    job uses it. On a cold cache the engine's filter compiles in a second process
    (engine.compile_filter) while this one compiles the simulator and the metrics."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    cold = bool(cache) and not any(Path(cache).rglob("*.nbi"))
    if cold:
        log.info("first use of this version: numba compiles the kernels (~12 s, cached after)")
    if job is not None:
        first = np.array([0])
        if cold:
            helper = engine.compile_filter_elsewhere(spec)
            results.score(
                engine.run_chunk(job, first, engine.no_filter), spec.tau, spec.metrics, spec.grasp
            )
            helper.wait()
        results.score(engine.run_chunk(job, first), spec.tau, spec.metrics, spec.grasp)
        return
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


def choose_engine(cfg: DictConfig, spec: TrialSpec):
    """The engine's Job if this job runs batched (engine=auto where it applies, or
    engine=batched, which refuses a job it cannot run), else None."""
    why = engine.supports(spec)
    if cfg.engine == "per_trial":
        return None
    if why is not None:
        if cfg.engine == "batched":
            raise ValueError(f"engine=batched cannot run this job: {why}")
        log.info("trial by trial: %s", why)
        return None
    return engine.prepare(spec)


def chunks(n: int, size: int, job) -> list[np.ndarray]:
    """The trial numbers in chunks: of `size` for the engine, of one trial otherwise."""
    step = size if job is not None else 1
    return [np.arange(i, min(n, i + step)) for i in range(0, n, step)]


def run_job(cfg: DictConfig, out_dir: Path, console: Console | None = None) -> pd.DataFrame:
    """Run cfg.trials trials and write both Parquet files into out_dir; returns the summary.
    Trials run in chunks (batched, or one by one) and trials.parquet is written chunk by
    chunk, so memory stays bounded for any trial count."""
    console = console or Console(stderr=True)
    config_yaml, digest = OmegaConf.to_yaml(cfg, resolve=True), sweep.job_hash(cfg)
    spec = resolve(cfg)
    job = choose_engine(cfg, spec)
    warm_up(spec, job)
    keys = job_keys(cfg, 0)
    tau = float(spec.tau)
    summaries = []
    with (
        Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
            disable=not cfg.progress,
            transient=True,
        ) as bar,
        ParquetChunks(out_dir / "trials.parquet", config_yaml, digest) as steps,
        small_dense(),  # a trial's algebra is small: one BLAS thread (threads.py)
    ):
        task = bar.add_task(f"{cfg.filter.name} trials", total=int(cfg.trials))
        for trials in chunks(int(cfg.trials), int(cfg.chunk), job):
            if job is not None:
                arrays = engine.run_chunk(job, trials)
            else:
                arrays = results.concat([trial_arrays(spec, int(t))[0] for t in trials])
            summary, per_step = results.score(arrays, tau, spec.metrics, spec.grasp)
            steps.write(pd.DataFrame(results.step_columns(arrays, per_step)))
            summaries.append(pd.DataFrame(results.summary_columns(keys, arrays, summary)))
            bar.advance(task, len(trials))
        summary_df = pd.concat(summaries, ignore_index=True)
    write_parquet(summary_df, out_dir / "summary.parquet", config_yaml, digest)
    return summary_df


def task(cfg: DictConfig) -> None:
    """One Hydra job. In a multirun: skip it if already complete (unless force), report
    progress, and record a failure without stopping the sweep (unless fail_fast)."""
    hc = HydraConfig.get()
    cfg = apply_load(cfg)
    out_dir = Path(hc.runtime.output_dir)
    overrides = list(hc.overrides.task)
    multirun = hc.mode == RunMode.MULTIRUN
    n_jobs = hc.launcher.get("n_jobs") if multirun else None
    if isinstance(n_jobs, int):  # a parallel launcher's worker: its share of the cores
        os.environ[JOBS_ENV] = str(n_jobs if n_jobs > 0 else cores())
    lock = DirLock(out_dir)
    try:  # a single run holds it already (cli.run_once: re-entrant)
        lock.acquire()
    except Busy as e:
        if not multirun:
            raise
        log.info("skipped: %s (another sweep is running this job)", e)
        return
    try:
        _task(cfg, hc, out_dir, overrides, multirun)
    finally:
        lock.release()


def _task(cfg: DictConfig, hc, out_dir: Path, overrides: list[str], multirun: bool) -> None:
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
    console.print(summary_table(df))
    log.info("wrote %s and %s", out_dir / "trials.parquet", out_dir / "summary.parquet")
