"""`tpmbm`: the trajectory Poisson multi-Bernoulli mixture filter (Garcia-Fernandez,
Svensson, Williams, Xia & Granstrom, IEEE TSP 68, 2020) -- the paper's "TPMBM Filter" --
with the force as control input. It estimates trajectories: each Bernoulli holds a Gaussian
over the last `window` states (the L-scan approximation the authors use for speed; older
states are marginalised out), so the filter smooths the recent past as it goes.

Posterior: a Poisson point process (undetected targets, GM intensity lambda) and a mixture of
global hypotheses h (weight W_h), each a set of Bernoullis (r, N(m, P) over the window).
Update with observations Z, for every global hypothesis, over every assignment in which each
Bernoulli is missed or takes a distinct gated observation and every other observation is a
new Bernoulli (a newly detected target or clutter):
    missed b:      factor 1 - r + r (1 - p_D),      r' = r (1 - p_D) / factor
    b -> z:        factor r p_D q_b(z),             r' = 1, Kalman update of the last state
    z new:         factor kappa + e(z),  e(z) = p_D sum_c lambda_c q_c(z),  r' = e / (kappa + e)
    W_h' proportional to W_h * prod(factors);       lambda' = (1 - p_D) lambda.
The hypotheses are enumerated exactly and the `max_hypotheses` heaviest kept (the authors
use Murty's algorithm for large problems). Estimate: the Bernoullis with r > extraction
threshold of the heaviest global hypothesis; the reported CoG is the last state of each
trajectory. Re-acquisition birth enters the PPP (weight w_b at the last estimate) while no
target is confirmed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.special import logsumexp

from stbphd_cli.fields import param
from stbphd_cli.filters import NAN3, NAN33, FilterBase, StepOutput
from stbphd_cli.filters.common import (
    LOG_TINY,
    RfsParams,
    birth_cov,
    clutter_intensity,
    gate_field,
    gate_threshold,
    mahalanobis2,
    missing_cov,
    needs_birth,
    track_prune_field,
)
from stbphd_cli.filters.gaussian import (
    GaussianMixture,
    kf_predict,
    kf_update,
    kf_update_terms,
    last_state_selector,
    log_likelihoods,
    trajectory_predict,
)
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS


@dataclass
class TpmbmParams(RfsParams):
    name: str = "tpmbm"
    family: str = "Trajectory PMBM (Garcia-Fernandez et al. 2020), L-scan window"
    window: int = param(5, ge=1, doc="trajectory states kept per Bernoulli (L-scan)")
    max_hypotheses: int = param(10, ge=1)
    track_prune: float = track_prune_field()
    gate_prob: float = gate_field(0.9999)


@dataclass(frozen=True)
class Bern:
    """Existence r, Gaussian N(m (l n,), P (l n, l n)) over the last l states."""

    r: float
    m: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class Hyp:
    log_w: float
    berns: tuple


@dataclass(frozen=True)
class TpmbmState:
    ppp: GaussianMixture
    hyps: tuple
    last_u: np.ndarray
    anchor: np.ndarray


@FILTERS.register("tpmbm")
@dataclass(frozen=True)
class Tpmbm(FilterBase):
    Params: ClassVar[type] = TpmbmParams

    model: LinearModel
    Q_missing: np.ndarray
    p_survival: float
    p_detect: float
    kappa: float
    birth_weight: float
    birth_cov: np.ndarray
    window: int
    max_hypotheses: int
    track_prune: float
    ppp_prune: float
    extract_threshold: float
    gate: float

    @classmethod
    def build(cls, p, model: LinearModel) -> "Tpmbm":
        return cls(
            model,
            missing_cov(model, p),
            float(p.p_survival),
            float(p.p_detect),
            clutter_intensity(p),
            float(p.birth_weight),
            birth_cov(p),
            int(p.window),
            int(p.max_hypotheses),
            float(p.track_prune),
            float(p.prune_threshold),
            float(p.extract_threshold),
            gate_threshold(p.gate_prob),
        )

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> TpmbmState:
        empty = GaussianMixture(np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6, 6)))
        return TpmbmState(
            empty, (Hyp(0.0, (Bern(1.0, m0.copy(), P0.copy()),)),), np.zeros(3), m0.copy()
        )

    # --- prediction ----------------------------------------------------------------------

    def predict(self, s: TpmbmState, u: np.ndarray | None) -> TpmbmState:
        mdl = self.model
        Q = mdl.Q if u is not None else mdl.Q + self.Q_missing
        u_eff = s.last_u if u is None else u
        Bu = mdl.B @ u_eff
        hyps = tuple(
            Hyp(
                h.log_w,
                tuple(
                    Bern(
                        self.p_survival * b.r,
                        *trajectory_predict(b.m, b.P, mdl.F, Q, Bu, self.window),
                    )
                    for b in h.berns
                ),
            )
            for h in s.hyps
        )
        ppp = s.ppp
        if ppp.size:
            m, P = kf_predict(ppp.means, ppp.covs, mdl.F, Q, Bu)
            ppp = GaussianMixture(self.p_survival * ppp.weights, m, P)
        total = sum(b.r for b in hyps[0].berns) if hyps else 0.0
        if needs_birth(self.birth_weight, total, self.extract_threshold):
            ppp = GaussianMixture(
                np.concatenate([ppp.weights, [self.birth_weight]]),
                np.concatenate([ppp.means, s.anchor[None]]),
                np.concatenate([ppp.covs, self.birth_cov[None]]),
            )
        return TpmbmState(ppp, hyps, u_eff, s.anchor)

    # --- update --------------------------------------------------------------------------

    def new_bernoullis(
        self, ppp: GaussianMixture, Z: np.ndarray
    ) -> list[tuple[float, Bern | None]]:
        """Per observation z: log(kappa + e(z)) and the new Bernoulli it would start."""
        mdl = self.model
        out = []
        if ppp.size:
            t = kf_update_terms(ppp.means, ppp.covs, mdl.H, mdl.R)
            lq = log_likelihoods(Z, t) + np.log(ppp.weights)[None] + np.log(self.p_detect)
        for i in range(Z.shape[0]):
            if not ppp.size:
                out.append((np.log(self.kappa) if self.kappa > 0 else LOG_TINY, None))
                continue
            log_e = logsumexp(lq[i])
            log_f = np.logaddexp(np.log(self.kappa), log_e) if self.kappa > 0 else log_e
            a = np.exp(lq[i] - log_e)
            m_i = ppp.means + np.einsum("jnd,jd->jn", t.K, Z[i] - t.z_pred)
            mean = a @ m_i
            d = m_i - mean
            cov = np.einsum("j,jnk->nk", a, t.P_upd + d[:, :, None] * d[:, None, :])
            out.append((log_f, Bern(float(np.exp(log_e - log_f)), mean, 0.5 * (cov + cov.T))))
        return out

    def update(self, s: TpmbmState, Z: np.ndarray) -> TpmbmState:
        mdl, M, pd = self.model, Z.shape[0], self.p_detect
        news = self.new_bernoullis(s.ppp, Z)
        out: list[Hyp] = []
        for h in s.hyps:
            opts = []  # per Bernoulli: list of (choice, log factor, Bern)
            for b in h.berns:
                H = last_state_selector(mdl.H, b.m.size // 6)
                f_miss = 1 - b.r + b.r * (1 - pd)
                o = [
                    (
                        -1,
                        np.log(f_miss) if f_miss > 0 else -np.inf,
                        Bern(b.r * (1 - pd) / f_miss if f_miss > 0 else 0.0, b.m, b.P),
                    )
                ]
                if M:
                    t = kf_update_terms(b.m[None], b.P[None], H, mdl.R)
                    lq = log_likelihoods(Z, t)[:, 0]
                    y = Z - t.z_pred[0]
                    d2 = mahalanobis2(y, t.S[0])
                    for i in np.flatnonzero(d2 <= self.gate):
                        m1, P1 = kf_update(b.m[None], b.P[None], Z[i], H, mdl.R)
                        o.append((int(i), np.log(b.r * pd) + lq[i], Bern(1.0, m1[0], P1[0])))
                opts.append(o)
            for combo in itertools.product(*opts) if opts else [()]:
                used = [c[0] for c in combo if c[0] >= 0]
                if len(used) != len(set(used)):
                    continue
                lw = h.log_w + sum(c[1] for c in combo)
                berns = [c[2] for c in combo]
                for i in range(M):
                    if i not in used:
                        lw += news[i][0]
                        if news[i][1] is not None:
                            berns.append(news[i][1])
                if np.isfinite(lw):
                    out.append(Hyp(lw, tuple(b for b in berns if b.r >= self.track_prune)))
        if (
            not out
        ):  # every hypothesis impossible (e.g. an observation with no origin): keep the prior
            out = list(s.hyps)
        out.sort(key=lambda h: -h.log_w)
        out = out[: self.max_hypotheses]
        norm = logsumexp([h.log_w for h in out])
        hyps = tuple(Hyp(h.log_w - norm, h.berns) for h in out)
        ppp = s.ppp
        if ppp.size:
            keep = (1 - pd) * ppp.weights >= self.ppp_prune
            ppp = GaussianMixture((1 - pd) * ppp.weights[keep], ppp.means[keep], ppp.covs[keep])
        return TpmbmState(ppp, hyps, s.last_u, s.anchor)

    def step(
        self, s: TpmbmState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[TpmbmState, StepOutput]:
        s = self.predict(s, u)
        if u is not None:
            s = self.update(s, Z)
        best = sorted(
            (b for b in s.hyps[0].berns if b.r > self.extract_threshold), key=lambda b: -b.r
        )
        if not best:
            return s, StepOutput(np.zeros((0, 3)), NAN33, np.nan, False, NAN3)
        est = np.array([b.m[-6:-3] for b in best])
        s = TpmbmState(s.ppp, s.hyps, s.last_u, best[0].m[-6:].copy())
        return s, StepOutput(est, best[0].P[-6:-3, -6:-3], np.nan, False, NAN3)
