"""`phd_ha`: GM-PHD with online adaptation of the observation-noise covariance, the family of
the paper's PHD-HA baseline (its reference did not survive in our copy; this is the standard
Sage-Husa adaptive scheme on a GM-PHD filter).

Sage & Husa (1969), with forgetting factor b in (0, 1):
    d_k = (1 - b) / (1 - b^(k+1))
    eps_k = z_k - H m_k|k-1            (innovation of the heaviest component, gated nearest z)
    R_k = (1 - d_k) R_{k-1} + d_k (eps_k eps_k^T - H P_k|k-1 H^T)
The bracket can be indefinite, so R_k is projected onto the symmetric matrices with
eigenvalues >= `r_floor_cm2` (a standard safeguard). The GM-PHD update then uses R_k.

Code: `step`, `run` and `run_chunk` are the compiled kernel (compiled/phd_ha.py);
`reference_step` is the readable Python recursion (numpy's eigh for the projection), kept as
the kernel's test oracle (tests/test_compiled_phd_ha.py).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.filters import NAN3, ChunkFilter, StepOutput
from stbphd_cli.filters.common import (
    RfsParams,
    gate_field,
    gate_threshold,
    nearest_in_gate,
    one_step_inputs,
)
from stbphd_cli.filters.compiled import ChunkOutputs, advance
from stbphd_cli.filters.compiled.phd_ha import PhdHaConstants, phd_ha_advance, phd_ha_state
from stbphd_cli.filters.gaussian import GaussianMixture
from stbphd_cli.filters.gm_phd import GmPhd, PhdState
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS
from stbphd_cli.units import from_cm2


@dataclass
class PhdHaParams(RfsParams):
    name: str = "phd_ha"
    family: str = "Adaptive GM-PHD, Sage-Husa observation-noise estimation (PHD-HA family)"
    forgetting: float = param(0.97, gt=0, lt=1, doc="b")
    r_floor_cm2: float = param(0.01, gt=0, le=1e4, unit="cm^2")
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
class PhdHa(ChunkFilter):
    Params: ClassVar[type] = PhdHaParams
    KERNEL: ClassVar = staticmethod(phd_ha_advance)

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

    def reference_step(
        self, s: PhdHaState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[PhdHaState, StepOutput]:
        """One step in Python (GM-PHD predict, Sage-Husa adapt, update or reduce, estimate):
        the compiled kernel's test oracle."""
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

    def step(
        self, s: PhdHaState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[PhdHaState, StepOutput]:
        """One step: the kernel on a one-step stream from the state (the numbers of `run`)."""
        gm, J, k = s.phd.gm, s.phd.gm.size, self.constants()
        st = phd_ha_state(s.phd.anchor[None], np.eye(6), s.R, k)  # then the mixture
        st.J[0], st.w[0, :J], st.m[0, :J], st.P[0, :J] = J, gm.weights, gm.means, gm.covs
        st.last_u[0], st.k[0] = s.phd.last_u, s.k
        out = ChunkOutputs.empty(1, 1, self.cap)
        inp = one_step_inputs(u, Z, s.phd.last_u, self.noise(1))
        advance(self.KERNEL, self.model.tau, st, inp, k, out)
        J = int(st.J[0])
        gm = GaussianMixture(st.w[0, :J].copy(), st.m[0, :J].copy(), st.P[0, :J].copy())
        phd = PhdState(gm, st.last_u[0].copy(), st.anchor[0].copy())
        n = int(out.n_est[0, 0])
        est = StepOutput(out.est[0, 0, :n].copy(), out.est_cov[0, 0], np.nan, False, NAN3)
        return PhdHaState(phd, st.R[0].copy(), int(st.k[0])), est

    @property
    def model(self) -> LinearModel:
        return self.phd.model

    @property
    def q_miss(self) -> float:
        return self.phd.q_miss

    @property
    def cap(self) -> int:
        return self.phd.max_components

    def constants(self) -> PhdHaConstants:
        """The constants of the compiled kernel (compiled/phd_ha.py)."""
        return PhdHaConstants(
            self.model.kinematic,
            *self.phd.mixture_constants(),
            self.b,
            self.floor,
            self.gate,
            self.phd.max_weight,
        )

    def initial_state(self, m0: np.ndarray, P0: np.ndarray, seeds=None):
        """The prior of B trials in the kernel's layout (compiled/phd_ha.py: phd_ha_state)."""
        return phd_ha_state(m0, P0, self.model.R, self.constants())
