"""Dynamics backends (registry.DYNAMICS): point_mass, fem, lattice. A backend is a chunk of B
bodies on one fine grid (dt = tau / substeps), a frozen dataclass with

    Params, CHECKS                       its config schema and cross-field rules
    TILTS: bool                          whether it follows a tilting gripper (the posture
                                         correction): declared, never sniffed
    chunk(params, cuts, plan, dt, seed, trials) -> backend   B bodies on their plans
    integrate() -> Fine                  the open-loop fine trajectory of every body
    start() -> state; advance(state, fine, j0, j1, R)  the closed loop: fine steps j0 .. j1 - 1
                                         with the gripper turned by R (B, 3, 3)
    centroid(cog, tilt), surface(cog, tilt)   what a camera sees (B, K, 3) at the CoGs
    cog_seconds(steps) -> (B,)           the time a per-element CoG computation takes
Backends use sim.meat and sim.gripper, nothing else of the simulator (the simulator's driver,
pipeline/, uses them)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Fine(NamedTuple):
    """A chunk's trajectory on the fine grid: cog, vel (B, Nf + 1, 3) and the claw force
    applied over each fine step (B, Nf, 3)."""

    cog: np.ndarray
    vel: np.ndarray
    force: np.ndarray


def tilt_matrices(tilt: np.ndarray) -> np.ndarray:
    """R = R_x(tilt[..., 0]) R_y(tilt[..., 1]) for tilts (..., 2) rad: (..., 3, 3)."""
    cx, sx = np.cos(tilt[..., 0]), np.sin(tilt[..., 0])
    cy, sy = np.cos(tilt[..., 1]), np.sin(tilt[..., 1])
    z, o = np.zeros_like(cx), np.ones_like(cx)
    Rx = np.stack([o, z, z, z, cx, -sx, z, sx, cx], axis=-1).reshape(tilt.shape[:-1] + (3, 3))
    Ry = np.stack([cy, z, sy, z, o, z, -sy, z, cy], axis=-1).reshape(tilt.shape[:-1] + (3, 3))
    return Rx @ Ry


def tilt_matrix(tilt: np.ndarray) -> np.ndarray:
    """R = R_x(tilt[0]) R_y(tilt[1]) (3, 3)."""
    return tilt_matrices(np.asarray(tilt, dtype=float))
