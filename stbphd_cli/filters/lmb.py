"""`lmb`: the labeled multi-Bernoulli filter of Reuter, Vo, Vo & Dietmayer (IEEE TSP 62(12),
2014) with Gaussian-mixture track densities and the force as control input -- the family of
the paper's MGSTM-LMB (its reference did not survive in our copy).

Tracks (label l, existence r_l, density p_l a Gaussian mixture). Prediction: r <- p_S r,
p_l through the CoG model; a re-acquisition birth track N(a, P_b) of existence r_B while no
track is confirmed (sum r < extraction threshold). Update: the delta-GLMB update over all
joint hypotheses (which tracks exist; each existing track missed or assigned to a distinct
gated observation), weight
    prod_{l absent} (1 - r_l) prod_{l missed} r_l (1 - p_D) prod_{l -> z} r_l p_D q_l(z)
    * kappa^(#observations left to clutter),
then collapsed back to an LMB: r_l' = total weight of the hypotheses where l exists, p_l' the
correspondingly weighted mixture of its missed / updated densities. With one or two tracks
and a handful of gated observations the hypotheses are enumerated exactly (Reuter et al. use
Murty's algorithm to truncate them for many targets).

Heavy-tailed observation noise (`noise_scales`, `noise_weights`): e ~ sum_c pi_c N(0, s_c R),
the finite scale-mixture approximation of a Student-t used by the MGSTM family; every track
component is updated under every noise component. The default is plain Gaussian noise.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import ClassVar, List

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
    kf_update_terms,
    log_likelihoods,
    prune_merge_cap,
    updated_means,
)
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS


@dataclass
class LmbParams(RfsParams):
    name: str = "lmb"
    family: str = "Labeled multi-Bernoulli (Reuter et al. 2014), GM tracks (MGSTM-LMB family)"
    noise_scales: List[float] = param([1.0], gt=0, min_length=1, allowed="a list of scales > 0")
    noise_weights: List[float] = param(
        [1.0], gt=0, min_length=1, allowed="a list of weights > 0, one per scale"
    )
    track_prune: float = track_prune_field()
    gate_prob: float = gate_field(0.9999)


@dataclass(frozen=True)
class Track:
    label: int
    r: float
    gm: GaussianMixture


@dataclass(frozen=True)
class LmbState:
    tracks: tuple
    next_label: int
    last_u: np.ndarray
    anchor: np.ndarray


def bernoulli_options(n_tracks: int, gated: list[list[int]]) -> list[tuple]:
    """Every joint hypothesis: per track -2 (absent), -1 (missed) or an observation index,
    with no observation used twice."""
    choices = [[-2, -1, *g] for g in gated]
    out = []
    for combo in itertools.product(*choices):
        used = [c for c in combo if c >= 0]
        if len(used) == len(set(used)):
            out.append(combo)
    return out


@FILTERS.register("lmb")
@dataclass(frozen=True)
class Lmb(FilterBase):
    Params: ClassVar[type] = LmbParams
    CHECKS: ClassVar[tuple] = (
        (
            "noise_weights",
            "one weight per entry of noise_scales",
            lambda p: len(p.noise_weights) == len(p.noise_scales),
        ),
    )

    model: LinearModel
    Q_missing: np.ndarray
    p_survival: float
    p_detect: float
    log_kappa: float
    birth_r: float
    birth_cov: np.ndarray
    scales: np.ndarray
    log_pi: np.ndarray
    prune: float
    merge: float
    cap: int
    track_prune: float
    extract_threshold: float
    gate: float

    @classmethod
    def build(cls, p, model: LinearModel) -> "Lmb":
        if len(p.noise_scales) != len(p.noise_weights):
            raise ValueError("filter.noise_scales and filter.noise_weights differ in length")
        kappa = clutter_intensity(p)
        pi = np.asarray(p.noise_weights, dtype=float)
        return cls(
            model,
            missing_cov(model, p),
            float(p.p_survival),
            float(p.p_detect),
            np.log(kappa) if kappa > 0 else LOG_TINY,
            float(p.birth_weight),
            birth_cov(p),
            np.asarray(p.noise_scales, dtype=float),
            np.log(pi / pi.sum()),
            float(p.prune_threshold),
            float(p.merge_threshold),
            int(p.max_components),
            float(p.track_prune),
            float(p.extract_threshold),
            gate_threshold(p.gate_prob),
        )

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> LmbState:
        gm = GaussianMixture(np.ones(1), m0[None].copy(), P0[None].copy())
        return LmbState((Track(0, 1.0, gm),), 1, np.zeros(3), m0.copy())

    def predict(self, s: LmbState, u: np.ndarray | None) -> LmbState:
        mdl = self.model
        Q = mdl.Q if u is not None else mdl.Q + self.Q_missing
        u_eff = s.last_u if u is None else u
        tracks = []
        for t in s.tracks:
            m, P = kf_predict(t.gm.means, t.gm.covs, mdl.F, Q, mdl.B @ u_eff)
            tracks.append(
                Track(t.label, self.p_survival * t.r, GaussianMixture(t.gm.weights, m, P))
            )
        label = s.next_label
        if needs_birth(self.birth_r, sum(t.r for t in tracks), self.extract_threshold):
            gm = GaussianMixture(np.ones(1), s.anchor[None].copy(), self.birth_cov[None].copy())
            tracks.append(Track(label, self.birth_r, gm))
            label += 1
        return LmbState(tuple(tracks), label, u_eff, s.anchor)

    def track_update(self, gm: GaussianMixture, Z: np.ndarray):
        """Per observation: log q(z) = log sum_{c, comp} pi_c w N(z; H m, H P H^T + s_c R) (M,)
        and the normalised updated mixture under each z."""
        mdl = self.model
        lls, comps = [], []
        for sc, lpi in zip(self.scales, self.log_pi, strict=True):
            t = kf_update_terms(gm.means, gm.covs, mdl.H, sc * mdl.R)
            ll = log_likelihoods(Z, t) + np.log(gm.weights)[None] + lpi  # (M, J)
            lls.append(ll)
            comps.append((updated_means(gm.means, t.K, t.z_pred, Z), t.P_upd))
        ll_all = np.concatenate(lls, axis=1)  # (M, C*J)
        log_q = logsumexp(ll_all, axis=1)
        posts = []
        for i in range(Z.shape[0]):
            w = np.exp(ll_all[i] - log_q[i])
            m = np.concatenate([c[0][i] for c in comps])
            P = np.concatenate([c[1] for c in comps])
            posts.append(GaussianMixture(w, m, P))
        return log_q, posts

    def update(self, s: LmbState, Z: np.ndarray) -> LmbState:
        mdl, M = self.model, Z.shape[0]
        upd, gated = [], []
        for t in s.tracks:
            log_q, posts = self.track_update(t.gm, Z) if M else (np.zeros(0), [])
            upd.append((log_q, posts))
            # Gate on the mixture's moment-matched prediction.
            j = int(np.argmax(t.gm.weights))
            S = mdl.H @ t.gm.covs[j] @ mdl.H.T + mdl.R * self.scales.max()
            y = Z - mdl.H @ t.gm.means[j]
            d2 = mahalanobis2(y, S) if M else np.zeros(0)
            gated.append([int(i) for i in np.flatnonzero(d2 <= self.gate)])
        hyps = bernoulli_options(len(s.tracks), gated)
        logw = np.empty(len(hyps))
        for h, combo in enumerate(hyps):
            lw = 0.0
            for t, c, (log_q, _) in zip(s.tracks, combo, upd, strict=True):
                if c == -2:
                    lw += np.log1p(-min(t.r, 1.0)) if t.r < 1.0 else -np.inf
                elif c == -1:
                    lw += np.log(t.r) + (np.log1p(-self.p_detect) if self.p_detect < 1 else -np.inf)
                else:
                    lw += np.log(t.r) + np.log(self.p_detect) + log_q[c]
            logw[h] = lw + (M - sum(c >= 0 for c in combo)) * self.log_kappa
        W = np.exp(logw - logsumexp(logw))
        tracks = []
        for i, t in enumerate(s.tracks):
            w_opt: dict[int, float] = {}
            for h, combo in enumerate(hyps):
                if combo[i] != -2:
                    w_opt[combo[i]] = w_opt.get(combo[i], 0.0) + W[h]
            r = sum(w_opt.values())
            if r < self.track_prune:
                continue
            parts = []
            for c, wc in w_opt.items():
                g = t.gm if c == -1 else upd[i][1][c]
                parts.append(GaussianMixture(g.weights * wc / r, g.means, g.covs))
            gm = GaussianMixture(
                np.concatenate([p.weights for p in parts]),
                np.concatenate([p.means for p in parts]),
                np.concatenate([p.covs for p in parts]),
            )
            tracks.append(
                Track(t.label, min(r, 1.0), prune_merge_cap(gm, self.prune, self.merge, self.cap))
            )
        return LmbState(tuple(tracks), s.next_label, s.last_u, s.anchor)

    def step(self, s: LmbState, u: np.ndarray | None, Z: np.ndarray) -> tuple[LmbState, StepOutput]:
        s = self.predict(s, u)
        if u is not None:
            s = self.update(s, Z)
        conf = sorted((t for t in s.tracks if t.r > self.extract_threshold), key=lambda t: -t.r)
        if not conf:
            return s, StepOutput(np.zeros((0, 3)), NAN33, np.nan, False, NAN3)
        heads = [int(np.argmax(t.gm.weights)) for t in conf]
        est = np.array([t.gm.means[j, :3] for t, j in zip(conf, heads, strict=True)])
        anchor = conf[0].gm.means[heads[0]]
        s = LmbState(s.tracks, s.next_label, s.last_u, anchor)
        return s, StepOutput(est, conf[0].gm.covs[heads[0], :3, :3], np.nan, False, NAN3)
