"""The sensors of a simulated grasp, as their datasheet states them: the F/T sensor (its noise
per raw sample, bias, torque noise) and the camera's CoG observation (its covariance R,
detection, gross errors, clutter). The filters are told these values; the world
(sim/world.py) draws each unit's own around them, and pipeline/sensing.py turns a true
trajectory into the measurement stream. Docs: docs/method.md §4."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.units import from_cm2


@dataclass
class SensorParams:
    """Force/torque sensor and CoG observation, both sampled every tau (paper Table 2)."""

    name: str = "ft_camera"
    force_std: float = param(
        0.2, ge=0, le=50, unit="N", doc="white noise per axis of one raw F/T sample"
    )
    force_bias_std: float = param(
        0.0, ge=0, le=50, unit="N", doc="per-trial constant bias per axis (after the tare)"
    )
    torque_std: float = param(
        0.01, ge=0, le=5, unit="N m", doc="white noise per axis on the F/T torque"
    )
    obs_var_cm2: List[float] = param(
        [3.0, 3.0, 1.0],
        gt=0,
        le=1e4,
        length=3,
        allowed="3 variances in (0, 1e4] (a camera's CoG error within 1 m)",
        unit="cm^2",
        doc="R diagonal",
    )
    outlier_rate: float = param(
        0.0, ge=0, le=1, doc="fraction of CoG observations with a gross error"
    )
    outlier_std_cm: float = param(
        5.0, ge=0, le=100, unit="cm", doc="std of that gross error per axis"
    )
    p_detect: float = param(0.98, gt=0, le=1, doc="probability a CoG observation is produced")
    clutter_rate: float = param(
        0.0, ge=0, le=100, doc="mean Poisson number of false CoG observations per step"
    )
    workspace_cm: List[float] = param(
        [0.0, 50.0, 0.0, 50.0, 0.0, 50.0],
        length=6,
        ge=-1000,
        le=1000,
        unit="cm",
        rule=lambda v: all(v[2 * i] < v[2 * i + 1] for i in range(3)),
        allowed="[x0, x1, y0, y1, z0, z1] in [-1000, 1000] cm with x0 < x1 etc.",
    )


def obs_covariance(sensor: SensorParams) -> np.ndarray:
    """R (3, 3) in m^2 from `obs_var_cm2` (cm^2)."""
    return np.diag(from_cm2(sensor.obs_var_cm2))
