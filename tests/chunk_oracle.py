"""Simulated trials as one chunk, for the tests of the compiled chunk kernels against their
Python oracles: the chunk's inputs, the kernel run over it (whole, in parts, step by step)
and a filter's `reference_step` stepped over each trial's own stream."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stbphd_cli.filters import collect
from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs, advance
from stbphd_cli.pipeline.single import trial_inputs
from stbphd_cli.streams import MeasurementBatch


@dataclass
class Chunk:
    """B trials of filter `name`: filts and metas (Measurements) per trial, the chunk's
    inputs (each trial's control and noise from its own model), priors m0 (B, 6), P0."""

    filts: list
    metas: list
    inp: ChunkInputs
    m0: np.ndarray
    P0: np.ndarray

    @property
    def filt(self):
        return self.filts[0]


def chunk(make_cfg, name: str, ov, trials) -> Chunk:
    cfg = make_cfg(f"filter={name}", *ov)
    filts, metas, us, noise, m0s, batches = [], [], [], [], [], []
    for trial in trials:
        i = trial_inputs(cfg, trial)
        filt, meas, m0, P0 = i.filt, i.meas, i.m0, i.P0
        filts.append(filt)
        metas.append(meas)
        us.append(i.u)
        noise.append(filt.noise(1)[0])
        m0s.append(m0)
        batches.append(MeasurementBatch.of(meas))
    batch = MeasurementBatch.concat(batches)
    inp = ChunkInputs(
        np.array(us),
        batch.available,
        batch.obs,
        batch.off,
        np.array(noise),
        np.zeros(len(us), dtype=np.uint64),
    )
    return Chunk(filts, metas, inp, np.array(m0s), P0)


def run_kernel(c: Chunk, inp: ChunkInputs | None = None, rows=None, threads: bool = True):
    """The kernel over the chunk's trials `rows` (default all) from their priors: (state,
    outputs with cap estimate slots). threads False: one call on this thread."""
    rows = np.arange(len(c.filts)) if rows is None else np.asarray(rows)
    inp = (c.inp if inp is None else inp).rows(rows)
    f = c.filt
    st = f.initial_state(c.m0[rows], c.P0, inp.seeds)
    out = ChunkOutputs.empty(*inp.avail.shape, int(f.cap))
    if threads:
        advance(f.KERNEL, f.model.tau, st, inp, f.constants(), out)
    else:
        f.KERNEL(0, rows.size, f.model.tau, st, inp, f.constants(), out)
    return st, out


def step_slice(inp: ChunkInputs, t: int) -> ChunkInputs:
    """Step t of every trial as a one-step chunk (the flat observations as they are)."""
    return ChunkInputs(
        inp.u[:, t : t + 1],
        inp.avail[:, t : t + 1],
        inp.obs,
        inp.off[:, t : t + 2],
        inp.noise,
        inp.seeds,
    )


def run_steps(c: Chunk):
    """The kernel called once per step on the chunk, the state carried between calls:
    (state, outputs) as run_kernel's."""
    f, inp = c.filt, c.inp
    B, T = inp.avail.shape
    st = f.initial_state(c.m0, c.P0, inp.seeds)
    out = ChunkOutputs.empty(B, T, int(f.cap))
    for t in range(T):
        one = ChunkOutputs.empty(B, 1, int(f.cap))
        advance(f.KERNEL, f.model.tau, st, step_slice(inp, t), f.constants(), one)
        for full, part in zip(out.numbers(), one.numbers(), strict=True):
            full[:, t] = part[:, 0]
    return st, out


def oracle(c: Chunk, b: int):
    """Trial b through its filter's `reference_step` (Python): (Trace, final state)."""
    f, meas = c.filts[b], c.metas[b]
    u = c.inp.u[b]
    s = f.init(c.m0[b], c.P0)
    outs = []
    for k in range(meas.available.size):
        s, o = f.reference_step(s, u[k] if meas.available[k] else None, meas.observations(k))
        outs.append(o)
    return collect(outs), s


def assert_outputs_equal(a: ChunkOutputs, b: ChunkOutputs) -> None:
    """The same numbers (the seconds, a time, aside)."""
    for x, y in zip(a.numbers(), b.numbers(), strict=True):
        np.testing.assert_array_equal(x, y)


def assert_independent_of_chunk_and_threads(c: Chunk, trial: int = 3) -> None:
    """Trial `trial` alone, inside the whole chunk on threads, inside it on one thread, and
    the chunk split in two calls: the same numbers exactly."""
    B = len(c.filts)
    _, whole = run_kernel(c)
    _, alone = run_kernel(c, rows=[trial])
    _, single = run_kernel(c, threads=False)
    assert_outputs_equal(single, whole)
    assert_outputs_equal(alone, ChunkOutputs(*(x[trial : trial + 1] for x in whole)))
    halves = [run_kernel(c, rows=r)[1] for r in (range(0, B // 2 + 1), range(B // 2 + 1, B))]
    assert_outputs_equal(ChunkOutputs(*map(np.concatenate, zip(*halves, strict=True))), whole)


def assert_stream_equals_steps(c: Chunk):
    """One kernel call over the whole stream and one call per step carrying the state: the
    same outputs and final states exactly. Returns (state, outputs)."""
    st, out = run_kernel(c)
    st1, out1 = run_steps(c)
    assert_outputs_equal(out1, out)
    for x, y in zip(st, st1, strict=True):
        np.testing.assert_array_equal(x, y)
    return st, out
