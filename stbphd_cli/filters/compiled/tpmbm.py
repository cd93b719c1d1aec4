"""TPMBM as a compiled kernel over a chunk of trials (compiled/__init__.py: the contract).

`tpmbm_advance` moves trials b0 .. b1 - 1 through the T steps of their inputs from the state
they are in, each step as tpmbm.TpmbmReference.step takes it (the test oracle: the same
prediction, hypothesis enumeration and order, weights, capacities and extraction, in the
same arithmetic). State per trial (TpmbmState, leading trial axis): the Poisson part (n_ppp
components of the 6-dim state, in order), the global hypotheses (n_hyp, heaviest first:
log-weight and the pool slots of their Bernoullis, in order) and the Bernoulli pool
(existence r, window length in states, mean (6 L,) and covariance (6 L, 6 L) over the last
states, oldest first). A Bernoulli that several hypotheses hold is one slot, as it is one
object in the Python filter; a step makes each child (parent slot, missed or which
observation) the kept hypotheses hold once.

The structure of the window makes a step O(6^2) per Bernoulli and the window O((6 L)^2) per
Bernoulli per call. The prediction appends x' = F x_last + B u + w: the old blocks stay,
the new column is P[:, last] F^T, the new corner F P_last F^T + Q; only the last position is
observed, so S, the gain's last rows, the likelihoods, the weights and the estimates need
the last state's 6 x 6 block alone (compiled/algebra.py's gain and Joseph form, as the
generic kernels compute them). The older states take the rank-3 correction P <- P - V V^T,
V = C L^-T, C = P H^T, S = L L^T (exactly symmetric), m <- m + C S^-1 (z - H m), and nothing
of the step reads them: so a step keeps, per Bernoulli, its parent, its residual and its
last state, and its parent's gain terms, in a ring of L steps, and the windows are built
once at the end of the call by replaying each Bernoulli's last steps (`materialise`) -- the
same operations on the same entries as building them step by step (an entry of the window
after step T depends only on the states it joins, all of them in the last L steps), so the
same numbers however the steps are split into calls (tested).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.filters.compiled.algebra import (
    NOT_PD,
    SLOTS,
    cog_structure,
    control,
    gain,
    joseph,
    predict_one,
    process_noise,
    quad3,
)
from stbphd_cli.filters.compiled.tpmbm_hyp import (
    admit,
    enumerate_hypotheses,
    logsumexp,
    new_bernoullis,
)
from stbphd_cli.filters.gaussian import LOG_2PI, heaviest_first
from stbphd_cli.jit import inner, thread_clock


class TpmbmConstants(NamedTuple):
    """The constants of a TPMBM stream (tpmbm.Tpmbm)."""

    kinematic: bool  # B = 0: the force does not drive the prediction
    R: np.ndarray  # (3, 3)
    birth_cov: np.ndarray  # (6, 6)
    p_survival: float
    p_detect: float
    kappa: float  # clutter intensity (per m^3)
    birth_weight: float
    window: int  # L: states per Bernoulli
    max_hypotheses: int
    max_bernoullis: int  # the pool's slots
    max_components: int  # the PPP's
    track_prune: float
    ppp_prune: float
    extract: float
    gate: float


class TpmbmState(NamedTuple):
    """Per trial (leading axis B), H = max_hypotheses, NB = max_bernoullis, C =
    max_components, n = 6 L: n_hyp (B,), log_w (B, H), n_in (B, H) Bernoullis of each
    hypothesis, slots (B, H, NB) their pool slots; n_pool (B,), r (B, NB), length (B, NB)
    states in each window, m (B, NB, n), P (B, NB, n, n) (symmetric); n_ppp (B,), ppp_w (B,
    C), ppp_m (B, C, 6), ppp_P (B, C, 6, 6); last_u (B, 3) the held control; anchor (B, 6);
    status (B,) 0 or NOT_PD."""

    n_hyp: np.ndarray
    log_w: np.ndarray
    n_in: np.ndarray
    slots: np.ndarray
    n_pool: np.ndarray
    r: np.ndarray
    length: np.ndarray
    m: np.ndarray
    P: np.ndarray
    n_ppp: np.ndarray
    ppp_w: np.ndarray
    ppp_m: np.ndarray
    ppp_P: np.ndarray
    last_u: np.ndarray
    anchor: np.ndarray
    status: np.ndarray


def tpmbm_state(m0: np.ndarray, P0: np.ndarray, k: TpmbmConstants) -> TpmbmState:
    """The prior of B trials (tpmbm.TpmbmReference.init): one hypothesis of weight 1 holding
    one Bernoulli r = 1, N(m0 (B, 6), P0 (6, 6)) over one state; no PPP; the held control 0,
    the anchor m0."""
    B, H, NB, C, n = m0.shape[0], k.max_hypotheses, k.max_bernoullis, k.max_components, 6 * k.window
    st = TpmbmState(
        np.ones(B, dtype=np.int64), np.zeros((B, H)), np.zeros((B, H), dtype=np.int64),
        np.zeros((B, H, NB), dtype=np.int64), np.ones(B, dtype=np.int64), np.zeros((B, NB)),
        np.ones((B, NB), dtype=np.int64), np.zeros((B, NB, n)), np.zeros((B, NB, n, n)),
        np.zeros(B, dtype=np.int64), np.zeros((B, C)), np.zeros((B, C, 6)), np.zeros((B, C, 6, 6)),
        np.zeros((B, 3)), np.array(m0, dtype=float), np.zeros(B, dtype=np.int64),
    )  # fmt: skip
    st.n_in[:, 0], st.r[:, 0], st.m[:, 0, :6], st.P[:, 0, :6, :6] = 1, 1.0, m0, P0
    return st


@inner
def transition(P, m, ln, s, pm, pP, S_inv, Li, p, upd, y, cm, cP, x, L, tau, oP, om, oln, q,
               Cx, V):  # fmt: skip
    """Window s of (P, m, ln) through one step into window q of (oP, om, oln): predicted
    (gaussian.trajectory_predict: the oldest state dropped from a full window, the new column
    P[:, last] F^T, the new state pm[p], pP[p]) and, if upd, updated with the residual y of
    its last position (gain terms S_inv[p], Li[p]: m += C S^-1 y and P -= V V^T); the new
    last state (cm[x], cP[x]) as the step computed it (gaussian.kf_update's). The old-old
    block is computed whole (the formula is exactly symmetric), the new column once and
    mirrored. Cx (n, 6), V (3, n) scratch."""
    nl = ln[s]
    sh = 6 if nl == L else 0
    n_old, lp = 6 * nl - sh, 6 * (nl - 1)
    n = n_old + 6
    oln[q] = n // 6
    for a in range(n_old):  # the new column of the old rows
        ra = a + sh
        for i in range(3):
            xv = P[s, ra, lp + i + 3]
            Cx[a, i], Cx[a, i + 3] = P[s, ra, lp + i] + tau * xv, xv
    if upd:
        for a in range(6):
            for i in range(3):
                Cx[n_old + a, i] = pP[p, a, i]
        for a in range(n):
            for i in range(3):
                acc = 0.0
                for c in range(i + 1):
                    acc += Cx[a, c] * Li[p, i, c]
                V[i, a] = acc
    for a in range(n_old):
        if not upd:
            om[q, a] = m[s, a + sh]
            for c in range(n_old):
                oP[q, a, c] = P[s, a + sh, c + sh]
            for i in range(6):
                oP[q, a, n_old + i] = Cx[a, i]
                oP[q, n_old + i, a] = Cx[a, i]
            continue
        acc = 0.0
        for i in range(3):
            g = 0.0
            for c in range(3):
                g += Cx[a, c] * S_inv[p, c, i]
            acc += g * y[i]
        om[q, a] = m[s, a + sh] + acc
        v0, v1, v2 = V[0, a], V[1, a], V[2, a]
        for c in range(n_old):
            oP[q, a, c] = P[s, a + sh, c + sh] - ((v0 * V[0, c] + v1 * V[1, c]) + v2 * V[2, c])
        for i in range(6):
            c = n_old + i
            oP[q, a, c] = Cx[a, i] - ((v0 * V[0, c] + v1 * V[1, c]) + v2 * V[2, c])
            oP[q, c, a] = oP[q, a, c]
    for a in range(6):
        om[q, n_old + a] = cm[x, a]
        for c in range(6):
            oP[q, n_old + a, n_old + c] = cP[x, a, c]


@inner
def materialise(q, T, L, tau, par_r, obs_r, y_r, pm_r, pP_r, Si_r, Li_r, cm_r, cP_r, sP, sm, sln,
                chain, WP, Wm, Wl, oP, om, oln, Cx, V):  # fmt: skip
    """The window of slot q after step T (the call's last) into (oP[q], om[q], oln[q]): back
    along its parents (par_r) to where it starts -- a window of one state (its last state at
    step T - L + 1, or where it was born) or the call's starting pool (sP, sm, sln) -- then
    forward through `transition` with each step's records. WP, Wm, Wl (2, ...) scratch."""
    j, x = T, q
    while True:
        chain[T - j] = x
        p = par_r[j % L, x]
        if p < 0 or j == T - L + 1:  # a window of one state: x's last at step j
            Wl[0] = 1
            for a in range(6):
                Wm[0, a] = cm_r[j % L, x, a]
                for c in range(6):
                    WP[0, a, c] = cP_r[j % L, x, a, c]
            first, base = j + 1, False
            break
        if j == 0:
            first, base = 0, True
            break
        x, j = p, j - 1
    if first > T:
        for a in range(6):
            om[q, a] = Wm[0, a]
            for c in range(6):
                oP[q, a, c] = WP[0, a, c]
        oln[q] = 1
        return
    w = 0
    for jj in range(first, T + 1):
        x = chain[T - jj]
        r, p = jj % L, par_r[jj % L, x]
        upd = obs_r[r, x] >= 0
        if jj == T:
            dP, dm, dl, dq = oP, om, oln, q
        else:
            dP, dm, dl, dq = WP, Wm, Wl, 1 - w
        if base and jj == first:
            transition(sP, sm, sln, p, pm_r[r], pP_r[r], Si_r[r], Li_r[r], p, upd, y_r[r, x],
                       cm_r[r], cP_r[r], x, L, tau, dP, dm, dl, dq, Cx, V)  # fmt: skip
        else:
            transition(WP, Wm, Wl, w, pm_r[r], pP_r[r], Si_r[r], Li_r[r], p, upd, y_r[r, x],
                       cm_r[r], cP_r[r], x, L, tau, dP, dm, dl, dq, Cx, V)  # fmt: skip
        w = 1 - w


@njit(cache=True, nogil=True)
def tpmbm_advance(b0, b1, tau, st, inp, k, out):
    """Trials b0 .. b1 - 1 through the T = inp.avail.shape[1] steps of `inp` (ChunkInputs)
    from their state `st` (TpmbmState, updated in place), step t's outputs into row t of
    `out` (ChunkOutputs). Releases the GIL."""
    I0 = SLOTS[0]
    b_pos, b_vel, g_pos, g_vel = cog_structure(tau, k.kinematic)
    H, NB, C, L = k.max_hypotheses, k.max_bernoullis, k.max_components, k.window
    n, pd, c3, Kb = 6 * L, k.p_detect, 3.0 * LOG_2PI, out.est.shape[2]
    Q, Q_lost = np.empty((1, 6, 6)), np.empty((1, 6, 6))
    for b in range(b0, b1):
        T_steps = inp.avail.shape[1]
        if st.status[b] or T_steps == 0:
            continue
        t_start = thread_clock()  # the trial's own CPU time (out.seconds)
        Mx = 1
        for t in range(T_steps):
            Mx = max(Mx, inp.off[b, t + 1] - inp.off[b, t])
        # the ring of the last L steps: per parent slot its predicted last state and gain
        # terms, per child its parent, residual and last state
        pm_r, pP_r = np.empty((L, NB, 6)), np.empty((L, NB, 6, 6))
        Si_r, Li_r, K_r = np.empty((L, NB, 3, 3)), np.empty((L, NB, 3, 3)), np.empty((L, NB, 6, 3))
        cm_r, cP_r = np.empty((L, NB, 6)), np.empty((L, NB, 6, 6))
        par_r, obs_r = np.empty((L, NB), dtype=np.int64), np.empty((L, NB), dtype=np.int64)
        y_r = np.empty((L, NB, 3))
        r, r2, pr, ld = np.empty(NB), np.empty(NB), np.empty(NB), np.empty(NB)
        lmiss, rmiss, ldet = np.empty(NB), np.empty(NB), np.empty(NB)
        ll, gated = np.empty((NB, Mx)), np.empty((NB, Mx), dtype=np.bool_)
        # the PPP's prediction, gain terms and new Bernoullis
        qw, qm, qP = np.empty(C), np.empty((C, 6)), np.empty((C, 6, 6))
        qS, qK, qld, qPu = (
            np.empty((C, 3, 3)),
            np.empty((C, 6, 3)),
            np.empty(C),
            np.empty((C, 6, 6)),
        )
        lq, mij, tmp = np.empty(C), np.empty((C, 6)), np.empty(max(C, H))
        log_f, rn, mn, Pn = np.empty(Mx), np.empty(Mx), np.empty((Mx, 6)), np.empty((Mx, 6, 6))
        # enumeration and admission
        c_lw, c_h, c_opt = (
            np.empty(H),
            np.empty(H, dtype=np.int64),
            np.empty((H, NB), dtype=np.int64),
        )
        c_ord, used = np.empty(H, dtype=np.int64), np.empty(Mx, dtype=np.bool_)
        j, choice, part = (
            np.empty(NB, dtype=np.int64),
            np.empty(NB, dtype=np.int64),
            np.empty(NB + 1),
        )
        child_of, new_of = np.empty((NB, Mx + 1), dtype=np.int64), np.empty(Mx, dtype=np.int64)
        src, opt = np.empty(NB, dtype=np.int64), np.empty(NB, dtype=np.int64)
        mem_s, mem_o = np.empty(NB + Mx, dtype=np.int64), np.empty(NB + Mx, dtype=np.int64)
        mem_r = np.empty(NB + Mx)
        lw2, nin2, slots2 = (
            np.empty(H),
            np.empty(H, dtype=np.int64),
            np.empty((H, NB), dtype=np.int64),
        )
        T, W = np.empty((3, 3, 3)), np.empty((3, 6, 6))
        y, Bu = np.empty(3), np.empty(6)
        er, es, order = np.empty(NB), np.empty(NB, dtype=np.int64), np.empty(NB, dtype=np.int64)
        log_w, n_in, slots, last_u, anchor = (
            st.log_w[b],
            st.n_in[b],
            st.slots[b],
            st.last_u[b],
            st.anchor[b],
        )
        n_hyp, n_pool, J = st.n_hyp[b], st.n_pool[b], st.n_ppp[b]
        for s in range(n_pool):  # the starting pool's last states, as the ring's step -1
            r[s] = st.r[b, s]
            lo = 6 * (st.length[b, s] - 1)
            for a in range(6):
                cm_r[L - 1, s, a] = st.m[b, s, lo + a]
                for c in range(6):
                    cP_r[L - 1, s, a, c] = st.P[b, s, lo + a, lo + c]
        process_noise(inp.noise[b, 0], inp.noise[b, 1], g_pos, g_vel, Q[0], Q_lost[0])
        for t in range(T_steps):
            have_u = inp.avail[b, t]
            if have_u:
                for i in range(3):
                    last_u[i] = inp.u[b, t, i]
            control(last_u, b_pos, b_vel, Bu)
            Qx = Q if have_u else Q_lost
            ro, rp = t % L, (t - 1) % L
            cm, cP, pm, pP = cm_r[rp], cP_r[rp], pm_r[ro], pP_r[ro]
            Si, Li, K, ncm, ncP = Si_r[ro], Li_r[ro], K_r[ro], cm_r[ro], cP_r[ro]
            # prediction: each Bernoulli's last state, the PPP, and the re-acquisition birth
            for s in range(n_pool):
                pr[s] = k.p_survival * r[s]
                predict_one(cm, cP, s, Qx, I0, Bu, tau, pm, pP, s, W)
            for q in range(J):
                qw[q] = k.p_survival * st.ppp_w[b, q]
                predict_one(st.ppp_m[b], st.ppp_P[b], q, Qx, I0, Bu, tau, qm, qP, q, W)
            total = 0.0
            for d in range(n_in[0]):
                total += pr[slots[0, d]]
            if k.birth_weight > 0 and total < k.extract and J < C:
                qw[J] = k.birth_weight
                for a in range(6):
                    qm[J, a] = anchor[a]
                    for c in range(6):
                        qP[J, a, c] = k.birth_cov[a, c]
                J += 1
            n_c, z0, M = 0, inp.off[b, t], inp.off[b, t + 1] - inp.off[b, t]
            if have_u:
                ok = True
                for s in range(n_pool):
                    ld[s], ok = gain(pP, s, k.R, Si, K, s, T)
                    if not ok:
                        break
                    for a in range(3):
                        for c in range(3):
                            Li[s, a, c] = T[2, a, c]
                    if s > 0 and pr[s] == pr[s - 1]:  # the same numbers (r = 1, mostly)
                        lmiss[s], rmiss[s], ldet[s] = lmiss[s - 1], rmiss[s - 1], ldet[s - 1]
                    else:
                        f = (1.0 - pr[s]) + pr[s] * (1.0 - pd)
                        lmiss[s] = np.log(f) if f > 0 else -np.inf
                        rmiss[s] = pr[s] * (1.0 - pd) / f if f > 0 else 0.0
                        ldet[s] = np.log(pr[s] * pd)
                    for i in range(M):
                        for q in range(3):
                            y[q] = inp.obs[z0 + i, q] - pm[s, q]
                        d2 = quad3(y, Si, s)
                        ll[s, i] = -0.5 * ((d2 + ld[s]) + c3)
                        gated[s, i] = d2 <= k.gate
                ok = ok and new_bernoullis(
                    J, qw, qm, qP, inp.obs, z0, M, k, qld, qS, qK, qPu, T, W, y, lq, mij, tmp,
                    log_f, rn, mn, Pn,
                )  # fmt: skip
                if not ok:
                    st.status[b] = NOT_PD
                    break
                n_c = enumerate_hypotheses(
                    n_hyp, log_w, n_in, slots, M, lmiss, ldet, ll, gated, log_f, H, j, choice,
                    part, used, c_lw, c_h, c_opt, c_ord,
                )  # fmt: skip
            if n_c > 0:  # the kept hypotheses over a new pool of their Bernoullis' children
                n_hyp, n_pool = admit(
                    n_c, c_lw, c_h, c_opt, c_ord, n_in, slots, n_pool, M, J > 0, rmiss, rn, k,
                    child_of, new_of, src, opt, mem_s, mem_o, mem_r, used, lw2, nin2, slots2,
                )  # fmt: skip
                norm = logsumexp(lw2, n_hyp, tmp)
                for h in range(n_hyp):
                    log_w[h], n_in[h] = lw2[h] - norm, nin2[h]
                    for d in range(nin2[h]):
                        slots[h, d] = slots2[h, d]
            else:  # a lost step, or no hypothesis possible: the prediction is the posterior
                for s in range(n_pool):
                    src[s], opt[s] = s, -1
                    rmiss[s] = pr[s]
                if have_u:
                    norm = logsumexp(log_w, n_hyp, tmp)
                    for h in range(n_hyp):
                        log_w[h] = log_w[h] - norm
            for q in range(n_pool):  # each child's last state (its window: materialise)
                s, o = src[q], opt[q]
                par_r[ro, q], obs_r[ro, q] = s, -1 if s < 0 else o
                if s < 0:  # a new Bernoulli of observation o
                    r2[q] = rn[o]
                    for a in range(6):
                        ncm[q, a] = mn[o, a]
                        for c in range(6):
                            ncP[q, a, c] = Pn[o, a, c]
                elif o < 0:  # missed, or predicted only
                    r2[q] = rmiss[s]
                    for a in range(6):
                        ncm[q, a] = pm[s, a]
                        for c in range(6):
                            ncP[q, a, c] = pP[s, a, c]
                else:  # the Kalman update of its last state with observation o
                    r2[q] = 1.0
                    for i in range(3):
                        y_r[ro, q, i] = inp.obs[z0 + o, i] - pm[s, i]
                    for a in range(6):
                        acc = 0.0
                        for i in range(3):
                            acc += K[s, a, i] * y_r[ro, q, i]
                        ncm[q, a] = pm[s, a] + acc
                    joseph(pP, s, K, s, k.R, ncP, q, W)
            r, r2 = r2, r
            # the PPP: missed ((1 - p_D) w), the light pruned
            n_keep = 0
            for q in range(J):
                w = (1.0 - pd) * qw[q] if have_u else qw[q]
                if have_u and not w >= k.ppp_prune:
                    continue
                st.ppp_w[b, n_keep] = w
                for a in range(6):
                    st.ppp_m[b, n_keep, a] = qm[q, a]
                    for c in range(6):
                        st.ppp_P[b, n_keep, a, c] = qP[q, a, c]
                n_keep += 1
            J = n_keep
            # the estimate: the best hypothesis' Bernoullis with r > extract, likeliest first
            ne = 0
            for d in range(n_in[0]):
                s = slots[0, d]
                if r[s] > k.extract:
                    er[ne], es[ne] = r[s], s
                    ne += 1
            heaviest_first(er, ne, order)
            for e in range(min(ne, Kb)):
                for q in range(3):
                    out.est[b, t, e, q] = ncm[es[order[e]], q]
            out.n_est[b, t] = ne
            if ne:
                s = es[order[0]]
                for a in range(6):
                    anchor[a] = ncm[s, a]
                for a in range(3):
                    for c in range(3):
                        out.est_cov[b, t, a, c] = ncP[s, a, c]
        out.seconds[b] = thread_clock() - t_start
        if st.status[b]:
            continue
        # the windows of the final pool, then into the state
        m2, P2, ln2 = np.empty((NB, n)), np.empty((NB, n, n)), np.empty(NB, dtype=np.int64)
        WP, Wm, Wl = np.empty((2, n, n)), np.empty((2, n)), np.empty(2, dtype=np.int64)
        chain, Cx, V = np.empty(L, dtype=np.int64), np.empty((n, 6)), np.empty((3, n))
        for q in range(n_pool):
            materialise(q, T_steps - 1, L, tau, par_r, obs_r, y_r, pm_r, pP_r, Si_r, Li_r, cm_r,
                        cP_r, st.P[b], st.m[b], st.length[b], chain, WP, Wm, Wl, P2, m2, ln2, Cx,
                        V)  # fmt: skip
        for q in range(n_pool):
            nq = 6 * ln2[q]
            st.r[b, q], st.length[b, q] = r[q], ln2[q]
            for a in range(nq):
                st.m[b, q, a] = m2[q, a]
                for c in range(nq):
                    st.P[b, q, a, c] = P2[q, a, c]
        st.n_hyp[b], st.n_pool[b], st.n_ppp[b] = n_hyp, n_pool, J
        out.seconds[b] = thread_clock() - t_start
