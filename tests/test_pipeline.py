"""The one pipeline (pipeline/): a trial's numbers depend only on (seed, trial) -- not on the
chunk it runs in, the chunk size or the threads -- for every source and world; the closed
loop without correction is the open loop; the flat measurement layouts join and split
exactly; chunked Parquet is the whole; summation kernels equal numpy's."""

import time
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from stbphd_cli import results
from stbphd_cli.io import ParquetChunks
from stbphd_cli.jit import numpy_sum
from stbphd_cli.pipeline import prepare, resolve, run_chunk
from stbphd_cli.streams import MeasurementBatch

TIMING = ("comp_time_s", "comp_time_per_step_us", "cog_time_s")
HARD = ("loss=0.2", "sensor.clutter_rate=2", "T=1.5", "filter.kl_threshold=0.0")


def columns(job, arrays) -> tuple[pd.DataFrame, pd.DataFrame]:
    spec = job.spec
    summary, per_step = results.score(arrays, spec.tau, spec.metrics, spec.grasp)
    steps = pd.DataFrame(results.step_columns(arrays, per_step))
    rows = pd.DataFrame(results.summary_columns({}, arrays, summary))
    drop = dict(columns=list(TIMING), errors="ignore")
    return steps.drop(**drop), rows.drop(**drop)


def chunked(job, trials) -> tuple[pd.DataFrame, pd.DataFrame]:
    return columns(job, run_chunk(job, np.asarray(trials)))


def assert_same(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        pd.testing.assert_frame_equal(x.reset_index(drop=True), y.reset_index(drop=True))


CASES = [
    ("filter=stb_phd", *HARD),
    ("filter=stb_phd", *HARD, "world=paper"),
    ("filter=gm_phd", "world=paper", "T=1.5", "dropout=burst", "loss=0.3"),
    ("filter=kf", "world=paper", "T=1.5", "world.mass_source=scale"),
    ("filter=starting_point", "T=1.5", "meat=sim_blob"),
    ("filter=stb_phd", "T=1.0", "controller=posture", "world=paper"),
    ("filter=kf", "T=1.0", "mass=auto", "sensor.force_bias_std=1"),
]


@pytest.mark.parametrize("ov", CASES, ids=["-".join(c) for c in CASES])
def test_a_trial_is_the_same_alone_and_in_any_chunk(make_cfg, ov):
    """Every Parquet column but the timings: trial 5 alone equals trial 5 of a chunk of 7,
    and chunks of two make the whole."""
    job = prepare(resolve(make_cfg(*ov)))
    whole = chunked(job, range(7))
    alone = chunked(job, [5])
    steps, rows = whole
    assert_same(alone, (steps[steps.trial == 5], rows[rows.trial == 5]))
    pairs = [chunked(job, [i, i + 1]) for i in (0, 2, 4)] + [chunked(job, [6])]
    assert_same((pd.concat([p[0] for p in pairs]), pd.concat([p[1] for p in pairs])), whole)


def test_threads_do_not_change_the_numbers(make_cfg, monkeypatch):
    from stbphd_cli import jit

    job = prepare(resolve(make_cfg(*HARD)))
    two = chunked(job, range(9))
    monkeypatch.setattr(jit, "threads", lambda: 1)
    assert_same(chunked(job, range(9)), two)


@pytest.mark.parametrize("world", ["ideal", "paper"])
def test_closed_loop_with_no_correction_is_the_open_loop(make_cfg, world):
    """The closed-loop driver (a filter step at a time, the controller in the loop) with a
    controller that never tilts reproduces the one-way pipeline exactly: the same stages."""
    from stbphd_cli.pipeline.closed import run_closed
    from stbphd_cli.sim.controller import NoCorrection

    ov = (f"world={world}", "T=1.5", "loss=0.1", "sensor.clutter_rate=0.5")
    job = prepare(resolve(make_cfg(*ov)))
    open_loop = columns(job, run_chunk(job, np.arange(4)))
    closed = columns(job, run_closed(replace(job, controller=NoCorrection()), np.arange(4)))
    assert_same(closed, open_loop)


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


@pytest.mark.parametrize(
    "name",
    ["stb_phd", "gm_phd", "kf", "ukf", "lmb", "tpmbm", "phd_ha", "smc_phd", "starting_point"],
)
def test_times_are_each_trials_own(make_cfg, name):
    """comp_time_s is measured per trial (each kernel times each of its trials with the
    thread's CPU clock, jit.thread_clock), not a chunk's time divided by its trials: the
    trials of one chunk have different times, every one of them written."""
    job = prepare(resolve(make_cfg("T=2", f"filter={name}")))
    a = run_chunk(job, np.arange(20))
    assert (a.seconds > 0).all() and np.unique(a.seconds).size > 10


def test_a_run_does_not_import_scipy_linalg_or_pandas_and_blas_still_works(tmp_path):
    """jit's ensure_blas shim: a default run never imports scipy.linalg (numba's check no
    longer does, and no kernel of the run calls BLAS); a compiled function that does call
    BLAS still gets numpy's numbers (numba's C helpers import it on that first call). Nor
    does it import pandas or pyarrow.compute (io.arrow_array, report/labels.py): the run
    writes both files and prints its table without them."""
    import subprocess
    import sys

    from stbphd_cli.cli import main

    # compiled here first (an empty cache): the fresh process below loads every kernel
    assert main(["run", "trials=3", "progress=false", f"hydra.run.dir={tmp_path / 'w'}"]) == 0
    code = (
        "import sys; from stbphd_cli.cli import main; "
        f"main(['run', 'trials=3', 'progress=false', 'hydra.run.dir={tmp_path / 'r'}']); "
        "print('scipy.linalg' in sys.modules, 'pandas' in sys.modules, "
        "'pyarrow.compute' in sys.modules, 'numba.typed.typeddict' in sys.modules); "
        # numba.np.arraymath, whose import asks numba's ensure_blas (a cached kernel that
        # uses one of its functions loads it): still no scipy.linalg
        "import numba.np.arraymath; print('scipy.linalg' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # scipy.linalg, pandas, pyarrow.compute not loaded, nor the registries a compilation
    # needs (jit._load_own_kernel: the kernels came from the cache)
    assert r.stdout.split()[-5:] == ["False", "False", "False", "False", "False"]
    assert "ospa_pct" in r.stderr and "filter=stb_phd" in r.stderr  # the summary printed
    assert {p.name for p in (tmp_path / "r").glob("*.parquet")} == {
        "trials.parquet",
        "summary.parquet",
    }

    from numba import njit

    import stbphd_cli.jit  # noqa: F401 (the shim)

    @njit
    def blas(a, b):
        return np.dot(a, b), a @ b

    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(4, 5)), rng.normal(size=(5, 3))
    d, m = blas(a[0], b[:, 0].copy())
    assert np.isclose(d, a[0] @ b[:, 0]) and np.allclose(blas(a, b)[1], a @ b)


def test_only_the_packages_kernels_load_without_numbas_registries(monkeypatch):
    """jit._load_own_kernel: a function of another module (a user's plugin) is loaded by
    numba's own load_overload, registries refreshed; the package's by its cache alone."""
    import contextlib
    import types

    import stbphd_cli.jit as jit

    calls = []
    monkeypatch.setattr(jit, "_numba_load_overload", lambda *a: calls.append("numba") or "cres")

    class Cache:
        _guard_against_spurious_io_errors = contextlib.nullcontext

        def __init__(self, module):
            self._py_func = types.SimpleNamespace(__module__=module)

        def _load_overload(self, sig, ctx):
            calls.append("own")
            return "own cres"

    from numba.core.registry import cpu_target

    ctx = cpu_target.target_context
    assert jit._load_own_kernel(Cache("my_plugin.kernels"), (), ctx) == "cres"
    assert jit._load_own_kernel(Cache("stbphd_cli.draws"), (), ctx) == "own cres"
    assert calls == ["numba", "own"]


def test_the_kernels_clock_is_the_threads_cpu_time():
    """jit.thread_clock reads the clock time.thread_time reads: around compiled work of
    ~50 ms, the compiled difference lies within the Python one (which adds the call)."""
    from numba import njit

    from stbphd_cli.jit import thread_clock

    @njit(nogil=True)
    def busy(n, out):
        t0 = thread_clock()
        s = 0.0
        for i in range(n):
            s += np.sin(i * 1e-3)
        out[0] = thread_clock() - t0
        out[1] = t0
        return s

    out = np.zeros(2)
    busy(10, out)
    t0 = time.thread_time()
    busy(3_000_000, out)
    py = time.thread_time() - t0
    assert 0.01 < out[0] <= py + 1e-6 and out[0] > 0.8 * py
    assert abs(out[1] - t0) < py + 0.01  # the same clock, not another one's epoch


def test_steps_join_into_the_flat_layout():
    rng = np.random.default_rng(0)
    B, N = 3, 5
    counts = rng.integers(0, 3, size=(B, N))
    steps = []
    for k in range(N):
        n = counts[:, k]
        off = np.concatenate([[0], np.cumsum(n)])
        obs = rng.normal(size=(int(off[-1]), 3))
        f = rng.normal(size=(B, 1, 3))
        steps.append(MeasurementBatch(f, f, obs, np.stack([off[:-1], off[1:]], 1),
                                      np.ones((B, 1), bool), n[:, None] > 0))  # fmt: skip
    joined = MeasurementBatch.join_steps(steps)
    np.testing.assert_array_equal(joined.n_obs, counts)
    for b in range(B):
        for k in range(N):
            s = steps[k]
            want = s.obs[s.off[b, 0] : s.off[b, 1]]
            got = joined.obs[joined.off[b, k] : joined.off[b, k + 1]]
            np.testing.assert_array_equal(got, want)
    assert joined.off[0, 0] == 0 and (joined.off[1:, 0] == joined.off[:-1, -1]).all()


def test_chunked_parquet_is_the_whole(tmp_path):
    df = pd.DataFrame({"a": np.arange(10), "b": np.linspace(0, 1, 10)})
    with ParquetChunks(tmp_path / "x.parquet", "cfg: 1", "h") as w:
        w.write(df.iloc[:4])
        w.write(df.iloc[4:])
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "x.parquet"), df)
    assert not list(tmp_path.glob(".*.tmp"))


def test_numpy_columns_are_written_required_and_keep_their_nans(tmp_path):
    """Columns given as numpy numbers are required (not nullable) in the file: a NaN is a
    value, read back as NaN; the other columns (here strings) stay nullable."""
    import pyarrow.parquet as pq

    b = np.array([0.5, np.nan, 2.0, np.nan])
    cols = {"i": np.arange(4), "b": b, "ok": b > 1, "name": np.array(list("wxyz"), object)}
    with ParquetChunks(tmp_path / "x.parquet", "cfg: 1", "h") as w:
        w.write({k: v[:2] for k, v in cols.items()})
        w.write({k: v[2:] for k, v in cols.items()})
    schema = pq.read_schema(tmp_path / "x.parquet")
    assert [schema.field(n).nullable for n in cols] == [False, False, False, True]
    back = pd.read_parquet(tmp_path / "x.parquet")
    assert np.array_equal(back["b"].to_numpy(), b, equal_nan=True)
    assert back["i"].tolist() == [0, 1, 2, 3] and back["name"].tolist() == list("wxyz")


def test_numpy_columns_become_the_arrow_arrays_pyarrow_makes_of_them():
    """io.arrow_array (built from the buffers, without pandas) gives what pa.array gives a
    numpy column: numbers, NaNs as values, flags, text; an object column with None and a
    column converted to another type go to pa.array itself."""
    import pyarrow as pa

    from stbphd_cli.io import arrow_array, to_arrow

    rng = np.random.default_rng(3)
    n = 37  # not a multiple of 8: the flags' last byte is partial
    cols = {
        "x": np.where(rng.random(n) < 0.3, np.nan, rng.normal(size=n)),
        "strided": rng.normal(size=(n, 2))[:, 1],
        "i": rng.integers(-5, 5, n),
        "u": rng.integers(0, 5, n).astype(np.uint32),
        "f32": rng.normal(size=n).astype(np.float32),
        "ok": rng.random(n) < 0.5,
        "name": np.array([f"k{j % 3}é" for j in range(n)], dtype=object),
        "key": np.array(["stb_phd"] * n, dtype=object),  # one text throughout
        "none": np.array([None, "a"] * (n // 2) + ["b"], dtype=object),
    }
    for k, v in cols.items():
        got, want = arrow_array(v), pa.array(v)
        assert got.type == want.type and got.null_count == want.null_count, k
        assert got.to_pylist() == want.to_pylist() or k == "x", k
    x = arrow_array(cols["x"])
    assert x.null_count == 0 and np.array_equal(x.to_numpy(), cols["x"], equal_nan=True)
    assert arrow_array(cols["i"], pa.float64()).type == pa.float64()
    table = to_arrow(cols)
    assert table.num_rows == n and table.column_names == list(cols)


def test_measurement_columns_are_written_plain_and_the_rest_encoded(tmp_path):
    """io.encodings, from the first chunk: a float column of distinct values is PLAIN,
    uncompressed, without statistics; a few-valued float column (a time axis, zeros),
    counters and flags dictionary-encoded, Snappy, with statistics; every value read back
    bit for bit, NaNs included."""
    import pyarrow.parquet as pq

    rng = np.random.default_rng(0)
    n = 6000
    cols = {
        "trial": np.repeat(np.arange(n // 100), 100),
        "t": np.tile(np.arange(100) * 0.01, n // 100),
        "x": rng.normal(size=n),
        "zero": np.zeros(n),
        "nan": np.where(rng.random(n) < 0.3, np.nan, rng.normal(size=n)),
        "ok": rng.random(n) < 0.5,
    }
    with ParquetChunks(tmp_path / "x.parquet", "cfg: 1", "h") as w:
        w.write({k: v[:4000] for k, v in cols.items()})
        w.write({k: v[4000:] for k, v in cols.items()})
    meta = pq.ParquetFile(tmp_path / "x.parquet").metadata
    for g in range(meta.num_row_groups):
        col = {meta.schema.column(i).name: meta.row_group(g).column(i) for i in range(6)}
        for name in ("x", "nan"):
            c = col[name]
            assert c.compression == "UNCOMPRESSED" and not c.is_stats_set, name
            assert "RLE_DICTIONARY" not in c.encodings and "PLAIN_DICTIONARY" not in c.encodings
        for name in ("trial", "t", "zero", "ok"):
            c = col[name]
            assert c.compression == "SNAPPY" and c.is_stats_set, name
        for name in ("trial", "t", "zero"):
            assert {"RLE_DICTIONARY", "PLAIN_DICTIONARY"} & set(col[name].encodings), name
    back = pd.read_parquet(tmp_path / "x.parquet")
    for k, v in cols.items():
        assert np.array_equal(back[k].to_numpy(), v, equal_nan=True), k


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 127, 128, 129, 1000, 4097])
def test_pairwise_sum_is_numpys(n):
    a = np.random.default_rng(n).normal(size=n) * 1e3
    assert numpy_sum(a) == np.sum(a)


def test_a_borrowed_view_is_its_arrays_own_memory():
    """jit.borrowed: the view reads and writes the array's memory with its shape and
    strides (a row, and a column's strided slice), and leaves its reference count alone."""
    import sys

    from numba import njit

    from stbphd_cli.jit import borrowed

    @njit
    def through(a):
        row, col = borrowed(a[1]), borrowed(a[:, 2])
        row[0] = 5.0
        col[3] = 7.0
        return row.shape[0], row.strides[0], col.shape[0], col.strides[0], row.sum()

    a = np.arange(20.0).reshape(4, 5)
    refs = sys.getrefcount(a)
    assert through(a) == (5, 8, 4, 40, 5.0 + 6 + 7 + 8 + 9)
    assert a[1, 0] == 5.0 and a[3, 2] == 7.0 and a[0, 0] == 0.0
    assert sys.getrefcount(a) == refs


@pytest.mark.parametrize("name", ["stb_phd", "smc_phd"])
def test_time_runs_keeps_the_numbers_and_takes_each_trials_fastest(make_cfg, monkeypatch, name):
    """time_runs=3 runs each chunk's filter 3 times from its priors: the outputs are the
    first run's (those of time_runs=1, bit for bit) and each trial's seconds the minimum of
    its three runs (spied on the timed calls)."""
    import stbphd_cli.filters.compiled as compiled

    ov = (f"filter={name}", "T=1", "loss=0.2", "sensor.clutter_rate=1")
    one = run_chunk(prepare(resolve(make_cfg(*ov))), np.arange(5))
    timed = []
    real = compiled.advance

    def spy(*args, **kw):
        s = real(*args, **kw)
        if kw.get("timed"):
            timed.append(s.copy())
        return s

    monkeypatch.setattr(compiled, "advance", spy)
    three = run_chunk(prepare(resolve(make_cfg(*ov, "time_runs=3"))), np.arange(5))
    assert len(timed) == 3
    assert np.array_equal(three.seconds, np.minimum.reduce(timed))
    for f in ("est", "n_est", "est_cov", "kl"):
        assert np.array_equal(getattr(one, f), getattr(three, f), equal_nan=True), f


@pytest.mark.parametrize("time_runs, thread", [(1, "stbphd-chunk"), (3, "MainThread")])
def test_chunks_run_ahead_except_in_a_timing_run(make_cfg, monkeypatch, time_runs, thread):
    """run.ahead computes the next chunk on its own thread, except when the trials are being
    timed (time_runs > 1): then each chunk runs alone, in order, on the caller's thread."""
    import threading

    from stbphd_cli import run

    job = prepare(resolve(make_cfg("trials=3", "chunk=1", f"time_runs={time_runs}", "T=1")))
    names, real = [], run.run_chunk

    def spy(j, part):
        names.append(threading.current_thread().name)
        return real(j, part)

    monkeypatch.setattr(run, "run_chunk", spy)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1, thread_name_prefix="stbphd-chunk") as pool:
        out = list(run.ahead(job, run.chunks(3, 1), pool))
    assert [a.trial.tolist() for a in out] == [[0], [1], [2]]
    assert all(n.startswith(thread) for n in names) and len(names) == 3


@pytest.mark.parametrize("n, size", [(10000, 1024), (2000, 1024), (1000, 1024), (20, 8), (9, 8)])
def test_chunks_cover_the_trials_in_order_and_end_small(n, size):
    """run.chunks: every trial once, in order; chunks of `size` but the last, which is cut
    into a half and two quarters when there are several (a short tail after the last)."""
    from stbphd_cli import run

    parts = run.chunks(n, size)
    assert np.array_equal(np.concatenate(parts), np.arange(n))
    assert all(p.size == size for p in parts[:-3]) and max(p.size for p in parts) <= size
    if n > size:
        last = n - size * ((n - 1) // size)
        if last >= 8:
            tail = [p.size for p in parts[-3:]]
            assert sum(tail) == last and tail == [
                last // 2,
                3 * last // 4 - last // 2,
                last - 3 * last // 4,
            ]
        else:
            assert parts[-1].size == last
    else:
        assert len(parts) == 1


def numpy_observations(sn, k0, k1, ok, target):
    """The observation sets as step_range built them with numpy before they were compiled
    (sensing._observations): the oracle."""
    K = k1 - k0
    avail = sn.available[:, k0:k1]
    frame = np.full((sn.B, K), -1, dtype=np.int64)
    b_idx, f_idx = np.nonzero(ok)  # row-major: later frames overwrite earlier ones
    frame[b_idx, sn.frame_step[b_idx, f_idx] - k0] = f_idx
    detected = frame >= 0
    obs_true = np.zeros((sn.B, K, 3))
    bb, kk = np.nonzero(detected)
    ff = frame[bb, kk]
    obs_true[bb, kk] = target[bb, sn.frame_index[bb, ff]] + sn.frame_error[bb, ff]
    n_cl = np.diff(sn.clutter_off, axis=1)[:, k0:k1]
    n_obs = np.where(avail, detected.astype(np.int64) + n_cl, 0)
    off = np.concatenate([[0], np.cumsum(n_obs.ravel())]).astype(np.int64)
    starts = off[:-1].reshape(n_obs.shape)
    obs = np.empty((int(off[-1]), 3))
    true_rows = avail & detected
    obs[starts[true_rows]] = obs_true[true_rows]
    keep = np.repeat(avail.ravel(), n_cl.ravel())
    first = np.repeat((starts + true_rows).ravel(), n_cl.ravel())
    src0 = sn.clutter_off[:, k0:k1].ravel()
    rank = np.arange(keep.size) - np.repeat(np.cumsum(n_cl.ravel()) - n_cl.ravel(), n_cl.ravel())
    src = np.repeat(src0, n_cl.ravel()) + rank
    obs[(first + rank)[keep]] = sn.clutter[src[keep]]
    offsets = np.concatenate([starts, off[1:].reshape(n_obs.shape)[:, -1:]], axis=1)
    return obs, offsets, detected


@pytest.mark.parametrize(
    "ov",
    [
        ("loss=0.3", "sensor.clutter_rate=3"),  # lost steps, false points
        ("world=paper", "world.camera_latency_ms=70"),  # frames off the step grid, late
        ("sensor.p_detect=0.5", "sensor.clutter_rate=0.2"),
    ],
)
def test_compiled_observations_are_numpys(make_cfg, ov):
    """sensing._observations gives step_range's observation sets, offsets and detections of
    the numpy code it replaced, exactly, for the whole stream and for a range of steps; and
    camera_bias the numpy formula's value."""
    from stbphd_cli.pipeline import sensing
    from stbphd_cli.pipeline.truth import simulate

    job = prepare(resolve(make_cfg("trials=6", "T=1", *ov)))
    trials = np.arange(6)
    truth, _ = simulate(job, trials)
    sn = sensing.sensors(job.spec, job.spec.seed, trials, job.s, truth.mass)
    for k0, k1 in ((0, job.spec.steps), (3, 11)):
        sel = (sn.frame_step >= k0) & (sn.frame_step < k1)
        p = sensing.worlds.detect_probability(sn.world, sn.units.p_detect, sn.frame_time, None)
        ok = sel & (sn.frame_u < p)
        got = sensing._observations(
            k0, k1, ok, sn.frame_step, sn.frame_index, sn.frame_error, truth.target,
            np.ascontiguousarray(sn.available[:, k0:k1]), sn.clutter_off, sn.clutter,
        )  # fmt: skip
        want = numpy_observations(sn, k0, k1, ok, truth.target)
        assert got[0].shape[0] > 0
        for g, w in zip(got, want, strict=True):
            assert g.shape == w.shape and np.array_equal(g, w)
    b = np.arange(sn.B)[:, None]
    d = truth.target[b, sn.frame_index] - truth.fine.cog[b, sn.frame_index]
    used = (sn.frame_step >= 0)[..., None]
    mean = (d * used).sum(axis=1) / np.maximum(used.sum(axis=1), 1)
    want = np.linalg.norm(mean, axis=1)
    assert np.array_equal(sensing.camera_bias(sn, truth.fine.cog, truth.target), want)
