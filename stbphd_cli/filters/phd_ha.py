"""`phd_ha`: GM-PHD with online adaptation of the observation-noise covariance, the family of
the paper's PHD-HA baseline (its reference did not survive in our copy; this is the standard
Sage-Husa adaptive scheme on a GM-PHD filter).

Sage & Husa (1969), with forgetting factor b in (0, 1):
    d_k = (1 - b) / (1 - b^(k+1))
    eps_k = z_k - H m_k|k-1            (innovation of the heaviest component, gated nearest z)
    R_k = (1 - d_k) R_{k-1} + d_k (eps_k eps_k^T - H P_k|k-1 H^T)
The bracket can be indefinite, so R_k is projected onto the symmetric matrices with
eigenvalues >= `r_floor_cm2` (a standard safeguard). The GM-PHD update then uses R_k.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.filters import NAN3, FilterBase, StepOutput
from stbphd_cli.filters.common import RfsParams, gate_field, gate_threshold, nearest_in_gate
from stbphd_cli.filters.gm_phd import GmPhd, PhdState
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS
from stbphd_cli.units import from_cm2


@dataclass
class PhdHaParams(RfsParams):
    name: str = "phd_ha"
    family: str = "Adaptive GM-PHD, Sage-Husa observation-noise estimation (PHD-HA family)"
    forgetting: float = param(0.97, gt=0, lt=1, doc="b")
    r_floor_cm2: float = param(0.01, gt=0, unit="cm^2")
    gate_prob: float = gate_field(0.999)


@dataclass(frozen=True)
class PhdHaState:
    phd: PhdState
    R: np.ndarray
    k: int


def psd_floor(A: np.ndarray, floor: float) -> np.ndarray:
    """Nearest symmetric matrix with eigenvalues >= floor."""
    vals, vecs = np.linalg.eigh(0.5 * (A + A.T))
    return (vecs * np.maximum(vals, floor)) @ vecs.T


@FILTERS.register("phd_ha")
@dataclass(frozen=True)
class PhdHa(FilterBase):
    Params: ClassVar[type] = PhdHaParams

    phd: GmPhd
    b: float
    floor: float
    gate: float

    @classmethod
    def build(cls, p, model: LinearModel) -> "PhdHa":
        return cls(
            GmPhd.build(p, model),
            float(p.forgetting),
            from_cm2(float(p.r_floor_cm2)),
            gate_threshold(p.gate_prob),
        )

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> PhdHaState:
        return PhdHaState(self.phd.init(m0, P0), self.phd.model.R.copy(), 0)

    def adapt(self, R: np.ndarray, k: int, gm, Z: np.ndarray) -> np.ndarray:
        """One Sage-Husa step of R from the heaviest predicted component."""
        H = self.phd.model.H
        if gm.size == 0:
            return R
        j = int(np.argmax(gm.weights))
        z_pred, HPH = H @ gm.means[j], H @ gm.covs[j] @ H.T
        z = nearest_in_gate(Z, z_pred, HPH + R, self.gate)
        if z is None:
            return R
        d = (1 - self.b) / (1 - self.b ** (k + 1))
        eps = z - z_pred
        return psd_floor((1 - d) * R + d * (np.outer(eps, eps) - HPH), self.floor)

    def step(
        self, s: PhdHaState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[PhdHaState, StepOutput]:
        phd = self.phd
        st = phd.predict(s.phd, u)
        R, k = s.R, s.k
        if u is not None:
            R = self.adapt(R, k, st.gm, Z)
            k += 1
            st = phd.update(st, Z, R)
        else:
            st = replace(st, gm=phd.reduce(st.gm))
        est, cov = phd.estimate(st.gm)
        return PhdHaState(st, R, k), StepOutput(est, cov, np.nan, False, NAN3)
