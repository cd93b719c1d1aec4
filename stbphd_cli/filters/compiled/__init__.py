"""Compiled filter kernels over a chunk of trials: the one way every filter runs.

The contract every kernel module here follows (phd.py, kf.py, and one module per other
filter):

    <F>Constants   a NamedTuple of the filter's frozen hyperparameters (arrays and numbers)
    <F>State       a NamedTuple of arrays, every one with a leading trial axis B: the state of
                   B trials between steps, updated in place; `status` (B,) is 0, or NOT_PD
                   once a covariance lost positive definiteness (the trial then stops)
    <f>_state(...) -> <F>State       the prior of B trials (numpy, from m0 (B, 6), P0, ...)
    <f>_advance(b0, b1, tau, st, inp, k, out)
                   @njit(cache=True, nogil=True): trials b0 .. b1 - 1 through the T steps of
                   `inp` (ChunkInputs) from the state they are in, step t's outputs written to
                   row t of `out` (ChunkOutputs); tau (s) the step (the Tracker's may change
                   from call to call); trial b reads and writes only row b, so a trial's
                   numbers do not depend on the chunk it runs in or on the threads; each
                   trial's CPU seconds (jit.thread_clock from its start to its end) into
                   out.seconds[b].

One call with all N steps runs open-loop streams (run_streams); a call per step runs the
closed loop (the controller needs each estimate before the next step) and the online Tracker.
The per-step Python classes of filters/*.py (`step`) are these kernels' test oracles.

Layouts. Inputs of B trials over T steps: u (B, T, 3) the control of every step (F/M + g; read
only where the F/T sample arrived), avail (B, T), the observations flat, obs (K, 3), step t of
trial b owning rows off[b, t] : off[b, t + 1] (off (B, T + 1), int64), noise (B, 2) the process
noise intensities [q, q_miss] (Q = q G G^T, a lost step's Q + q_miss G G^T: filters/model.py),
seeds (B,) uint64 the trials' own randomness (particle filters). Outputs: est (B, T, S, 3)
NaN-padded (S estimate slots), n_est (B, T) the estimates extracted (may exceed S: see
run_streams), est_cov (B, T, 3, 3) of the heaviest, kl (B, T), fired (B, T), refs (B, T, 3),
seconds (B,) of the last call (0 for a trial that had stopped).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from stbphd_cli.filters.compiled.algebra import NOT_PD
from stbphd_cli.jit import on_threads


class ChunkInputs(NamedTuple):
    u: np.ndarray
    avail: np.ndarray
    obs: np.ndarray
    off: np.ndarray
    noise: np.ndarray
    seeds: np.ndarray

    def rows(self, idx: np.ndarray) -> "ChunkInputs":
        """The trials idx as a chunk (their observations keep their flat indices)."""
        return ChunkInputs(
            self.u[idx], self.avail[idx], self.obs, self.off[idx], self.noise[idx], self.seeds[idx]
        )


class ChunkOutputs(NamedTuple):
    est: np.ndarray
    n_est: np.ndarray
    est_cov: np.ndarray
    kl: np.ndarray
    fired: np.ndarray
    refs: np.ndarray
    seconds: np.ndarray

    @classmethod
    def empty(cls, B: int, T: int, slots: int) -> "ChunkOutputs":
        """B trials of T steps with no estimate yet (NaN, zero counts and seconds)."""
        return cls(
            np.full((B, T, slots, 3), np.nan),
            np.zeros((B, T), dtype=np.int64),
            np.full((B, T, 3, 3), np.nan),
            np.full((B, T), np.nan),
            np.zeros((B, T), dtype=np.bool_),
            np.full((B, T, 3), np.nan),
            np.zeros(B),
        )

    def numbers(self) -> tuple:
        """The outputs with a step axis, all but the seconds: what a trial computed (its
        seconds are its time, never the same twice)."""
        return tuple(self)[:-1]


def check_status(status: np.ndarray) -> None:
    """Refuse a chunk in which a trial's covariance lost positive definiteness (what the
    generic kernels raise: gaussian._chol)."""
    if (status == NOT_PD).any():
        raise np.linalg.LinAlgError("matrix is not positive definite")


def advance(
    kernel, tau: float, st, inp: ChunkInputs, k, out: ChunkOutputs, timed: bool = False
) -> np.ndarray | None:
    """kernel(b0, b1, tau, st, inp, k, out) over the chunk's trials on threads
    (jit.on_threads); timed: each trial's own seconds (B,), out.seconds (the kernel's
    thread_clock: the CPU time of the thread that ran it)."""
    on_threads(kernel, inp.avail.shape[0], float(tau), st, inp, k, out)
    check_status(st.status)
    return out.seconds.copy() if timed else None


def run_streams(
    kernel, init: Callable[[np.ndarray], tuple], tau: float, inp: ChunkInputs, k, slots: int,
    cap: int, runs: int = 1,
) -> tuple[ChunkOutputs, np.ndarray]:  # fmt: skip
    """Every trial's whole stream from its prior (init(rows) -> the state of those trials)
    with `slots` estimate slots a step, and each trial's seconds (B,); a trial that extracts
    more at some step is run again from its prior with `cap` slots (the same numbers: a
    trial's stream depends on nothing else), so the outputs hold every estimate.
    runs > 1: the chunk runs again from its priors runs - 1 times, each trial's seconds the
    fastest of its runs (other work on the machine only adds time; timeit's rule) and its
    numbers the first run's (a rerun gives the same: it is a function of its inputs)."""
    B, T = inp.avail.shape
    out = ChunkOutputs.empty(B, T, slots)
    seconds = advance(kernel, tau, init(np.arange(B)), inp, k, out, timed=True)
    for _ in range(runs - 1):
        again = advance(
            kernel, tau, init(np.arange(B)), inp, k, ChunkOutputs.empty(B, T, slots), timed=True
        )
        seconds = np.minimum(seconds, again)
    over = np.flatnonzero((out.n_est > slots).any(axis=1))
    if over.size == 0 or slots >= cap:
        return out, seconds
    again = ChunkOutputs.empty(over.size, T, cap)
    advance(kernel, tau, init(over), inp.rows(over), k, again)
    est = np.full((B, T, cap, 3), np.nan)
    est[:, :, :slots] = out.est
    est[over] = again.est
    return out._replace(est=est), seconds
