"""The gripper's kinematic motion plan: where the grasp centre is, how fast it moves and
how it accelerates at each sample time. Later a controller may change it per step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig
from scipy.interpolate import CubicSpline


@dataclass(frozen=True)
class GripperPlan:
    """Grasp-centre position p (N+1, 3), velocity v (N+1, 3) and acceleration a (N+1, 3) at
    the sample times t (N+1,), in metres and seconds."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


def build_plan(spec: DictConfig, start: np.ndarray, lift_speed: float, T: float,
               tau: float) -> GripperPlan:
    """Lift z(t) = z0 + v0 t + a_z t^2 / 2 from `start` (3,) with v0 = `lift_speed` (m/s);
    lateral (x, y) through `spec.waypoints_cm` offsets at evenly spaced times, a cubic spline
    clamped to zero lateral speed at both ends (so the grasp starts with a pure lift)."""
    n = int(round(T / tau))
    t = np.arange(n + 1) * tau
    az = float(spec.lift_accel_cm_s2) / 100.0
    wp = np.asarray(spec.waypoints_cm, dtype=float) / 100.0
    spline = CubicSpline(np.linspace(0.0, T, len(wp)), wp, bc_type="clamped")
    p = np.empty((n + 1, 3))
    v = np.empty_like(p)
    a = np.empty_like(p)
    p[:, :2] = start[:2] + spline(t)
    v[:, :2] = spline(t, 1)
    a[:, :2] = spline(t, 2)
    p[:, 2] = start[2] + lift_speed * t + 0.5 * az * t**2
    v[:, 2] = lift_speed + az * t
    a[:, 2] = az
    return GripperPlan(t, p, v, a)
