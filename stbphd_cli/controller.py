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

from stbphd_cli.registry import CONTROLLERS


@dataclass
class ControllerParams:
    name: str = "none"
    gain_per_s: float = 1.0  # k
    max_tilt_rate_deg_s: float = 20.0
    max_tilt_deg: float = 30.0
    min_lever_cm: float = 1.0  # l_min


CONTROLLER_CHECKS: list = [
    ("gain_per_s", lambda v: v >= 0, ">= 0"),
    ("max_tilt_rate_deg_s", lambda v: v >= 0, ">= 0"),
    ("max_tilt_deg", lambda v: 0 <= v < 90, "in [0, 90)"),
    ("min_lever_cm", lambda v: v > 0, "> 0"),
]


@dataclass(frozen=True)
class Command:
    """tilt (2,) rad about x and y after this step, and the commanded rate (2,) rad/s."""

    tilt: np.ndarray
    rate: np.ndarray


@CONTROLLERS.register("none")
@dataclass(frozen=True)
class NoCorrection:
    Params: ClassVar[type] = ControllerParams
    CHECKS: ClassVar[list] = CONTROLLER_CHECKS

    @classmethod
    def build(cls, p, tau: float) -> "NoCorrection":
        return cls()

    def step(self, tilt: np.ndarray, estimate: np.ndarray | None, grip: np.ndarray) -> Command:
        return Command(tilt, np.zeros(2))


@CONTROLLERS.register("posture")
@dataclass(frozen=True)
class PostureCorrection:
    Params: ClassVar[type] = ControllerParams
    CHECKS: ClassVar[list] = CONTROLLER_CHECKS

    tau: float
    gain: float
    max_rate: float
    max_tilt: float
    min_lever: float

    @classmethod
    def build(cls, p, tau: float) -> "PostureCorrection":
        return cls(tau, float(p.gain_per_s), np.deg2rad(float(p.max_tilt_rate_deg_s)),
                   np.deg2rad(float(p.max_tilt_deg)), float(p.min_lever_cm) / 100)

    def step(self, tilt: np.ndarray, estimate: np.ndarray | None, grip: np.ndarray) -> Command:
        """One control step from the CoG estimate (3,) or None and the grasp centre (3,)."""
        if estimate is None:
            return Command(tilt, np.zeros(2))
        d = estimate - grip
        lever = max(abs(d[2]), self.min_lever)
        rate = np.clip(self.gain * np.array([-d[1], d[0]]) / lever, -self.max_rate, self.max_rate)
        return Command(np.clip(tilt + rate * self.tau, -self.max_tilt, self.max_tilt), rate)
