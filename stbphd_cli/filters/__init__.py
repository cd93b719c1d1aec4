"""The filters: one protocol, what every filter returns, and the loop that drives one over
a measurement stream.

A filter is a frozen dataclass of hyperparameters, registered by name (registry.FILTERS):

    Params   its config schema (a dataclass whose fields carry their ranges, fields.param)
    CHECKS   cross-field rules the ranges cannot say: (key, allowed, fn(params) -> bool)
    build(params, model) -> filter            from its Params and the shared CoG model
    init(m0, P0, rng) -> state                the prior; states are frozen dataclasses
    step(state, u, Z) -> (state, StepOutput)  one time step (u None: a lost F/T sample)
    run(u, meas, m0, P0, rng) -> StreamOutput the whole stream (u (N, 3) the control of
                                              every step): FilterBase steps in Python;
                                              a ChunkFilter runs its compiled kernel

A module here imports only streams, units, fields, registry and filters/*: the filters know
nothing of the simulator (see tests/test_layout.py).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, NamedTuple, Protocol

import numpy as np

from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs, run_streams
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.streams import MeasurementBatch, Measurements, control_input

NAN3 = np.full(3, np.nan)
NAN33 = np.full((3, 3), np.nan)


class StepOutput(NamedTuple):
    """est (K, 3): the extracted CoG set (K may be 0); est_cov (3, 3): position covariance
    of the first (heaviest) estimate, NaN if K = 0; kl: D_KL of the step (NaN if the filter
    has none); compensated: whether a correction was applied; ref (3,): the physics
    reference (NaN if none)."""

    est: np.ndarray
    est_cov: np.ndarray
    kl: float
    compensated: bool
    ref: np.ndarray


@dataclass(frozen=True)
class StreamOutput:
    """A filter's outputs over N steps: est (N, Kmax, 3) NaN-padded with n_est (N,),
    est_cov (N, 3, 3), kl (N,), compensated (N,), ref (N, 3)."""

    est: np.ndarray
    n_est: np.ndarray
    est_cov: np.ndarray
    kl: np.ndarray
    compensated: np.ndarray
    ref: np.ndarray

    @classmethod
    def empty(cls, B: int, N: int, slots: int) -> "StreamOutput":
        """B trials of N steps with no estimate (NaN, zero counts), typed as a batched
        filter's outputs are."""
        return cls(
            np.full((B, N, slots, 3), np.nan),
            np.zeros((B, N), dtype=np.int64),
            np.full((B, N, 3, 3), np.nan),
            np.full((B, N), np.nan),
            np.zeros((B, N), dtype=np.bool_),
            np.full((B, N, 3), np.nan),
        )

    def row(self, b: int) -> "StreamOutput":
        """Trial b of a batched output (every array with a leading trial axis)."""
        return StreamOutput(
            self.est[b],
            self.n_est[b],
            self.est_cov[b],
            self.kl[b],
            self.compensated[b],
            self.ref[b],
        )


@dataclass(frozen=True)
class Trace(StreamOutput):
    """StreamOutput plus `seconds`, the filter's own time over the stream."""

    seconds: float = 0.0

    @property
    def first(self) -> np.ndarray:
        """The heaviest estimate per step (N, 3), NaN where none was extracted."""
        return self.est[:, 0, :]


class Filter(Protocol):
    """What run_filter, the closed loop, the config and the registry rely on."""

    Params: ClassVar[type]
    CHECKS: ClassVar[tuple]

    @classmethod
    def build(cls, params: Any, model: LinearModel) -> "Filter": ...

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> Any: ...

    def step(self, state: Any, u: np.ndarray | None, Z: np.ndarray) -> tuple[Any, StepOutput]: ...

    def run(
        self,
        u: np.ndarray,
        meas: Measurements,
        m0: np.ndarray,
        P0: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> StreamOutput: ...


class FilterBase:
    """The protocol's defaults: no cross-field checks, and `run` stepping from Python."""

    CHECKS: ClassVar[tuple[tuple[str, str, Callable[[Any], bool]], ...]] = ()

    def run(
        self,
        u: np.ndarray,
        meas: Measurements,
        m0: np.ndarray,
        P0: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> StreamOutput:
        """Step through the stream: u (N, 3) the control of every step (ignored where the
        F/T sample was lost), meas its observations."""
        state = self.init(m0, P0, rng)  # type: ignore[attr-defined]
        outs = []
        for k in range(meas.available.shape[0]):
            uk = u[k] if meas.available[k] else None
            state, out = self.step(state, uk, meas.observations(k))  # type: ignore[attr-defined]
            outs.append(out)
        return collect(outs)


class ChunkFilter(FilterBase):
    """A filter that runs as a compiled chunk kernel (filters/compiled/__init__.py: the
    contract). Subclasses give KERNEL (the <f>_advance function), `constants()` (its
    Constants) and `initial_state(m0, P0, seeds)`; `q_miss` (sigma_miss^2) and `cap` (the most
    estimates a step can extract) are attributes or properties. `run_chunk` runs B whole
    streams, `run` one (the numbers `step` gives: tested)."""

    KERNEL: ClassVar[Callable]  # staticmethod(<f>_advance): a numba dispatcher binds as a method

    def noise(self, B: int) -> np.ndarray:
        """[q, q_miss] (B, 2) of this filter's model for B trials."""
        return np.broadcast_to([self.model.q, self.q_miss], (B, 2)).copy()  # type: ignore[attr-defined]

    def run_chunk(
        self, inp: ChunkInputs, m0: np.ndarray, P0: np.ndarray, slots: int = 4, runs: int = 1
    ) -> tuple[ChunkOutputs, np.ndarray]:
        """B whole streams from the priors m0 (B, 6), P0 (6, 6) (compiled.run_streams), and
        each trial's seconds (B,), the fastest of `runs` runs."""

        def init(rows: np.ndarray):
            return self.initial_state(m0[rows], P0, inp.seeds[rows])  # type: ignore[attr-defined]

        cap = int(self.cap)  # type: ignore[attr-defined]
        tau = self.model.tau  # type: ignore[attr-defined]
        k = self.constants()  # type: ignore[attr-defined]
        return run_streams(self.KERNEL, init, tau, inp, k, min(slots, cap), cap, runs)

    def run(
        self,
        u: np.ndarray,
        meas: Measurements,
        m0: np.ndarray,
        P0: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> StreamOutput:
        batch = MeasurementBatch.of(meas)
        seeds = np.array([seed_of(rng)], dtype=np.uint64)
        inp = ChunkInputs(u[None], batch.available, batch.obs, batch.off, self.noise(1), seeds)
        out, _ = self.run_chunk(inp, m0[None], P0)
        return StreamOutput(*(x[0] for x in out.numbers()))


def seed_of(rng: np.random.Generator | None) -> int:
    """A trial's filter seed (uint64) drawn from its generator (0 without one)."""
    return 0 if rng is None else int(rng.integers(2**63))


def check_stream(meas: Measurements) -> None:
    """Refuse a malformed stream with a message naming what is wrong (ValueError)."""
    n = meas.available.shape[0]
    shapes = {
        "force": (meas.force, (n, 3)),
        "torque": (meas.torque, (n, 3)),
        "n_obs": (meas.n_obs, (n,)),
        "detected": (meas.detected, (n,)),
    }
    for name, (arr, shape) in shapes.items():
        if arr.shape != shape:
            raise ValueError(f"measurements.{name} has shape {arr.shape}, expected {shape}")
    if meas.obs.ndim != 3 or meas.obs.shape[0] != n or meas.obs.shape[2] != 3:
        raise ValueError(f"measurements.obs has shape {meas.obs.shape}, expected ({n}, M, 3)")
    bad = ~np.isfinite(meas.force[meas.available]).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(meas.available)[bad][0])
        raise ValueError(f"measurements.force is not finite at available step {k + 1}")
    if (meas.n_obs < 0).any() or (meas.n_obs > meas.obs.shape[1]).any():
        raise ValueError("measurements.n_obs out of range of measurements.obs")
    real = np.arange(meas.obs.shape[1])[None, :] < meas.n_obs[:, None]  # (n, M): not padding
    bad = real & ~np.isfinite(meas.obs).all(axis=2)
    if bad.any():
        k = int(np.flatnonzero(bad.any(axis=1))[0]) + 1
        raise ValueError(f"measurements.obs is not finite at step {k}")


def run_filter(
    filt: Filter,
    model: LinearModel,
    meas: Measurements,
    m0: np.ndarray,
    P0: np.ndarray,
    rng: np.random.Generator | None = None,
    u: np.ndarray | None = None,
) -> Trace:
    """Drive `filt` over the stream (its `run`); time only the filter's own work. The
    control input is u = F / model.mass + g unless given (N, 3) (mass=auto: F / M_k + g)."""
    check_stream(meas)
    u = control_input(meas.force, model.mass) if u is None else u
    t0 = time.thread_time()  # CPU time, as jit.on_threads times the chunk kernels
    out = filt.run(u, meas, m0, P0, rng)
    seconds = time.thread_time() - t0
    kmax = max(1, int(out.n_est.max(initial=0)))
    return Trace(
        out.est[:, :kmax], out.n_est, out.est_cov, out.kl, out.compensated, out.ref, seconds
    )


def collect(outs: list[StepOutput], seconds: float = 0.0) -> Trace:
    """Stack per-step outputs into a Trace."""
    n = len(outs)
    kmax = max(1, max((o.est.shape[0] for o in outs), default=1))
    est = np.full((n, kmax, 3), np.nan)
    for k, o in enumerate(outs):
        est[k, : o.est.shape[0]] = o.est
    return Trace(
        est=est,
        n_est=np.array([o.est.shape[0] for o in outs]),
        est_cov=np.array([o.est_cov for o in outs]),
        kl=np.array([o.kl for o in outs]),
        compensated=np.array([o.compensated for o in outs]),
        ref=np.array([o.ref for o in outs]),
        seconds=seconds,
    )
