"""STB-PHD (Li, Cai, Wu, Cai, Symmetry 2025, Section 3.2 and Algorithm 1): a GM-PHD filter
with the force as control input, a physics reference, a KL consistency test and an adaptive
error-compensation covariance. Our reading of what the paper leaves open is in
docs/method.md; in short, per step t:

1. r_ref(t): the reference state advanced by the Section 3.1 equations with the measured
   force (held over lost steps) -- from the reference's own previous state
   (`reference: dead_reckoning`, the physics-only trajectory from the starting point) or
   from the previous estimate (`reference: one_step`).
2-4. GM-PHD predict / update, or covariance inflation on a lost step (gm_phd.py).
5. G_pre = N(m, P): position part of the heaviest component.
6. D = KL(G_pre || N(r_ref, R)), closed form (gaussian.gaussian_kl).
7. If the F/T sample arrived, gamma > 0 and D > delta_th:
       C   = 1/(n-1) sum_{i in window} e_i e_i^T,  e_i = m_pre,i - r_ref,i   (Cov(G_pre, G_ref))
       R_t = gamma R_{t-1} + (1 - gamma) (C + eps I)                          (R_0 = R)
   and every component j is corrected by a pseudo-measurement r_ref whose gain is weighted
   by gamma:
       K_j = gamma P_j H^T (gamma H P_j H^T + (1 - gamma) R_t)^-1
       m_j <- m_j + K_j (r_ref - H m_j)
       P_j <- (I - K_j H) P_j (I - K_j H)^T + K_j R_t K_j^T     (Joseph: SPD for any gain)
   gamma = 0 gives K = 0 (compensation off); gamma = 1 gives H K = I, i.e. the estimate is
   moved onto the reference (full reliance on the dynamics model) with covariance R_t = R.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from stbphd_cli.filters.base import StepOutput
from stbphd_cli.filters.gm_phd import GMPHD_CHECKS, GmPhd, GmPhdParams, PhdState
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.gaussian import GaussianMixture, _update_terms, gaussian_kl, joseph, updated_means
from stbphd_cli.registry import FILTERS


@dataclass
class StbPhdParams(GmPhdParams):
    name: str = "stb_phd"
    family: str = "STB-PHD (Li et al. 2025): GM-PHD + physics reference + KL-triggered compensation"
    gamma: float = 0.7  # error-compensation weight (Table 2)
    kl_threshold: float = 6.0  # delta_th, nats
    window: int = 10  # steps of (estimate, reference) pairs in Cov(G_pre, G_ref)
    reference: str = "dead_reckoning"  # or one_step
    cov_floor_cm2: float = 1e-3  # eps: keeps R_t positive definite


REFERENCES = ("dead_reckoning", "one_step")


@dataclass(frozen=True)
class StbPhdState:
    """phd: the GM-PHD state; ref: reference state [r, v] (6,); R_t (3, 3); resid (W, 3) a
    ring buffer of the last residuals e_i; n: how many residuals were ever written."""

    phd: PhdState
    ref: np.ndarray
    R_t: np.ndarray
    resid: np.ndarray
    n: int


def compensation_covariance(R_prev: np.ndarray, resid: np.ndarray, gamma: float,
                            floor: float) -> np.ndarray:
    """R_t = gamma R_{t-1} + (1 - gamma) (C + floor I), C = sum e e^T / max(n - 1, 1)."""
    n = resid.shape[0]
    C = resid.T @ resid / max(n - 1, 1)
    R_t = gamma * R_prev + (1.0 - gamma) * (C + floor * np.eye(3))
    return 0.5 * (R_t + R_t.T)


def compensate(gm: GaussianMixture, r_ref: np.ndarray, R_t: np.ndarray, H: np.ndarray,
               gamma: float) -> GaussianMixture:
    """The gamma-weighted pseudo-measurement correction of every component (step 7).

    For gamma > 0, gamma P H^T (gamma H P H^T + (1 - gamma) R_t)^-1 is the Kalman gain for
    a measurement covariance (1 - gamma) / gamma R_t, so the shared Kalman kernels apply;
    the covariance uses the Joseph form with the reference's covariance R_t itself."""
    R_gain = (1.0 - gamma) / gamma * R_t
    z_pred, _, _, _, K = _update_terms(gm.means, gm.covs, H, R_gain)
    m = updated_means(gm.means, K, z_pred, r_ref[None, :])[0]
    return GaussianMixture(gm.weights, m, joseph(gm.covs, K, H, R_t))


@FILTERS.register("stb_phd")
@dataclass(frozen=True)
class StbPhd:
    Params: ClassVar[type] = StbPhdParams
    CHECKS: ClassVar[list] = GMPHD_CHECKS + [
        ("gamma", lambda v: 0 <= v <= 1, "in [0, 1]"),
        ("kl_threshold", lambda v: v >= 0, ">= 0"),
        ("window", lambda v: v >= 2, ">= 2"),
        ("reference", lambda v: v in REFERENCES, f"one of {', '.join(REFERENCES)}"),
        ("cov_floor_cm2", lambda v: v > 0, "> 0"),
    ]

    phd: GmPhd
    gamma: float
    kl_threshold: float
    window: int
    one_step: bool
    floor: float

    @classmethod
    def build(cls, p, model: LinearModel) -> "StbPhd":
        return cls(GmPhd.build(p, model), float(p.gamma), float(p.kl_threshold),
                   int(p.window), p.reference == "one_step", float(p.cov_floor_cm2) * 1e-4)

    def init(self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None) -> StbPhdState:
        return StbPhdState(self.phd.init(m0, P0), m0.copy(), self.phd.model.R.copy(),
                           np.zeros((self.window, 3)), 0)

    def step(self, s: StbPhdState, u: np.ndarray | None, Z: np.ndarray) -> tuple[StbPhdState, StepOutput]:
        mdl, phd = self.phd.model, self.phd
        u_eff = s.phd.last_u if u is None else u
        prev = s.phd.gm
        base = prev.means[int(np.argmax(prev.weights))] if (self.one_step and prev.size) else s.ref
        ref = mdl.F @ base + mdl.B @ u_eff
        st = phd.cycle(s.phd, u, Z)
        gm = st.gm
        if gm.size == 0:
            est, cov = phd.estimate(gm)
            return StbPhdState(st, ref, s.R_t, s.resid, s.n), StepOutput(est, cov, np.nan, False, ref[:3])
        j = int(np.argmax(gm.weights))
        m_pre, P_pre = gm.means[j, :3], gm.covs[j, :3, :3]
        kl = gaussian_kl(m_pre, P_pre, ref[:3], mdl.R)
        resid = s.resid.copy()
        resid[s.n % self.window] = m_pre - ref[:3]
        n = s.n + 1
        R_t = s.R_t
        # A lost step brings no new force sample, so the reference is no new information;
        # correcting with it would shrink the covariance without data (docs/method.md).
        fire = u is not None and self.gamma > 0 and kl > self.kl_threshold
        if fire:
            R_t = compensation_covariance(s.R_t, resid[: min(n, self.window)], self.gamma,
                                          self.floor)
            st = replace(st, gm=compensate(gm, ref[:3], R_t, mdl.H, self.gamma))
        est, cov = phd.estimate(st.gm)
        return StbPhdState(st, ref, R_t, resid, n), StepOutput(est, cov, kl, fire, ref[:3])
