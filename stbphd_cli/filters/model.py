"""The linear-Gaussian CoG model every filter shares (paper Section 3.1 as a state space).

State x = [r_c, v_c] (6,), control u = F_grasp / M + g (3,):
    x_{t+1} = F x_t + B u_t + w,   F = [[I, tau I], [0, I]],  G = [[tau^2/2 I], [tau I]]
    z_t     = H x_t + e,           H = [I 0],  e ~ N(0, R)
`prediction: force` (the paper's dynamics): B = G, and the process noise is what the
measured force leaves unknown: w = G (n_F / M + n_a) with n_F ~ N(0, sigma_F^2 I) the F/T
noise and n_a ~ N(0, sigma_a^2 I) the unmodelled acceleration, so
Q = (sigma_F^2 / M^2 + sigma_a^2) G G^T.
`prediction: kinematic` (a generic tracker's constant-velocity model): B = 0 -- the force
never enters the prediction -- and Q = sigma_k^2 G G^T, white acceleration of std sigma_k.
G is always the physics' input matrix: covariance inflation and STB-PHD's physics reference
use it whatever the prediction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LinearModel:
    """F (6, 6), B (6, 3) the control matrix of the prediction (0 for a kinematic model),
    Q (6, 6) = q G G^T, H (3, 6), R (3, 3); tau (s) and the mass the filter is given (kg); G
    (6, 3) the acceleration input matrix; x0_known (6,) the initial state the task gives
    (Table 1's speed and Table 3's initial CoG; STB-PHD's `reference_init: known`), or None;
    q the white-acceleration intensity of Q (m^2/s^4)."""

    tau: float
    mass: float
    F: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    H: np.ndarray
    R: np.ndarray
    G: np.ndarray
    x0_known: np.ndarray | None = None
    q: float = 0.0

    @property
    def kinematic(self) -> bool:
        return not self.B.any()

    def accel_cov(self, accel_std: float) -> np.ndarray:
        """G (sigma^2 I) G^T: the state covariance an acceleration error of std sigma adds."""
        return accel_std**2 * (self.G @ self.G.T)


def cog_model(
    tau: float,
    mass: float,
    force_std: float,
    accel_std: float,
    R: np.ndarray,
    kinematic_accel_std: float | None = None,
    x0_known: np.ndarray | None = None,
) -> LinearModel:
    """The force-driven model, or with `kinematic_accel_std` the kinematic one."""
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    F = np.block([[I3, tau * I3], [Z3, I3]])
    G = np.vstack([0.5 * tau**2 * I3, tau * I3])
    H = np.hstack([I3, Z3])
    q = process_intensity(mass, force_std, accel_std, kinematic_accel_std)
    B = G if kinematic_accel_std is None else np.zeros_like(G)
    return LinearModel(
        tau, mass, F, B, q * (G @ G.T), H, np.asarray(R, dtype=float), G, x0_known, q
    )


def process_intensity(
    mass: float, force_std: float, accel_std: float, kinematic_accel_std: float | None = None
) -> float:
    """q of Q = q G G^T: sigma_F^2 / M^2 + sigma_a^2 for the force-driven model (what the
    measured force leaves unknown, for the mass M the filter is given), sigma_k^2 for the
    kinematic one."""
    if kinematic_accel_std is None:
        return force_std**2 / mass**2 + accel_std**2
    return kinematic_accel_std**2
