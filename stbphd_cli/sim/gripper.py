"""The gripper's kinematic motion plan: where the grasp centre is, how fast it moves and
how it accelerates at each sample time. A controller may tilt it per step (controller.py)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.units import from_cm


@dataclass
class GripperParams:
    """Gripper motion plan: lift with constant vertical acceleration from the initial speed,
    while the grasp centre follows a clamped cubic spline through lateral waypoints spaced
    evenly in time over [0, T]."""

    lift_accel_cm_s2: float = param(
        0.56, unit="cm/s^2", doc="with the 2 cm/s start: ~17 cm rise over 5 s (Table 3)"
    )
    waypoints_cm: List[List[float]] = param(
        [[0.0, 0.0], [0.4, 0.9], [-0.2, 1.8], [-0.6, 1.9]],
        min_length=2,
        rule=lambda v: all(len(p) == 2 for p in v),
        allowed=">= 2 [x, y] points",
        unit="cm",
    )


@dataclass(frozen=True)
class GripperPlan:
    """Grasp-centre position p (N+1, 3), velocity v (N+1, 3) and acceleration a (N+1, 3) at
    the sample times t (N+1,), in metres and seconds."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


def build_plan(
    spec: GripperParams, start: np.ndarray, lift_speed: float, T: float, tau: float
) -> GripperPlan:
    """Lift z(t) = z0 + v0 t + a_z t^2 / 2 from `start` (3,) with v0 = `lift_speed` (m/s);
    lateral (x, y) through `spec.waypoints_cm` offsets at evenly spaced times, a cubic spline
    clamped to zero lateral speed at both ends (so the grasp starts with a pure lift)."""
    from scipy.interpolate import CubicSpline  # 0.8 s to import: only when a plan is built

    n = int(round(T / tau))
    t = np.arange(n + 1) * tau
    az = from_cm(float(spec.lift_accel_cm_s2))
    wp = from_cm(spec.waypoints_cm)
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
