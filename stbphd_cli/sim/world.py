"""The world the filters face: what the truth and the sensors have that the filters' model
lacks (docs/method.md §4a). `world=ideal` is the filters' own model (every knob off: an F/T
sample and a camera frame per filter step, the F/T sensor measuring the claw force, the
camera the CoG, the mass known, the prior as good as it says); `world=paper` a real cell
with datasheet values (conf/world/paper.yaml, each with its source), every knob settable
alone (`world.ft_latency_ms=8`).

The knobs, in the order the signal meets them (pipeline/sensing.py applies them):
- the truth on the F/T sensor's own grid, tau / substeps (substeps = tau * ft_rate_hz), so the
  claw force varies within a filter step;
- the F/T sensor at the wrist above a gripper of mass m_g: F_w = F_c + m_g (a_g - g),
  compensated with m_g (1 + eps_g), so F_c - eps_g m_g (a_g - g) remains; the sensor's
  first-order low-pass (cut-off f_c, on its raw samples), a per-axis gain (1 + delta), white
  noise of this unit's level at the raw rate, a per-trial bias and a random-walk drift; the
  driver hands the filter, once a step, the mean (or the last) of the samples that arrived in
  the step, `ft_latency_ms` after they were taken;
- the mass the filters are given (`mass_source`): identified from the same F/T sensor by a
  static weighing before the lift (its gain error is then shared and cancels in F / M), a
  checkweigher of relative error `mass_error`, or density x volume from the depth camera
  (relative error `volume_error`); `given` is the true mass (the ideal world);
- the camera at its own rate and phase with `camera_latency_ms`: it sees the CoG (ideal), the
  geometric centroid, or the visible surface (the centroid of the upward-facing surface,
  lowered by half the body's height, as a depth pipeline estimates a centre: cm-level off
  the CoG of an unevenly dense cut, and moving with tilt); its errors Student-t of this
  unit's noise level (around the covariance the filters are told), detection at this unit's
  p_D, lower while the claws close and while the gripper tilts; a step uses the latest frame
  that arrived in it (a driver's latest-message rule), none if no frame arrived;
- the filters' prior: the truth plus a draw from their prior covariance (ideal), or the first
  camera frame with the camera's covariance (`prior_source: camera`).
Every knob draws from its own stream of draws.py, so turning one knob off leaves every other
draw of the trial unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Optional

import numpy as np

from stbphd_cli import draws
from stbphd_cli.fields import param
from stbphd_cli.units import G

MASS_SOURCES = ("given", "ft", "scale", "volume")
CAMERA_SEES = ("cog", "centroid", "surface")
PRIOR_SOURCES = ("truth", "camera")


@dataclass
class WorldParams:
    name: str = "ideal"
    # the truth and the F/T sensor (bounds: what a wrist F/T and its driver can do)
    substeps: Optional[int] = param(
        None,
        ge=1,
        le=1000,
        nullable=True,
        doc="truth integrated on tau / substeps; null: the F/T rate's (tau * ft_rate_hz), else 1",
    )
    ft_rate_hz: Optional[float] = param(
        None, gt=0, le=10000, nullable=True, unit="Hz", doc="F/T sample rate; null: one a step"
    )
    ft_cutoff_hz: Optional[float] = param(
        None, gt=0, le=5000, nullable=True, unit="Hz", doc="the sensor's first-order low-pass"
    )
    ft_latency_ms: float = param(0.0, ge=0, le=1000, unit="ms", doc="sample to driver delay")
    ft_decimate: str = param(
        "mean", choices=("mean", "last"), doc="how the driver hands a step's samples over"
    )
    ft_noise_spread: float = param(
        0.0, ge=0, le=1, doc="relative std of this unit's noise level around the datasheet's"
    )
    ft_gain_error: float = param(0.0, ge=0, le=0.2, doc="std of the per-axis relative gain error")
    ft_drift_n_sqrt_s: float = param(0.0, ge=0, le=10, unit="N/sqrt(s)", doc="bias random walk")
    gripper_mass_kg: float = param(0.0, ge=0, le=100, unit="kg", doc="gripper below the F/T")
    gripper_mass_tolerance: float = param(
        0.0, ge=0, le=0.5, doc="relative std of the gripper mass the compensation uses"
    )
    # the mass the filters are given
    mass_source: str = param(
        "given", choices=MASS_SOURCES, doc="given (the true mass), ft, scale or volume"
    )
    mass_error: float = param(0.0, ge=0, le=0.5, doc="the checkweigher's relative std (scale)")
    volume_error: float = param(
        0.04, ge=0, le=0.5, doc="relative std of the camera's volume estimate (volume)"
    )
    weighing_s: float = param(
        0.5, gt=0, le=60, unit="s", doc="the static weighing before the lift (mass_source: ft)"
    )
    # the camera
    camera_rate_hz: Optional[float] = param(
        None, gt=0, le=1000, nullable=True, unit="Hz", doc="frame rate; null: one frame a step"
    )
    camera_latency_ms: float = param(0.0, ge=0, le=2000, unit="ms")
    camera_sees: str = param("cog", choices=CAMERA_SEES, doc="what the CoG observation is of")
    camera_dof: Optional[float] = param(
        None, gt=2, le=1e6, nullable=True, doc="Student-t dof of its errors; null: Gaussian"
    )
    camera_noise_spread: float = param(
        0.0, ge=0, le=1, doc="relative std of this unit's noise level around the datasheet's"
    )
    camera_noise_scale: float = param(
        1.0, gt=0, le=100, doc="the camera's noise level over the one the filters are told"
    )
    detect_spread: float = param(
        0.0, ge=0, le=0.5, doc="std of this unit's p_D around the one the filters are told"
    )
    occlusion_closing_s: float = param(0.0, ge=0, le=60, unit="s", doc="the claws close this long")
    occlusion_tilt_deg: float = param(
        90.0, gt=0, le=90, unit="deg", doc="tilt beyond which claws occlude"
    )
    occluded_detect_factor: float = param(
        1.0, ge=0, le=1, doc="p_detect is multiplied by this while the claws occlude the cut"
    )
    # the filters' prior
    prior_source: str = param("truth", choices=PRIOR_SOURCES)


def is_ideal(w: WorldParams) -> bool:
    """Every knob off: the filter-model world."""
    return all(getattr(w, f.name) == f.default for f in fields(w) if f.name != "name")


def substeps(w: WorldParams, tau: float) -> int:
    """Fine samples per filter step: `substeps`, or tau * ft_rate_hz, or 1."""
    if w.substeps is not None:
        return int(w.substeps)
    if w.ft_rate_hz is not None:
        return max(1, int(round(tau * float(w.ft_rate_hz))))
    return 1


def latency_samples(w: WorldParams, tau: float) -> int:
    """The F/T latency in fine samples (round(latency / dt), dt = tau / substeps)."""
    return int(round(float(w.ft_latency_ms) * 1e-3 / (tau / substeps(w, tau))))


def lowpass_alpha(w: WorldParams, tau: float) -> float:
    """alpha of y_j = y_{j-1} + alpha (x_j - y_{j-1}) for cut-off f_c on the fine grid dt:
    1 - exp(-2 pi f_c dt); 1 without a low-pass."""
    if w.ft_cutoff_hz is None:
        return 1.0
    dt = tau / substeps(w, tau)
    return 1.0 - math.exp(-2.0 * math.pi * float(w.ft_cutoff_hz) * dt)


def camera_times(w: WorldParams, T: float, tau: float, phase: np.ndarray) -> np.ndarray:
    """Capture times (B, F) of each trial's frames: phase_b + f / rate for the frames that
    can arrive by T (f = 0, 1, ...), or one frame at each step's end (tau, 2 tau, ...)."""
    n = int(round(T / tau))
    if w.camera_rate_hz is None:
        return np.broadcast_to(np.arange(1, n + 1) * tau, (phase.size, n)).copy()
    rate = float(w.camera_rate_hz)
    frames = int(math.ceil(T * rate)) + 1
    return phase[:, None] + np.arange(frames)[None, :] / rate


@dataclass(frozen=True)
class UnitDraws:
    """What a world randomises per trial (B trials; zeros / ones where a knob is off): the
    F/T gain error delta (B, 3), the gripper-mass error eps_g (B,), the F/T noise level
    factor (B,), the camera's noise level factor (B,) and p_D (B,), the camera's phase
    (B,) s, and the given mass's relative error (B,)."""

    gain: np.ndarray
    gripper_error: np.ndarray
    ft_noise: np.ndarray
    camera_noise: np.ndarray
    p_detect: np.ndarray
    camera_phase: np.ndarray


def _spread(seed, trials, name, spread: float) -> np.ndarray:
    """A unit's level relative to the datasheet's: 1 + spread z, z ~ N(0, 1) (at least 0.1)."""
    if spread == 0:
        return np.ones(len(trials))
    return np.maximum(0.1, 1.0 + spread * draws.normal(seed, trials, name))


def draw_units(w: WorldParams, p_detect: float, seed: int, trials: np.ndarray) -> UnitDraws:
    """The per-trial draws of the world's units (each knob its own stream; nothing drawn for
    a knob that is off)."""
    B = len(trials)
    zeros = np.zeros(B)
    gain = (
        w.ft_gain_error * draws.normal(seed, trials, "world.ft_gain", 3)
        if w.ft_gain_error > 0
        else np.zeros((B, 3))
    )
    grip = (
        w.gripper_mass_tolerance * draws.normal(seed, trials, "world.gripper")
        if w.gripper_mass_tolerance > 0
        else zeros
    )
    pd = np.full(B, float(p_detect))
    if w.detect_spread > 0:
        pd = np.clip(pd + w.detect_spread * draws.normal(seed, trials, "world.detect"), 0.01, 1.0)
    phase = zeros.copy()
    if w.camera_rate_hz is not None:
        phase = draws.uniform(seed, trials, "world.camera_phase") / float(w.camera_rate_hz)
    return UnitDraws(
        gain,
        grip,
        _spread(seed, trials, "world.ft_noise", w.ft_noise_spread),
        _spread(seed, trials, "world.camera_noise", w.camera_noise_spread)
        * float(w.camera_noise_scale),
        pd,
        phase,
    )


def given_mass(
    w: WorldParams,
    mass: float,
    seed: int,
    trials: np.ndarray,
    gain_z: np.ndarray,
    bias_z: np.ndarray,
    weighing_std_n: np.ndarray,
) -> np.ndarray:
    """The mass (B,) the filters are given: the true mass; the F/T's static weighing
    M (1 + delta_z) + (b_z + e) / g -- this unit's gain and bias (B,), which its force
    readings carry too, and e the mean noise of its samples (weighing_std_n (B,) its std,
    N); a checkweigher M (1 + e), e ~ N(0, mass_error^2); or rho0 V (1 + e), e ~ N(0,
    volume_error^2)."""
    B = len(trials)
    if w.mass_source == "given":
        return np.full(B, float(mass))
    if w.mass_source == "ft":
        e = weighing_std_n * draws.normal(seed, trials, "world.weighing")
        return mass * (1.0 + gain_z) + (bias_z + e) / G
    err = w.mass_error if w.mass_source == "scale" else w.volume_error
    name = "world.scale" if w.mass_source == "scale" else "world.volume"
    return mass * (1.0 + err * draws.normal(seed, trials, name))


def detect_probability(
    w: WorldParams, p_detect: np.ndarray, t: np.ndarray, tilt_deg: np.ndarray | None
) -> np.ndarray:
    """p_D (B, K) at the capture times t (B, K): the unit's p_detect (B,) times
    occluded_detect_factor while the claws close (t < occlusion_closing_s) or the gripper is
    tilted beyond occlusion_tilt_deg (tilt_deg (B, K, 2) or None)."""
    occluded = t < float(w.occlusion_closing_s)
    if tilt_deg is not None:
        occluded = occluded | (np.abs(tilt_deg).max(axis=-1) > float(w.occlusion_tilt_deg))
    p = np.broadcast_to(p_detect[:, None], t.shape)
    return np.where(occluded, p * float(w.occluded_detect_factor), p)
