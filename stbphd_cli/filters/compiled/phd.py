"""GM-PHD and STB-PHD as compiled kernels over a chunk of trials (compiled/__init__.py: the
contract every chunk kernel follows).

`phd_advance` moves trials b0 .. b1 - 1 of a chunk through the T steps of its inputs from the
state they are in (gm_phd.phd_step and stb_phd.stb_step, one step after the other, in the
operation order of the generic kernels of gaussian.py: the same numbers bit for bit, tested
against `step`). State per trial (PhdState, leading trial axis): the posterior mixture
(J components of weights w, means m, covariances P, heaviest first), the held control, the
re-acquisition anchor and, for STB-PHD, the reference [r, v], R_t and the residual ring.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.filters.compiled.algebra import (
    NOT_PD,
    SLOTS,
    chol,
    cog_structure,
    control,
    copy_component,
    first_max,
    gain,
    joseph,
    logdiag3,
    predict_one,
    process_noise,
    quad3,
    tril_inv3,
)
from stbphd_cli.filters.gaussian import LOG_2PI, heaviest_first
from stbphd_cli.jit import borrowed, inlined, inner, thread_clock

# reference_anchor: posterior re-anchors once reanchor_s of stream time has passed, to within
# this (s): steps of tau summed to reanchor_s fall short of it by rounding (10 x 0.01 < 0.1).
REANCHOR_TOL = 1e-9


class PhdConstants(NamedTuple):
    """The constants of a GM-PHD / STB-PHD stream (gm_phd.GmPhd, stb_phd.StbPhd)."""

    kinematic: bool  # B = 0: the force does not drive the prediction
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
    stb: bool  # STB-PHD's reference, KL test and compensation
    gamma: float
    kl_threshold: float
    window: int
    one_step: bool
    floor: float
    pseudo: bool
    likelihood: bool
    reweight: bool
    reanchor: bool  # reference_anchor: posterior -- the reference restarts from the posterior
    reanchor_s: float  # ... every reanchor_s seconds of stream (0: every step)
    max_weight: bool  # extraction: the heaviest component always, else those above `extract`


class PhdState(NamedTuple):
    """Per trial (leading axis B): J (B,) components in use; w (B, C), m (B, C, 6), P (B, C,
    6, 6) the posterior mixture, C = cap + 1; last_u (B, 3) the held control; anchor (B, 6);
    ref (B, 6) STB-PHD's reference state; R_t (B, 3, 3); resid (B, window, 3) the residual
    ring and n_res (B,) how many were ever written; since (B,) the stream time (s) since the
    reference was last anchored (reference_anchor: posterior); status (B,) 0 or NOT_PD."""

    J: np.ndarray
    w: np.ndarray
    m: np.ndarray
    P: np.ndarray
    last_u: np.ndarray
    anchor: np.ndarray
    ref: np.ndarray
    R_t: np.ndarray
    resid: np.ndarray
    n_res: np.ndarray
    since: np.ndarray
    status: np.ndarray


def phd_state(m0: np.ndarray, P0: np.ndarray, ref0: np.ndarray, k: PhdConstants) -> PhdState:
    """The prior of B trials (gm_phd.GmPhd.init): one component of weight 1 at m0 (B, 6) with
    P0 (6, 6); the held control 0 (held against gravity), the anchor m0, the reference ref0
    (B, 6), R_t = R."""
    B, C = m0.shape[0], k.cap + 1
    w, m, P = np.zeros((B, C)), np.zeros((B, C, 6)), np.zeros((B, C, 6, 6))
    w[:, 0], m[:, 0], P[:, 0] = 1.0, m0, P0
    return PhdState(
        np.ones(B, dtype=np.int64),
        w,
        m,
        P,
        np.zeros((B, 3)),
        np.array(m0, dtype=float),
        np.array(ref0, dtype=float),
        np.broadcast_to(k.R, (B, 3, 3)).copy(),
        np.zeros((B, max(1, k.window), 3)),
        np.zeros(B, dtype=np.int64),
        np.zeros(B),
        np.zeros(B, dtype=np.int64),
    )


@inner
def phd_update(
    J, Z0, Z1, obs, R, p_d, kappa, pw, pm, pP, uw, um, uP, S_inv, K, ld, Pu, T, W, y, num
):
    """gaussian.gm_phd_update of the J predicted components (pw, pm, pP) with the
    observations obs[Z0:Z1] under R, into (uw, um, uP): the J missed components, then J per
    observation. S_inv, K, ld, Pu (per component), T, W, y, num: scratch. Returns (count,
    ok)."""
    for j in range(J):
        ld[j], ok = gain(pP, j, R, S_inv, K, j, T)
        if not ok:
            return 0, False
        joseph(pP, j, K, j, R, Pu, j, W)
    c3 = 3.0 * LOG_2PI
    for j in range(J):
        copy_component(pm, pP, j, um, uP, j)
        uw[j] = (1.0 - p_d) * pw[j]
    for i in range(Z1 - Z0):
        z = Z0 + i
        den = 0.0
        for j in range(J):
            for q in range(3):
                y[q] = obs[z, q] - pm[j, q]
            ll = -0.5 * ((quad3(y, S_inv, j) + ld[j]) + c3)
            num[j] = (p_d * pw[j]) * np.exp(ll)
            den += num[j]
        den = kappa + den
        for j in range(J):
            o = J * (i + 1) + j
            uw[o] = num[j] / den if den > 0 else 0.0 * num[j]
            for q in range(3):
                y[q] = obs[z, q] - pm[j, q]
            for a in range(6):
                acc = 0.0
                for q in range(3):
                    acc += K[j, a, q] * y[q]
                um[o, a] = pm[j, a] + acc
                for c in range(6):
                    uP[o, a, c] = Pu[j, a, c]
    return J * (Z1 - Z0 + 1), True


@inlined
def reduce_mixture(
    w, m, P, J, prune, merge, cap, ow, om, oP, L, remaining, group, dv, order, rw, rm, rP
):
    """gaussian.reduce_mixture of the J components (w, m, P) into (rw, rm, rP), heaviest
    first, at most cap; ow/om/oP, L, remaining, group, dv (2, 6), order: scratch. Returns
    (count, ok)."""
    I0, I1, I2, N3, N6 = SLOTS
    for j in range(J):
        remaining[j] = w[j] >= prune
        if remaining[j] and not chol(P, j, L, j, N6):
            return 0, False
        ow[j] = 0.0
        for a in range(6):
            om[j, a] = 0.0
            for c in range(6):
                oP[j, a, c] = 0.0
    n = 0
    while True:
        best, jbest = -1.0, -1
        for j in range(J):
            if remaining[j] and w[j] > best:
                best, jbest = w[j], j
        if jbest < 0:
            break
        w_sum = 0.0
        for i in range(J):
            group[i] = False
            if remaining[i]:
                # gaussian.mahalanobis2_chol: |L^-1 dm|^2 by forward substitution
                acc = 0.0
                for r in range(6):
                    x = m[i, r] - m[jbest, r]
                    for q in range(r):
                        x -= L[i, r, q] * dv[1, q]
                    dv[1, r] = x / L[i, r, r]
                    acc += dv[1, r] * dv[1, r]
                if acc <= merge:
                    group[i] = True
                    w_sum += w[i]
                    for a in range(6):
                        om[n, a] += w[i] * m[i, a]
        for a in range(6):
            om[n, a] /= w_sum
        for i in range(J):
            if group[i]:
                remaining[i] = False
                for a in range(6):
                    dv[0, a] = m[i, a] - om[n, a]
                for a in range(6):
                    for c in range(6):
                        oP[n, a, c] += w[i] * (P[i, a, c] + dv[0, a] * dv[0, c])
        ow[n] = w_sum
        for a in range(6):
            for c in range(a, 6):
                v = 0.5 * (oP[n, a, c] + oP[n, c, a]) / w_sum
                oP[n, a, c] = v
                oP[n, c, a] = v
        n += 1
    heaviest_first(ow, n, order)
    kept = min(n, cap)
    for r in range(kept):
        rw[r] = ow[order[r]]
        copy_component(om, oP, order[r], rm, rP, r)
    return kept, True


@inlined
def kl_to_reference(m, P, j, ref, RF, logdiag_R, T, y, d):
    """stb_phd's D = KL(N(m_pre, P_pre) || N(ref, R)) of component j's position part
    (gaussian.gaussian_kl); RF[1] = L_R^-1 and logdiag_R = sum ln diag L_R, the constant
    reference covariance's factor; T, y, d scratch. Returns (D, ok)."""
    I0, I1, I2, N3, N6 = SLOTS
    if not chol(P, j, T, I0, N3):
        return 0.0, False
    for i in range(3):
        for c in range(3):
            acc = 0.0
            for q in range(3):
                acc += RF[1, i, q] * T[0, q, c]
            T[1, i, c] = acc
    for q in range(3):
        d[q] = ref[q] - m[j, q]
    for i in range(3):
        acc = 0.0
        for q in range(3):
            acc += RF[1, i, q] * d[q]
        y[i] = acc
    logdet = 2.0 * (logdiag_R - logdiag3(T, I0))
    sAA = 0.0
    for i in range(3):
        for c in range(3):
            sAA += T[1, i, c] * T[1, i, c]
    yy = 0.0  # y . y term by term, as gaussian.gaussian_kl sums it (no BLAS call)
    for q in range(3):
        yy += y[q] * y[q]
    return 0.5 * (((sAA + yy) - 3) + logdet), True


@inlined
def compensation_covariance(R_t, resid, n, gamma, floor, C):
    """stb_phd.compensation_covariance, in place on R_t, over resid[:n]; C (3, 3) scratch."""
    for a in range(3):
        for c in range(3):
            C[a, c] = 0.0
    for i in range(n):
        for a in range(3):
            for c in range(3):
                C[a, c] += resid[i, a] * resid[i, c]
    den = max(n - 1, 1)
    for a in range(3):
        for c in range(3):
            eye = floor * (1.0 if a == c else 0.0)
            C[a, c] = gamma * R_t[a, c] + (1.0 - gamma) * (C[a, c] / den + eye)
    for a in range(3):
        for c in range(3):
            R_t[a, c] = 0.5 * (C[a, c] + C[c, a])


@inner
def reweight(J, ref, R_t, gamma, w, m, P, S_inv, K, T, y, order, ow, om, oP):
    """stb_phd.agreement_reweight of the J components (w, m, P), in place."""
    for j in range(J):
        _, ok = gain(P, j, R_t, S_inv, K, j, T)
        if not ok:
            return False
        for q in range(3):
            y[q] = ref[q] - m[j, q]
        w[j] = w[j] * np.exp(-0.5 * gamma * quad3(y, S_inv, j))
    heaviest_first(w, J, order)
    for r in range(J):
        ow[r] = w[order[r]]
        copy_component(m, P, order[r], om, oP, r)
    for r in range(J):
        w[r] = ow[r]
        copy_component(om, oP, r, m, P, r)
    return True


@inner
def compensate(J, ref, R_t, R_gain, gamma, m, P, S_inv, K, T, W, y, tP):
    """stb_phd.compensate: the gamma-weighted pseudo-measurement correction of the J
    components (m, P), in place; tP (>= 1, 6, 6) scratch."""
    I0, I1, I2, N3, N6 = SLOTS
    g = (1.0 - gamma) / gamma
    for a in range(3):
        for c in range(3):
            R_gain[a, c] = g * R_t[a, c]
    for j in range(J):
        _, ok = gain(P, j, R_gain, S_inv, K, j, T)
        if not ok:
            return False
        for q in range(3):
            y[q] = ref[q] - m[j, q]
        for a in range(6):
            acc = 0.0
            for q in range(3):
                acc += K[j, a, q] * y[q]
            m[j, a] = m[j, a] + acc
        joseph(P, j, K, j, R_t, tP, I0, W)
        for a in range(6):
            for c in range(6):
                P[j, a, c] = tP[0, a, c]
    return True


@inner
def take1(buf, o, n):
    """buf[o : o + n] and the offset after it (the scratch of phd_advance), borrowed (jit.
    borrowed: valid while `buf` lives)."""
    return borrowed(buf[o : o + n]), o + n


@inner
def take2(buf, o, n, a):
    """buf[o : o + n a] as (n, a) and the offset after it."""
    return borrowed(buf[o : o + n * a].reshape((n, a))), o + n * a


@inner
def take3(buf, o, n, a, c):
    """buf[o : o + n a c] as (n, a, c) and the offset after it."""
    return borrowed(buf[o : o + n * a * c].reshape((n, a, c))), o + n * a * c


@inlined
def write_estimates(w, m, P, J, extract, max_weight, est, n_est, est_cov, b, t):
    """gm_phd.GmPhd.estimate into step t of trial b: the heaviest component (max_weight) or
    the components with w > extract (heaviest first; n_est counts them all, est holds the
    first S), the heaviest's position covariance (ChunkOutputs' est, n_est, est_cov)."""
    n = 0
    for j in range(J):
        if (max_weight and j == 0) or (not max_weight and w[j] > extract):
            if n < est.shape[2]:
                for q in range(3):
                    est[b, t, n, q] = m[j, q]
            n += 1
    n_est[b, t] = n
    if n:
        for a in range(3):
            for c in range(3):
                est_cov[b, t, a, c] = P[0, a, c]


@njit(cache=True, nogil=True)
def phd_advance(b0, b1, tau, st, inp, k, out):
    """Trials b0 .. b1 - 1 through the T = inp.avail.shape[1] steps of `inp` (compiled/
    __init__.py: ChunkInputs) from their state `st` (PhdState, updated in place), writing
    step t's outputs into row t of `out` (ChunkOutputs). Releases the GIL."""
    I0, I1, I2, N3, N6 = SLOTS
    b_pos, b_vel, g_pos, g_vel = cog_structure(tau, k.kinematic)
    Jp = k.cap + 1
    # every array the steps touch, borrowed (jit.borrowed): the inputs, outputs and state are
    # the kernel's arguments, the scratch is carved from fb, bb and ob, which each trial uses
    avail, u_in, off, obs = (
        borrowed(inp.avail),
        borrowed(inp.u),
        borrowed(inp.off),
        borrowed(inp.obs),
    )
    R, birth_cov, status = borrowed(k.R), borrowed(k.birth_cov), borrowed(st.status)
    refs, kl_out, fired = borrowed(out.refs), borrowed(out.kl), borrowed(out.fired)
    est, n_est, est_cov = borrowed(out.est), borrowed(out.n_est), borrowed(out.est_cov)
    T_steps = avail.shape[1]
    m_max = 0  # the block's largest observation set: one scratch for all its trials
    for b in range(b0, b1):
        for t in range(T_steps):
            m_max = max(m_max, off[b, t + 1] - off[b, t])
    Ju = Jp * (m_max + 1)
    # the scratch, carved from one buffer (one allocation, not thirty: a one-step call,
    # the Tracker's, pays it every step)
    fb = np.empty(99 + Jp * 108 + Ju * 122 + 183)
    bb = np.empty(2 * Ju, dtype=np.bool_)
    ob = np.empty(Ju, dtype=np.int64)
    RF, o0 = take3(fb, 0, 3, 3, 3)  # the reference covariance's factor, constant
    Q, o0 = take3(fb, o0, 1, 6, 6)
    Q_lost, o0 = take3(fb, o0, 1, 6, 6)
    for a in range(3):
        for c in range(3):
            RF[2, a, c] = R[a, c]
    chol(RF, I2, RF, I0, N3)
    tril_inv3(RF, I0, RF, I1)
    logdiag_R = logdiag3(RF, I0)
    for b in range(b0, b1):
        if status[b]:
            continue
        t_start = thread_clock()  # the trial's own CPU time (out.seconds)
        # the posterior (views of the state)
        w, m, P = borrowed(st.w[b]), borrowed(st.m[b]), borrowed(st.P[b])
        pw, o = take1(fb, o0, Jp)  # the prediction
        pm, o = take2(fb, o, Jp, 6)
        pP, o = take3(fb, o, Jp, 6, 6)
        uw, o = take1(fb, o, Ju)  # the update
        um, o = take2(fb, o, Ju, 6)
        uP, o = take3(fb, o, Ju, 6, 6)
        ow, o = take1(fb, o, Ju)  # merging
        om, o = take2(fb, o, Ju, 6)
        oP, o = take3(fb, o, Ju, 6, 6)
        L, o = take3(fb, o, Ju, 6, 6)
        S_inv, o = take3(fb, o, Jp, 3, 3)
        K, o = take3(fb, o, Jp, 6, 3)
        ld, o = take1(fb, o, Jp)
        Pu, o = take3(fb, o, Jp, 6, 6)
        num, o = take1(fb, o, Jp)
        T, o = take3(fb, o, 3, 3, 3)
        W, o = take3(fb, o, 3, 6, 6)
        dv, o = take2(fb, o, 2, 6)
        y, o = take1(fb, o, 3)
        d, o = take1(fb, o, 3)
        Bu, o = take1(fb, o, 6)
        base, o = take1(fb, o, 6)
        R_gain, o = take2(fb, o, 3, 3)
        C, o = take2(fb, o, 3, 3)
        remaining, group, order = borrowed(bb[:Ju]), borrowed(bb[Ju:]), borrowed(ob[:Ju])
        last_u, anchor, ref, R_t, resid = (
            borrowed(st.last_u[b]),
            borrowed(st.anchor[b]),
            borrowed(st.ref[b]),
            borrowed(st.R_t[b]),
            borrowed(st.resid[b]),
        )
        J = st.J[b]
        n_res = st.n_res[b]
        since = st.since[b]
        process_noise(inp.noise[b, 0], inp.noise[b, 1], g_pos, g_vel, Q[0], Q_lost[0])
        for t in range(T_steps):
            have_u = avail[b, t]
            if k.stb:  # the reference's base: the previous estimate (one_step) or its own state
                jb = first_max(w, J) if (k.one_step and J > 0) else -1
                for a in range(6):
                    base[a] = m[jb, a] if jb >= 0 else ref[a]
            # gm_phd.prediction_terms
            if have_u:
                for i in range(3):
                    last_u[i] = u_in[b, t, i]
            total = 0.0
            for j in range(J):
                total += w[j]
            if J > 0:
                for a in range(6):
                    anchor[a] = m[0, a]
            control(last_u, b_pos, b_vel, Bu)
            for j in range(J):
                pw[j] = k.p_survival * w[j]
                predict_one(m, P, j, Q if have_u else Q_lost, I0, Bu, tau, pm, pP, j, W)
            Jp_t = J
            if k.birth_weight > 0 and total < k.extract:
                pw[Jp_t] = k.birth_weight
                for a in range(6):
                    pm[Jp_t, a] = anchor[a]
                    for c in range(6):
                        pP[Jp_t, a, c] = birth_cov[a, c]
                Jp_t += 1
            if have_u:
                R_lik = R_t if (k.stb and k.likelihood) else R
                Ju_t, ok = phd_update(
                    Jp_t,
                    off[b, t],
                    off[b, t + 1],
                    obs,
                    R_lik,
                    k.p_detect,
                    k.kappa,
                    pw,
                    pm,
                    pP,
                    uw,
                    um,
                    uP,
                    S_inv,
                    K,
                    ld,
                    Pu,
                    T,
                    W,
                    y,
                    num,
                )
                if not ok:
                    status[b] = NOT_PD
                    break
                sw, sm, sP, n_src = uw, um, uP, Ju_t
            else:  # a lost step: the prediction is the posterior
                sw, sm, sP, n_src = pw, pm, pP, Jp_t
            J, ok = reduce_mixture(
                sw, sm, sP, n_src, k.prune, k.merge, k.cap, ow, om, oP, L, remaining, group, dv,
                order, w, m, P,
            )  # fmt: skip
            if not ok:
                status[b] = NOT_PD
                break
            if k.stb:
                # the reference F base + G u (u held over a lost step)
                for i in range(3):
                    ref[i] = (base[i] + tau * base[i + 3]) + g_pos * last_u[i]
                    ref[i + 3] = base[i + 3] + g_vel * last_u[i]
                    refs[b, t, i] = ref[i]
                if J > 0:
                    j = first_max(w, J)
                    D, ok = kl_to_reference(m, P, j, ref, RF, logdiag_R, T, y, d)
                    if not ok:
                        status[b] = NOT_PD
                        break
                    kl_out[b, t] = D
                    for q in range(3):
                        resid[n_res % k.window, q] = m[j, q] - ref[q]
                    n_res += 1
                    fire = have_u and k.gamma > 0 and D > k.kl_threshold
                    fired[b, t] = fire
                    if fire:
                        compensation_covariance(
                            R_t, resid, min(n_res, k.window), k.gamma, k.floor, C
                        )
                        if k.reweight and not reweight(
                            J, ref, R_t, k.gamma, w, m, P, S_inv, K, T, y, order, ow, om, oP
                        ):
                            status[b] = NOT_PD
                            break
                        if k.pseudo and not compensate(
                            J, ref, R_t, R_gain, k.gamma, m, P, S_inv, K, T, W, y, pP
                        ):
                            status[b] = NOT_PD
                            break
                if k.reanchor:  # restart the dead reckoning from the corrected posterior
                    since += tau
                    if J > 0 and since >= k.reanchor_s - REANCHOR_TOL:
                        j = first_max(w, J)
                        for a in range(6):
                            ref[a] = m[j, a]
                        since = 0.0
            write_estimates(w, m, P, J, k.extract, k.max_weight, est, n_est, est_cov, b, t)
        st.J[b] = J
        st.n_res[b] = n_res
        st.since[b] = since
        out.seconds[b] = thread_clock() - t_start
