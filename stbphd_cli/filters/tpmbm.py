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

Capacities (the compiled kernel's fixed sizes; the reference below keeps the same rules):
- the PPP holds at most `max_components` components: no birth is added to a full PPP;
- the filter holds at most `max_bernoullis` distinct Bernoullis over all its hypotheses (a
  Bernoulli several hypotheses hold counts once: it is one object, each Bernoulli's
  prediction and update are computed once however many hypotheses hold it). A new global
  hypothesis keeps at most that many, the most likely to exist (ties: the earlier); the
  `max_hypotheses` heaviest are then admitted heaviest first, and one whose Bernoullis not
  yet held would overflow the capacity is dropped.

Code: `TpmbmReference.step` is the readable reference in Python (the test oracle);
`Tpmbm` (the registered filter) runs the compiled chunk kernel (compiled/tpmbm.py), its
`step` one step of it: the same numbers bit for bit (tests/test_compiled_tpmbm.py).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields
from typing import ClassVar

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
from stbphd_cli.filters.compiled.tpmbm import TpmbmConstants, tpmbm_advance, tpmbm_state
from stbphd_cli.filters.compiled.tpmbm import TpmbmState as TpmbmChunkState
from stbphd_cli.filters.compiled.tpmbm_hyp import moment_match
from stbphd_cli.filters.gaussian import (
    GaussianMixture,
    kf_predict,
    kf_update,
    kf_update_terms,
    last_state_selector,
    log_likelihoods,
    logsumexp,
    quad,
    trajectory_predict,
    updated_means,
)
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS


@dataclass
class TpmbmParams(RfsParams):
    name: str = "tpmbm"
    family: str = "Trajectory PMBM (Garcia-Fernandez et al. 2020), L-scan window"
    # a Bernoulli's covariance is (6 window)^2: window and the capacities bound the state
    window: int = param(5, ge=1, le=50, doc="trajectory states kept per Bernoulli (L-scan)")
    max_hypotheses: int = param(10, ge=1, le=1000)
    max_bernoullis: int = param(
        16,
        ge=1,
        le=1000,
        doc="distinct Bernoullis held over all global hypotheses (module docstring: what "
        "happens at capacity)",
    )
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


def most_likely(berns: tuple, cap: int) -> tuple:
    """The `cap` Bernoullis of highest existence, in their order (ties: the earlier kept)."""
    if len(berns) <= cap:
        return berns
    keep = sorted(sorted(range(len(berns)), key=lambda i: -berns[i].r)[:cap])
    return tuple(berns[i] for i in keep)


@dataclass(frozen=True)
class TpmbmReference(FilterBase):
    """The filter in Python, step by step (the module docstring's recursion): the test
    oracle of the compiled kernel."""

    model: LinearModel
    Q_missing: np.ndarray
    q_miss: float  # sigma_miss^2: Q_missing = q_miss G G^T
    p_survival: float
    p_detect: float
    kappa: float
    birth_weight: float
    birth_cov: np.ndarray
    window: int
    max_hypotheses: int
    max_bernoullis: int
    max_components: int
    track_prune: float
    ppp_prune: float
    extract_threshold: float
    gate: float

    @classmethod
    def build(cls, p, model: LinearModel):
        return cls(
            model,
            missing_cov(model, p),
            float(p.missing_accel_std) ** 2,
            float(p.p_survival),
            float(p.p_detect),
            clutter_intensity(p),
            float(p.birth_weight),
            birth_cov(p),
            int(p.window),
            int(p.max_hypotheses),
            int(p.max_bernoullis),
            int(p.max_components),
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
        memo: dict[int, Bern] = {}  # one prediction per Bernoulli, however many hold it

        def pred(b: Bern) -> Bern:
            if id(b) not in memo:
                mw, Pw = trajectory_predict(b.m, b.P, mdl.F, Q, Bu, self.window)
                memo[id(b)] = Bern(self.p_survival * b.r, mw, Pw)
            return memo[id(b)]

        hyps = tuple(Hyp(h.log_w, tuple(pred(b) for b in h.berns)) for h in s.hyps)
        ppp = s.ppp
        if ppp.size:
            m, P = kf_predict(ppp.means, ppp.covs, mdl.F, Q, Bu)
            ppp = GaussianMixture(self.p_survival * ppp.weights, m, P)
        total = sum(b.r for b in hyps[0].berns) if hyps else 0.0
        if (
            needs_birth(self.birth_weight, total, self.extract_threshold)
            and ppp.size < self.max_components
        ):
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
            m_i = updated_means(ppp.means, t.K, t.z_pred, Z[i : i + 1])[0]
            mean, cov = np.empty((1, 6)), np.empty((1, 6, 6))
            moment_match(a, m_i, t.P_upd, ppp.size, mean, cov, 0)
            out.append((log_f, Bern(float(np.exp(log_e - log_f)), mean[0], cov[0])))
        return out

    def options(self, b: Bern, Z: np.ndarray) -> list:
        """Bernoulli b's (observation or -1, log factor, posterior Bernoulli): missed, then
        each gated observation in order."""
        mdl, pd = self.model, self.p_detect
        H = last_state_selector(mdl.H, b.m.size // 6)
        f_miss = 1 - b.r + b.r * (1 - pd)
        o = [
            (
                -1,
                np.log(f_miss) if f_miss > 0 else -np.inf,
                Bern(b.r * (1 - pd) / f_miss if f_miss > 0 else 0.0, b.m, b.P),
            )
        ]
        if Z.shape[0]:
            t = kf_update_terms(b.m[None], b.P[None], H, mdl.R)
            lq = log_likelihoods(Z, t)[:, 0]
            d2 = np.array([quad(z - t.z_pred[0], t.S_inv[0]) for z in Z])
            for i in np.flatnonzero(d2 <= self.gate):
                m1, P1 = kf_update(b.m[None], b.P[None], Z[i], H, mdl.R)
                o.append((int(i), np.log(b.r * pd) + lq[i], Bern(1.0, m1[0], P1[0])))
        return o

    def admit(self, cands: list[Hyp]) -> list[Hyp]:
        """Hypotheses heaviest first while their Bernoullis fit max_bernoullis (module
        docstring); one that would overflow it is dropped."""
        held: set[int] = set()
        out = []
        for h in cands:
            new = {id(b) for b in h.berns} - held
            if len(held) + len(new) <= self.max_bernoullis:
                held |= new
                out.append(h)
        return out

    def update(self, s: TpmbmState, Z: np.ndarray) -> TpmbmState:
        M, pd = Z.shape[0], self.p_detect
        news = self.new_bernoullis(s.ppp, Z)
        memo: dict[int, list] = {}  # one update per Bernoulli, however many hold it
        out: list[Hyp] = []
        for h in s.hyps:
            opts = []  # per Bernoulli: list of (choice, log factor, Bern)
            for b in h.berns:
                if id(b) not in memo:
                    memo[id(b)] = self.options(b, Z)
                opts.append(memo[id(b)])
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
                    kept = tuple(b for b in berns if b.r >= self.track_prune)
                    out.append(Hyp(lw, most_likely(kept, self.max_bernoullis)))
        if (
            not out
        ):  # every hypothesis impossible (e.g. an observation with no origin): keep the prior
            out = list(s.hyps)
        out.sort(key=lambda h: -h.log_w)
        out = self.admit(out[: self.max_hypotheses])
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


@FILTERS.register("tpmbm")
@dataclass(frozen=True)
class Tpmbm(ChunkFilter, TpmbmReference):
    """TPMBM on the compiled chunk kernel (compiled/tpmbm.py); `step` is one step of it,
    from and to the reference's TpmbmState."""

    Params: ClassVar[type] = TpmbmParams
    KERNEL: ClassVar = staticmethod(tpmbm_advance)

    @property
    def reference(self) -> TpmbmReference:
        """The same filter stepping in Python (the test oracle)."""
        return TpmbmReference(*(getattr(self, f.name) for f in fields(TpmbmReference)))

    @property
    def cap(self) -> int:
        return self.max_bernoullis

    def constants(self) -> TpmbmConstants:
        return TpmbmConstants(
            self.model.kinematic, self.model.R, self.birth_cov, self.p_survival,
            self.p_detect, self.kappa, self.birth_weight, self.window, self.max_hypotheses,
            self.max_bernoullis, self.max_components, self.track_prune, self.ppp_prune,
            self.extract_threshold, self.gate,
        )  # fmt: skip

    def initial_state(self, m0: np.ndarray, P0: np.ndarray, seeds=None) -> TpmbmChunkState:
        return tpmbm_state(m0, P0, self.constants())

    def to_chunk(self, s: TpmbmState) -> TpmbmChunkState:
        """One trial's reference state in the kernel's layout (a Bernoulli object that
        several hypotheses hold is one pool slot)."""
        st = self.initial_state(np.zeros((1, 6)), np.eye(6))
        slot: dict[int, int] = {}
        for h, hyp in enumerate(s.hyps):
            st.log_w[0, h], st.n_in[0, h] = hyp.log_w, len(hyp.berns)
            for d, b in enumerate(hyp.berns):
                if id(b) not in slot:
                    q = slot[id(b)] = len(slot)
                    n = b.m.size
                    st.r[0, q], st.length[0, q] = b.r, n // 6
                    st.m[0, q, :n], st.P[0, q, :n, :n] = b.m, b.P
                st.slots[0, h, d] = slot[id(b)]
        J = s.ppp.size
        st.ppp_w[0, :J], st.ppp_m[0, :J], st.ppp_P[0, :J] = s.ppp.weights, s.ppp.means, s.ppp.covs
        st.n_hyp[0], st.n_pool[0], st.n_ppp[0] = len(s.hyps), len(slot), J
        st.last_u[0], st.anchor[0] = s.last_u, s.anchor
        return st

    @staticmethod
    def from_chunk(st: TpmbmChunkState, b: int = 0) -> TpmbmState:
        """Trial b of a kernel state as the reference's TpmbmState (copies)."""
        pool = []
        for q in range(st.n_pool[b]):
            n = 6 * int(st.length[b, q])
            pool.append(Bern(float(st.r[b, q]), st.m[b, q, :n].copy(), st.P[b, q, :n, :n].copy()))
        hyps = tuple(
            Hyp(float(st.log_w[b, h]), tuple(pool[q] for q in st.slots[b, h, : st.n_in[b, h]]))
            for h in range(st.n_hyp[b])
        )
        J = st.n_ppp[b]
        ppp = GaussianMixture(
            st.ppp_w[b, :J].copy(), st.ppp_m[b, :J].copy(), st.ppp_P[b, :J].copy()
        )
        return TpmbmState(ppp, hyps, st.last_u[b].copy(), st.anchor[b].copy())

    def step(
        self, s: TpmbmState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[TpmbmState, StepOutput]:
        """One step of the kernel from and to the reference's state."""
        Z = np.ascontiguousarray(np.asarray(Z, dtype=float).reshape(-1, 3))
        have = u is not None
        st = self.to_chunk(s)
        inp = ChunkInputs(
            (u if have else s.last_u).reshape(1, 1, 3),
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
        return self.from_chunk(st), StepOutput(est, out.est_cov[0, 0].copy(), np.nan, False, NAN3)
