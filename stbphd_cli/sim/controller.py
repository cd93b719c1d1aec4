"""Posture correction from the predicted CoG (paper Figure 10): each step the controller
reads the filter's CoG estimate -- never the simulated truth -- and the gripper's own pose,
and tilts the gripper to swing the CoG under the grasp centre, driving the gravitational
moment toward zero within actuator limits.

With the estimated offset d = r_hat - p (p the grasp centre) and lever l = max(|d_z|, l_min),
the small-angle tilt rates (rotation about x, about y) are
    omega_x = -k d_y / l,   omega_y = +k d_x / l,
clipped to the maximum tilt rate, integrated over tau and clipped to the maximum tilt. No
estimate (a lost track): hold the tilt. `none` never moves (open loop). In the point-mass
body the CoG offset is rigid in the gripper frame, so shifting the grasp centre would carry
the CoG along; tilting is the correction that changes the moment.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.registry import CONTROLLERS
from stbphd_cli.units import from_cm


@dataclass
class ControllerParams:
    name: str = "none"
    # a wrist's bandwidth is a few Hz, its joint rates a few hundred deg/s
    gain_per_s: float = param(1.0, ge=0, le=100, unit="1/s", doc="k")
    max_tilt_rate_deg_s: float = param(20.0, ge=0, le=360, unit="deg/s")
    max_tilt_deg: float = param(30.0, ge=0, lt=90, unit="deg")
    min_lever_cm: float = param(1.0, gt=0, le=100, unit="cm", doc="l_min")


@dataclass(frozen=True)
class Command:
    """tilt (2,) rad about x and y after this step, and the commanded rate (2,) rad/s."""

    tilt: np.ndarray
    rate: np.ndarray


@CONTROLLERS.register("none")
@dataclass(frozen=True)
class NoCorrection:
    Params: ClassVar[type] = ControllerParams
    CHECKS: ClassVar[tuple] = ()

    @classmethod
    def build(cls, p, tau: float) -> "NoCorrection":
        return cls()

    def step(self, tilt: np.ndarray, estimate: np.ndarray | None, grip: np.ndarray) -> Command:
        return Command(tilt, np.zeros(2))

    def step_batch(self, tilt: np.ndarray, estimate: np.ndarray, grip: np.ndarray) -> Command:
        return Command(tilt, np.zeros_like(tilt))


@CONTROLLERS.register("posture")
@dataclass(frozen=True)
class PostureCorrection:
    Params: ClassVar[type] = ControllerParams
    CHECKS: ClassVar[tuple] = ()

    tau: float
    gain: float
    max_rate: float
    max_tilt: float
    min_lever: float

    @classmethod
    def build(cls, p, tau: float) -> "PostureCorrection":
        return cls(
            tau,
            float(p.gain_per_s),
            np.deg2rad(float(p.max_tilt_rate_deg_s)),
            np.deg2rad(float(p.max_tilt_deg)),
            from_cm(float(p.min_lever_cm)),
        )

    def step(self, tilt: np.ndarray, estimate: np.ndarray | None, grip: np.ndarray) -> Command:
        """One control step from the CoG estimate (3,) or None and the grasp centre (3,)."""
        if estimate is None:
            return Command(tilt, np.zeros(2))
        d = estimate - grip
        lever = max(abs(d[2]), self.min_lever)
        rate = np.clip(self.gain * np.array([-d[1], d[0]]) / lever, -self.max_rate, self.max_rate)
        return Command(np.clip(tilt + rate * self.tau, -self.max_tilt, self.max_tilt), rate)

    def step_batch(self, tilt: np.ndarray, estimate: np.ndarray, grip: np.ndarray) -> Command:
        """`step` of B trials: tilt (B, 2), estimate (B, 3) with NaN rows where there is
        none (the tilt is held), grip (B, 3)."""
        d = estimate - grip
        lever = np.maximum(np.abs(d[:, 2]), self.min_lever)
        raw = self.gain * np.stack([-d[:, 1], d[:, 0]], axis=1) / lever[:, None]
        rate = np.clip(raw, -self.max_rate, self.max_rate)
        none = ~np.isfinite(estimate).all(axis=1)
        rate[none] = 0.0
        new = np.clip(tilt + rate * self.tau, -self.max_tilt, self.max_tilt)
        new[none] = tilt[none]
        return Command(new, rate)
