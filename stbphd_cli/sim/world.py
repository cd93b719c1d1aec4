"""The world the filters face: what the truth and the sensors have that the filters' model
lacks (docs/method.md §4a). `world=ideal` is the filter's own model (every knob off: the
F/T sensor measures the claw force, the camera the CoG, the mass is known, the force is
held over a step); `world=paper` turns every knob on at a documented realistic value, and
each knob can be set alone (`world.ft_latency_steps=2`).

The knobs, in the order the signal meets them:
- truth on a finer internal step tau / substeps, so the claw force varies within a filter
  step and the filter's held-force discretisation is an approximation;
- the F/T sensor sits at the wrist, above a gripper of mass m_g: it measures
  F_w = F_c + m_g (a_g - g), compensated with m_g (1 + eps_g), eps_g ~ N(0, tol^2) per trial,
  so F_c + eps_g m_g (g - a_g) remains; then the sensor's first-order low-pass (cut-off
  f_c, on the fine samples), a per-axis gain (1 + delta), delta ~ N(0, gain^2), sampling at
  the filter step, a latency of L samples, and (sensors.py) the per-trial bias, a random-walk
  drift of intensity q (N/sqrt(s)) and white noise;
- the cut's mass given to the filter: M (1 + e), e ~ N(0, mass_error^2) per trial;
- the camera sees the geometric centroid of the cut (not the density-weighted CoG), with
  Student-t errors of covariance R, lower detection while the claws close and while the
  gripper is tilted, and a latency of L_c samples.
Every random draw of a world comes from its own generator ("world"), so `world=ideal`
draws nothing and reproduces the filter-model world bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.units import GRAVITY


@dataclass
class WorldParams:
    name: str = "ideal"
    substeps: int = param(1, ge=1, le=100, doc="truth integrated on tau / substeps")
    gripper_mass_kg: float = param(0.0, ge=0, unit="kg", doc="gripper below the wrist F/T sensor")
    gripper_mass_tolerance: float = param(
        0.0, ge=0, lt=1, doc="relative std of the gripper mass the compensation uses"
    )
    ft_cutoff_hz: Optional[float] = param(
        None, gt=0, nullable=True, unit="Hz", doc="F/T first-order low-pass; null: none"
    )
    ft_gain_error: float = param(0.0, ge=0, lt=0.5, doc="std of the per-axis relative gain error")
    ft_latency_steps: int = param(0, ge=0, le=100, unit="samples")
    ft_drift_n_sqrt_s: float = param(0.0, ge=0, unit="N/sqrt(s)", doc="bias random walk per axis")
    mass_error: float = param(
        0.0, ge=0, lt=0.5, doc="std of the relative error of the filter's mass"
    )
    camera_centroid: bool = False  # the camera sees the geometric centroid, not the CoG
    camera_dof: Optional[float] = param(
        None, gt=2, nullable=True, doc="Student-t dof of the CoG observation error; null: Gaussian"
    )
    camera_latency_steps: int = param(0, ge=0, le=100, unit="samples")
    occlusion_closing_s: float = param(0.0, ge=0, unit="s", doc="the claws close over this long")
    occlusion_tilt_deg: float = param(
        90.0, gt=0, le=90, unit="deg", doc="tilt beyond which claws occlude"
    )
    occluded_detect_factor: float = param(
        1.0, ge=0, le=1, doc="p_detect is multiplied by this while the claws occlude the cut"
    )


@dataclass(frozen=True)
class WorldDraws:
    """The per-trial random part of a world: the filter's relative mass error e, the
    gripper-mass error eps_g, the per-axis gain error delta (3,), the drift increments
    (N, 3) in N (cumulated into the random walk), and the Student-t scale factors (N,)."""

    mass_error: float
    gripper_error: float
    gain: np.ndarray
    drift: np.ndarray
    t_scale: np.ndarray


def draw_world(w: WorldParams, n: int, tau: float, rng: np.random.Generator) -> WorldDraws:
    """Draw what the world randomises in a trial of n steps (nothing for a knob that is off,
    so turning one knob on does not change another's draws)."""
    mass_error = float(rng.normal(0.0, w.mass_error)) if w.mass_error > 0 else 0.0
    gripper = (
        float(rng.normal(0.0, w.gripper_mass_tolerance)) if w.gripper_mass_tolerance > 0 else 0.0
    )
    gain = rng.normal(0.0, w.ft_gain_error, size=3) if w.ft_gain_error > 0 else np.zeros(3)
    if w.ft_drift_n_sqrt_s > 0:
        drift = rng.normal(0.0, w.ft_drift_n_sqrt_s * np.sqrt(tau), size=(n, 3))
    else:
        drift = np.zeros((n, 3))
    if w.camera_dof is not None:
        nu = float(w.camera_dof)
        # z sqrt(nu / chi2_nu) is Student-t; times sqrt((nu - 2) / nu) its covariance is R.
        t_scale = np.sqrt((nu - 2.0) / rng.chisquare(nu, size=n))
    else:
        t_scale = np.ones(n)
    return WorldDraws(mass_error, gripper, gain, drift, t_scale)


def is_ideal(w: WorldParams) -> bool:
    """Every knob off: the filter-model world."""
    return w == WorldParams(name=w.name)


def filter_mass(w: WorldParams, draws: WorldDraws, mass: float) -> float:
    """M (1 + e): the mass the filter is given."""
    return mass * (1.0 + draws.mass_error) if w.mass_error > 0 else mass


def lowpass(x: np.ndarray, cutoff_hz: float | None, dt: float) -> np.ndarray:
    """First-order low-pass y_j = y_{j-1} + alpha (x_j - y_{j-1}), alpha = 1 - exp(-2 pi f_c dt),
    started at y_0 = x_0 (the sensor at rest before the lift): x (M, 3) -> (M, 3)."""
    if cutoff_hz is None or x.shape[0] == 0:
        return x
    from scipy.signal import lfilter

    alpha = 1.0 - np.exp(-2.0 * np.pi * float(cutoff_hz) * dt)
    zi = ((1.0 - alpha) * x[0])[None, :]
    return lfilter([alpha], [1.0, alpha - 1.0], x, axis=0, zi=zi)[0]


def delay(x: np.ndarray, steps: int) -> np.ndarray:
    """x shifted by `steps` samples: row k holds x[k - steps] (the first rows hold x[0])."""
    if steps == 0 or x.shape[0] == 0:
        return x
    idx = np.maximum(np.arange(x.shape[0]) - steps, 0)
    return x[idx]


def ft_signal(
    w: WorldParams, draws: WorldDraws, force_fine: np.ndarray, grip_acc_fine: np.ndarray, tau: float
) -> np.ndarray:
    """The F/T sensor's noiseless reading of every filter step (N, 3) in N, from the claw
    force on the cut force_fine (N s, 3) and the gripper's acceleration grip_acc_fine (N s, 3)
    on the fine grid of s = substeps samples per step: the gripper's weight and inertia
    left over by its compensation, the low-pass, sampling at each step's start, the gain and
    the latency. In the ideal world this is force_fine itself."""
    s = int(w.substeps)
    f = force_fine
    if w.gripper_mass_kg > 0 and w.gripper_mass_tolerance > 0:
        # F_w - m_g (1 + eps) (a_g - g) = F_c - eps m_g (a_g - g)
        f = f - draws.gripper_error * w.gripper_mass_kg * (grip_acc_fine - GRAVITY)
    f = lowpass(f, w.ft_cutoff_hz, tau / s)
    f = f[::s]
    if w.ft_gain_error > 0:
        f = f * (1.0 + draws.gain)
    return delay(f, int(w.ft_latency_steps))


def camera_target(w: WorldParams, cog: np.ndarray, centroid: np.ndarray) -> np.ndarray:
    """What the camera observes at each step (N, 3): the CoG, or the geometric centroid,
    delayed by the camera latency."""
    x = centroid if w.camera_centroid else cog
    return delay(x, int(w.camera_latency_steps))


def detect_probability(
    w: WorldParams, p_detect: float, t: np.ndarray, tilt_deg: np.ndarray | None
) -> np.ndarray:
    """p_detect per step (N,), times occluded_detect_factor while the claws close (t <
    occlusion_closing_s) or the gripper is tilted beyond occlusion_tilt_deg."""
    occluded = t < float(w.occlusion_closing_s)
    if tilt_deg is not None:
        occluded |= np.abs(tilt_deg).max(axis=1) > float(w.occlusion_tilt_deg)
    return np.where(occluded, p_detect * float(w.occluded_detect_factor), p_detect)
