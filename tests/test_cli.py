"""End-to-end: the `stbphd` console script as a user types it."""

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from stbphd_cli.io import read_metadata
from stbphd_cli.run import TIMING_COLUMNS

EXE = Path(sys.executable).with_name("stbphd")


def stbphd(*args, cwd, env=None, timeout=300):
    return subprocess.run(
        [str(EXE), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=timeout,
    )


def run_dirs(root: Path):
    return sorted(p.parent for p in root.rglob("summary.parquet"))


def test_run_writes_both_parquet_files(tmp_path):
    r = stbphd(
        "run",
        "filter=stb_phd",
        "loss=0.15",
        "mass=5.74",
        "trials=3",
        "progress=false",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    (d,) = run_dirs(tmp_path)
    summary = pd.read_parquet(d / "summary.parquet")
    steps = pd.read_parquet(d / "trials.parquet")
    assert len(summary) == 3 and len(steps) == 3 * 100
    for col in ("ospa_pct", "atcd_pct", "mean_error_cm", "comp_time_s", "set_distance_pct", "nees"):
        assert summary[col].notna().all(), col
    assert (summary["mass"] == 5.74).all() and (summary["loss"] == 0.15).all()
    assert summary["mass_kg"].iloc[0] == 5.74
    # ~15 % of steps lost, flagged in the per-step log with their data NaN.
    assert 0.05 < 1 - steps["available"].mean() < 0.3
    assert steps.loc[~steps["available"], "force_x_n"].isna().all()
    meta = read_metadata(d / "summary.parquet")
    assert "loss: 0.15" in meta["stbphd.config"] and meta["stbphd.version"]
    assert not list(d.glob("*.tmp"))
    assert "OSPA" in r.stderr  # the rich summary table
    # the console script leaves by os._exit (cli.entry): the log was flushed before it
    assert "wrote" in (d / "run.log").read_text()


def test_entry_exits_the_usual_way_while_another_thread_runs(monkeypatch):
    """cli.entry skips the interpreter's teardown only when no thread but the package's
    idle pool workers is alive: here one is, so it raises SystemExit with main's code."""
    import threading

    from stbphd_cli import cli

    monkeypatch.setattr(cli, "main", lambda: 3)
    release = threading.Event()
    other = threading.Thread(target=release.wait, name="someone-elses")
    other.start()
    try:
        with pytest.raises(SystemExit) as e:
            cli.entry()
        assert e.value.code == 3
    finally:
        release.set()
        other.join()


def test_entry_exit_code_and_output_through_python_m(tmp_path):
    """`python -m stbphd_cli` (cli.entry): main's exit code, and stdout flushed."""
    r = subprocess.run(
        [sys.executable, "-m", "stbphd_cli", "--version"], capture_output=True, text=True
    )
    assert r.returncode == 0 and r.stdout.startswith("stbphd ")
    r = subprocess.run(
        [sys.executable, "-m", "stbphd_cli", "run", "trials=0"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "trials=0" in r.stderr


def test_same_command_gives_identical_data(tmp_path):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        r = stbphd(
            "run", "trials=2", "progress=false", "sensor.clutter_rate=0.3", cwd=tmp_path / sub
        )
        assert r.returncode == 0, r.stderr
    (a,), (b,) = run_dirs(tmp_path / "a"), run_dirs(tmp_path / "b")
    for name in ("trials.parquet", "summary.parquet"):
        da, db = pd.read_parquet(a / name), pd.read_parquet(b / name)
        da, db = (x.drop(columns=[c for c in TIMING_COLUMNS if c in x]) for x in (da, db))
        pd.testing.assert_frame_equal(da, db)


@pytest.mark.parametrize(
    "arg, needle",
    [
        ("loss=1.5", "loss=1.5: must be in [0, 1)"),
        ("mass=-1", "mass=-1: must be in [0.01, 1000]"),
        (
            "mass=heavy",
            "mass='heavy': must be in [0.01, 1000], null (the preset's mass, or rho0 * volume)",
        ),
        ("gamma=2", "gamma=2.0: must be in [0, 1]"),
        (
            "filter=nope",
            "filter=nope: unknown option; available: gm_phd, kf, lmb, phd_ha, smc_phd, "
            "starting_point, stb_phd, tpmbm, ukf",
        ),
        ("meat.nu=0.5", "meat.nu=0.5: must be in (0, 0.5)"),
        ("loss=abc", "loss=abc"),
        ("seed=-1", "seed=-1: must be an integer in [0, 2^63 - 1]"),
        ("engine=fast", "engine: no such option"),
        ("chunk=0", "chunk=0: must be in [1, 65536]"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_run_dir(tmp_path, arg, needle):
    r = stbphd("run", *arg.split(), cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())


def test_bad_job_in_a_sweep_stops_before_the_first_job(tmp_path):
    r = stbphd("run", "-m", "loss=0.1,1.5", "trials=1", cwd=tmp_path)
    assert r.returncode == 2 and "loss=1.5" in r.stderr
    assert not any(tmp_path.iterdir())


def test_multirun_sweeps_the_grid(tmp_path):
    r = stbphd(
        "run", "-m", "loss=0.05,0.15", "mass=5.25,5.74", "trials=1", "progress=false", cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    dirs = run_dirs(tmp_path)
    assert len(dirs) == 4
    got = {tuple(pd.read_parquet(d / "summary.parquet")[["loss", "mass"]].iloc[0]) for d in dirs}
    assert got == {(0.05, 5.25), (0.05, 5.74), (0.15, 5.25), (0.15, 5.74)}


def test_cfg_help_version_and_completion(tmp_path):
    r = stbphd("run", "--cfg", "job", "gamma=0.3", cwd=tmp_path)
    assert r.returncode == 0 and "gamma: 0.3" in r.stdout
    r = stbphd("run", "--help", cwd=tmp_path)
    assert (
        "filter: gm_phd, kf, lmb, phd_ha, smc_phd, starting_point, stb_phd, tpmbm, ukf" in r.stdout
    )
    r = stbphd("--version", cwd=tmp_path)
    assert r.stdout.startswith("stbphd ")
    r = stbphd("-sc", "query=bash", cwd=tmp_path, env={"COMP_LINE": "stbphd run filter=g"})
    assert "filter=gm_phd" in r.stdout.split()
    r = stbphd("-sc", "query=bash", cwd=tmp_path, env={"COMP_LINE": "stbphd r"})
    assert r.stdout.split() == ["run", "report", "reproduce"]
    r = stbphd("run", "-sc", "install=bash", cwd=tmp_path)
    assert "complete" in r.stdout and "stbphd" in r.stdout
    assert not any(tmp_path.iterdir())
    r = stbphd("nope", cwd=tmp_path)
    assert r.returncode == 2 and "available: run, export, report, reproduce" in r.stderr


@pytest.mark.slow
def test_installed_wheel_runs_outside_the_repo(tmp_path):
    """The wheel carries conf/: install it (deps from this venv) and run from elsewhere.
    (filter=kf: filterpy only, so the installed copy does not JIT-compile the GM kernels
    again -- numba's cache is per source path; that costs ~100 s and tests nothing here.)"""
    repo = Path(__file__).resolve().parent.parent
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--target",
            str(target),
            str(repo),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    work = tmp_path / "work"
    work.mkdir()
    code = "import sys; from stbphd_cli.cli import main; sys.exit(main(sys.argv[1:]))"
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            code,
            "run",
            "trials=1",
            "progress=false",
            "meat=pork_5_25",
            "filter=kf",
            "tag=table5",  # the report writes a paper table only where its experiment's runs are
        ],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONPATH": str(target)},
    )
    assert r.returncode == 0, r.stderr
    (d,) = run_dirs(work)
    assert pd.read_parquet(d / "summary.parquet")["meat"].iloc[0] == "pork_5_25"
    # The report finds the paper's values as package data of the installed copy.
    r = subprocess.run(
        [sys.executable, "-c", code, "report", str(d), "--out", "rep"],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(target)},
    )
    assert r.returncode == 0, r.stderr
    assert "14.46" in (work / "rep" / "table5.md").read_text()  # the paper column, gamma = 0


def test_start_up_pauses_the_collector_and_resumes_it(monkeypatch):
    """cli.main pauses the cyclic collector while a command's modules load, then freezes what
    they made and resumes it (startup.py), also when the import fails; once a process: a later
    call neither pauses nor freezes again, and a caller's own gc.disable() is left alone."""
    import gc

    from stbphd_cli import cli, startup

    seen = []

    class Command:
        @staticmethod
        def main(argv):
            seen.append(("runs", gc.isenabled(), gc.get_freeze_count()))
            return 0

    def importing(name):
        seen.append(("imports", gc.isenabled()))
        return Command

    def broken(name):
        raise ImportError("a broken install")

    monkeypatch.setattr(startup, "_frozen", False)
    try:
        monkeypatch.setattr(cli, "command", broken)
        with pytest.raises(ImportError):
            cli.main(["report"])
        assert gc.isenabled() and gc.get_freeze_count() > 0
        gc.unfreeze()
        monkeypatch.setattr(startup, "_frozen", False)
        monkeypatch.setattr(cli, "command", importing)
        assert cli.main(["report"]) == 0
        (_, on_while_importing), (_, on_while_running, frozen) = seen
        assert not on_while_importing and on_while_running and frozen > 0
        gc.unfreeze()
        assert cli.main(["report"]) == 0  # settled already: not paused, nothing frozen
        assert seen[2:] == [("imports", True), ("runs", True, 0)]
        gc.disable()  # the caller's choice stays
        assert cli.main(["report"]) == 0 and not gc.isenabled()
    finally:
        gc.unfreeze()
        gc.enable()
