"""Issue 29's machinery, piece by piece: the preflight's model, what a failed run removes, a
write that fails for space, the numba cache's ownership check, locks without a start time,
the compilation notice, unique directories, what the guard lets through, chdir runs."""

import errno
import json
import os
import resource
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_cli import EXE, stbphd

from stbphd_cli import guard, preflight, rundir, unsafe_cache_dir
from stbphd_cli.cli import main
from stbphd_cli.lock import NAME, Busy, DirLock, holder

SAMPLE = Path(__file__).resolve().parent.parent / "data" / "recordings" / "synthetic_grasp.csv"


def test_the_time_model_is_the_documented_formula(make_cfg):
    """seconds = JOB_S + trials (steps (c_step + SCORE_US) 1e-6) by hand for the default job
    (stb_phd, 100 steps, 20 trials), and the terms it adds; linear in the steps too (the
    set distance's search measures a few pairs a point: SCORE_US holds it)."""
    p = preflight
    est = p.estimate(make_cfg())
    per_trial = 100 * (p.FILTER_US["stb_phd"] + p.SCORE_US) * 1e-6
    assert est.seconds == pytest.approx(p.JOB_S + 20 * per_trial, rel=1e-12)
    double = p.estimate(make_cfg("trials=40")).seconds - p.JOB_S
    assert double == pytest.approx(2 * (est.seconds - p.JOB_S), rel=1e-12)
    smc = p.estimate(
        make_cfg("filter=smc_phd", "filter.particles=1000", "filter.birth_particles=0")
    )
    step_us = p.FILTER_US["smc_phd"] + p.PARTICLE_US * 1000 + p.SCORE_US
    assert smc.seconds == pytest.approx(p.JOB_S + 20 * (100 * step_us * 1e-6))
    loop = p.estimate(make_cfg("controller=posture")).seconds - est.seconds
    assert loop == pytest.approx(20 * 100 * p.CLOSED_LOOP_US * 1e-6)
    long = p.estimate(make_cfg("T=500", "tau=0.001", "trials=1")).seconds - p.JOB_S  # 5e5 steps
    longer = p.estimate(make_cfg("T=1000", "tau=0.001", "trials=1")).seconds - p.JOB_S
    assert long == pytest.approx(5e5 * (p.FILTER_US["stb_phd"] + p.SCORE_US) * 1e-6)
    assert longer == pytest.approx(2 * long, rel=1e-12)


def test_the_preflight_refuses_over_the_limit_and_says_a_long_estimate(make_cfg):
    problem, note = preflight.check([make_cfg("trials=2000", "time_limit_h=0.001")])
    assert problem.startswith("trials=2000: the run would take about") and note is None
    problem, note = preflight.check([make_cfg("trials=100000")])  # ~12 min
    assert problem is None and note.startswith("stbphd: this will take about")
    assert preflight.check([make_cfg()]) == (None, None)


def test_a_full_file_size_limit_is_one_line_and_removes_the_run(tmp_path):
    """ulimit -f 40 (kB): the trials file cannot be written; the run says which file and
    why in one line, exits 1, and removes the directory it made (.hydra/ included)."""

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (40 * 1024, 40 * 1024))

    warm = stbphd("warmup", cwd=tmp_path)  # numba's cache files are larger than 40 kB
    assert warm.returncode == 0, warm.stderr

    r = subprocess.run(
        [str(EXE), "run", "progress=false", "trials=300", f"hydra.run.dir={tmp_path / 'r'}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        preexec_fn=limit,
        timeout=300,
    )
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines == [f"stbphd: error: {tmp_path / 'r' / 'trials.parquet'}: cannot write: file "
                     "too large (a file-size limit: ulimit -f)"], r.stderr  # fmt: skip
    assert not any(tmp_path.iterdir())


def test_a_failed_run_removes_only_what_it_created(tmp_path):
    kept = tmp_path / "old"
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    c = rundir.Created(kept)
    (kept / ".hydra").mkdir()
    (kept / ".hydra" / "config.yaml").write_text("x")
    (kept / "run.log").write_text("x")
    c.remove()
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"]
    new = tmp_path / "a" / "b" / "run"
    c = rundir.Created(new)
    new.mkdir(parents=True)
    (new / "run.log").write_text("x")
    (tmp_path / "a" / "other").mkdir()  # another run's, made meanwhile: kept, and its parent
    c.remove()
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["other"]


@pytest.mark.parametrize(
    "exc, line",
    [
        (OSError(errno.ENOSPC, "No space left on device", "/d/x"), "/d/x: cannot write: no space"),
        (OSError(errno.EROFS, "Read-only file system", "/d"), "/d: cannot write: read-only"),
        (OSError(errno.EACCES, "Permission denied", "/d/y"), "/d/y: cannot write: permission"),
        (
            OSError("Error writing bytes to file. Detail: [errno 28] No space left on device"),
            "a file it writes: cannot write: no space",  # pyarrow's: the errno in its text
        ),
        (ValueError("no"), None),
    ],
)
def test_write_failures_are_named(exc, line):
    got = rundir.write_failure(exc)
    assert got == line if line is None else got.startswith(line), got


def test_pyarrow_write_errors_get_the_file_name(tmp_path):
    from stbphd_cli.io import named

    e = named(OSError(errno.EFBIG, "Error writing bytes"), tmp_path / "t.parquet")
    assert rundir.write_failure(e) == (
        f"{tmp_path / 't.parquet'}: cannot write: file too large (a file-size limit: ulimit -f)"
    )


def test_the_numba_cache_must_be_private(tmp_path):
    d = tmp_path / "cache"
    d.mkdir(mode=0o700)
    os.chmod(tmp_path, 0o755)
    assert unsafe_cache_dir(str(d)) is None
    os.chmod(d, 0o777)
    assert "is writable by others (mode 777)" in unsafe_cache_dir(str(d))
    os.chmod(d, 0o700)
    os.chmod(tmp_path, 0o777)  # a parent anyone can write (and rename d in)
    assert "(above it) is writable by others" in unsafe_cache_dir(str(d))
    os.chmod(tmp_path, 0o1777)  # sticky, as /tmp: fine
    assert unsafe_cache_dir(str(d)) is None
    if os.getuid() == 0:
        os.chown(d, 12345, -1)
        assert "belongs to uid 12345, not to you" in unsafe_cache_dir(str(d))


def test_an_unsafe_numba_cache_is_not_used(tmp_path):
    d = tmp_path / "shared"
    d.mkdir()
    os.chmod(d, 0o777)
    code = "import os, stbphd_cli; print(os.environ['NUMBA_CACHE_DIR'])"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(d)}
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.stdout.strip() != str(d) and "stbphd-numba-" in r.stdout
    assert (
        r.stderr.startswith("stbphd: warning: numba's cache not used") and r.stderr.count("\n") == 1
    )


def test_a_lock_without_a_start_time_is_stale_once_its_pid_is_reused(tmp_path):
    """An older lock (no start time) naming a pid that is alive: held if the process is
    older than the lock, stale if it started after the lock was written (a reused pid)."""
    lock = tmp_path / NAME
    lock.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))
    assert holder(tmp_path) is not None  # this process predates the file
    day_ago = time.time() - 86400 * 365
    os.utime(lock, (day_ago, day_ago))
    assert holder(tmp_path) is None


def test_a_lock_message_says_whose_and_how_to_release(tmp_path):
    info = {"pid": 4242, "host": "cluster-node-7", "since": "2026-12-01 10:00:00"}
    (tmp_path / NAME).write_text(json.dumps(info))
    with pytest.raises(Busy) as e:
        DirLock(tmp_path).acquire()
    text = str(e.value)
    assert "in use by pid 4242 on cluster-node-7 (since 2026-12-01 10:00:00)" in text
    assert f"if that process is gone (on cluster-node-7), remove {tmp_path / NAME}" in text


def test_default_directories_are_unique_per_run():
    from hydra import compose, initialize_config_dir

    from stbphd_cli.commands import config_dir

    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        a = compose("config", return_hydra_config=True)
        b = compose("config", return_hydra_config=True)
    assert a.hydra.sweep.dir != b.hydra.sweep.dir and a.hydra.run.dir != b.hydra.run.dir
    assert a.hydra.sweep.dir == a.hydra.sweep.dir  # one value within a config
    assert str(a.hydra.sweep.dir)[-6:] == str(a.hydra.run.dir)[-6:]


@pytest.mark.parametrize(
    "override",
    [
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "hydra.job_logging.root.level=DEBUG",
        "hydra/job_logging=disabled",
        "hydra.job.env_set.OMP_NUM_THREADS=1",
        "hydra.sweep.dir=x",
        "filter.class_weight=1",  # a word containing "class" is not logging's `class`
    ],
)
def test_the_guard_lets_settings_through(override):
    assert guard.overrides([override]) is None


def test_the_packaged_configs_name_no_code_the_guard_refuses(make_cfg):
    from hydra import compose, initialize_config_dir

    from stbphd_cli.commands import config_dir

    for extra in ([], ["hydra/launcher=joblib"], ["hydra/launcher=submitit_local"]):
        with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
            cfg = compose("config", overrides=extra, return_hydra_config=True)
        assert guard.composed(cfg) is None, extra
    cfg.hydra.launcher._target_ = "hydra_plugins.hydra_joblib_launcher._core.Path.touch"
    assert "hydra.launcher._target_=" in guard.composed(cfg)


def test_a_relative_recording_path_under_chdir(tmp_path):
    (tmp_path / "rec.csv").write_text(SAMPLE.read_text())
    args = ("run", "source=recording", "recording.path=rec.csv", "hydra.job.chdir=true")
    r = stbphd(*args, "progress=false", f"hydra.run.dir={tmp_path / 'r'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = stbphd(*args, "progress=false", f"hydra.run.dir={tmp_path / 'r'}", cwd=tmp_path)
    assert r.returncode == 0 and "is complete for this config" in r.stderr  # same hash


def test_the_first_use_of_a_path_is_announced_once(tmp_path, monkeypatch, make_cfg, capsys):
    from stbphd_cli import run
    from stbphd_cli.pipeline import prepare, resolve

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    job = prepare(resolve(make_cfg("filter=kf", "controller=posture")))
    key = run.warm_key(job)
    run.announce(job, key)
    err = capsys.readouterr().err.splitlines()
    want = run.SHARED_COMPILE_S + run.FILTER_COMPILE_S["kf"] + run.CLOSED_LOOP_COMPILE_S
    assert len(err) == 1 and "first use of filter=kf, the closed loop" in err[0]
    assert f"(~{want:.0f} s, once; cached in {tmp_path})" in err[0]
    run._mark(key, 1.0)
    run.announce(job, key)
    assert capsys.readouterr().err == ""
    other = prepare(resolve(make_cfg("filter=gm_phd")))
    run.announce(other, run.warm_key(other))  # the shared kernels are compiled: less
    assert f"(~{run.FILTER_COMPILE_S['gm_phd']:.0f} s" in capsys.readouterr().err


def test_warmup_compiles_a_sweeps_paths(capsys):
    assert main(["warmup", "filter=kf,gm_phd"]) == 0
    out = capsys.readouterr().out
    assert "filter=kf," in out and "filter=gm_phd," in out and "2 path(s)" in out


def test_every_numeric_field_has_both_bounds():
    """The class behind the catalogue: no number of any schema is unbounded."""
    import dataclasses

    from stbphd_cli.config import PLUGIN_SECTIONS, RunSchema, register_configs
    from stbphd_cli.fields import RANGE

    register_configs()
    schemas = [RunSchema] + [
        f.default_factory
        for f in dataclasses.fields(RunSchema)
        if f.name not in PLUGIN_SECTIONS and callable(f.default_factory)
    ]
    schemas += [r.get(n).Params for r in PLUGIN_SECTIONS.values() for n in r.names()]
    missing = []
    for schema in schemas:
        for f in dataclasses.fields(schema):
            kind, rng = str(f.type), f.metadata.get(RANGE)
            if "bool" in kind or not ("int" in kind or "float" in kind):
                continue
            ok = rng is not None and (
                rng.choices is not None
                or (
                    (rng.gt is not None or rng.ge is not None)
                    and (rng.lt is not None or rng.le is not None)
                )
                or (rng.rule is not None and f.name == "mass")  # its rule bounds it
            )
            if not ok:
                missing.append(f"{schema.__name__}.{f.name}")
    assert not missing, missing
