"""The `stbphd` console script.

    stbphd run [HYDRA ARGS...]   run trials (a Hydra app: -m, --cfg job, --help, --info, -sc)
    stbphd --version

Before Hydra creates any run directory, `run` composes the config of every job of the
sweep and checks its ranges (config.validate); any problem is one line on stderr and exit
code 2.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from stbphd_cli import __version__
from stbphd_cli.sweep import FAILED, TOTAL_ENV

USAGE = """usage: stbphd <command> [args]

commands:
  run        run trials of a filter on simulated grasps or a recording (Hydra app;
             `stbphd run --help`)
  export     write one trial of a simulated run as a recording (`stbphd export --help`)
  report     tables (Markdown, CSV), figures and claims from runs (`stbphd report --help`)
  reproduce  run the experiments of Tables 3-7, then the report (`stbphd reproduce --help`)
  identify   the held load (mass, CoG, F/T bias) from a recording's static poses
             (`stbphd identify --help`)

options:
  --version  print the version and exit
  -h, --help this message
"""
COMMANDS = ("run", "export", "report", "reproduce", "identify")
EXIT_USAGE = 2


def config_dir() -> str:
    """The Hydra config directory: the package stbphd_cli.conf (the top-level conf/ of the
    source tree, shipped inside the wheel), found through importlib.resources."""
    from importlib.resources import files

    d = files("stbphd_cli.conf")
    if not d.joinpath("config.yaml").is_file():
        raise FileNotFoundError(f"no Hydra config.yaml in {d}")
    return str(d)


def fail(message: str) -> int:
    print(f"stbphd: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def _one_line(exc: BaseException) -> str:
    """First meaningful line of an exception and of its cause, joined."""
    parts = []
    while exc is not None and len(parts) < 2:
        text = " ".join(str(exc).split())
        if text and text not in parts:
            parts.append(text)
        exc = exc.__cause__
    return ": ".join(parts)


def job_overrides(overrides: list[str], multirun: bool) -> list[list[str]]:
    """The override lists of every job Hydra would launch (the basic sweeper's expansion of
    hydra.sweeper.params and the command-line sweeps, in the same order)."""
    from hydra import compose
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    parsed = parser.parse_overrides(overrides)
    if not multirun:
        return [overrides]
    fixed = [o.input_line for o in parsed if not o.is_sweep_override()]
    base = compose("config", overrides=fixed, return_hydra_config=True)
    params = base.hydra.sweeper.get("params") or {}
    lines = [f"{k}={v}" for k, v in params.items()] + list(overrides)
    return BasicSweeper.split_arguments(parser.parse_overrides(lines), None)[0]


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


def _missing(e) -> str:
    """A MissingConfigException as one line: the unknown option and the available ones."""
    group = os.path.dirname(e.missing_cfg_file or "")
    name = os.path.basename(e.missing_cfg_file or "")
    if group and e.options:
        return f"{group}={name}: unknown option; available: {', '.join(sorted(e.options))}"
    return _one_line(e)


def check_job(cfg) -> str | None:
    """What config.validate cannot see without the code: engine=batched on a job the
    engine cannot batch (the one line, or None). Then the run's recording, if it has one:
    a bad file raises RecordingError (a ValueError) naming its problem before any output
    is written."""
    if cfg.get("load"):
        from stbphd_cli.identify import apply_load

        cfg = apply_load(cfg.copy())  # a bad load file raises ValueError, one line
    if cfg.engine == "batched":
        from stbphd_cli.engine import supports
        from stbphd_cli.trial import resolve

        why = supports(resolve(cfg))
        if why:
            return f"engine=batched: cannot run this job ({why}); use engine=auto"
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
    """Compose and validate every job; the first problem as one line, or None. Sets
    STBPHD_SWEEP_TOTAL (the job count) for the jobs' progress lines."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException, MissingConfigException
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.config import validate

    problem = added_keys(overrides)
    if problem:
        return problem
    try:
        with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
            jobs = job_overrides(overrides, multirun)
            os.environ[TOTAL_ENV] = str(len(jobs))
            for job in jobs:
                try:
                    cfg = compose("config", overrides=job)
                    errors = validate(cfg)
                except MissingConfigException as e:
                    return _missing(e)
                where = f" (job {' '.join(job)})" if multirun else ""
                if errors:
                    return "; ".join(errors) + where
                problem = check_job(cfg)
                if problem:
                    return problem + where
    except (HydraException, OmegaConfBaseException, KeyError, ValueError) as e:
        return _one_line(e)
    return None


def run_once(overrides: list[str]) -> int:
    """A single run (no -m) as Hydra.run does it -- compose (with the hydra node), the
    callbacks, hydra.core.utils.run_job -- but composed once: the check (config.validate)
    reads the very config the job runs, where hydra.main would compose twice more (to find
    the mode, then to run)."""
    from hydra import initialize_config_dir
    from hydra._internal.callbacks import Callbacks
    from hydra._internal.utils import run_and_report
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.utils import run_job
    from hydra.errors import HydraException, MissingConfigException
    from hydra.types import HydraContext, RunMode
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.config import validate
    from stbphd_cli.lock import Busy, DirLock, Unusable
    from stbphd_cli.run import task

    problem = added_keys(overrides)
    if problem:
        return fail(problem)
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3", job_name="run"):
        hydra = GlobalHydra.instance().hydra
        try:
            cfg = hydra.compose_config(
                "config",
                [*overrides, "hydra.mode=RUN"],  # as hydra.main adds it
                run_mode=RunMode.RUN,
                with_log_configuration=True,
            )
            problem = "; ".join(validate(cfg)) or check_job(cfg)
        except MissingConfigException as e:
            problem = _missing(e)
        except (HydraException, OmegaConfBaseException, KeyError, ValueError) as e:
            problem = _one_line(e)
        if problem:
            return fail(problem)
        os.environ[TOTAL_ENV] = "1"
        callbacks = Callbacks(cfg)
        FAILED.clear()
        lock = DirLock(cfg.hydra.run.dir)
        try:  # before Hydra writes .hydra/ into it
            lock.acquire()
        except (Busy, Unusable) as e:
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
            _ = ret.return_value  # re-raises the job's exception

        try:
            run_and_report(go)
        finally:
            lock.release()
    return 0


def run(argv: list[str]) -> int:
    import hydra
    from hydra._internal.utils import get_args_parser

    from stbphd_cli.config import register_configs
    from stbphd_cli.run import task

    register_configs()
    try:
        args = get_args_parser().parse_args(argv)
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code or 0)
    launches = not (args.help or args.hydra_help or args.cfg or args.info or args.shell_completion)
    plain = not (args.config_path or args.config_name or args.config_dir)
    if launches and plain and not args.multirun and not args.experimental_rerun:
        return run_once(args.overrides)
    if launches:
        problem = preflight(args.overrides, args.multirun)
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


def export(argv: list[str]) -> int:
    import argparse

    from stbphd_cli.recordings.export import FORMATS, bag_overrides
    from stbphd_cli.recordings.export import export as write
    from stbphd_cli.recordings.readers import RecordingError

    ap = argparse.ArgumentParser(
        prog="stbphd export",
        description="Write one trial of a simulated "
        "run as a recording (schema: docs/recordings.md).",
    )
    ap.add_argument(
        "run_dir", type=Path, help="a run directory holding trials.parquet and summary.parquet"
    )
    ap.add_argument("--trial", type=int, default=0)
    ap.add_argument("--format", choices=FORMATS, default="csv")
    ap.add_argument("--out", type=Path, required=True, help="output file (a bag: a folder)")
    args = ap.parse_args(argv)
    try:
        out = write(args.run_dir, args.trial, args.format, args.out)
        print(f"wrote {out}")
        if args.format == "rosbag":
            print(
                "run it with: stbphd run source=recording recording.path="
                + str(out)
                + " "
                + " ".join(bag_overrides(args.run_dir, args.trial))
            )
    except RecordingError as e:
        return fail(str(e))
    except ImportError:
        return fail("--format rosbag needs the optional extra: pip install 'stbphd[ros]'")
    return 0


def report(argv: list[str]) -> int:
    import argparse
    import logging

    from stbphd_cli.report.write import write_report

    ap = argparse.ArgumentParser(
        prog="stbphd report",
        description="Our numbers beside the paper's: "
        "Tables 3, 4, 5 and 7 as Markdown and CSV, figures, and report.md.",
    )
    ap.add_argument(
        "run_dirs",
        nargs="*",
        type=Path,
        default=[Path("outputs")],
        help="where to look for runs (default: outputs/)",
    )
    ap.add_argument("--out", type=Path, default=Path("outputs/report"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    for d in args.run_dirs:
        if not d.exists():
            return fail(f"{d}: no such directory")
    try:
        written = write_report(args.run_dirs, args.out)
    except FileNotFoundError as e:
        return fail(str(e))
    print(f"wrote {len(written)} files to {args.out}: {args.out / 'report.md'}")
    return 0


def reproduce(argv: list[str]) -> int:
    import argparse
    import importlib.util

    from stbphd_cli.reproduce import reproduce as run_all

    ap = argparse.ArgumentParser(
        prog="stbphd reproduce",
        description="Run experiment=table3, table4, table5 and table7 (in parallel where the "
        "joblib launcher is installed), extend the experiments whose main claims are still "
        "undecided to the trial counts a power calculation asks for, within a time budget, then "
        "`stbphd report outputs/reproduce`. Re-running resumes. Extra arguments are Hydra "
        "overrides for every experiment.",
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the pilot only: every experiment at its own trial count (a few minutes)",
    )
    ap.add_argument(
        "--budget-min",
        type=float,
        default=15.0,
        help="wall-time budget of the whole reproduction, minutes (default 15)",
    )
    ap.add_argument("--max-trials", type=int, default=400, help="cap on an extension's trial count")
    ap.add_argument(
        "--trials",
        type=int,
        default=None,
        help="run every experiment at this trial count, no extension",
    )
    ap.add_argument("--jobs", type=int, default=2, help="parallel jobs with the joblib launcher")
    args, extra = ap.parse_known_args(argv)
    for name, v in (
        ("--budget-min", args.budget_min),
        ("--max-trials", args.max_trials),
        ("--trials", args.trials or 1),
        ("--jobs", args.jobs),
    ):
        if not v > 0:
            return fail(f"{name}={v}: must be > 0")
    launcher = []
    if importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") and args.jobs > 1:
        launcher = ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.jobs}"]
    try:
        lines = run_all(args.quick, args.budget_min, args.max_trials, launcher, extra, args.trials)
    except RuntimeError as e:
        return fail(str(e))
    for line in lines:
        print(f"stbphd reproduce: {line}", file=sys.stderr)
    return report(["outputs/reproduce", "--out", "outputs/report"])


def identify(argv: list[str]) -> int:
    import argparse

    import numpy as np
    import yaml
    from rich.console import Console

    from stbphd_cli.identify import identify_recording, pose_table, recording_params, table
    from stbphd_cli.io import atomic_write_text
    from stbphd_cli.recordings.identify import StaticRule

    ap = argparse.ArgumentParser(
        prog="stbphd identify",
        description="Mass, CoG (sensor frame) and F/T bias of the held load from the static "
        "stretches of a recording (least squares; docs/recordings.md). Recording options "
        "as overrides after the path, e.g. recording.wrench_frame=world.",
    )
    ap.add_argument("recording", help="a CSV, Parquet or ROS 2 bag recording")
    ap.add_argument("overrides", nargs="*", help="recording.KEY=VALUE")
    ap.add_argument("--out", type=Path, help="write the load as YAML (stbphd run load=PATH)")
    rule = StaticRule()
    ap.add_argument("--static-column", help="a 0/1 column marking the static samples")
    ap.add_argument("--force-rate", type=float, default=rule.force_rate_n_s, help="N/s")
    ap.add_argument("--angular-rate", type=float, default=rule.angular_rate_deg_s, help="deg/s")
    ap.add_argument("--window", type=int, default=rule.window, help="samples")
    ap.add_argument("--min-samples", type=int, default=rule.min_samples)
    ap.add_argument("--max-condition", type=float, default=30.0)
    args = ap.parse_args(argv)
    for name, v in (
        ("--force-rate", args.force_rate),
        ("--angular-rate", args.angular_rate),
        ("--window", args.window),
        ("--min-samples", args.min_samples),
        ("--max-condition", args.max_condition),
    ):
        if not (np.isfinite(v) and v > 0):
            return fail(f"{name}={v}: must be > 0")
    try:
        rc = recording_params(args.recording, args.overrides)
        est = identify_recording(
            rc,
            StaticRule(args.force_rate, args.angular_rate, args.window, args.min_samples),
            args.static_column,
            args.max_condition,
        )
    except ValueError as e:  # RecordingError included
        return fail(str(e))
    console = Console()
    console.print(table(est, f"load identified from {args.recording}"))
    console.print(pose_table(est))
    for w in est.warnings:
        print(f"stbphd identify: warning: {w}", file=sys.stderr)
    if args.out:
        atomic_write_text(args.out, yaml.safe_dump(est.as_dict(), sort_keys=False))
        print(f"wrote {args.out} (stbphd run load={args.out})")
    return 0


def complete(argv: list[str]) -> int:
    """Shell completion callback: Hydra's script calls `stbphd -sc query=...` with the whole
    line in COMP_LINE. Complete the subcommand, or strip it and let Hydra complete."""
    words = os.environ.get("COMP_LINE", "").split()
    if len(words) <= 1 or (len(words) == 2 and not os.environ.get("COMP_LINE", "").endswith(" ")):
        prefix = words[1] if len(words) == 2 else ""
        print(" ".join(c for c in (*COMMANDS, "--version") if c.startswith(prefix)))
        return 0
    if words[1] not in COMMANDS:
        return 0
    line = os.environ["COMP_LINE"]
    os.environ["COMP_LINE"] = line.replace(f" {words[1]}", "", 1)
    return run(argv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE, end="")
        return 0 if argv else EXIT_USAGE
    if argv[0] == "--version":
        print(f"stbphd {__version__}")
        return 0
    if argv[0] in ("-sc", "--shell-completion"):
        return complete(argv)
    if argv[0] == "run":
        return run(argv[1:])
    if argv[0] == "export":
        return export(argv[1:])
    if argv[0] == "report":
        return report(argv[1:])
    if argv[0] == "reproduce":
        return reproduce(argv[1:])
    if argv[0] == "identify":
        return identify(argv[1:])
    return fail(f"unknown command {argv[0]!r}; available: {', '.join(COMMANDS)}")
