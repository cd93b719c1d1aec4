"""The gripper's kinematic motion plan: where the grasp centre is, how fast it moves and
how it accelerates at each sample time. A controller may tilt it per step (controller.py)."""

from __future__ import annotations

import hashlib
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
        0.56,
        ge=-1000,
        le=1000,
        allowed="in [-1000, 1000] cm/s^2 (a robot arm's lift stays within ~1 g)",
        unit="cm/s^2",
        doc="with the 2 cm/s start: ~17 cm rise over 5 s (Table 3)",
    )
    waypoints_cm: List[List[float]] = param(
        [[0.0, 0.0], [0.4, 0.9], [-0.2, 1.8], [-0.6, 1.9]],
        min_length=2,
        ge=-100,
        le=100,
        rule=lambda v: all(len(p) == 2 for p in v),
        allowed=">= 2 [x, y] points in [-100, 100] cm (lateral offsets of a lift)",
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


@dataclass(frozen=True)
class PlanProfile:
    """The part of a plan every start point shares: t (N+1,), the lateral spline offset,
    velocity and acceleration (N+1, 2), the lift terms lift_speed t and a_z t^2 / 2, the
    vertical velocity (N+1,) and acceleration a_z."""

    t: np.ndarray
    lateral: np.ndarray
    lateral_v: np.ndarray
    lateral_a: np.ndarray
    lift: np.ndarray
    rise: np.ndarray
    vz: np.ndarray
    az: float


def plan_profile(spec: GripperParams, lift_speed: float, T: float, tau: float) -> PlanProfile:
    """Lift z(t) = z0 + v0 t + a_z t^2 / 2 with v0 = `lift_speed` (m/s); lateral (x, y)
    through `spec.waypoints_cm` offsets at evenly spaced times, a cubic spline clamped to
    zero lateral speed at both ends (so the grasp starts with a pure lift)."""
    n = int(round(T / tau))
    t = np.arange(n + 1) * tau
    az = from_cm(float(spec.lift_accel_cm_s2))
    wp = from_cm(spec.waypoints_cm)
    lat = lateral_spline(wp, T, t)
    return PlanProfile(
        t,
        lat["p"],
        lat["v"],
        lat["a"],
        lift_speed * t,
        0.5 * az * t**2,
        lift_speed + az * t,
        az,
    )


def lateral_spline(wp: np.ndarray, T: float, t: np.ndarray) -> dict[str, np.ndarray]:
    """The clamped cubic spline (scipy's CubicSpline) through the waypoints wp (W, 2) at
    times linspace(0, T, W), and its first two derivatives, at t (n,): {"p", "v", "a"} each
    (n, 2). Kept on disk (cache.py, keyed by the inputs and the arithmetic identity, under
    cache_home()/plans): importing scipy.interpolate is ~0.7 s of every run's start-up, the
    spline a few microseconds; without a writable cache it is computed here every time."""
    from stbphd_cli import cache_home
    from stbphd_cli.cache import cached
    from stbphd_cli.machine import arithmetic_identity

    def build() -> dict[str, np.ndarray]:
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(np.linspace(0.0, T, len(wp)), wp, bc_type="clamped")
        return {"p": spline(t), "v": spline(t, 1), "a": spline(t, 2)}

    key = {
        "what": "clamped cubic spline",
        "wp": np.asarray(wp, dtype=float).tolist(),
        "T": float(T),
        "t": [t.size, float(t[0]), float(t[-1]), hashlib.sha256(t.tobytes()).hexdigest()],
        "arithmetic": arithmetic_identity(),
    }
    try:
        return cached(cache_home() / "plans", key, build)
    except OSError:  # a read-only or missing home: no cache, the same numbers
        return build()


def place_plan(prof: PlanProfile, start: np.ndarray) -> GripperPlan:
    """The plan from `start` (3,), or plans from B starts (B, 3) with a leading axis."""
    start = np.asarray(start, dtype=float)
    lead = start.shape[:-1]
    p = np.empty(lead + (prof.t.size, 3))
    p[..., :2] = start[..., None, :2] + prof.lateral
    p[..., 2] = start[..., None, 2] + prof.lift + prof.rise
    v = np.empty((prof.t.size, 3))
    a = np.empty_like(v)
    v[:, :2], a[:, :2] = prof.lateral_v, prof.lateral_a
    v[:, 2], a[:, 2] = prof.vz, prof.az
    return GripperPlan(prof.t, p, v, a)


def build_plan(
    spec: GripperParams, start: np.ndarray, lift_speed: float, T: float, tau: float
) -> GripperPlan:
    """The plan from `start` (3,): place_plan of plan_profile."""
    return place_plan(plan_profile(spec, lift_speed, T, tau), start)
