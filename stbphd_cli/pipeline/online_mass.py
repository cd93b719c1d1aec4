"""mass=auto: the filters are not told the mass. Each trial's mass (and force bias) is
estimated step by step from its own wrench (recordings/identify.track_mass, with the
apparent gravity g_app = g - a of each step), step k's control input is u_k = (F_k - b_k) /
M_k + g, and the mass estimate's error enters the told force noise: sigma_F^2 + mean_k
|F_k|^2 (se_k / M_k)^2 (u's error -F dM / M^2, per axis, bounded by the force's norm)."""

from __future__ import annotations

import numpy as np

from stbphd_cli.streams import MeasurementBatch, control_input
from stbphd_cli.units import GRAVITY


def online_mass(
    job, meas: MeasurementBatch, grip_vel: np.ndarray | None, g_app: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The control inputs (B, N, 3), the last mass estimates (B,) and the extra force
    variance (B,) N^2 of B trials; g_app (B, N, 3), or from the gripper's velocities
    grip_vel (N + 1, 3) (the plan's acceleration over each step is known)."""
    from stbphd_cli.recordings.identify import track_mass

    sc, tau = job.spec.sensor, float(job.spec.tau)
    if g_app is None:
        g_app = np.broadcast_to(GRAVITY - np.diff(grip_vel, axis=0) / tau, meas.force.shape)
    B = meas.force.shape[0]
    u, last, extra = np.empty(meas.force.shape), np.empty(B), np.empty(B)
    for b in range(B):
        F = meas.force[b]
        M, se, bias = track_mass(F, g_app[b], float(sc.force_std), float(sc.force_bias_std))
        ok = np.isfinite(F).all(axis=1)
        extra[b] = np.mean(np.sum(F[ok] ** 2, axis=1) * (se[ok] / M[ok]) ** 2)
        u[b] = control_input(F - bias, M[:, None])
        last[b] = M[-1]
    return u, last, extra
