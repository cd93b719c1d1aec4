"""Sweeps: launcher-independent results, resume after SIGKILL, failure isolation, and the
process-safe cache."""

import multiprocessing as mp
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_cli import EXE, run_dirs, stbphd

from stbphd_cli.cache import cached, entry_path, load_entry
from stbphd_cli.run import TIMING_COLUMNS

SWEEP = ["-m", "loss=0.05,0.15", "filter=stb_phd,gm_phd", "trials=3", "progress=false"]


def summaries(root: Path) -> pd.DataFrame:
    frames = [pd.read_parquet(d / "summary.parquet") for d in run_dirs(root)]
    df = pd.concat(frames).drop(columns=list(TIMING_COLUMNS))
    return df.sort_values(["filter", "loss", "trial"]).reset_index(drop=True)


def have(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


LAUNCHERS = [
    pytest.param("basic", []),
    pytest.param(
        "joblib",
        ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
        marks=pytest.mark.skipif(
            not have("hydra_plugins.hydra_joblib_launcher"), reason="[joblib] extra"
        ),
    ),
    pytest.param(
        "submitit_local",
        ["hydra/launcher=submitit_local"],
        marks=pytest.mark.skipif(
            not have("hydra_plugins.hydra_submitit_launcher"), reason="[slurm] extra"
        ),
    ),
    pytest.param(
        "ray",
        ["hydra/launcher=ray"],
        marks=pytest.mark.skipif(
            not have("hydra_plugins.hydra_ray_launcher"), reason="[ray] extra"
        ),
    ),
]


@pytest.fixture(scope="module")
def basic_result(tmp_path_factory):
    root = tmp_path_factory.mktemp("basic")
    r = stbphd("run", *SWEEP, "hydra.sweep.dir=sw", cwd=root)
    assert r.returncode == 0, r.stderr
    return summaries(root)


@pytest.mark.slow
@pytest.mark.parametrize("name, extra", LAUNCHERS)
def test_launchers_give_identical_summaries(tmp_path, basic_result, name, extra):
    r = stbphd("run", *SWEEP, *extra, "hydra.sweep.dir=sw", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    got = summaries(tmp_path)
    assert len(got) == 4 * 3
    pd.testing.assert_frame_equal(got, basic_result)


@pytest.mark.slow
def test_sigkill_then_rerun_completes_every_job_once(tmp_path):
    args = [
        str(EXE),
        "run",
        "-m",
        "loss=0,0.05,0.1,0.15,0.2,0.25",
        "trials=40",
        "progress=false",
        "hydra.sweep.dir=sw",
    ]
    p = subprocess.Popen(
        args,
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 240
    while len(list((tmp_path / "sw").glob("*/summary.parquet"))) < 2 and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    done_before = len(list((tmp_path / "sw").glob("*/summary.parquet")))
    assert 2 <= done_before < 6
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"skipped {done_before} (already complete)" in r.stdout + r.stderr
    dirs = sorted((tmp_path / "sw").glob("[0-9]*"))
    assert len(dirs) == 6
    losses = []
    for d in dirs:
        s = pd.read_parquet(d / "summary.parquet")
        assert len(s) == 40 and len(pd.read_parquet(d / "trials.parquet")) == 40 * 100
        losses.append(s["loss"].iloc[0])
        assert not list(d.glob(".*.tmp"))
    assert sorted(losses) == [0, 0.05, 0.1, 0.15, 0.2, 0.25]
    forced = subprocess.run(
        args + ["force=true", "trials=40"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert "ran 6, skipped 0" in forced.stdout + forced.stderr


def fail_kf_at_accel_std(monkeypatch, value: float) -> None:
    """Kf.build raises for that accel_std: a job that fails at run time (every bad config is
    refused before a sweep starts)."""
    from stbphd_cli.filters.kalman import Kf

    real = Kf.build.__func__

    def build(cls, p, model):
        if p.accel_std == value:
            raise RuntimeError("injected failure")
        return real(cls, p, model)

    monkeypatch.setattr(Kf, "build", classmethod(build))


def test_a_failed_job_does_not_stop_the_others(tmp_path, monkeypatch, capfd):
    """A job that fails at run time (here: an injected error in the filter's build for one
    value, since every bad config is refused before the sweep starts) is reported with its
    overrides; the other jobs run; exit code 1. fail_fast stops at the first failure."""
    from stbphd_cli.cli import main

    fail_kf_at_accel_std(monkeypatch, 0.5)
    monkeypatch.chdir(tmp_path)
    sweep = [
        "run",
        "-m",
        "filter=kf",
        "filter.accel_std=0.01,0.5",
        "loss=0.05,0.1",
        "trials=1",
        "progress=false",
    ]
    assert main([*sweep, "hydra.sweep.dir=sw"]) == 1
    out = capfd.readouterr()
    assert "2 job(s) failed" in out.err and "filter.accel_std=0.5" in out.err
    assert "ran 2, skipped 0 (already complete), failed 2" in out.out + out.err
    assert len(run_dirs(tmp_path)) == 2
    with pytest.raises(SystemExit) as stop:  # Hydra reports the error and exits
        main([*sweep, "fail_fast=true", "hydra.sweep.dir=sw2"])
    assert stop.value.code == 1 and "injected failure" in capfd.readouterr().err


def build_slow(counter: Path):
    def build():
        with open(counter, "a") as f:
            f.write("x")
        time.sleep(0.5)
        return {"K": np.arange(1000.0).reshape(10, 100), "modes": np.eye(7)}

    return build


def _worker(cache_dir, counter, q):
    out = cached(Path(cache_dir), {"what": "test", "n": 1}, build_slow(Path(counter)))
    q.put(float(out["K"].sum()))


def test_truncated_cache_entry_is_rebuilt(tmp_path):
    key = {"what": "test", "n": 2}
    counter = tmp_path / "count"
    a = cached(tmp_path, key, build_slow(counter))
    path = entry_path(tmp_path, key)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert load_entry(path) is None
    b = cached(tmp_path, key, build_slow(counter))
    np.testing.assert_array_equal(a["K"], b["K"])
    assert counter.read_text() == "xx" and load_entry(path) is not None
    # A flipped byte in the payload fails the checksum too.
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 3] ^= 0xFF
    path.write_bytes(bytes(raw))
    assert load_entry(path) is None


def test_two_processes_building_the_same_entry(tmp_path):
    counter = tmp_path / "count"
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(str(tmp_path), str(counter), q)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    results = [q.get(timeout=5) for _ in procs]
    assert results == [float(np.arange(1000.0).sum())] * 2
    assert counter.read_text() == "x"  # built once; the other waited on the lock and loaded it
    assert load_entry(entry_path(tmp_path, {"what": "test", "n": 1})) is not None


def test_parsing_each_yaml_once_composes_the_same_configs(tmp_path, monkeypatch):
    """commands/composition.parse_each_yaml_once (a sweep's YAML files parsed once, not per job) and
    copy_sources_shallowly (the config repository copied shallowly per composition) change
    no composed config: a sweep's jobs composed with and without it give the same
    YAML, hydra node included; a file that does not parse still fails naming the file."""
    import yaml
    from hydra import compose, initialize_config_dir
    from hydra._internal.config_repository import CachingConfigRepository
    from omegaconf import OmegaConf

    from stbphd_cli.commands import config_dir
    from stbphd_cli.commands.composition import copy_sources_shallowly, parse_each_yaml_once
    from stbphd_cli.config import register_configs

    register_configs()
    jobs = [
        ["experiment=mismatch", f"mismatch={m}", f"reading={r}", "gamma=0.7"]
        for m in ("none", "camera_noise_2", "pair_mass_error_0.01__ft_bias_0.5")
        for r in ("default", "paper")
    ] + [["experiment=table4", "filter=lmb", "controller=posture", "world=paper"]]

    def composed() -> list[str]:
        with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
            return [
                OmegaConf.to_yaml(compose("config", overrides=j, return_hydra_config=True))
                for j in jobs * 2  # the second pass from what the first one parsed
            ]

    before = composed()
    # restored after the test
    monkeypatch.setattr(OmegaConf, "load", OmegaConf.load)
    monkeypatch.setattr(CachingConfigRepository, "__init__", CachingConfigRepository.__init__)
    parse_each_yaml_once()
    copy_sources_shallowly()
    assert getattr(OmegaConf.load, "shared", False)
    assert getattr(CachingConfigRepository.__init__, "shared", False)
    assert composed() == before
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(yaml.YAMLError, match="bad.yaml"):
        OmegaConf.load(bad)


def test_statuses_are_read_again_only_when_replaced(tmp_path, monkeypatch):
    """sweep.read_statuses keeps what it read: a job's status replaced by another is seen
    at once, an unchanged one is not parsed again."""
    import json

    from stbphd_cli import sweep

    for i in range(3):
        (tmp_path / str(i)).mkdir()
        sweep.write_status(tmp_path / str(i), "ran", [f"x={i}"])
    assert [s["state"] for s in sweep.read_statuses(tmp_path)] == ["ran"] * 3
    parsed = []
    loads = json.loads
    monkeypatch.setattr(json, "loads", lambda t: parsed.append(t) or loads(t))
    sweep.write_status(tmp_path / "1", "failed", ["x=1"], "boom")
    got = sweep.read_statuses(tmp_path)
    assert [s["state"] for s in got] == ["ran", "failed", "ran"]
    assert got[1]["detail"] == "boom" and got[1]["dir"] == str(tmp_path / "1")
    assert len(parsed) == 1  # only the replaced file
    assert sweep.counts(sweep.read_statuses(tmp_path)) == {"ran": 2, "skipped": 0, "failed": 1}
