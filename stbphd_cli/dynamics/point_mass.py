"""Point-mass CoG dynamics (paper Section 3.1), a chunk of trials at once.

Because internal forces cancel in pairs, the CoG of any deforming body obeys
M r_c'' = F_grasp + M g. Discretised as in the paper (exact for a force held over a step):
    a_t     = (F_grasp(t) + M g) / M
    v_{t+1} = v_t + tau a_t
    r_{t+1} = r_t + tau v_t + tau^2 / 2 a_t
The grasp force is that of compliant claws following the gripper plan, plus a smooth seeded
asymmetric disturbance that stands in for mass redistribution in the soft cut:
    F_grasp = M (a_p - g) + k (p + R h - r) + c (v_p - v) + F_d(t),
with h = r_c(0) - p(0) the hold offset (turned by the gripper's tilt R), k = M (2 pi f)^2,
c = 2 zeta sqrt(k M), and
    F_d(t) = M |g| eps sum_j A_j (sin(2 pi f_j t + phi_j) - sin phi_j),  F_d(0) = 0.
The body is rigid in the gripper frame: its geometric centroid is r - R (r_c - centre).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, List

import numpy as np
from numba import njit

from stbphd_cli import draws
from stbphd_cli.dynamics import Fine, tilt_matrices
from stbphd_cli.fields import param
from stbphd_cli.jit import on_threads
from stbphd_cli.registry import DYNAMICS
from stbphd_cli.sim.gripper import GripperPlan
from stbphd_cli.sim.meat import MeatCut
from stbphd_cli.units import GRAVITY, G

_G = GRAVITY  # a global array numba compiles in as a constant


@dataclass
class PointMassParams:
    name: str = "point_mass"
    grip_freq_hz: float = param(
        1.5, gt=0, le=1000, unit="Hz", doc="natural frequency f of the claw compliance"
    )
    grip_damping_ratio: float = param(0.7, ge=0, le=100, doc="zeta")
    disturbance_rel: float = param(
        0.01, ge=0, le=1, doc="eps: disturbance amplitude as a fraction of M |g|"
    )
    disturbance_freq_hz: List[float] = param(
        [0.1, 0.6],
        length=2,
        gt=0,
        le=1000,
        rule=lambda v: 0 < v[0] <= v[1] <= 1000,
        unit="Hz",
        allowed="[f_min, f_max] with 0 < f_min <= f_max <= 1000",
        doc="range of the f_j",
    )
    disturbance_modes: int = param(3, ge=0, le=64)
    disturbance_vertical: float = param(
        0.3, ge=0, le=1, doc="vertical share of each A_j (mostly lateral)"
    )


def compliance(params: PointMassParams, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k = M (2 pi f)^2 and c = 2 zeta sqrt(k M) of the claws (per trial)."""
    k = M * (2 * np.pi * params.grip_freq_hz) ** 2
    return k, 2 * params.grip_damping_ratio * np.sqrt(k * M)


def draw_disturbance(
    params: PointMassParams, M: np.ndarray, seed: int, trials: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trials' disturbance modes (stream "dynamics.disturbance"): amplitudes A_j (B, J,
    3) in N (mostly lateral directions of norm M |g| eps), frequencies f_j (B, J) Hz and
    phases (B, J)."""
    J = int(params.disturbance_modes)
    z = draws.normal(seed, trials, "dynamics.disturbance", (J, 3))
    d = z[:, :, :3].copy()
    d[:, :, 2] *= params.disturbance_vertical
    d /= np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-12)
    amp = d * (np.asarray(M, dtype=float) * G * params.disturbance_rel)[:, None, None]
    u = draws.uniform(seed, trials, "dynamics.disturbance_f", (J, 2))
    lo, hi = params.disturbance_freq_hz
    return amp, lo + (hi - lo) * u[:, :, 0], 2 * np.pi * u[:, :, 1]


def disturbance_series(amp, freq, phase, t: np.ndarray) -> np.ndarray:
    """F_d(t) = sum_j A_j (sin(2 pi f_j t + phi_j) - sin phi_j) of B trials at the times t
    (n,): amp (B, J, 3), freq, phase (B, J) -> (B, n, 3). Compiled and run on threads
    (_disturbance); the numbers of numpy's formula (disturbance_numpy, tested)."""
    B, n = amp.shape[0], t.shape[0]
    out = np.empty((B, n, 3))
    f, ph = np.ascontiguousarray(freq, dtype=float), np.ascontiguousarray(phase, dtype=float)
    on_threads(_disturbance, B, np.ascontiguousarray(amp, dtype=float), f, ph,
               np.ascontiguousarray(t, dtype=float), out)  # fmt: skip
    return out


def disturbance_numpy(amp, freq, phase, t: np.ndarray) -> np.ndarray:
    """disturbance_series as numpy writes it: the oracle of its tests."""
    s = np.sin(2 * np.pi * freq[:, None, :] * t[None, :, None] + phase[:, None, :])
    s -= np.sin(phase)[:, None, :]
    return np.einsum("bnj,bjd->bnd", s, amp)


@njit(cache=True, nogil=True)
def _disturbance(b0, b1, amp, freq, phase, t, out):
    """disturbance_series of trials b0 .. b1 - 1, in numpy's order: the argument (2 pi f_j)
    t + phi_j, the sine minus sin phi_j (the C library's sin, as numpy's), and the modes
    summed in order from 0, as np.einsum adds them (a 15 ms numpy pass over (B, n, J)
    temporaries for a chunk of 1,024 trials)."""
    J = freq.shape[1]
    w, s0, sj = np.empty(J), np.empty(J), np.empty(J)
    for b in range(b0, b1):
        for j in range(J):
            w[j] = 2 * np.pi * freq[b, j]
            s0[j] = np.sin(phase[b, j])
        for q in range(t.shape[0]):
            for j in range(J):
                sj[j] = np.sin(w[j] * t[q] + phase[b, j]) - s0[j]
            for d in range(3):
                acc = 0.0
                for j in range(J):
                    acc += sj[j] * amp[b, j, d]
                out[b, q, d] = acc


@njit(cache=True, nogil=True)
def _advance(b0, b1, j0, j1, dt, M, k, c, hold, a_p, p, v_p, D, r, v, cog, vel, force):
    """Fine steps j0 .. j1 - 1 of trials b0 .. b1 - 1 from their state (r, v (B, 3), in
    place): F = M (a_p - g) + k (p + hold - r) + c (v_p - v) + D, then the exact update of a
    force held over the step; cog, vel (B, Nf + 1, 3) and force (B, Nf, 3) written at j + 1
    and j. hold (B, 3) the turned hold offset; a_p, v_p (Nf + 1, 3) the plan's, p (B, Nf + 1,
    3) its positions."""
    g = _G
    h2 = 0.5 * dt * dt
    for b in range(b0, b1):
        for j in range(j0, j1):
            for i in range(3):
                F = (
                    M[b] * (a_p[j, i] - g[i])
                    + k[b] * ((p[b, j, i] + hold[b, i]) - r[b, i])
                    + c[b] * (v_p[j, i] - v[b, i])
                )
                F = F + D[b, j, i]
                a = F / M[b] + g[i]
                r[b, i] = r[b, i] + dt * v[b, i] + h2 * a
                v[b, i] = v[b, i] + dt * a
                force[b, j, i] = F
                cog[b, j + 1, i] = r[b, i]
                vel[b, j + 1, i] = v[b, i]


@DYNAMICS.register("point_mass")
@dataclass(frozen=True)
class PointMass:
    """B point-mass bodies on one fine grid (the chunk's plans share their profile)."""

    Params: ClassVar[type] = PointMassParams
    CHECKS: ClassVar[tuple] = ()

    M: np.ndarray  # (B,)
    k: np.ndarray
    c: np.ndarray
    hold: np.ndarray  # (B, 3) h = r_c(0) - p(0)
    D: np.ndarray  # (B, Nf, 3) the disturbance over each fine step
    density_offset: np.ndarray  # (B, 3) r_c - the geometric centre, body frame at grasp
    surface0: np.ndarray  # (B, 3) the upright surface estimate - the centre (meat.py)
    plan: GripperPlan  # p (B, Nf + 1, 3), v, a (Nf + 1, 3)
    dt: float

    @classmethod
    def chunk(
        cls, params, cuts: list[MeatCut], plan: GripperPlan, dt: float, seed: int, trials
    ) -> "PointMass":
        """The bodies of the chunk's cuts on their plans (fine step dt)."""
        M = np.array([c.mass for c in cuts])
        k, c = compliance(params, M)
        amp, freq, phase = draw_disturbance(params, M, seed, np.asarray(trials))
        n = plan.t.size - 1
        t = np.arange(n) * dt
        cog0 = np.stack([m.cog0 for m in cuts])
        return cls(
            M,
            k,
            c,
            cog0 - plan.p[:, 0],
            disturbance_series(amp, freq, phase, t),
            np.stack([m.density_offset for m in cuts]),
            np.stack([m.surface_offset0 for m in cuts]),
            plan,
            dt,
        )

    @staticmethod
    def follows_tilt(params) -> bool:
        return True  # the claws hold the CoG at p + R h whatever R

    def start(self) -> tuple[np.ndarray, np.ndarray]:
        """The state at grasp: r = r_c(0), v = the plan's initial velocity (B, 3) each."""
        r = self.plan.p[:, 0] + self.hold
        return r, np.broadcast_to(self.plan.v[0], r.shape).copy()

    def fine_arrays(self, sees: str) -> tuple[Fine, dict]:
        B, n = self.M.size, self.plan.t.size - 1
        fine = Fine(np.empty((B, n + 1, 3)), np.empty((B, n + 1, 3)), np.empty((B, n, 3)))
        return fine, {"torque": np.empty((B, n, 3)), "target": np.empty((B, n + 1, 3))}

    def advance(self, state, fine: Fine, extra: dict, j0: int, j1: int, tilt, sees: str):
        """Fine steps j0 .. j1 - 1 from `state` (r, v, updated in place), the gripper tilted
        by tilt (B, 2) rad (None: upright), into the fine arrays: the CoG, velocity, claw
        force, its torque about the grasp centre, and what the camera sees."""
        r, v = state
        R = None if tilt is None else tilt_matrices(tilt)
        hold = self.hold if R is None else np.einsum("bij,bj->bi", R, self.hold)
        p = self.plan
        on_threads(_advance, self.M.size, j0, j1, self.dt, self.M, self.k, self.c,
                   np.ascontiguousarray(hold), p.a, p.p, p.v, self.D, r, v,
                   fine.cog, fine.vel, fine.force)  # fmt: skip
        cog = fine.cog[:, j0 : j1 + 1]
        extra["torque"][:, j0:j1] = np.cross(cog[:, :-1] - p.p[:, j0:j1], fine.force[:, j0:j1])
        tl = None if tilt is None else np.broadcast_to(tilt[:, None], (r.shape[0], j1 - j0, 2))
        extra["target"][:, j0 + 1 : j1 + 1] = self.target(cog[:, 1:], tl, sees)

    def integrate(self, sees: str) -> tuple[Fine, dict]:
        """The open-loop fine trajectory of every body (upright gripper)."""
        fine, extra = self.fine_arrays(sees)
        r, v = self.start()
        fine.cog[:, 0], fine.vel[:, 0] = r, v
        extra["target"][:, :1] = self.target(fine.cog[:, :1], None, sees)
        self.advance((r, v), fine, extra, 0, self.plan.t.size - 1, None, sees)
        return fine, extra

    def target(self, cog: np.ndarray, tilt: np.ndarray | None, sees: str) -> np.ndarray:
        """What the camera sees at the CoGs cog (B, K, 3), tilt (B, K, 2) rad or None: the
        CoG, the geometric centroid r - R (r_c - centre), or the surface estimate r - R (r_c
        - centre - s0), s0 meat.surface_offset (the body is rigid in the gripper frame)."""
        if sees == "cog":
            return cog
        off = self.density_offset
        if sees == "surface":  # the surface estimate's offset from the centre turns with it
            off = off - self.surface0
        if tilt is None:
            return cog - off[:, None, :]
        return cog - np.einsum("bkij,bj->bki", tilt_matrices(tilt), off)

    def cog_seconds(self, steps: int) -> np.ndarray:
        """The time a per-element CoG computation takes: none, the state is the CoG."""
        return np.zeros(self.M.size)


def step_reference(M, k, c, hold, a_p, p, v_p, D, r, v, dt) -> tuple:
    """One fine step of one body in numpy (the law of _advance; the tests' reference)."""
    F = M * (a_p - GRAVITY) + k * ((p + hold) - r) + c * (v_p - v) + D
    a = F / M + GRAVITY
    return r + dt * v + 0.5 * dt * dt * a, v + dt * a, F
