"""`starting_point`: the physics-only prediction from the starting point (paper Figure 4's
"Starting Point" method): dead reckoning of the Section 3.1 equations with the measured
force and no measurement update,
    r_{t+1} = r_t + tau v_t + tau^2 / (2M) (F(t) + M g),   v_{t+1} = v_t + tau / M (F(t) + M g),
the force held over lost steps. Its covariance F P F^T + Q (+ Q_miss) is what the force noise
implies, so NEES stays meaningful.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from stbphd_cli.filters.kalman import CompiledGaussian, KfParams
from stbphd_cli.registry import FILTERS


@dataclass
class StartingPointParams(KfParams):
    name: str = "starting_point"
    family: str = "Physics-only dead reckoning from the starting point (paper Fig. 4), no update"


@FILTERS.register("starting_point")
@dataclass(frozen=True)
class StartingPoint(CompiledGaussian):
    Params: ClassVar[type] = StartingPointParams
    # The compiled Gaussian without its update: the Section 3.1 equations are the whole
    # method.
