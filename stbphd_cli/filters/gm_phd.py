"""Gaussian-mixture PHD filter with a control input (Vo & Ma, "The Gaussian mixture
probability hypothesis density filter", IEEE TSP 54(11), 2006), the core of STB-PHD.

Prediction (survival p_S, birth b):
    D_{t|t-1}(x) = p_S sum_j w_j N(x; F m_j + B u, F P_j F^T + Q) + b(x)
The target (the cut) is present throughout, so birth serves only to re-acquire a lost
track: b = w_b N(x; a, P_b) is added only while the total weight is below the extraction
threshold, at the last belief a (the heaviest component, else the prior) -- a broad
re-acquisition component rather than a static birth far from the moving cut.
Update with observation set Z (detection p_D, Poisson clutter of intensity kappa):
    D_t(x) = (1 - p_D) D_{t|t-1}(x)
             + sum_{z in Z} sum_j  p_D w_j q_j(z) / (kappa + p_D sum_i w_i q_i(z)) N(x; m_j|z, P_j+)
    q_j(z) = N(z; H m_j, H P_j H^T + R)
A lost F/T step (no control, no observations) is missing data, not a missed detection: the
control is held from the last sample, Q_miss = sigma_miss^2 B B^T is added to every
predicted covariance (Algorithm 1, line 12) and the prediction is carried forward.

Code: a compiled step kernel (`phd_step`: predict, update, prune/merge/cap) serves
`GmPhd.step` (Python, one step at a time: the closed loop); `GmPhd.run` and `run_batch`
run whole streams of one or many trials in the compiled, allocation-free kernels of
kernels.py, the same arithmetic for the CoG model's structure; the two give identical
numbers (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.filters import NAN3, NAN33, ChunkFilter, StepOutput
from stbphd_cli.filters.common import RfsParams, birth_cov, clutter_intensity, missing_cov
from stbphd_cli.filters.compiled.phd import PhdConstants, phd_advance, phd_state
from stbphd_cli.filters.compiled.phd import PhdState as PhdChunkState
from stbphd_cli.filters.gaussian import (
    GaussianMixture,
    gm_phd_predict,
    gm_phd_update,
    mv,
    prune_merge_cap,
    reduce_mixture,
)
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS


@dataclass
class GmPhdParams(RfsParams):
    name: str = "gm_phd"
    family: str = "GM-PHD (Vo & Ma 2006) with force control input"


NO_U = np.zeros(3)  # the control argument of a lost step (unused: the last one is held)


@dataclass(frozen=True)
class PhdState:
    """The posterior intensity `gm`, the last received control `last_u` (3,), held over lost
    steps, and the re-acquisition anchor (6,): the last heaviest component's mean."""

    gm: GaussianMixture
    last_u: np.ndarray
    anchor: np.ndarray


class PhdKernel(NamedTuple):
    """The GM-PHD constants the compiled kernels read (numba takes a named tuple of arrays
    and numbers; a dataclass it cannot)."""

    F: np.ndarray  # (6, 6)
    B: np.ndarray  # (6, 3)
    Q: np.ndarray  # (6, 6)
    Q_lost: np.ndarray  # (6, 6) Q + Q_missing
    H: np.ndarray  # (3, 6)
    R: np.ndarray  # (3, 3)
    birth_cov: np.ndarray  # (6, 6)
    p_survival: float
    p_detect: float
    kappa: float
    birth_weight: float
    prune: float
    merge: float
    extract: float
    cap: int


@njit(cache=True)
def prediction_terms(w, m, last_u, anchor, u, have_u, k):
    """(Q, B u, birth (w_b, m_b, P_b), held control, anchor) of one step; `k` a PhdKernel.
    A lost step (have_u False) holds the last control and adds Q_missing; while the total
    weight is below the extraction threshold a re-acquisition birth N(anchor, P_b) is added
    at the last belief (the heaviest component: the mixture is kept sorted heaviest first)."""
    u_eff = u.copy() if have_u else last_u
    anchor = m[0].copy() if w.shape[0] else anchor
    if k.birth_weight > 0 and w.sum() < k.extract:
        birth = (
            np.full(1, k.birth_weight),
            anchor.reshape(1, -1).copy(),
            k.birth_cov.reshape(1, 6, 6).copy(),
        )
    else:
        birth = (np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6, 6)))
    return (k.Q if have_u else k.Q_lost), mv(k.B, u_eff), birth, u_eff, anchor


@njit(cache=True)
def phd_step(w, m, P, last_u, anchor, u, have_u, Z, k, R):
    """One GM-PHD recursion with the step's bookkeeping, compiled (Vo & Ma 2006, Tables
    I-II): prediction_terms, gm_phd_predict, gm_phd_update with Z under observation
    covariance R (3, 3) if the F/T sample arrived, then prune/merge/cap. Returns (w, m, P,
    held control, anchor)."""
    Qk, Bu, birth, u_eff, anchor = prediction_terms(w, m, last_u, anchor, u, have_u, k)
    w, m, P = gm_phd_predict(w, m, P, k.F, Qk, Bu, k.p_survival, birth[0], birth[1], birth[2])
    if have_u:
        w, m, P = gm_phd_update(w, m, P, Z, k.H, R, k.p_detect, k.kappa)
    w, m, P = reduce_mixture(w, m, P, k.prune, k.merge, k.cap)
    return w, m, P, u_eff, anchor


@FILTERS.register("gm_phd")
@dataclass(frozen=True)
class GmPhd(ChunkFilter):
    Params: ClassVar[type] = GmPhdParams
    KERNEL: ClassVar = staticmethod(phd_advance)

    model: LinearModel
    p_survival: float
    p_detect: float
    kappa: float  # clutter intensity per m^3
    Q_missing: np.ndarray
    Q_lost: np.ndarray  # Q + Q_missing
    q_miss: float  # sigma_miss^2: Q_missing = q_miss G G^T
    birth_weight: float
    birth_cov: np.ndarray
    prune_threshold: float
    merge_threshold: float
    max_components: int
    extract_threshold: float
    max_weight: bool = False  # extract: max_weight (the heaviest component always)

    @classmethod
    def build(cls, p, model: LinearModel) -> "GmPhd":
        return cls(
            model=model,
            p_survival=float(p.p_survival),
            p_detect=float(p.p_detect),
            kappa=clutter_intensity(p),
            Q_missing=missing_cov(model, p),
            Q_lost=model.Q + missing_cov(model, p),
            q_miss=float(p.missing_accel_std) ** 2,
            birth_weight=float(p.birth_weight),
            birth_cov=birth_cov(p),
            prune_threshold=float(p.prune_threshold),
            merge_threshold=float(p.merge_threshold),
            max_components=int(p.max_components),
            extract_threshold=float(p.extract_threshold),
            max_weight=p.extract == "max_weight",
        )

    @cached_property
    def kernel(self) -> PhdKernel:
        mdl = self.model
        return PhdKernel(mdl.F, mdl.B, mdl.Q, self.Q_lost, mdl.H, mdl.R, *self.mixture_constants())

    def mixture_constants(self) -> tuple:
        """What both kernel structs (PhdKernel, compiled.phd.PhdConstants) take after the
        model, in their field order: birth_cov, p_survival, p_detect, kappa, birth_weight,
        prune, merge, extract, cap."""
        return (
            self.birth_cov,
            self.p_survival,
            self.p_detect,
            self.kappa,
            self.birth_weight,
            self.prune_threshold,
            self.merge_threshold,
            self.extract_threshold,
            self.max_components,
        )

    # --- the recursion -------------------------------------------------------------------

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> PhdState:
        gm = GaussianMixture(np.ones(1), m0[None, :].copy(), P0[None, :, :].copy())
        # Before the first F/T sample the best control guess is "held against gravity": u = 0.
        return PhdState(gm, np.zeros(3), m0.copy())

    def predict(self, s: PhdState, u: np.ndarray | None) -> PhdState:
        """Surviving components moved by the model with control u (birth as above)."""
        gm = s.gm
        Q, Bu, birth, u_eff, anchor = prediction_terms(
            gm.weights,
            gm.means,
            s.last_u,
            s.anchor,
            NO_U if u is None else u,
            u is not None,
            self.kernel,
        )
        gm = GaussianMixture(
            *gm_phd_predict(
                gm.weights, gm.means, gm.covs, self.model.F, Q, Bu, self.p_survival, *birth
            )
        )
        return PhdState(gm, u_eff, anchor)

    def update(self, s: PhdState, Z: np.ndarray, R: np.ndarray | None = None) -> PhdState:
        """GM-PHD measurement update with the observation set Z (M, 3) under observation
        covariance R (default: the model's), then reduction."""
        gm, mdl = s.gm, self.model
        gm = GaussianMixture(
            *gm_phd_update(
                gm.weights,
                gm.means,
                gm.covs,
                Z,
                mdl.H,
                mdl.R if R is None else R,
                self.p_detect,
                self.kappa,
            )
        )
        return replace(s, gm=self.reduce(gm))

    def reduce(self, gm: GaussianMixture) -> GaussianMixture:
        return prune_merge_cap(gm, self.prune_threshold, self.merge_threshold, self.max_components)

    def estimate(self, gm: GaussianMixture) -> tuple[np.ndarray, np.ndarray]:
        """Components with w > extract_threshold, heaviest first: positions (K, 3) and the
        position covariance (3, 3) of the heaviest (NaN if K = 0)."""
        # reduce() and the compensation keep the mixture sorted heaviest first.
        if self.max_weight:
            k = min(1, gm.size)
        else:
            k = int(np.count_nonzero(gm.weights > self.extract_threshold))
        if k == 0:
            return np.zeros((0, 3)), NAN33
        return gm.means[:k, :3], gm.covs[0, :3, :3]

    def step(self, s: PhdState, u: np.ndarray | None, Z: np.ndarray) -> tuple[PhdState, StepOutput]:
        """predict, update (if the F/T sample arrived) and reduce, in one compiled call."""
        gm = s.gm
        w, m, P, u_eff, anchor = phd_step(
            gm.weights,
            gm.means,
            gm.covs,
            s.last_u,
            s.anchor,
            NO_U if u is None else u,
            u is not None,
            Z,
            self.kernel,
            self.model.R,
        )
        s = PhdState(GaussianMixture(w, m, P), u_eff, anchor)
        est, cov = self.estimate(s.gm)
        return s, StepOutput(est, cov, np.nan, False, NAN3)

    @property
    def cap(self) -> int:
        return self.max_components

    def constants(self, **stb) -> PhdConstants:
        """The constants of the compiled kernel (compiled/phd.py); `stb` STB-PHD's own."""
        extra = dict(
            stb=False,
            gamma=0.0,
            kl_threshold=0.0,
            window=1,
            one_step=False,
            floor=0.0,
            pseudo=False,
            likelihood=False,
            reweight=False,
            reanchor=False,
            reanchor_s=0.0,
        )
        extra.update(stb)
        return PhdConstants(
            self.model.kinematic,
            self.model.R,
            *self.mixture_constants(),
            **extra,
            max_weight=self.max_weight,
        )

    def reference_start(self, m0: np.ndarray) -> np.ndarray:
        """Where a physics reference would start: the prior mean (B, 6) (GM-PHD has none)."""
        return m0

    def initial_state(self, m0: np.ndarray, P0: np.ndarray, seeds=None) -> PhdChunkState:
        """The prior of B trials in the kernel's layout (compiled/phd.py: phd_state)."""
        return phd_state(m0, P0, self.reference_start(m0), self.constants())
