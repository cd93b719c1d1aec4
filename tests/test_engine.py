"""The batched engine (engine.py) against the per-trial path (trial.py), and the pieces
that make the two agree bit for bit: the vectorised seeding, the prior draw, numpy's
summation order, the density kernel, the flat measurement layout, chunked Parquet."""

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from stbphd_cli import engine, results
from stbphd_cli.io import ParquetChunks
from stbphd_cli.jit import numpy_sum
from stbphd_cli.sim.meat import relative_batch
from stbphd_cli.sim.scenario import STREAMS, trial_rngs
from stbphd_cli.sim.seeding import TrialStreams
from stbphd_cli.sim.sensors import SensorNoise, measure_batch, stack_noise
from stbphd_cli.trial import resolve, trial_arrays

TIMING = ("comp_time_s", "comp_time_per_step_us", "cog_time_s")
HARD = ("loss=0.2", "sensor.clutter_rate=2", "T=1.5", "filter.kl_threshold=0.0")


def columns(spec, arrays) -> tuple[pd.DataFrame, pd.DataFrame]:
    summary, per_step = results.score(arrays, float(spec.tau), spec.metrics, spec.grasp)
    steps = pd.DataFrame(results.step_columns(arrays, per_step))
    rows = pd.DataFrame(results.summary_columns({}, arrays, summary))
    return steps.drop(columns=list(TIMING), errors="ignore"), rows.drop(
        columns=list(TIMING), errors="ignore"
    )


def per_trial(spec, trials) -> tuple[pd.DataFrame, pd.DataFrame]:
    return columns(spec, results.concat([trial_arrays(spec, int(t))[0] for t in trials]))


def batched(spec, trials) -> tuple[pd.DataFrame, pd.DataFrame]:
    return columns(spec, engine.run_chunk(engine.prepare(spec), np.asarray(trials)))


def assert_same(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        pd.testing.assert_frame_equal(x.reset_index(drop=True), y.reset_index(drop=True))


CASES = [
    ("stb_phd", ()),
    ("stb_phd", HARD),
    ("stb_phd", (*HARD, "world=paper")),
    ("gm_phd", HARD),
    ("gm_phd", ("world=paper", "T=1.5")),
    ("kf", HARD),
    ("kf", ("world=paper", "T=1.5", "loss=0.3")),
    ("starting_point", HARD[:3]),
]


@pytest.mark.parametrize(
    "name,ov", CASES, ids=[f"{n}-{'-'.join(o) or 'default'}" for n, o in CASES]
)
def test_batched_equals_per_trial(make_cfg, name, ov):
    """Every Parquet column but the timings, trial by trial: the engine's chunk of six
    trials is the per-trial loop's six trials, exactly."""
    ov = [o for o in ov if name == "stb_phd" or not o.startswith("filter.kl")]
    spec = resolve(make_cfg(f"filter={name}", *ov))
    assert engine.supports(spec) is None
    assert_same(batched(spec, range(6)), per_trial(spec, range(6)))


def test_a_trial_is_the_same_alone_and_in_any_chunk(make_cfg):
    spec = resolve(make_cfg(*HARD))
    whole = batched(spec, range(7))
    alone = batched(spec, [5])
    pairs = [batched(spec, [i, i + 1]) for i in (0, 2, 4)] + [batched(spec, [6])]
    steps, rows = whole
    assert_same(alone, (steps[steps.trial == 5], rows[rows.trial == 5]))
    assert_same(
        (pd.concat([p[0] for p in pairs]), pd.concat([p[1] for p in pairs])),
        (steps, rows),
    )


def test_run_job_chunks_do_not_change_the_files(make_cfg, tmp_path):
    from stbphd_cli.run import run_job

    out = {}
    for chunk in (3, 1024):
        cfg = make_cfg("trials=7", f"chunk={chunk}", "progress=false", *HARD[:2])
        run_job(cfg, tmp_path / str(chunk))
        out[chunk] = [
            pd.read_parquet(tmp_path / str(chunk) / f).drop(columns=list(TIMING), errors="ignore")
            for f in ("summary.parquet", "trials.parquet")
        ]
    assert_same(out[3], out[1024])


def test_engine_refuses_what_it_cannot_batch(make_cfg):
    assert "no batched integrator" in engine.supports(resolve(make_cfg("dynamics=lattice")))
    assert "no batched kernel" in engine.supports(resolve(make_cfg("filter=smc_phd")))
    assert "closed loop" in engine.supports(resolve(make_cfg("controller=posture")))


@pytest.mark.parametrize("seed", [0, 1, 7, 2**31 + 5, 2**63 + 11])
def test_vectorised_seeding_is_numpys_seed_sequence(seed):
    trials = np.array([0, 1, 2, 99, 12345, 2**32 - 1])
    streams = TrialStreams(seed, trials, STREAMS)
    for i, t in enumerate(trials):
        got = {k: g.random(4) for k, g in streams(i).items()}
        want = {k: g.random(4) for k, g in trial_rngs(seed, int(t)).items()}
        for k in STREAMS:
            np.testing.assert_array_equal(got[k], want[k])


def test_prior_draw_is_numpys_multivariate_normal():
    A = np.random.default_rng(3).normal(size=(6, 6))
    P0 = A @ A.T + 0.1 * np.eye(6)
    u, s, _ = np.linalg.svd(P0)
    for seed in range(20):
        want = np.random.default_rng(seed).multivariate_normal(np.zeros(6), P0)
        got = engine._multivariate_normal(np.random.default_rng(seed), u * np.sqrt(s))
        np.testing.assert_array_equal(got, want)


def test_pairwise_sum_is_numpys_summation_order():
    rng = np.random.default_rng(0)
    for n in [*range(0, 40), 127, 128, 129, 255, 256, 1000, 1331, 4097]:
        x = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, size=n)
        assert numpy_sum(x) == np.sum(x), n


def test_density_kernel_is_the_numpy_formula():
    rng = np.random.default_rng(1)
    phases = rng.uniform(-20, 20, size=(5, 1331, 6))
    amp = rng.uniform(0.05, 0.3, size=5)
    f = np.cos(phases).sum(axis=2)
    f -= f.mean(axis=1, keepdims=True)
    f *= (amp / f.std(axis=1))[:, None]
    np.testing.assert_array_equal(relative_batch(phases, amp), f)


def test_flat_measurements_by_brute_force():
    """Step k of trial b: the true observation first (if detected), then its false points;
    nothing on a lost step; the offsets index the flat rows."""
    rng = np.random.default_rng(2)
    B, N = 3, 40
    noises = []
    for _ in range(B):
        n_cl = rng.poisson(1.5, size=N)
        noises.append(
            SensorNoise(
                rng.normal(size=(N, 3)),
                rng.normal(size=(N, 3)),
                rng.normal(size=(N, 3)),
                rng.random(N),
                rng.normal(size=(int(n_cl.sum()), 3)),
                np.concatenate([[0], np.cumsum(n_cl)]).astype(np.int64),
                rng.random(N) > 0.3,
            )
        )
    target, force, torque = (rng.normal(size=(B, N, 3)) for _ in range(3))
    meas = measure_batch(target, force, torque, stack_noise(noises), 0.7)
    for b, nz in enumerate(noises):
        one = meas.trial(b)
        for k in range(N):
            want = []
            if nz.available[k]:
                if nz.u_detect[k] < 0.7:
                    want.append(target[b, k] + nz.obs[k])
                want += list(nz.clutter[nz.clutter_off[k] : nz.clutter_off[k + 1]])
            got = one.observations(k)
            np.testing.assert_array_equal(got, np.array(want).reshape(-1, 3))
            a, e = meas.off[b, k], meas.off[b, k + 1]
            np.testing.assert_array_equal(meas.obs[a:e], got)
        np.testing.assert_array_equal(
            np.isnan(meas.force[b]).all(axis=1), ~nz.available.astype(bool)
        )


def test_parquet_chunks_leave_nothing_when_a_run_fails(tmp_path):
    target = tmp_path / "trials.parquet"
    with pytest.raises(RuntimeError, match="boom"):
        with ParquetChunks(target, "a: 1\n", "h") as out:
            out.write(pd.DataFrame({"x": [1.0, 2.0]}))
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with ParquetChunks(target, "a: 1\n", "h") as out:
        out.write(pd.DataFrame({"x": [1.0, 2.0]}))
        out.write(pd.DataFrame({"x": [3.0]}))
    assert pd.read_parquet(target).x.tolist() == [1.0, 2.0, 3.0]


def test_cached_kernels_reload_in_a_fresh_process(tmp_path):
    """numba's cache written by one interpreter and read by the next gives the same
    numbers (a recursive cached function once crashed on reload)."""
    code = (
        "import numpy as np; from stbphd_cli.sim.meat import relative_batch;"
        "p = np.random.default_rng(0).uniform(-5, 5, (2, 50, 4));"
        "print(repr(relative_batch(p, np.array([0.1, 0.2])).sum()))"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    first, second = (
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        ).stdout
        for _ in range(2)
    )
    assert any(tmp_path.rglob("*.nbi"))
    assert first == second and first.strip()
