"""What flows between the roles: the true trajectory (sim -> scoring), the measurement
stream (sim or a recording -> filters) and the control input the filters derive from it.
Plain frozen dataclasses of arrays; nothing here knows where the data came from.

Data flow: config -> sim -> streams -> filters -> scoring -> Parquet -> report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stbphd_cli.units import GRAVITY


@dataclass(frozen=True)
class Truth:
    """The true grasp over N steps: t (N+1,); cog, vel (N+1, 3); force, torque (N, 3) the
    claw wrench applied over step k -> k+1 (force on the cut, torque about the grasp
    centre); grip, grip_vel (N+1, 3) the grasp centre's position and velocity; the cut's
    mass (kg), volume (m^3) and claw contact points claws (n, 3) at grasp; the cut's
    geometric centroid (N+1, 3) (what a camera sees); and, on the simulator's fine grid of
    `substeps` samples per step, the claw force force_fine (N substeps, 3) and the gripper's
    acceleration grip_acc_fine (N substeps, 3), from which the F/T sensor's reading is made.
    A recording's Truth is NaN where it has none (and None for the fine series)."""

    t: np.ndarray
    cog: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    grip: np.ndarray
    grip_vel: np.ndarray
    mass: float
    volume: float
    claws: np.ndarray
    centroid: np.ndarray | None = None
    force_fine: np.ndarray | None = None
    grip_acc_fine: np.ndarray | None = None
    substeps: int = 1


@dataclass(frozen=True)
class Measurements:
    """What the estimator sees at steps k = 1..N.

    force (N, 3): F/T force sample over step k-1 -> k (N); torque (N, 3);
    obs (N, Mmax, 3) CoG observations padded with NaN, n_obs (N,) how many are real;
    available (N,) whether the F/T sample of step k arrived (if not, force, torque and the
    observations of that step are lost: NaN and n_obs = 0); detected (N,) whether the true
    CoG produced an observation.
    """

    force: np.ndarray
    torque: np.ndarray
    obs: np.ndarray
    n_obs: np.ndarray
    available: np.ndarray
    detected: np.ndarray

    def observations(self, k: int) -> np.ndarray:
        """The observation set of step k+1 (0-based row k): (M, 3)."""
        return self.obs[k, : self.n_obs[k]]


def control_input(force: np.ndarray, mass) -> np.ndarray:
    """u = F_grasp / M + g (paper Section 3.1), the acceleration the force implies:
    force (..., 3) in N -> (..., 3) in m/s^2; M a number, or broadcast against force
    ((..., 1): a mass per step)."""
    return force / mass + GRAVITY


@dataclass(frozen=True)
class MeasurementBatch:
    """The measurement streams of B trials of N steps, observations in a flat layout (no
    padding to the largest set): force, torque (B, N, 3); obs (K, 3) every observation, step
    k of trial b owning rows off[b, k] : off[b, k + 1] (off (B, N + 1), int64); available,
    detected (B, N) as in Measurements."""

    force: np.ndarray
    torque: np.ndarray
    obs: np.ndarray
    off: np.ndarray
    available: np.ndarray
    detected: np.ndarray

    @property
    def n_obs(self) -> np.ndarray:
        """(B, N) observations per step."""
        return np.diff(self.off, axis=1)

    @classmethod
    def of(cls, meas: Measurements) -> "MeasurementBatch":
        """One trial's padded stream as a batch of one."""
        n_obs = np.asarray(meas.n_obs, dtype=np.int64)
        real = np.arange(meas.obs.shape[1])[None, :] < n_obs[:, None]
        off = np.concatenate([[0], np.cumsum(n_obs)])[None, :]
        return cls(
            meas.force[None],
            meas.torque[None],
            np.ascontiguousarray(meas.obs[real]),
            off.astype(np.int64),
            meas.available[None],
            meas.detected[None],
        )

    def first_obs(self) -> np.ndarray:
        """The first observation of every step (B, N, 3), NaN where there is none."""
        out = np.full(self.force.shape, np.nan)
        has = self.n_obs > 0
        out[has] = self.obs[self.off[:, :-1][has]]
        return out

    def trial(self, b: int) -> Measurements:
        """Trial b as padded Measurements (observation sets padded to the largest)."""
        n_obs = self.n_obs[b]
        width = max(1, int(n_obs.max()) if n_obs.size else 1)
        obs = np.full((n_obs.size, width, 3), np.nan)
        rows = np.arange(width)[None, :] < n_obs[:, None]
        obs[rows] = self.obs[self.off[b, 0] : self.off[b, -1]]
        return Measurements(
            self.force[b], self.torque[b], obs, n_obs, self.available[b], self.detected[b]
        )

    @staticmethod
    def join_steps(steps: list["MeasurementBatch"]) -> "MeasurementBatch":
        """The streams of B trials from batches of the same trials over consecutive steps
        (the closed loop's, one step each), trial by trial in the flat layout."""
        n_obs = np.concatenate([b.n_obs for b in steps], axis=1)  # (B, N)
        src = np.concatenate([b.off[:, :-1] for b in steps], axis=1)  # each step's first row
        base = np.cumsum([0] + [b.obs.shape[0] for b in steps[:-1]])
        src = src + np.repeat(base, [b.n_obs.shape[1] for b in steps])[None, :]
        flat = n_obs.ravel()
        off = np.concatenate([[0], np.cumsum(flat)]).astype(np.int64)
        rank = np.arange(off[-1]) - np.repeat(off[:-1], flat)
        obs_all = np.concatenate([b.obs for b in steps]) if steps else np.zeros((0, 3))
        obs = obs_all[np.repeat(src.ravel(), flat) + rank]
        B, N = n_obs.shape
        offsets = np.concatenate([off[:-1].reshape(B, N), off[1:].reshape(B, N)[:, -1:]], axis=1)
        cat = lambda name: np.concatenate([getattr(b, name) for b in steps], axis=1)  # noqa: E731
        return MeasurementBatch(
            cat("force"), cat("torque"), obs, offsets, cat("available"), cat("detected")
        )

    @staticmethod
    def concat(batches: list["MeasurementBatch"]) -> "MeasurementBatch":
        """The trials of several batches, in order, as one batch."""
        base = np.cumsum([0] + [b.obs.shape[0] for b in batches[:-1]])
        return MeasurementBatch(
            np.concatenate([b.force for b in batches]),
            np.concatenate([b.torque for b in batches]),
            np.concatenate([b.obs for b in batches]),
            np.concatenate([b.off - b.off[0, 0] + s for b, s in zip(batches, base, strict=True)]),
            np.concatenate([b.available for b in batches]),
            np.concatenate([b.detected for b in batches]),
        )
