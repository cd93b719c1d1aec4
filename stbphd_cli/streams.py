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


def control_input(force: np.ndarray, mass: float) -> np.ndarray:
    """u = F_grasp / M + g (paper Section 3.1), the acceleration the force implies:
    force (..., 3) in N -> (..., 3) in m/s^2."""
    return force / mass + GRAVITY
