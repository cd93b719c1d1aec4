"""`hydra/launcher=interleaved` (hydra_plugins.stbphd.interleaved_launcher): a sweep's jobs
run in turns, trial by trial, in this process (the timing experiments' launcher:
conf/experiment/timing_*.yaml select it).

A computation-time claim compares the same trial's time between jobs (filters, gamma, mass x
loss: docs/metrics.md, "Computation time"). Run job after job, a change of the machine's
state that lasts seconds -- another process on the sibling hyperthread, a frequency step --
falls on a few jobs only and decides a comparison by itself: two quick `stbphd reproduce`
runs timed the same job at 0.20 and 0.34 ms a trial (the median of its trials' fastest of
3 runs), and a gamma trend moved from -0.02 to -0.17 between them. Here every job of the
sweep is opened first (its directory, .hydra files, resume check, warm-up: nothing
compiles once a trial is timed), then chunk i of each job runs within milliseconds of the
others' chunk i, the jobs' order rotated from chunk to chunk so that none always comes
first; so a slow spell falls on every arm of the trials it lasts alike, and the paired
comparison cancels it. The jobs of one `repeat` take their turns together and the repeats
run one after another, so a trial's fastest over the repeats comes from independent runs.

Each job's numbers are the basic launcher's (a trial is a function of its inputs, whatever
runs beside it; times aside); each keeps its directory, status and resume. The trials'
outputs are kept in memory until the repeat's turns are over and written then, so no Parquet
encoding runs beside a timed trial: meant for timing sweeps (tens of trials a job), not
for 10,000-trial jobs.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from hydra.core.config_store import ConfigStore
from hydra.core.utils import JobReturn, JobStatus, configure_log, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

log = logging.getLogger("stbphd")

TARGET = "hydra_plugins.stbphd.interleaved_launcher.InterleavedLauncher"


@dataclass
class InterleavedLauncherConf:
    _target_: str = TARGET


ConfigStore.instance().store(
    group="hydra/launcher", name="interleaved", node=InterleavedLauncherConf, provider="stbphd"
)


def register() -> None:
    """Make the launcher known to Hydra (its config is stored on import): Hydra's plugin scan
    finds it in an installed wheel but not through an editable install's import hook, so
    `stbphd run` registers it by hand, which is found either way."""
    from hydra.core.plugins import Plugins

    Plugins.instance().register(InterleavedLauncher)


@dataclass
class Turns:
    """One open job in the turns: its chunks (trial numbers), and the outputs of the chunks
    run so far, in order."""

    job: object  # run.OpenJob
    pipeline: object  # pipeline.Job
    parts: list
    outputs: list = field(default_factory=list)
    error: Exception | None = None


def rotated(items: list, i: int) -> list:
    """items starting from item i mod len: turn i's order."""
    k = i % len(items) if items else 0
    return items[k:] + items[:k]


def by_repeat(turns: list[Turns]) -> list[list[Turns]]:
    """The open jobs grouped by their `repeat`, the groups in the sweep's order."""
    groups: dict[int, list[Turns]] = {}
    for t in turns:
        groups.setdefault(int(t.job.cfg.repeat), []).append(t)
    return list(groups.values())


def take_turns(group: list[Turns]) -> None:
    """Chunk i of every job of the group, for i = 0, 1, ..., the order rotated by i. A job
    that raises keeps its error (Turns.error) and takes no more turns, unless it is
    fail_fast (then the error stops the sweep), as the basic launcher's jobs do."""
    from stbphd_cli.pipeline import run_chunk
    from stbphd_cli.threads import small_dense

    with small_dense():
        for i in range(max((len(t.parts) for t in group), default=0)):
            for t in rotated([t for t in group if i < len(t.parts) and t.error is None], i):
                try:
                    t.outputs.append(run_chunk(t.pipeline, t.parts[i]))
                except Exception as e:
                    if t.job.stops_on_failure:
                        raise
                    t.error = e


class InterleavedLauncher(Launcher):
    """The basic launcher's jobs, in this process, run in turns (the module's docstring)."""

    def __init__(self) -> None:
        super().__init__()
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.config = config
        self.hydra_context = hydra_context  # the task is run.task's two halves, not task itself

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        from stbphd_cli import run

        assert self.config is not None and self.hydra_context is not None
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        log.info("Launching %d jobs here, their trials in turns", len(job_overrides))
        returns, turns = [], []
        try:
            for idx, overrides in enumerate(job_overrides, initial_job_idx):
                ret = self._open(idx, list(overrides))
                returns.append(ret)
                if ret.status == JobStatus.COMPLETED and ret.return_value is not None:
                    turns.append(ret.return_value)
                    ret.return_value = None
            for group in by_repeat(turns):
                log.info(
                    "%d jobs (repeat %s) in turns: %d trials each",
                    len(group),
                    group[0].job.cfg.repeat,
                    int(group[0].job.cfg.trials),
                )
                take_turns(group)
                for t in group:  # written before the next repeat's turns: nothing runs beside them
                    if t.error is not None:
                        run.failed(t.job, t.error)  # recorded: take_turns raised the others
                        continue
                    run.finish(t.job, lambda t=t: run.write_job(
                        t.job.cfg, t.job.out_dir, t.pipeline, t.outputs, digest=t.job.digest
                    ))  # fmt: skip
                    t.outputs = []
        finally:
            for t in turns:
                t.job.lock.release()
        return returns

    def _open(self, idx: int, overrides: list[str]) -> JobReturn:
        """Hydra's run_job of the job with run.open_task and the job's preparation (its
        directory, .hydra files and log as the basic launcher makes them); the return value
        is the job's Turns, or None if there is nothing to run (skipped, or failed)."""
        from stbphd_cli import run

        assert self.config is not None and self.hydra_context is not None
        sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, overrides)
        with open_dict(sweep_config):
            sweep_config.hydra.job.id = idx
            sweep_config.hydra.job.num = idx

        def opened(cfg: DictConfig) -> Turns | None:
            job = run.open_task(cfg)
            if job is None:
                return None
            try:
                pipeline = run.prepared(job.cfg)
            except Exception as e:
                job.lock.release()
                run.failed(job, e)  # raised, or recorded
                return None
            return Turns(job, pipeline, run.chunks(int(job.cfg.trials), int(job.cfg.chunk)))

        ret = run_job(
            hydra_context=self.hydra_context,
            task_function=opened,
            config=sweep_config,
            job_dir_key="hydra.sweep.dir",
            job_subdir_key="hydra.sweep.subdir",
        )
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        return ret
