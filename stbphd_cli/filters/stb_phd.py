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
8. The estimate is appended; the posterior is the next prior.
9. `reference_anchor: posterior` (not in Algorithm 1; docs/method.md §5b): once
   `reanchor_s` of stream time has passed since the last anchoring (0: every step), the
   reference state restarts from the corrected posterior's heaviest mean [r, v], so its
   dead reckoning never integrates the force noise for longer than reanchor_s.
   `grasp` (the default) never re-anchors: the reference is dead-reckoned from the grasp.

The readings of Algorithm 1 the paper leaves open (docs/method.md §5a), each an option:
- `prediction: kinematic` -- the GM-PHD predicts with constant velocity; the physics enters
  only through the reference (line 8 never says the prediction uses the force);
- `reference_init: known` -- the reference starts from the initial state the task gives
  (Table 1's speed, Table 3's initial CoG) instead of the filter's prior;
- `compensation: likelihood` -- R_t replaces R in the update's likelihood (Section 4.1:
  "adjusting the covariance matrix parameters within the likelihood function"), no
  pseudo-measurement; `both` -- both;
- `reweight: true` -- when the test fires, component weights are scaled by their agreement
  with the reference, w_j <- w_j exp(-gamma d_j^2 / 2), d_j^2 = (r_ref - H m_j)^T
  (H P_j H^T + R_t)^-1 (r_ref - H m_j) ("the probability in high-error regions is
  reduced"): weights only shrink, so the cardinality estimate can drop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.fields import param
from stbphd_cli.filters import ChunkFilter, StepOutput
from stbphd_cli.filters.common import RfsParams
from stbphd_cli.filters.compiled.phd import REANCHOR_TOL, PhdConstants, phd_advance, phd_state
from stbphd_cli.filters.gaussian import (
    GaussianMixture,
    gain_terms,
    gaussian_kl,
    heaviest_first,
    joseph,
    mv,
    quad,
    updated_means,
)
from stbphd_cli.filters.gm_phd import NO_U, GmPhd, PhdState, phd_step
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS
from stbphd_cli.units import from_cm2

REFERENCES = ("dead_reckoning", "one_step")
ANCHORS = ("grasp", "posterior")
REFERENCE_INITS = ("prior", "known")
COMPENSATIONS = ("pseudo_measurement", "likelihood", "both")


@dataclass
class StbPhdParams(RfsParams):
    name: str = "stb_phd"
    family: str = "STB-PHD (Li et al. 2025): GM-PHD + physics reference + KL-triggered compensation"
    gamma: float = param(0.7, ge=0, le=1, doc="error-compensation weight (Table 2)")
    kl_threshold: float = param(6.0, ge=0, le=1e4, unit="nats", doc="delta_th")
    window: int = param(
        10,
        ge=2,
        le=1_000_000,
        doc="steps of (estimate, reference) pairs in Cov(G_pre, G_ref) (at most T / tau)",
    )
    reference: str = param("dead_reckoning", choices=REFERENCES)
    cov_floor_cm2: float = param(
        1e-3, gt=0, le=1e4, unit="cm^2", doc="eps: keeps R_t positive definite"
    )
    reference_init: str = param(
        "prior",
        choices=REFERENCE_INITS,
        doc="the reference starts from the prior or the given initial state",
    )
    compensation: str = param(
        "pseudo_measurement",
        choices=COMPENSATIONS,
        doc="how R_t enters: a pseudo-measurement, the likelihood, or both",
    )
    reweight: bool = False  # scale component weights by their agreement with the reference
    reference_anchor: str = param(
        "grasp",
        choices=ANCHORS,
        doc="grasp: the dead-reckoned reference starts at the grasp and is never re-anchored "
        "(Algorithm 1 as written; it drifts on long streams); posterior: it restarts from the "
        "corrected posterior every reanchor_s (docs/method.md §5b)",
    )
    reanchor_s: float = param(
        0.0,
        ge=0,
        le=3600,
        unit="s",
        doc="reference_anchor: posterior -- stream time between re-anchorings; 0: every step",
    )


@dataclass(frozen=True)
class StbPhdState:
    """phd: the GM-PHD state; ref: reference state [r, v] (6,); R_t (3, 3); resid (W, 3) a
    ring buffer of the last residuals e_i; n: how many residuals were ever written; since:
    the stream time (s) since the reference was last anchored (reference_anchor: posterior)."""

    phd: PhdState
    ref: np.ndarray
    R_t: np.ndarray
    resid: np.ndarray
    n: int
    since: float = 0.0


@njit(cache=True)
def compensation_covariance(
    R_prev: np.ndarray, resid: np.ndarray, gamma: float, floor: float
) -> np.ndarray:
    """R_t = gamma R_{t-1} + (1 - gamma) (C + floor I), C = sum e e^T / max(n - 1, 1)."""
    n = resid.shape[0]
    C = np.zeros((3, 3))
    for i in range(n):
        C += np.outer(resid[i], resid[i])
    R_t = gamma * R_prev + (1.0 - gamma) * (C / max(n - 1, 1) + floor * np.eye(3))
    return 0.5 * (R_t + R_t.T)


@njit(cache=True)
def compensate(
    m: np.ndarray, P: np.ndarray, r_ref: np.ndarray, R_t: np.ndarray, H: np.ndarray, gamma: float
) -> tuple[np.ndarray, np.ndarray]:
    """The gamma-weighted pseudo-measurement correction of every component (step 7):
    means (J, 6), covariances (J, 6, 6) -> corrected (means, covariances).

    For gamma > 0, gamma P H^T (gamma H P H^T + (1 - gamma) R_t)^-1 is the Kalman gain for
    a measurement covariance (1 - gamma) / gamma R_t, so the shared Kalman kernels apply;
    the covariance uses the Joseph form with the reference's covariance R_t itself."""
    R_gain = (1.0 - gamma) / gamma * R_t
    z_pred, _, _, _, K = gain_terms(m, P, H, R_gain)
    return updated_means(m, K, z_pred, r_ref.reshape(1, -1))[0], joseph(P, K, H, R_t)


class StbKernel(NamedTuple):
    """STB-PHD's own constants for the compiled step (beside the GM-PHD's PhdKernel)."""

    gamma: float
    kl_threshold: float
    window: int
    one_step: bool
    floor: float
    G: np.ndarray  # (6, 3) the physics' input matrix: the reference always uses the force
    pseudo: bool  # correct the posterior with the reference as a pseudo-measurement
    likelihood: bool  # R_t replaces R in the update's likelihood
    reweight: bool
    reanchor: bool  # reference_anchor: posterior
    reanchor_s: float
    tau: float  # the step (s): k.F's


@njit(cache=True)
def agreement_reweight(w, m, P, r_ref, R_t, H, gamma):
    """w_j <- w_j exp(-gamma d_j^2 / 2), d_j^2 the Mahalanobis distance^2 of r_ref from
    component j under H P_j H^T + R_t; then the mixture re-sorted heaviest first."""
    z_pred, _, S_inv, _, _ = gain_terms(m, P, H, R_t)
    w = w.copy()
    for j in range(w.shape[0]):
        y = r_ref - z_pred[j]
        w[j] = w[j] * np.exp(-0.5 * gamma * quad(y, S_inv[j]))
    order = np.empty(w.shape[0], dtype=np.int64)
    heaviest_first(w, w.shape[0], order)
    return w[order], m[order], P[order]


@njit(cache=True)
def stb_step(w, m, P, last_u, anchor, ref, R_t, resid, n, since, u, have_u, Z, k, sk):
    """One STB-PHD step (the module docstring's 1-8, and 9 with reference_anchor:
    posterior), compiled; `k` a PhdKernel, `sk` a StbKernel. Returns (w, m, P, held control,
    anchor, reference (6,) as this step tested it, the reference the next step advances,
    R_t, residual ring, n, since, D_KL, whether the compensation fired)."""
    base = m[np.argmax(w)].copy() if (sk.one_step and w.shape[0]) else ref
    R_lik = R_t if sk.likelihood else k.R
    w, m, P, last_u, anchor = phd_step(w, m, P, last_u, anchor, u, have_u, Z, k, R_lik)
    ref = mv(k.F, base) + mv(sk.G, last_u)  # last_u: this step's control, held if lost
    if sk.reanchor:
        since += sk.tau
    if w.shape[0] == 0:
        return w, m, P, last_u, anchor, ref, ref, R_t, resid, n, since, np.nan, False
    j = np.argmax(w)
    m_pre = m[j, :3].copy()
    kl = gaussian_kl(m_pre, P[j, :3, :3].copy(), ref[:3].copy(), k.R)
    resid = resid.copy()
    resid[n % sk.window] = m_pre - ref[:3]
    n += 1
    # A lost step brings no new force sample, so the reference is no new information;
    # correcting with it would shrink the covariance without data (docs/method.md).
    fire = have_u and sk.gamma > 0 and kl > sk.kl_threshold
    if fire:
        R_t = compensation_covariance(R_t, resid[: min(n, sk.window)], sk.gamma, sk.floor)
        if sk.reweight:
            w, m, P = agreement_reweight(w, m, P, ref[:3].copy(), R_t, k.H, sk.gamma)
        if sk.pseudo:
            m, P = compensate(m, P, ref[:3].copy(), R_t, k.H, sk.gamma)
    nxt = ref
    if sk.reanchor and since >= sk.reanchor_s - REANCHOR_TOL:  # 9. restart from the posterior
        nxt, since = m[np.argmax(w)].copy(), 0.0
    return w, m, P, last_u, anchor, ref, nxt, R_t, resid, n, since, kl, fire


@FILTERS.register("stb_phd")
@dataclass(frozen=True)
class StbPhd(ChunkFilter):
    Params: ClassVar[type] = StbPhdParams
    KERNEL: ClassVar = staticmethod(phd_advance)

    phd: GmPhd
    gamma: float
    kl_threshold: float
    window: int
    one_step: bool
    floor: float
    known_start: bool
    compensation: str
    reweight: bool
    reanchor: bool = False  # reference_anchor: posterior
    reanchor_s: float = 0.0

    @classmethod
    def build(cls, p, model: LinearModel) -> "StbPhd":
        return cls(
            GmPhd.build(p, model),
            float(p.gamma),
            float(p.kl_threshold),
            int(p.window),
            p.reference == "one_step",
            from_cm2(float(p.cov_floor_cm2)),
            p.reference_init == "known",
            str(p.compensation),
            bool(p.reweight),
            p.reference_anchor == "posterior",
            float(p.reanchor_s),
        )

    @property
    def kernel(self) -> StbKernel:
        return StbKernel(
            self.gamma,
            self.kl_threshold,
            self.window,
            self.one_step,
            self.floor,
            self.phd.model.G,
            self.compensation != "likelihood",
            self.compensation != "pseudo_measurement",
            self.reweight,
            self.reanchor,
            self.reanchor_s,
            self.phd.model.tau,
        )

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> StbPhdState:
        """The GM-PHD prior; the reference starts from the prior mean, or from the given
        initial state (`reference_init: known`, the model's x0_known)."""
        known = self.phd.model.x0_known
        ref0 = known.copy() if (self.known_start and known is not None) else m0.copy()
        return StbPhdState(
            self.phd.init(m0, P0), ref0, self.phd.model.R.copy(), np.zeros((self.window, 3)), 0
        )

    def step(
        self, s: StbPhdState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[StbPhdState, StepOutput]:
        p, gm = s.phd, s.phd.gm
        w, m, P, last_u, anchor, ref, nxt, R_t, resid, n, since, kl, fire = stb_step(
            gm.weights,
            gm.means,
            gm.covs,
            p.last_u,
            p.anchor,
            s.ref,
            s.R_t,
            s.resid,
            s.n,
            s.since,
            NO_U if u is None else u,
            u is not None,
            Z,
            self.phd.kernel,
            self.kernel,
        )
        gm = GaussianMixture(w, m, P)
        est, cov = self.phd.estimate(gm)
        state = StbPhdState(PhdState(gm, last_u, anchor), nxt, R_t, resid, n, since)
        return state, StepOutput(est, cov, kl, fire, ref[:3])

    @property
    def model(self) -> LinearModel:
        return self.phd.model

    @property
    def q_miss(self) -> float:
        return self.phd.q_miss

    @property
    def cap(self) -> int:
        return self.phd.max_components

    def constants(self) -> PhdConstants:
        """The GM-PHD constants of the compiled kernel plus STB-PHD's (compiled/phd.py)."""
        return self.phd.constants(
            stb=True,
            gamma=self.gamma,
            kl_threshold=self.kl_threshold,
            window=self.window,
            one_step=self.one_step,
            floor=self.floor,
            pseudo=self.compensation != "likelihood",
            likelihood=self.compensation != "pseudo_measurement",
            reweight=self.reweight,
            reanchor=self.reanchor,
            reanchor_s=self.reanchor_s,
        )

    def reference_start(self, m0: np.ndarray) -> np.ndarray:
        """Where the reference starts, per trial (B, 6): the prior mean, or the given
        initial state (`reference_init: known`)."""
        known = self.phd.model.x0_known
        if self.known_start and known is not None:
            return np.broadcast_to(known, m0.shape)
        return m0

    def initial_state(self, m0: np.ndarray, P0: np.ndarray, seeds=None):
        """The prior of B trials in the kernel's layout, the reference at reference_start."""
        return phd_state(m0, P0, self.reference_start(m0), self.constants())
