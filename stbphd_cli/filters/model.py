"""The linear-Gaussian CoG model every filter shares (paper Section 3.1 as a state space).

State x = [r_c, v_c] (6,), control u = F_grasp / M + g (3,):
    x_{t+1} = F x_t + B u_t + w,   F = [[I, tau I], [0, I]],  B = [[tau^2/2 I], [tau I]]
    z_t     = H x_t + e,           H = [I 0],  e ~ N(0, R)
The process noise is what the measured force leaves unknown: w = B (n_F / M + n_a) with
n_F ~ N(0, sigma_F^2 I) the F/T noise and n_a ~ N(0, sigma_a^2 I) the unmodelled
acceleration, so Q = (sigma_F^2 / M^2 + sigma_a^2) B B^T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LinearModel:
    """F (6, 6), B (6, 3), Q (6, 6), H (3, 6), R (3, 3); tau (s) and mass (kg)."""

    tau: float
    mass: float
    F: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    H: np.ndarray
    R: np.ndarray

    def accel_cov(self, accel_std: float) -> np.ndarray:
        """B (sigma^2 I) B^T: the state covariance an acceleration error of std sigma adds."""
        return accel_std**2 * (self.B @ self.B.T)


def cog_model(
    tau: float, mass: float, force_std: float, accel_std: float, R: np.ndarray
) -> LinearModel:
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    F = np.block([[I3, tau * I3], [Z3, I3]])
    B = np.vstack([0.5 * tau**2 * I3, tau * I3])
    Q = (force_std**2 / mass**2 + accel_std**2) * (B @ B.T)
    H = np.hstack([I3, Z3])
    return LinearModel(tau, mass, F, B, Q, H, np.asarray(R, dtype=float))
