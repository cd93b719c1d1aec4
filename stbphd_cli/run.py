"""The Hydra task: all trials of one job -> trials.parquet + summary.parquet + a summary table."""

from __future__ import annotations

import itertools
import logging
import os
import sys
import time
from collections import deque
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Iterator

import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from stbphd_cli import __version__, results, sweep
from stbphd_cli.config import SourceParams
from stbphd_cli.dynamics.point_mass import PointMassParams
from stbphd_cli.io import ParquetChunks, write_parquet
from stbphd_cli.load_file import apply_load
from stbphd_cli.lock import Busy, DirLock
from stbphd_cli.pipeline import Job, prepare, resolve, run_chunk, with_filter
from stbphd_cli.rundir import absolute_paths
from stbphd_cli.sim.dropout import stationary_loss
from stbphd_cli.threads import JOBS_ENV, cores, small_dense

if TYPE_CHECKING:
    import pandas as pd

log = logging.getLogger("stbphd")

# STB-PHD's readings of Algorithm 1 (filters/stb_phd.py): key columns of every row.
READINGS = (
    "reference",
    "reference_init",
    "compensation",
    "reweight",
    "reference_anchor",
    "reanchor_s",
)
# Wall-clock columns: the only ones that differ between two runs of the same command.
TIMING_COLUMNS = ("comp_time_s", "comp_time_per_step_us", "cog_time_s")


def job_keys(cfg: DictConfig, job: Job) -> dict:
    """The key columns of a job's rows: what the run used, read from the resolved group
    configs (never from a shorthand a group-level override can bypass). loss: the dropout
    scenario's stationary loss rate (0 for `none`, the burst channel's realised rate); gamma:
    the filter's own (NaN for a filter without one); mass: the cut's mass (the override,
    the preset, or rho0 * volume); world and the filter's prediction; STB-PHD's readings of
    Algorithm 1 ("" for other filters); oracle_reference: whether the reference started from
    the true state (reference_init: known, an oracle); repeat: which independent run of the
    same job (timing experiments: the claims pair methods within a repeat)."""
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
        "loss": stationary_loss(job.spec.dropout),
        "mass": job.mass,
        "gamma": float(fc.gamma) if "gamma" in fc else float("nan"),
        "seed": int(cfg.seed),
        "tag": cfg.tag or "",
        "knob": cfg.knob or "",
        "world": cfg.world.name,
        "prediction": str(fc.get("prediction", "force")),
        **{k: str(fc.get(k, "")) for k in READINGS},
        "extract": str(fc.get("extract", "")),
        "mass_source": str(cfg.world.mass_source),
        "oracle_reference": job.oracle_reference,
        "repeat": int(cfg.repeat),
    }


WARMED: set = set()  # the (filter, backend, world, controller) paths this process has run
# Seconds the first use of a path compiles for (`stbphd warmup` on an empty cache, the
# 2-core development machine, 2026-12-16): the kernels every run shares (draws, simulator,
# sensors, metrics), each filter's own, the closed loop's; said before compiling (announce).
SHARED_COMPILE_S = 10.0
FILTER_COMPILE_S = {
    "stb_phd": 8.0,
    "gm_phd": 7.0,
    "kf": 3.0,
    "ukf": 6.0,
    "starting_point": 3.0,
    "phd_ha": 8.0,
    "lmb": 11.0,
    "smc_phd": 14.0,
    "tpmbm": 28.0,
}
CLOSED_LOOP_COMPILE_S = 2.0
MARKERS = "stbphd-warm"  # under NUMBA_CACHE_DIR: one file per path compiled there


def warm_key(job: Job) -> tuple[str, str, str, str]:
    spec = job.spec
    return (spec.filter.name, spec.dynamics.name, spec.world.name, type(job.controller).__name__)


def _marker(key: tuple) -> Path | None:
    cache = os.environ.get("NUMBA_CACHE_DIR")
    return Path(cache, MARKERS, "-".join(key)) if cache else None


def announce(job: Job, key: tuple) -> None:
    """One line on stderr (a terminal or not) before a path's first use in this cache:
    what compiles, about how long, and that no trial's time includes it."""
    marker = _marker(key)
    if marker is None or marker.exists():
        return
    seconds = FILTER_COMPILE_S.get(key[0], 20.0)
    if not marker.parent.is_dir() or not any(marker.parent.iterdir()):
        seconds += SHARED_COMPILE_S  # nothing compiled in this cache yet
    what = f"filter={key[0]}"
    if job.closed:
        seconds += CLOSED_LOOP_COMPILE_S
        what += f", the closed loop ({key[3]})"
    print(
        f"stbphd: first use of {what} with stbphd {__version__} here: numba compiles its "
        f"kernels (~{seconds:.0f} s, once; cached in {os.environ.get('NUMBA_CACHE_DIR')}); "
        "no trial's time includes it",
        file=sys.stderr,
        flush=True,
    )


def _mark(key: tuple, seconds: float) -> None:
    marker = _marker(key)
    if marker is None or marker.exists():
        return
    try:
        marker.parent.mkdir(mode=0o700, exist_ok=True)
        marker.write_text(f"{seconds:.1f}\n")
    except OSError:  # a read-only cache: the notice is said again next time
        pass


def warm_up(job: Job, cfg: DictConfig | None = None) -> None:
    """One throw-away trial through the job's kernels before any trial is timed, so that no
    trial's time includes compiling or loading them (docs/metrics.md): on the point-mass
    open loop with the job's filter, world and sensors (the kernels the other sources and
    the closed loop share), STB-PHD with a zero KL threshold so that its compensation path
    runs too; then the closed loop, if the job has one; chunks of one and of two trials.
    Once per process for a filter,
    backend, world and controller: a sweep's later jobs skip it. The first use of a path in
    a numba cache compiles it: `announce` says so first, on stderr."""
    key = warm_key(job)
    if key in WARMED:
        return
    announce(job, key)
    t0 = time.perf_counter()
    try:
        _warm(job)
    except OSError as e:  # numba's cache write names no file: name its directory
        if e.filename is not None or e.errno is None:
            raise
        raise OSError(e.errno, os.strerror(e.errno), os.environ.get("NUMBA_CACHE_DIR")) from e
    WARMED.add(key)
    _mark(key, time.perf_counter() - t0)


def _warm(job: Job) -> None:
    """warm_up's throw-away trials."""
    spec = job.spec
    has_kl = "kl_threshold" in {f.name for f in fields(spec.filter)}
    changes = {"kl_threshold": 0.0} if has_kl else {}
    warm = replace(
        with_filter(spec, **changes),
        dynamics=PointMassParams(),
        source=SourceParams("simulator"),
        T=max(2 * spec.tau, min(spec.T, 10 * spec.tau)),
    )
    wjob = prepare(warm)
    jobs = [wjob, replace(wjob, controller=job.controller)] if job.closed else [wjob]
    # a chunk of one trial and one of two: numba compiles a kernel per array type, and a
    # broadcast input is read-only when B = 1 and a writable copy when B > 1
    for j, trials in itertools.product(jobs, ([0], [0, 1])):
        arrays = run_chunk(j, np.array(trials))
        results.score(arrays, warm.tau, warm.metrics, warm.grasp)


def chunks(n: int, size: int) -> list[np.ndarray]:
    """The trial numbers in chunks of `size`, the last one cut into a half and two quarters:
    the last chunk is scored and written after every other is computed, alone on the
    machine, so the smaller it is, the shorter that tail (a trial's numbers do not depend
    on its chunk)."""
    parts = [np.arange(i, min(n, i + size)) for i in range(0, n, size)]
    if len(parts) > 1 and parts[-1].size >= 8:
        last = parts.pop()
        parts += np.array_split(last, [last.size // 2, 3 * last.size // 4])
    return parts


# Chunks computed at once, beside the one the caller scores and writes: the chunk's truth and
# sensors run on its own thread before its filter runs on all cores, so with one chunk in
# flight a core waits while they run; with two, one chunk's truth overlaps the other's filter.
IN_FLIGHT = 2


def ahead(job: Job, parts: list[np.ndarray], pool) -> Iterator:
    """run_chunk of each part in turn, the next IN_FLIGHT computed on `pool` (an executor of
    IN_FLIGHT threads; the caller shuts it down, which waits for the chunks in flight) while
    the caller scores and writes this one (the kernels release the GIL, so one chunk's Python
    overlaps the others' compiled work): IN_FLIGHT + 1 chunks in memory at most. The first
    chunks start at once, before the caller draws them, so that the caller's own set-up (the
    Parquet file) overlaps them. A trial's numbers do not depend on the thread that runs it
    (jit.on_threads), nor its time, which is the CPU time of the threads that ran it. The
    job's set-up (factorisations, bases) is done by warm_up before, so the threads share
    nothing they write. A timing run (time_runs > 1) runs its chunks one after another, on
    the caller's thread as they are drawn, instead: its trials are timed with nothing beside
    them (on a 2-core machine the other chunk's work would share the cache and the cores)."""
    if job.spec.time_runs > 1:
        return (run_chunk(job, p) for p in parts)
    pending = deque(pool.submit(run_chunk, job, p) for p in parts[:IN_FLIGHT])
    return _in_turn(pool, job, parts, pending)


def _in_turn(pool, job: Job, parts: list[np.ndarray], pending: deque) -> Iterator:
    """ahead's chunks in order as they finish, the next one submitted as one is handed out."""
    nxt = len(pending)
    while pending:
        arrays = pending.popleft().result()
        if nxt < len(parts):
            pending.append(pool.submit(run_chunk, job, parts[nxt]))
            nxt += 1
        yield arrays


def prepared(cfg: DictConfig) -> Job:
    """The job of a resolved config, its kernels warmed up (warm_up)."""
    job = prepare(resolve(cfg))
    with small_dense():  # a trial's algebra is small: one BLAS thread (threads.py)
        warm_up(job, cfg)
    return job


def run_job(
    cfg: DictConfig, out_dir: Path, console: Console | None = None, digest: str | None = None
) -> pd.DataFrame:
    """Run cfg.trials trials and write both Parquet files into out_dir; returns the summary
    (run_summary's columns as a DataFrame)."""
    import pandas as pd

    return pd.DataFrame(run_summary(cfg, out_dir, console, digest))


def run_summary(
    cfg: DictConfig, out_dir: Path, console: Console | None = None, digest: str | None = None
) -> dict[str, np.ndarray]:
    """run_job's work, its summary as columns (B,) (what `stbphd run` prints: no pandas).
    Trials run in chunks (pipeline/chunk.py) and trials.parquet is written chunk by chunk,
    so memory stays bounded for any trial count. digest: sweep.job_hash(cfg), if the caller
    has it already."""
    from concurrent.futures import ThreadPoolExecutor

    job = prepared(cfg)
    # the first chunks start in ahead: their algebra on one BLAS thread too (small_dense)
    with small_dense(), ThreadPoolExecutor(IN_FLIGHT, thread_name_prefix="stbphd-chunk") as pool:
        outputs = ahead(job, chunks(int(cfg.trials), int(cfg.chunk)), pool)
        return write_job(cfg, out_dir, job, outputs, console, digest)


def write_job(
    cfg: DictConfig,
    out_dir: Path,
    job: Job,
    outputs: Iterable,
    console: Console | None = None,
    digest: str | None = None,
) -> dict[str, np.ndarray]:
    """Score the job's chunks (run_chunk's arrays, in trial order, computed as they are
    drawn from `outputs`) and write both Parquet files into out_dir; returns the summary's
    columns (B,)."""
    console = console or Console(stderr=True)
    config_yaml, digest = OmegaConf.to_yaml(cfg, resolve=True), digest or sweep.job_hash(cfg)
    keys = job_keys(cfg, job)
    spec = job.spec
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
        small_dense(),
    ):
        task = bar.add_task(f"{cfg.filter.name} trials", total=int(cfg.trials))
        for arrays in outputs:
            summary, per_step = results.score(arrays, spec.tau, spec.metrics, spec.grasp)
            steps.write(results.step_columns(arrays, per_step))
            summaries.append(results.summary_columns(keys, arrays, summary))
            bar.advance(task, arrays.size)
    columns = {k: np.concatenate([s[k] for s in summaries]) for k in summaries[0]}
    write_parquet(columns, out_dir / "summary.parquet", config_yaml, digest)
    return columns


@dataclass
class OpenJob:
    """A Hydra job whose directory is locked and whose trials are still to run (open_task):
    its config (paths absolute, load applied), directory, overrides and config hash."""

    cfg: DictConfig
    out_dir: Path
    overrides: list[str]
    multirun: bool
    digest: str
    lock: DirLock

    @property
    def stops_on_failure(self) -> bool:
        """Whether a failure is raised (a single run, or a sweep with fail_fast) rather than
        recorded while the sweep goes on."""
        return not self.multirun or bool(self.cfg.fail_fast)


def task(cfg: DictConfig) -> None:
    """One Hydra job. In a multirun: skip it if already complete (unless force), report
    progress, and record a failure without stopping the sweep (unless fail_fast)."""
    job = open_task(cfg)
    if job is None:
        return
    try:
        finish(job, lambda: run_summary(job.cfg, job.out_dir, Console(stderr=True), job.digest))
    finally:
        job.lock.release()


def open_task(cfg: DictConfig) -> OpenJob | None:
    """The first half of `task`, in the Hydra job's context: the job's directory locked and
    cleaned of an interrupted run's files; None when there is nothing to run (a multirun's
    job that is complete, or that another sweep is running). The caller runs it (finish)
    and releases the lock."""
    hc = HydraConfig.get()
    if hc.job.chdir:  # the job runs in its directory: the user's paths are the launch's
        cfg = absolute_paths(cfg, hc.runtime.cwd)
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
        return None
    try:
        if sweep.clean_temp(out_dir):
            log.info("removed temporary files of an earlier, interrupted run of this job")
        digest = sweep.job_hash(cfg)
        if multirun:
            log.info(sweep.progress_line(out_dir.parent, hc.job.num, overrides))
            if not cfg.force and sweep.is_complete(out_dir, digest):
                sweep.write_status(out_dir, "skipped", overrides)
                log.info("skipped: %s is complete (force=true re-runs it)", out_dir)
                lock.release()
                return None
    except BaseException:
        lock.release()
        raise
    return OpenJob(cfg, out_dir, overrides, multirun, digest, lock)


def finish(job: OpenJob, compute: Callable[[], dict[str, np.ndarray]]) -> None:
    """Run compute() (the job's trials, written: run_summary or write_job) and say how it went:
    its status and summary table; a failure is raised or recorded (failed)."""
    try:
        columns = compute()
    except Exception as e:
        failed(job, e)
        return
    if job.multirun:
        sweep.write_status(job.out_dir, "ran", job.overrides)
    from stbphd_cli.report.console import summary_table

    Console(stderr=True).print(summary_table(columns))
    log.info("wrote %s and %s", job.out_dir / "trials.parquet", job.out_dir / "summary.parquet")


def failed(job: OpenJob, e: Exception) -> None:
    """A job's failure: raised if it stops the run (OpenJob.stops_on_failure; call it in the
    `except` block), else recorded in the job's status and the log, the sweep going on."""
    if job.stops_on_failure:
        raise e
    sweep.write_status(job.out_dir, "failed", job.overrides, f"{type(e).__name__}: {e}")
    log.error("job failed (%s): %s: %s", " ".join(job.overrides), type(e).__name__, e)
