"""`stbphd run`: trials of a filter on simulated grasps or a recording (a Hydra app: -m,
--cfg job, --help, --info, -sc).

Before Hydra creates any run directory, `run` composes the config of every job of the
sweep and checks its ranges (config.validate); any problem is one line on stderr and exit
code 2.
"""

from __future__ import annotations

import os
import re
import sys

from stbphd_cli.commands import config_dir, fail, one_line
from stbphd_cli.run import task  # the job, and with it what every run needs (startup.py)
from stbphd_cli.sweep import FAILED, TOTAL_ENV

UNKNOWN = re.compile(r"Could not override '([^']+)'")


def config_keys() -> list[str]:
    """Every dotted key of the default config (and of each group's options' keys)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    if GlobalHydra.instance().is_initialized():
        cfg = compose("config")
    else:
        with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
            cfg = compose("config")
    cfg = OmegaConf.to_container(cfg, resolve=False)

    def walk(node, prefix):
        for k, v in node.items():
            key = f"{prefix}{k}"
            yield key
            if isinstance(v, dict):
                yield from walk(v, key + ".")

    return sorted(set(walk(cfg, "")))


def _one_line(e: BaseException) -> str:
    """The exception as one line; an unknown key as what the user expects: the closest keys
    (difflib), and how to list them all."""
    m = UNKNOWN.search(str(e))
    if not m:
        return one_line(e)
    import difflib

    key = m.group(1)
    try:
        near = difflib.get_close_matches(key, config_keys(), n=3, cutoff=0.6)
    except Exception:  # noqa: BLE001 -- the suggestion is a courtesy
        near = []
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    return f"{key}: no such option{hint} (stbphd run --cfg job lists them)"


def job_overrides(overrides: list[str], multirun: bool) -> list[list[str]]:
    """The override lists of every job Hydra would launch (the basic sweeper's expansion of
    hydra.sweeper.params and the command-line sweeps, in the same order)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from stbphd_cli.commands.composition import compose_job

    parser = OverridesParser.create()
    parsed = parser.parse_overrides(overrides)
    if not multirun:
        return [overrides]
    fixed = [o.input_line for o in parsed if not o.is_sweep_override()]
    base = compose_job(fixed, return_hydra_config=True)
    params = base.hydra.sweeper.get("params") or {}
    lines = [f"{k}={v}" for k, v in params.items()] + list(overrides)
    return BasicSweeper.split_arguments(parser.parse_overrides(lines), None)[0]


def covering(jobs: list[list[str]]) -> list[list[str]]:
    """The jobs, in order, that each bring an override value no earlier kept job had: every
    value of every swept key is composed and validated at least once, in about the sum of
    the keys' value counts rather than their product (composition costs ~0.15 s a job; a
    combination of individually valid values that is invalid fails as that job)."""
    seen: set[str] = set()
    kept = []
    for job in jobs:
        if not kept or not seen.issuperset(job):  # the first always (it may be [])
            kept.append(job)
            seen.update(job)
    return kept


def added_keys(overrides: list[str]) -> str | None:
    """`+key=value` / `++key=value` add keys the schema does not have (a typo the run
    would ignore, and a changed config hash): refused unless they are Hydra's own."""
    for o in overrides:
        key = o.lstrip("+").split("=", 1)[0]
        if o.startswith("+") and not key.startswith("hydra"):
            return (
                f"{o}: adds a key the config does not have; set an existing one without the "
                "+ (stbphd run --cfg job lists them)"
            )
    return None


def refused_overrides(overrides: list[str]) -> str | None:
    """What the command line may not do, before Hydra sees it: keys added with +, code
    named by an override (guard.py), a launcher whose extra is not installed."""
    from stbphd_cli import guard

    return guard.overrides(overrides) or added_keys(overrides) or guard.launcher_extra(overrides)


def job_costs(cfgs: list, jobs: int | None = None) -> str | None:
    """The preflight of the jobs' time and memory (preflight.py; `cfgs` stand for `jobs`
    jobs): the refusal, or None; the estimate of a long run is said on stderr."""
    from stbphd_cli import preflight as costs

    problem, note = costs.check(cfgs, jobs)
    if note:
        print(note, file=sys.stderr, flush=True)
    return problem


def sweep_dir_problem(hydra_cfg, jobs: list[list[str]]) -> str | None:
    """A sweep directory that cannot be one, or that holds another sweep's jobs (unless
    force=true: every job is composed then, to know its config hash); and a composed
    config that names code (guard.composed)."""
    from omegaconf import OmegaConf

    from stbphd_cli import guard, rundir
    from stbphd_cli.commands.composition import compose_job

    d = hydra_cfg.hydra.sweep.dir
    problem = guard.composed(hydra_cfg) or rundir.unusable("hydra.sweep.dir", d)
    if problem or hydra_cfg.force or not rundir.has_outputs(d):
        return problem
    cfgs = [compose_job(job) for job in jobs]
    if any(c.force for c in cfgs):
        return None
    subdir = OmegaConf.to_container(hydra_cfg.hydra.sweep, resolve=False).get("subdir")
    hashes = [rundir.task_hash(c, bool(hydra_cfg.hydra.job.chdir)) for c in cfgs]
    return rundir.foreign_jobs(d, hashes, numbered=subdir == "${hydra.job.num}")


def _missing(e) -> str:
    """A MissingConfigException as one line: the unknown option and the available ones."""
    group = os.path.dirname(e.missing_cfg_file or "")
    name = os.path.basename(e.missing_cfg_file or "")
    if group and e.options:
        return f"{group}={name}: unknown option; available: {', '.join(sorted(e.options))}"
    return _one_line(e)


def check_job(cfg) -> str | None:
    """What config.validate cannot see without the code (the one line, or None): a load
    file, and the run's recording, if it has one:
    a bad file raises RecordingError (a ValueError) naming its problem before any output
    is written."""
    if cfg.get("load"):
        from stbphd_cli.load_file import apply_load

        cfg = apply_load(cfg.copy())  # a bad load file raises ValueError, one line
    if cfg.source.name == "recording":
        from stbphd_cli.recordings.readers import load
        from stbphd_cli.sim.meat import mass_and_volume

        load(
            cfg.recording,
            float(cfg.tau),
            None if cfg.mass == "auto" else mass_and_volume(cfg.meat)[0],
            float(cfg.meat.initial_speed_cm_s),
        )
    return None


def preflight(overrides: list[str], multirun: bool) -> str | None:
    """Compose and validate every value a sweep takes (`covering`), estimate its cost
    (preflight.py) and check its directory; the first problem as one line, or None. Sets
    STBPHD_SWEEP_TOTAL (the job count) for the jobs' progress lines."""
    from hydra import initialize_config_dir
    from hydra.errors import HydraException, MissingConfigException
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.commands.composition import compose_job
    from stbphd_cli.config import validate

    problem = refused_overrides(overrides)
    if problem:
        return problem
    try:
        with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
            jobs = job_overrides(overrides, multirun)
            os.environ[TOTAL_ENV] = str(len(jobs))
            cfgs = []
            for job in covering(jobs):
                try:
                    cfg = compose_job(job)
                    errors = validate(cfg)
                except MissingConfigException as e:
                    return _missing(e)
                where = f" (job {' '.join(job)})" if multirun else ""
                if errors:
                    return "; ".join(errors) + where
                problem = check_job(cfg)
                if problem:
                    return problem + where
                cfgs.append(cfg)
            hydra_cfg = compose_job(jobs[0], return_hydra_config=True)
            return job_costs(cfgs, len(jobs)) or sweep_dir_problem(hydra_cfg, jobs)
    except MissingConfigException as e:
        return _missing(e)
    except (HydraException, OmegaConfBaseException, KeyError, ValueError) as e:
        return _one_line(e)


def run_dir_problem(cfg, problem: str | None) -> tuple[str | None, str | None]:
    """After validation (its `problem`, if any): code in the composed config, the job's
    cost, and its run directory (rundir.single). (a refusal, a note)."""
    from stbphd_cli import guard, rundir

    problem = problem or guard.composed(cfg) or job_costs([cfg])
    return (problem, None) if problem else rundir.single(cfg)


def run_removing(go, created) -> int:
    """Hydra's run_and_report(go), removing what the run created if it fails; a write that
    fails for lack of space or permission is one line (exit 1), not a traceback. A log line
    that cannot be written (a full disk) is dropped, not printed as a traceback."""
    import logging

    from hydra._internal.utils import run_and_report

    from stbphd_cli.rundir import write_failure

    failed: list[str] = []

    def guarded() -> None:
        try:
            go()
        except BaseException as e:
            created.remove()
            line = write_failure(e)
            if line is None:
                raise
            failed.append(line)

    logging.raiseExceptions = False
    run_and_report(guarded)
    if failed:
        print(f"stbphd: error: {failed[0]}", file=sys.stderr)
        return 1
    return 0


def app_config(args, plain: bool) -> str | None:
    """With --config-dir / --config-path / --config-name: the config hydra.main will
    compose, checked for code (guard.app_config); the one line, or None."""
    if plain:
        return None
    from hydra.errors import HydraException, MissingConfigException
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.guard import app_config as check

    try:
        return check(args, config_dir(), task)
    except MissingConfigException as e:
        return _missing(e)
    except (HydraException, OmegaConfBaseException, KeyError, ValueError) as e:
        return _one_line(e)


def run_once(overrides: list[str]) -> int:
    """A single run (no -m) as Hydra.run does it -- compose (with the hydra node), the
    callbacks, hydra.core.utils.run_job -- but composed once: the check (config.validate)
    reads the very config the job runs, where hydra.main would compose twice more (to find
    the mode, then to run); a composition made before is loaded (composition.composed)."""
    from hydra import initialize_config_dir
    from hydra._internal.callbacks import Callbacks
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.utils import JobStatus, run_job
    from hydra.errors import HydraException, MissingConfigException
    from hydra.types import HydraContext
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.commands.composition import composed
    from stbphd_cli.config import validate
    from stbphd_cli.lock import Busy, DirLock, Unusable
    from stbphd_cli.rundir import Created

    problem = refused_overrides(overrides)
    if problem:
        return fail(problem)
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3", job_name="run"):
        hydra = GlobalHydra.instance().hydra
        try:
            cfg = composed(hydra, overrides)
            problem = "; ".join(validate(cfg)) or check_job(cfg)
            problem, note = run_dir_problem(cfg, problem)
        except MissingConfigException as e:
            problem, note = _missing(e), None
        except (HydraException, OmegaConfBaseException, KeyError, ValueError) as e:
            problem, note = _one_line(e), None
        if problem:
            return fail(problem)
        if note:  # this config's run is complete there: nothing to do
            print(note, file=sys.stderr)
            return 0
        os.environ[TOTAL_ENV] = "1"
        callbacks = Callbacks(cfg)
        FAILED.clear()
        created = Created(cfg.hydra.run.dir)  # what to remove if the run fails
        lock = DirLock(cfg.hydra.run.dir)
        try:  # before Hydra writes .hydra/ into it
            lock.acquire()
        except (Busy, Unusable) as e:
            created.remove()
            return fail(str(e))

        def go() -> None:
            callbacks.on_run_start(config=cfg, config_name="config")
            ret = run_job(
                hydra_context=HydraContext(config_loader=hydra.config_loader, callbacks=callbacks),
                task_function=task,
                config=cfg,
                job_dir_key="hydra.run.dir",
                job_subdir_key=None,
            )
            callbacks.on_run_end(config=cfg, config_name="config", job_return=ret)
            if ret.status == JobStatus.FAILED:  # (ret.return_value would print a line)
                raise ret._return_value

        try:
            return run_removing(go, created)
        finally:
            lock.release()


def main(argv: list[str]) -> int:
    import hydra
    from hydra._internal.utils import get_args_parser
    from hydra_plugins.stbphd.interleaved_launcher import register as register_launcher

    from stbphd_cli import guard
    from stbphd_cli.config import register_configs

    problem = guard.flags(argv)
    if problem:
        return fail(problem)
    register_configs()
    register_launcher()
    try:
        args = get_args_parser().parse_args(argv)
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code or 0)
    launches = not (args.help or args.hydra_help or args.cfg or args.info or args.shell_completion)
    plain = not (args.config_path or args.config_name or args.config_dir)
    if launches and plain and not args.multirun and not args.experimental_rerun:
        return run_once(args.overrides)
    if launches and args.multirun:  # a sweep composes many jobs: compose each one cheaply
        from stbphd_cli.commands.composition import (
            compose_each_job_once,
            copy_sources_shallowly,
            parse_each_yaml_once,
        )

        parse_each_yaml_once()
        copy_sources_shallowly()
        compose_each_job_once(by_config_groups=plain)
    if launches:
        problem = preflight(args.overrides, args.multirun) or app_config(args, plain)
        if problem:
            return fail(problem)
    sys.argv = [sys.argv[0], *argv]
    app = hydra.main(config_path=config_dir(), config_name="config", version_base="1.3")(task)
    FAILED.clear()
    app()
    if FAILED:
        print(f"stbphd: {len(FAILED)} job(s) failed: " + "; ".join(FAILED), file=sys.stderr)
        return 1
    return 0
