"""What the filters share, written once: parameter groups (with their ranges), the prior,
birth and missing-data covariances, the clutter intensity, the chi-square gate and the
Mahalanobis distance it is measured in. Each filter's Params is a combination of these
groups (dataclass inheritance) plus its own fields.

Missing data (Algorithm 1, line 12), shared by every filter: a lost F/T step holds the last
received control and adds Q_miss = sigma_miss^2 B B^T to the predicted covariance
(docs/method.md §5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.filters.compiled import ChunkInputs
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.units import from_cm

LOG_TINY = -700.0  # log of an intensity of 0 (exp underflows to 0, logs stay finite)


PREDICTIONS = ("force", "kinematic")


@dataclass
class MotionParams:
    prediction: str = param(
        "force",
        choices=PREDICTIONS,
        doc="force: the measured force drives the prediction (Section 3.1); kinematic: constant "
        "velocity with white acceleration noise, the force unused (a generic tracker)",
    )
    kinematic_accel_std: Optional[float] = param(
        None,
        gt=0,
        le=100,
        nullable=True,
        unit="m/s^2",
        doc="sigma_k of the kinematic model; null: the lift plan's peak acceleration",
    )
    accel_std: float = param(
        0.01, ge=0, le=100, unit="m/s^2", doc="unmodelled acceleration sigma_a in Q"
    )
    missing_accel_std: float = param(
        0.05, ge=0, le=100, unit="m/s^2", doc="sigma_miss: covariance inflation of a lost step"
    )
    force_uncertainty: str = param(
        "datasheet",
        choices=("datasheet", "none"),
        doc="the force noise the filter is told: the F/T's noise, bias and the calibration of "
        "F / M from the datasheet (pipeline/filtering.py), or the noise alone",
    )


@dataclass
class PriorParams:
    # a prior wider than the workspace (1 m, 10 m/s) says nothing a narrower one does not
    init_pos_std_cm: float = param(
        0.5, gt=0, le=100, unit="cm", doc="prior std of the CoG at grasp"
    )
    init_vel_std_cm_s: float = param(
        0.5, gt=0, le=1000, unit="cm/s", doc="prior std of its velocity"
    )


@dataclass
class DetectionParams:
    p_survival: float = param(1.0, gt=0, le=1)
    p_detect: float = param(0.98, gt=0, le=1)
    clutter_rate: float = param(
        0.0, ge=0, le=100, doc="mean false observations per step (as sensor.clutter_rate)"
    )
    workspace_cm: List[float] = param(
        [0.0, 50.0, 0.0, 50.0, 0.0, 50.0],
        length=6,
        ge=-1000,
        le=1000,
        unit="cm",
        rule=lambda v: all(v[2 * i] < v[2 * i + 1] for i in range(3)),
        allowed="[x0, x1, y0, y1, z0, z1] in [-1000, 1000] cm with x0 < x1 etc.",
        doc="clutter region (from sensor)",
    )


@dataclass
class BirthParams:
    birth_weight: float = param(
        1e-3, ge=0, le=1, doc="re-acquisition birth weight; 0 disables birth"
    )
    birth_pos_std_cm: float = param(5.0, gt=0, le=100, unit="cm")
    birth_vel_std_cm_s: float = param(5.0, gt=0, le=1000, unit="cm/s")


@dataclass
class MixtureParams:
    prune_threshold: float = param(1e-5, ge=0, lt=1)
    merge_threshold: float = param(4.0, ge=0, le=1e4, doc="Mahalanobis distance^2 for merging")
    # the chunk's mixture arrays hold chunk x max_components x 42 floats
    max_components: int = param(30, ge=1, le=1000)
    extract: str = param(
        "max_weight",
        choices=("threshold", "max_weight"),
        doc="threshold: every component with w > extract_threshold is a CoG estimate (Vo & "
        "Ma); max_weight: the heaviest component is, whatever its weight (one cut is always "
        "held: Table 2's theta = 1; docs/method.md §5)",
    )
    extract_threshold: float = param(
        0.5, ge=0, lt=1, doc="threshold extraction's weight; below it, birth re-acquires"
    )


@dataclass
class RfsParams(MixtureParams, BirthParams, DetectionParams, PriorParams, MotionParams):
    """The parameters every random-finite-set filter here shares (GM-PHD's set)."""


@dataclass
class SingleParams(PriorParams, MotionParams):
    """The parameters of the single-Gaussian filters (kf, ukf, starting_point)."""


def gate_field(default: float):
    """`gate_prob`: the chi-square probability of the gate that picks observations."""
    return param(default, gt=0, lt=1, doc="chi-square gate probability")


def track_prune_field(default: float = 1e-4):
    """`track_prune`: tracks (Bernoullis) with existence below this are dropped."""
    return param(default, ge=0, lt=1)


def diag_cov(pos_std: float, vel_std: float) -> np.ndarray:
    """diag(pos_std^2 I3, vel_std^2 I3) (6, 6)."""
    return np.diag([pos_std**2] * 3 + [vel_std**2] * 3)


def prior_cov(p: PriorParams) -> np.ndarray:
    """P0 (6, 6) from init_pos_std_cm / init_vel_std_cm_s."""
    return diag_cov(from_cm(float(p.init_pos_std_cm)), from_cm(float(p.init_vel_std_cm_s)))


def birth_cov(p: BirthParams) -> np.ndarray:
    """P_b (6, 6) of the re-acquisition birth from birth_pos_std_cm / birth_vel_std_cm_s."""
    return diag_cov(from_cm(p.birth_pos_std_cm), from_cm(p.birth_vel_std_cm_s))


def missing_cov(model: LinearModel, p: MotionParams) -> np.ndarray:
    """Q_miss = sigma_miss^2 B B^T (6, 6): what a lost step adds to the predicted covariance."""
    return model.accel_cov(float(p.missing_accel_std))


def clutter_intensity(p: DetectionParams) -> float:
    """kappa = clutter_rate / V: Poisson clutter uniform over the workspace box (per m^3)."""
    ws = from_cm(np.asarray(p.workspace_cm, dtype=float).reshape(3, 2))
    return float(p.clutter_rate) / float(np.prod(ws[:, 1] - ws[:, 0]))


def gate_threshold(prob: float, dim: int = 3) -> float:
    """The squared Mahalanobis distance inside which an observation of dimension `dim` falls
    with probability `prob`: the chi-square quantile chi2_dim^-1(prob) = 2 P^-1(dim / 2, prob),
    P the regularised lower incomplete gamma function: what scipy.stats.chi2.ppf computes,
    bit for bit (its _ppf), without importing scipy.stats (1 s; scipy.special 0.2 s)."""
    from scipy.special import gammaincinv

    return float(2.0 * gammaincinv(dim / 2, float(prob)))


def mahalanobis2(Y: np.ndarray, S: np.ndarray) -> np.ndarray:
    """y^T S^-1 y for every row y of Y (M, d) under one covariance S (d, d): (M,)."""
    return np.einsum("md,md->m", Y, np.linalg.solve(S, Y.T).T)


def nearest_in_gate(
    Z: np.ndarray, z_pred: np.ndarray, S: np.ndarray, gate: float
) -> np.ndarray | None:
    """The observation of Z (M, 3) nearest to z_pred in Mahalanobis distance under S, if its
    squared distance is within `gate`; else None."""
    if Z.shape[0] == 0:
        return None
    d2 = mahalanobis2(Z - z_pred, S)
    i = int(np.argmin(d2))
    return Z[i] if d2[i] <= gate else None


def needs_birth(birth_weight: float, total: float, extract: float) -> bool:
    """Re-acquisition birth (docs/method.md §5): the cut is present throughout, so birth
    only re-acquires a lost track -- added while the total weight / existence / mass is
    below the extraction threshold, at the last belief."""
    return birth_weight > 0 and total < extract


def one_step_inputs(
    u: np.ndarray | None, Z: np.ndarray, held: np.ndarray, noise: np.ndarray
) -> ChunkInputs:
    """One step of one trial as a chunk kernel's inputs (a ChunkFilter's `step`): the control
    u (3,), or None for a lost step (the held control `held` fills the unread row, and the
    step has no observations), the observation set Z (M, 3), noise (1, 2) = [q, q_miss]."""
    Z = np.ascontiguousarray(np.asarray(Z, dtype=float).reshape(-1, 3))
    have = u is not None
    return ChunkInputs(
        (u if have else held).reshape(1, 1, 3),
        np.array([[have]]),
        Z,
        np.array([[0, Z.shape[0] if have else 0]], dtype=np.int64),
        noise,
        np.zeros(1, dtype=np.uint64),
    )
