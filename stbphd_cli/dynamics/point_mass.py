"""Point-mass CoG dynamics (paper Section 3.1).

Because internal forces cancel in pairs, the CoG of any deforming body obeys
M r_c'' = F_grasp + M g. Discretised as in the paper (exact for a force held over a step):
    a_t     = (F_grasp(t) + M g) / M
    v_{t+1} = v_t + tau a_t
    r_{t+1} = r_t + tau v_t + tau^2 / 2 a_t
The grasp force is that of compliant claws following the gripper plan, plus a smooth seeded
asymmetric disturbance that stands in for mass redistribution in the soft cut:
    F_grasp = M (a_p - g) + k (p + h - r) + c (v_p - v) + F_d(t),
with h = r_c(0) - p(0) the hold offset, k = M (2 pi f)^2, c = 2 zeta sqrt(k M), and
    F_d(t) = M |g| eps sum_j A_j (sin(2 pi f_j t + phi_j) - sin phi_j),  F_d(0) = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, List

import numpy as np
from numba import njit

from stbphd_cli.dynamics import Trajectory
from stbphd_cli.fields import param
from stbphd_cli.registry import DYNAMICS
from stbphd_cli.sim.gripper import GripperPlan
from stbphd_cli.sim.meat import MeatCut
from stbphd_cli.units import GRAVITY, G


@dataclass
class PointMassParams:
    name: str = "point_mass"
    grip_freq_hz: float = param(
        1.5, gt=0, unit="Hz", doc="natural frequency f of the claw compliance"
    )
    grip_damping_ratio: float = param(0.7, ge=0, doc="zeta")
    disturbance_rel: float = param(
        0.01, ge=0, doc="eps: disturbance amplitude as a fraction of M |g|"
    )
    disturbance_freq_hz: List[float] = param(
        [0.1, 0.6],
        length=2,
        rule=lambda v: 0 < v[0] <= v[1],
        unit="Hz",
        allowed="[f_min, f_max] with 0 < f_min <= f_max",
        doc="range of the f_j",
    )
    disturbance_modes: int = param(3, ge=0)
    disturbance_vertical: float = param(
        0.3, ge=0, le=1, doc="vertical share of each A_j (mostly lateral)"
    )


@dataclass(frozen=True)
class PointMassState:
    """Step k: time t, CoG r (3,) and velocity v (3,); `force` (3,) and `torque` (3,) are the
    claw wrench applied over the step that led here (zeros at k = 0), torque about the grasp
    centre."""

    k: int
    t: float
    r: np.ndarray
    v: np.ndarray
    force: np.ndarray
    torque: np.ndarray


def tilt_matrix(tilt: np.ndarray) -> np.ndarray:
    """R = R_x(tilt[0]) R_y(tilt[1])."""
    cx, sx, cy, sy = np.cos(tilt[0]), np.sin(tilt[0]), np.cos(tilt[1]), np.sin(tilt[1])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return Rx @ Ry


@DYNAMICS.register("point_mass")
@dataclass(frozen=True)
class PointMass:
    Params: ClassVar[type] = PointMassParams
    CHECKS: ClassVar[tuple] = ()

    meat: MeatCut
    tau: float
    k: float
    c: float
    hold: np.ndarray  # h (3,)
    amp: np.ndarray  # (J, 3) disturbance amplitudes, N
    freq: np.ndarray  # (J,) Hz
    phase: np.ndarray  # (J,)

    @classmethod
    def build(
        cls, params, meat: MeatCut, plan: GripperPlan, tau: float, rng: np.random.Generator
    ) -> "PointMass":
        k, c = compliance(params, meat.mass)
        amp, freq, phase = draw_disturbance(params, meat.mass, rng)
        return cls(meat, tau, k, c, meat.cog0 - plan.p[0], amp, freq, phase)

    def init(self, plan: GripperPlan) -> PointMassState:
        z = np.zeros(3)
        return PointMassState(0, 0.0, self.meat.cog0.copy(), plan.v[0].copy(), z, z)

    def disturbance(self, t: float) -> np.ndarray:
        s = np.sin(2 * np.pi * self.freq * t + self.phase) - np.sin(self.phase)
        return s @ self.amp

    def disturbance_series(self, n: int) -> np.ndarray:
        """F_d at the n step times t_j = t_(j-1) + tau (as `step` accumulates them): (n, 3),
        row j equal to disturbance(t_j) bit for bit (the same operations, row by row)."""
        return disturbance_series(self.amp, self.freq, self.phase, step_times(n, self.tau))

    def cog_seconds(self, steps: int) -> float:
        """The time a per-element CoG computation takes over `steps` steps: none here, the
        point mass's state is its CoG."""
        return 0.0

    def centroid(self, s: PointMassState, tilt: np.ndarray | None = None) -> np.ndarray:
        """The cut's geometric centroid: the CoG minus the density offset, which turns with
        the gripper (the body is rigid in the gripper frame)."""
        off = (
            self.meat.density_offset
            if tilt is None
            else tilt_matrix(tilt) @ self.meat.density_offset
        )
        return s.r - off

    def integrate(self, plan: GripperPlan) -> Trajectory:
        """The open-loop trajectory along the whole plan in one compiled loop (what `step`
        computes step by step, bit for bit; tested)."""
        n = plan.t.size - 1
        out = integrate_batch(
            np.array([self.meat.mass]),
            np.array([self.k]),
            np.array([self.c]),
            self.tau,
            (plan.a[:-1] - GRAVITY)[None],
            (plan.p[:-1] + self.hold)[None],
            plan.v[:-1][None],
            self.disturbance_series(n)[None],
            self.meat.cog0[None],
            plan.v[0][None],
        )
        cog, vel, force = (a[0] for a in out)
        torque = np.cross(cog[:-1] - plan.p[:-1], force)
        return Trajectory(cog, vel, force, torque, cog - self.meat.density_offset)

    def grasp_force(
        self, s: PointMassState, plan: GripperPlan, tilt: np.ndarray | None
    ) -> np.ndarray:
        M, k = self.meat.mass, s.k
        hold = self.hold if tilt is None else tilt_matrix(tilt) @ self.hold
        return (
            M * (plan.a[k] - GRAVITY)
            + self.k * (plan.p[k] + hold - s.r)
            + self.c * (plan.v[k] - s.v)
            + self.disturbance(s.t)
        )

    def step(
        self, s: PointMassState, plan: GripperPlan, tilt: np.ndarray | None = None
    ) -> PointMassState:
        """Advance one step with the gripper at plan step s.k, tilted by `tilt` (2,) rad about
        x and y (the posture correction; None = upright): the claws hold the CoG at
        p + R(tilt) h."""
        M, tau = self.meat.mass, self.tau
        F = self.grasp_force(s, plan, tilt)
        a = F / M + GRAVITY
        r = s.r + tau * s.v + 0.5 * tau**2 * a
        v = s.v + tau * a
        torque = np.cross(s.r - plan.p[s.k], F)
        return PointMassState(s.k + 1, s.t + tau, r, v, F, torque)


def compliance(params: PointMassParams, M: float) -> tuple[float, float]:
    """k = M (2 pi f)^2 and c = 2 zeta sqrt(k M) of the claws."""
    k = M * (2 * np.pi * params.grip_freq_hz) ** 2
    return k, 2 * params.grip_damping_ratio * np.sqrt(k * M)


def draw_disturbance(
    params: PointMassParams, M: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A trial's disturbance modes: amplitudes A_j (J, 3) in N (mostly lateral directions
    of norm M |g| eps), frequencies f_j (J,) Hz and phases (J,)."""
    J = int(params.disturbance_modes)
    d = rng.normal(size=(J, 3))
    d[:, 2] *= params.disturbance_vertical
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    amp = d * (M * G * params.disturbance_rel)
    lo, hi = params.disturbance_freq_hz
    freq = rng.uniform(lo, hi, size=J)
    phase = rng.uniform(0, 2 * np.pi, size=J)
    return amp, freq, phase


def step_times(n: int, tau: float) -> np.ndarray:
    """t_j = t_(j-1) + tau from 0, accumulated as `step` does: (n,)."""
    return np.concatenate([[0.0], np.cumsum(np.full(n - 1, tau))]) if n else np.zeros(0)


def disturbance_series(amp, freq, phase, t: np.ndarray) -> np.ndarray:
    """F_d(t) = sum_j A_j (sin(2 pi f_j t + phi_j) - sin phi_j) at the times t (n,): (n, 3)."""
    s = np.sin(2 * np.pi * freq * t[:, None] + phase) - np.sin(phase)
    return s @ amp


def integrate_batch(M, k, c, tau, a_mg, p_hold, v_p, D, r0, v0):
    """B point-mass trajectories at once: M, k, c (B,); a_mg = a_p - g, p_hold = p + h,
    v_p, D = F_d (B, N, 3) on the steps' grid; r0, v0 (B, 3). Returns cog, vel (B, N+1, 3)
    and the claw force (B, N, 3) of
        F = M a_mg + k (p_hold - r) + c (v_p - v) + D,  a = F / M + g,
        r' = r + tau v + (tau^2 / 2) a,  v' = v + tau a
    (the module docstring's law, exact for a force held over a step)."""
    B, n = D.shape[0], D.shape[1]
    cog, vel, force = np.empty((B, n + 1, 3)), np.empty((B, n + 1, 3)), np.empty((B, n, 3))
    _integrate(M, k, c, tau, 0.5 * tau**2, a_mg, p_hold, v_p, D, r0, v0, GRAVITY, cog, vel, force)
    return cog, vel, force


@njit(cache=True)
def _integrate(M, k, c, tau, h2, a_mg, p_hold, v_p, D, r0, v0, g, cog, vel, force):
    # Every operation in the order PointMass.step writes it, so the two agree bit for bit.
    for b in range(D.shape[0]):
        r = r0[b].copy()
        v = v0[b].copy()
        cog[b, 0] = r
        vel[b, 0] = v
        for j in range(D.shape[1]):
            for i in range(3):
                F = (
                    M[b] * a_mg[b, j, i]
                    + k[b] * (p_hold[b, j, i] - r[i])
                    + c[b] * (v_p[b, j, i] - v[i])
                )
                F = F + D[b, j, i]
                a = F / M[b] + g[i]
                r[i] = r[i] + tau * v[i] + h2 * a
                v[i] = v[i] + tau * a
                force[b, j, i] = F
            cog[b, j + 1] = r
            vel[b, j + 1] = v
