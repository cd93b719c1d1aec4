"""Grasp outcome: the gravitational moment imbalance, slip, and the task-completion time
(paper Tables 4 and 7, "TC Time"). Pure functions over the true trajectory; definitions and
thresholds in docs/metrics.md.

- Moment imbalance about the grasp centre p: tau_g = |(r_c - p) x M g| = M |g| |d_lat|, with
  d_lat the horizontal part of r_c - p.
- Slip (the paper neglects friction in the CoG model; here it only decides failure): the
  claws hold at most T_f = mu N sum_i rho_i, rho_i the horizontal distance of claw i from
  the grasp centre, N the claw normal force, mu the friction coefficient (0.05-0.1 in the
  paper). The grasp fails at the first step with tau_g > T_f.
- TC Time: the first time t (from the first claw contact, t = 0) from which, for a dwell
  window, tau_g < M |g| * moment_threshold_cm and the CoG speed relative to the gripper is
  below speed_threshold_cm_s; undefined (NaN) for a failed or never-settled grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.units import G, from_cm


@dataclass
class GraspParams:
    """When the grasp slips and when it counts as stable."""

    # rubber on wet meat stays below 2; a gripper's claws push with at most a few kN
    friction_mu: float = param(0.08, ge=0, le=2, doc="claw friction coefficient (paper: 0.05-0.1)")
    claw_normal_force_n: float = param(
        80.0, ge=0, le=5000, unit="N", doc="normal force of each claw"
    )
    moment_threshold_cm: float = param(
        1.0, gt=0, le=100, unit="cm", doc="stable: moment below M g times this lateral offset"
    )
    speed_threshold_cm_s: float = param(
        1.0,
        gt=0,
        le=1000,
        unit="cm/s",
        doc="... and CoG speed relative to the gripper below this",
    )
    dwell_s: float = param(0.5, gt=0, le=3600, unit="s", doc="... for this long")


def moment_imbalance(cog: np.ndarray, grip: np.ndarray, mass: float) -> np.ndarray:
    """tau_g (N m) per step: cog, grip (N, 3)."""
    return mass * G * np.linalg.norm((cog - grip)[:, :2], axis=1)


def friction_capacity(
    mu: float, normal_force: float, claws: np.ndarray, centre: np.ndarray
) -> float:
    """T_f = mu N sum_i rho_i (N m) for claw points (n, 3) around the grasp centre (3,)."""
    return float(mu * normal_force * np.linalg.norm((claws - centre)[:, :2], axis=1).sum())


def first_true(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def tc_time(
    t: np.ndarray,
    moment: np.ndarray,
    rel_speed: np.ndarray,
    slip_k: int | None,
    moment_thr: float,
    speed_thr: float,
    dwell: int,
) -> float:
    """First t_k with moment < moment_thr and rel_speed < speed_thr over k .. k + dwell - 1,
    before any slip; NaN if none."""
    ok = (moment < moment_thr) & (rel_speed < speed_thr)
    if slip_k is not None:
        ok[slip_k:] = False
    run = np.convolve(ok.astype(int), np.ones(dwell, dtype=int), mode="valid") == dwell
    k = first_true(run)
    return float(t[k]) if k is not None else float("nan")


def outcome_batch(
    t: np.ndarray,
    cog: np.ndarray,
    vel: np.ndarray,
    grip: np.ndarray,
    grip_vel: np.ndarray,
    mass: np.ndarray,
    claws: np.ndarray,
    tau: float,
    g: GraspParams,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """outcome of B trials at once (the same numbers, scoring/kernels.py): t (N+1,); cog,
    vel, grip, grip_vel (B, N+1, 3); mass (B,); claws (B, n, 3). Per trial (B,) arrays and
    per-step (B, N+1) series."""
    from stbphd_cli.scoring.kernels import grasp_outcomes

    B, n1 = cog.shape[0], cog.shape[1]
    mass = np.asarray(mass, dtype=float)
    moment, out = np.empty((B, n1)), np.empty((B, 4))
    c = np.ascontiguousarray
    grasp_outcomes(
        c(t, dtype=float),
        c(cog),
        c(vel),
        c(grip),
        c(grip_vel),
        mass * G,
        c(claws),
        float(g.friction_mu) * float(g.claw_normal_force_n),
        from_cm(mass * G * float(g.moment_threshold_cm)),
        from_cm(float(g.speed_threshold_cm_s)),
        max(1, int(round(float(g.dwell_s) / tau))),
        moment,
        out,
    )
    tc, slip = out[:, 0], out[:, 1].astype(np.int64)
    return (
        {
            "tc_time_s": tc,
            "success": np.isfinite(tc),
            "slipped": slip >= 0,
            "peak_moment_nm": out[:, 2],
            "friction_capacity_nm": out[:, 3],
        },
        {
            "moment_nm": moment,
            "slipped": (slip[:, None] >= 0) & (np.arange(n1)[None, :] >= slip[:, None]),
        },
    )


def outcome(
    t: np.ndarray,
    cog: np.ndarray,
    vel: np.ndarray,
    grip: np.ndarray,
    grip_vel: np.ndarray,
    mass: float,
    claws: np.ndarray,
    tau: float,
    g: GraspParams,
) -> tuple[dict, dict]:
    """Per-trial grasp metrics and per-step series (moment_nm, slipped) for t (N+1,):
    outcome_batch of one trial."""
    s, steps = outcome_batch(
        t, cog[None], vel[None], grip[None], grip_vel[None], np.array([mass]), claws[None], tau, g
    )
    summary = {k: v[0].item() for k, v in s.items()}
    return summary, {k: v[0] for k, v in steps.items()}
