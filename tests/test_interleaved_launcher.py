"""hydra/launcher=interleaved (the timing experiments' launcher): the basic launcher's
numbers, its resume and failure isolation; its trials in turns, chunk i of every job of a
repeat before chunk i + 1 of any, the order rotated."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from test_cli import run_dirs
from test_sweep import fail_kf_at_accel_std

from stbphd_cli.run import TIMING_COLUMNS

SWEEP = ["run", "-m", "filter=stb_phd,kf", "loss=0.05,0.15", "trials=3", "chunk=1"]


def frames(root, name: str) -> pd.DataFrame:
    df = pd.concat([pd.read_parquet(d / name) for d in run_dirs(root)], ignore_index=True)
    keys = [c for c in ("filter", "loss", "trial", "step") if c in df]
    df = df.drop(columns=[c for c in TIMING_COLUMNS if c in df])
    return df.sort_values(keys, kind="stable").reset_index(drop=True)


def test_an_interleaved_sweep_has_the_basic_launchers_numbers_and_resumes(
    tmp_path, monkeypatch, capfd
):
    from stbphd_cli.cli import main

    monkeypatch.chdir(tmp_path)
    args = [*SWEEP, "progress=false"]
    assert main([*args, "hydra/launcher=interleaved", "hydra.sweep.dir=turns"]) == 0
    out = capfd.readouterr()
    assert "Launching 4 jobs here, their trials in turns" in out.out + out.err
    assert main([*args, "hydra.sweep.dir=basic"]) == 0
    for name in ("summary.parquet", "trials.parquet"):
        got, want = frames(tmp_path / "turns", name), frames(tmp_path / "basic", name)
        assert len(got) == len(want) > 0
        pd.testing.assert_frame_equal(got, want)
    capfd.readouterr()
    assert main([*args, "hydra/launcher=interleaved", "hydra.sweep.dir=turns"]) == 0
    out = capfd.readouterr()
    assert "ran 0, skipped 4 (already complete), failed 0" in out.out + out.err


def test_a_failing_job_in_turns_is_recorded_and_the_others_run(tmp_path, monkeypatch, capfd):
    from stbphd_cli.cli import main

    fail_kf_at_accel_std(monkeypatch, 0.5)
    monkeypatch.chdir(tmp_path)
    sweep = ["run", "-m", "filter=kf", "filter.accel_std=0.01,0.5", "trials=2", "chunk=1"]
    assert main([*sweep, "progress=false", "hydra/launcher=interleaved", "hydra.sweep.dir=sw"]) == 1
    out = capfd.readouterr()
    assert "1 job(s) failed" in out.err and "filter.accel_std=0.5" in out.err
    assert "ran 1, skipped 0 (already complete), failed 1" in out.out + out.err
    assert len(frames(tmp_path / "sw", "summary.parquet")) == 2


def fake(name: str, parts: int, repeat: int = 0):
    from hydra_plugins.stbphd.interleaved_launcher import Turns

    job = SimpleNamespace(cfg=SimpleNamespace(repeat=repeat), stops_on_failure=False)
    return Turns(job, name, [np.array([i]) for i in range(parts)])


def test_turns_take_chunk_i_of_every_job_before_chunk_i_plus_1(monkeypatch):
    from hydra_plugins.stbphd import interleaved_launcher as il

    calls = []

    def run_chunk(pipeline, part):
        if pipeline == "bad" and part[0] == 1:
            raise RuntimeError("boom")
        calls.append((pipeline, int(part[0])))
        return (pipeline, int(part[0]))

    monkeypatch.setattr("stbphd_cli.pipeline.run_chunk", run_chunk)
    group = [fake("a", 3), fake("b", 3), fake("c", 2), fake("bad", 3)]
    il.take_turns(group)
    assert calls == [
        ("a", 0), ("b", 0), ("c", 0), ("bad", 0),  # turn 0 from the first job
        ("b", 1), ("c", 1), ("a", 1),  # turn 1 from the second; bad fails here
        ("a", 2), ("b", 2),  # turn 2: c has no third chunk, bad takes no more turns
    ]  # fmt: skip
    assert [t.outputs for t in group[:2]] == [[(n, i) for i in range(3)] for n in "ab"]
    assert str(group[3].error) == "boom" and group[3].outputs == [("bad", 0)]
    with pytest.raises(RuntimeError, match="boom"):  # fail_fast: the error stops the sweep
        stop = fake("bad", 2)
        stop.job.stops_on_failure = True
        il.take_turns([stop])


def test_repeats_take_their_turns_one_after_another():
    from hydra_plugins.stbphd.interleaved_launcher import by_repeat, rotated

    jobs = [fake("a", 1, 0), fake("b", 1, 1), fake("c", 1, 0), fake("d", 1, 1)]
    assert [[t.pipeline for t in g] for g in by_repeat(jobs)] == [["a", "c"], ["b", "d"]]
    assert [rotated([1, 2, 3], i) for i in range(4)] == [[1, 2, 3], [2, 3, 1], [3, 1, 2], [1, 2, 3]]
    assert rotated([], 5) == []
