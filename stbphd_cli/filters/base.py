"""What every filter returns per step, and the loop that drives a filter over a stream."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from stbphd_cli.filters.model import LinearModel
from stbphd_cli.scenario import Measurements, control_input


class StepOutput(NamedTuple):
    """est (K, 3): the extracted CoG set (K may be 0); est_cov (3, 3): position covariance
    of the first (heaviest) estimate, NaN if K = 0; kl: D_KL of the step (NaN if the filter
    has none); compensated: whether a correction was applied; ref (3,): the physics
    reference (NaN if none); cov_trace: trace of est_cov (m^2)."""

    est: np.ndarray
    est_cov: np.ndarray
    kl: float
    compensated: bool
    ref: np.ndarray


NAN3 = np.full(3, np.nan)
NAN33 = np.full((3, 3), np.nan)


class Filter(Protocol):
    """A filter holds frozen hyperparameters; its state is a frozen dataclass of arrays."""

    def init(self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None) -> Any:
        """The prior state; `rng` seeds filters that sample (only smc_phd)."""
        ...

    def step(self, state: Any, u: np.ndarray | None, Z: np.ndarray) -> tuple[Any, StepOutput]:
        """One time step. u (3,) is the control (None when the F/T sample was lost, in which
        case Z is empty and must be treated as missing data, not as a missed detection)."""
        ...


@dataclass(frozen=True)
class Trace:
    """A filter's outputs over N steps: est (N, Kmax, 3) NaN-padded with n_est (N,),
    est_cov (N, 3, 3), kl (N,), compensated (N,), ref (N, 3), seconds (total filter time)."""

    est: np.ndarray
    n_est: np.ndarray
    est_cov: np.ndarray
    kl: np.ndarray
    compensated: np.ndarray
    ref: np.ndarray
    seconds: float

    @property
    def first(self) -> np.ndarray:
        """The heaviest estimate per step (N, 3), NaN where none was extracted."""
        return self.est[:, 0, :]


def check_stream(meas: Measurements) -> None:
    """Refuse a malformed stream with a message naming what is wrong (ValueError)."""
    n = meas.available.shape[0]
    shapes = {"force": (meas.force, (n, 3)), "torque": (meas.torque, (n, 3)),
              "n_obs": (meas.n_obs, (n,)), "detected": (meas.detected, (n,))}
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
        raise ValueError(f"measurements.obs is not finite at step {int(np.flatnonzero(bad.any(axis=1))[0]) + 1}")


def run_filter(filt: Filter, model: LinearModel, meas: Measurements, m0: np.ndarray,
               P0: np.ndarray, rng: np.random.Generator | None = None) -> Trace:
    """Drive `filt` over the stream; time only the filter's own work. A filter with a
    compiled whole-stream loop (`run`, over the same kernel as its `step`) is handed the
    arrays at once; the others are stepped from Python."""
    check_stream(meas)
    n = meas.available.shape[0]
    u_all = control_input(meas.force, model.mass)
    clock = time.perf_counter
    if hasattr(filt, "run"):
        t0 = clock()
        out = filt.run(u_all, meas.available, meas.obs, meas.n_obs.astype(np.int64), m0, P0)
        seconds = clock() - t0
        kmax = max(1, int(out["n_est"].max(initial=0)))
        return Trace(est=out["est"][:, :kmax], n_est=out["n_est"], est_cov=out["est_cov"],
                     kl=out.get("kl", np.full(n, np.nan)),
                     compensated=out.get("compensated", np.zeros(n, dtype=bool)),
                     ref=out.get("ref", np.full((n, 3), np.nan)), seconds=seconds)
    outs: list[StepOutput] = []
    t0 = clock()
    state = filt.init(m0, P0, rng)
    for k in range(n):
        u = u_all[k] if meas.available[k] else None
        state, out = filt.step(state, u, meas.observations(k))
        outs.append(out)
    return collect(outs, clock() - t0)


def collect(outs: list[StepOutput], seconds: float) -> Trace:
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
