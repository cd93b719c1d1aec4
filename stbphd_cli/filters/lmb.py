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

Capacities (the compiled kernel's state is of fixed size; this reference keeps the same
rules, so the two agree): at most `max_tracks` tracks (at capacity no birth is added); a
track takes at most `max_gated` observations a step into its hypotheses (the nearest inside
its gate, ties by index), so a step has at most (2 + max_gated)^max_tracks hypotheses; a
track whose every component falls below the prune threshold is dropped.

Heavy-tailed observation noise (`noise_scales`, `noise_weights`): e ~ sum_c pi_c N(0, s_c R),
the finite scale-mixture approximation of a Student-t used by the MGSTM family; every track
component is updated under every noise component. The default is plain Gaussian noise.

Code: `LmbReference` is the readable Python recursion (predict, update, step), kept as the
test oracle of the compiled chunk kernel (compiled/lmb.py) that `Lmb` runs: `Lmb.run`,
`run_chunk` and `Lmb.step` (one kernel step, for the closed loop) give the reference's numbers
(tests/test_compiled_lmb.py).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, List

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.filters import NAN3, NAN33, ChunkFilter, FilterBase, StepOutput
from stbphd_cli.filters.common import (
    LOG_TINY,
    RfsParams,
    birth_cov,
    clutter_intensity,
    gate_field,
    gate_threshold,
    missing_cov,
    needs_birth,
    track_prune_field,
)
from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs, advance
from stbphd_cli.filters.compiled.lmb import LmbConstants, lmb_advance, lmb_prior, lmb_state
from stbphd_cli.filters.gaussian import (
    GaussianMixture,
    gain_terms,
    kf_predict,
    kf_update_terms,
    log_likelihoods,
    logsumexp,
    prune_merge_cap,
    quad,
    updated_means,
)
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS


@dataclass
class LmbParams(RfsParams):
    name: str = "lmb"
    family: str = "Labeled multi-Bernoulli (Reuter et al. 2014), GM tracks (MGSTM-LMB family)"
    noise_scales: List[float] = param(
        [1.0], gt=0, le=1000, min_length=1, allowed="a list of scales in (0, 1000]"
    )
    noise_weights: List[float] = param(
        [1.0], gt=0, le=1000, min_length=1, allowed="a list of weights in (0, 1000], one per scale"
    )
    track_prune: float = track_prune_field()
    gate_prob: float = gate_field(0.9999)
    max_tracks: int = param(
        4, ge=1, le=8, doc="most tracks at once (the state's capacity); at it no birth is added"
    )
    max_gated: int = param(
        4, ge=1, le=8, doc="most observations a track is associated with a step: the nearest"
    )


MAX_HYPOTHESES = 2**20  # (2 + max_gated)^max_tracks: the joint hypotheses a step may need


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


def gated_observations(
    Z: np.ndarray, m: np.ndarray, P: np.ndarray, H: np.ndarray, R: np.ndarray, gate: float, cap: int
) -> list[int]:
    """The indices (ascending) of the observations Z (M, 3) within the chi-square gate
    (z - H m)^T S^-1 (z - H m) <= gate of N(m, P), S = H P H^T + R, at most `cap` of them:
    the nearest (ties: the lower index). S^-1 from the compiled gain terms (the kernel's
    arithmetic, so the two gate alike)."""
    if Z.shape[0] == 0:
        return []
    z_pred, _, S_inv, _, _ = gain_terms(m[None], P[None], H, R)
    d2 = np.array([quad(z - z_pred[0], S_inv[0]) for z in Z])
    idx = np.flatnonzero(d2 <= gate)
    if idx.size > cap:
        idx = np.sort(idx[np.argsort(d2[idx], kind="stable")[:cap]])
    return [int(i) for i in idx]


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


@dataclass(frozen=True)
class LmbReference(FilterBase):
    """The LMB recursion in Python, step by step: the readable reference and the test oracle
    of the compiled kernel (Lmb)."""

    Params: ClassVar[type] = LmbParams
    CHECKS: ClassVar[tuple] = (
        (
            "noise_weights",
            "one weight per entry of noise_scales",
            lambda p: len(p.noise_weights) == len(p.noise_scales),
        ),
        (
            "max_gated",
            f"such that (2 + max_gated)^max_tracks <= {MAX_HYPOTHESES} joint hypotheses",
            lambda p: (2 + p.max_gated) ** p.max_tracks <= MAX_HYPOTHESES,
        ),
    )

    model: LinearModel
    Q_missing: np.ndarray
    q_miss: float  # sigma_miss^2: Q_missing = q_miss G G^T
    p_survival: float
    p_detect: float
    log_kappa: float
    birth_r: float
    birth_cov: np.ndarray
    scales: np.ndarray
    log_pi: np.ndarray
    prune: float
    merge: float
    max_components: int
    track_prune: float
    extract_threshold: float
    gate: float
    max_tracks: int
    max_gated: int

    @classmethod
    def build(cls, p, model: LinearModel) -> "LmbReference":
        if len(p.noise_scales) != len(p.noise_weights):
            raise ValueError("filter.noise_scales and filter.noise_weights differ in length")
        kappa = clutter_intensity(p)
        pi = np.asarray(p.noise_weights, dtype=float)
        return cls(
            model,
            missing_cov(model, p),
            float(p.missing_accel_std) ** 2,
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
            int(p.max_tracks),
            int(p.max_gated),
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
        total = sum(t.r for t in tracks)
        if len(tracks) < self.max_tracks and needs_birth(
            self.birth_r, total, self.extract_threshold
        ):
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
            # Gate on the heaviest component, under the widest noise component.
            j = int(np.argmax(t.gm.weights))
            R_gate = mdl.R * self.scales.max()
            m_j, P_j = t.gm.means[j], t.gm.covs[j]
            gated.append(gated_observations(Z, m_j, P_j, mdl.H, R_gate, self.gate, self.max_gated))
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
            gm = prune_merge_cap(gm, self.prune, self.merge, self.max_components)
            if gm.size:  # else every component fell below the prune threshold: dropped
                tracks.append(Track(t.label, min(r, 1.0), gm))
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


@FILTERS.register("lmb")
@dataclass(frozen=True)
class Lmb(ChunkFilter, LmbReference):
    """The LMB filter as the compiled chunk kernel (compiled/lmb.py): `run` and `run_chunk`
    run whole streams, `step` one step of the kernel from an LmbState (the closed loop);
    predict / update stay LmbReference's (Python)."""

    KERNEL: ClassVar = staticmethod(lmb_advance)

    @property
    def cap(self) -> int:
        """The most estimates a step extracts: one per track."""
        return self.max_tracks

    @cached_property
    def kernel_constants(self) -> LmbConstants:
        mdl = self.model
        return LmbConstants(
            mdl.kinematic,
            mdl.R,
            self.scales,
            self.log_pi,
            self.birth_cov,
            self.p_survival,
            self.p_detect,
            self.log_kappa,
            self.birth_r,
            self.prune,
            self.merge,
            self.max_components,
            self.track_prune,
            self.extract_threshold,
            self.gate,
            self.max_tracks,
            self.max_gated,
        )

    def constants(self) -> LmbConstants:
        return self.kernel_constants

    def initial_state(self, m0: np.ndarray, P0: np.ndarray, seeds=None):
        """The prior of B trials in the kernel's layout (compiled/lmb.py: lmb_prior)."""
        return lmb_prior(m0, P0, self.constants())

    def to_kernel(self, s: LmbState):
        """An LmbState as the kernel's state of one trial."""
        k, cap = self.constants(), self.max_components
        if len(s.tracks) > self.max_tracks or any(t.gm.size > cap for t in s.tracks):
            raise ValueError(
                f"an LMB state of {len(s.tracks)} tracks exceeds max_tracks={self.max_tracks} "
                f"or max_components={cap}"
            )
        st = lmb_state(1, k)
        st.n[0], st.next_label[0] = len(s.tracks), s.next_label
        st.last_u[0], st.anchor[0] = s.last_u, s.anchor
        for i, t in enumerate(s.tracks):
            rows = slice(i * cap, i * cap + t.gm.size)
            st.label[0, i], st.r[0, i], st.J[0, i] = t.label, t.r, t.gm.size
            st.w[0, rows], st.m[0, rows], st.P[0, rows] = t.gm.weights, t.gm.means, t.gm.covs
        return st

    def from_kernel(self, st, b: int = 0) -> LmbState:
        """Trial b of the kernel's state as an LmbState."""
        cap, tracks = self.max_components, []
        for i in range(int(st.n[b])):
            rows = slice(i * cap, i * cap + int(st.J[b, i]))
            gm = GaussianMixture(st.w[b, rows].copy(), st.m[b, rows].copy(), st.P[b, rows].copy())
            tracks.append(Track(int(st.label[b, i]), float(st.r[b, i]), gm))
        return LmbState(
            tuple(tracks), int(st.next_label[b]), st.last_u[b].copy(), st.anchor[b].copy()
        )

    def step(self, s: LmbState, u: np.ndarray | None, Z: np.ndarray) -> tuple[LmbState, StepOutput]:
        """One step: the kernel on a one-step stream from the state."""
        Z = np.ascontiguousarray(np.asarray(Z, dtype=float).reshape(-1, 3))
        have = u is not None
        st = self.to_kernel(s)
        inp = ChunkInputs(
            np.asarray(u if have else s.last_u, dtype=float).reshape(1, 1, 3),
            np.array([[have]]),
            Z,
            np.array([[0, Z.shape[0] if have else 0]], dtype=np.int64),
            self.noise(1),
            np.zeros(1, dtype=np.uint64),
        )
        out = ChunkOutputs.empty(1, 1, self.cap)
        advance(self.KERNEL, self.model.tau, st, inp, self.constants(), out)
        n = int(out.n_est[0, 0])
        est = out.est[0, 0, :n].copy()
        return self.from_kernel(st), StepOutput(est, out.est_cov[0, 0].copy(), np.nan, False, NAN3)
