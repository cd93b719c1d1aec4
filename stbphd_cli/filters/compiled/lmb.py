"""The labeled multi-Bernoulli filter (lmb.Lmb) as a compiled kernel over a chunk of trials
(compiled/__init__.py: the contract every chunk kernel follows).

`lmb_advance` moves trials b0 .. b1 - 1 through the T steps of their inputs, one step as
lmb.LmbReference.step does it and in its operation order, so on a machine whose numpy calls
libm for exp / log (no AVX-512 dispatch of those loops) the numbers are the reference's bit
for bit (tested): predict every track (r <- p_S r, each component through the CoG model),
the re-acquisition birth while no track is confirmed, then, if the F/T sample arrived, gate
(the nearest `max_gated` observations inside the chi-square gate of each track's heaviest
component), enumerate every joint hypothesis in itertools.product's order, weigh them,
collapse back to one Bernoulli per track (existence, mixture) and prune / merge / cap each
track's mixture; extract the tracks with r above the threshold, most likely first.

State per trial (LmbState, leading trial axis B): n tracks in slots 0 .. n - 1 of capacity
NT = max_tracks, each with a label, an existence r and a mixture of J <= cap components
stored at rows i cap .. i cap + J - 1 of w, m, P (weights normalised, heaviest first).
Capacity rules (the reference keeps the same): at NT tracks no birth is added; a track
keeps at most max_gated observations a step (the nearest, ties by index); a track whose
every component falls below the prune threshold is dropped with it. The joint hypotheses
(at most prod_i (2 + g_i)) live in per-trial buffers that grow when a step needs more.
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
    copy_component,
    gain,
    joseph,
    predict_one,
    process_noise,
    quad3,
)
from stbphd_cli.filters.compiled.phd import reduce_mixture
from stbphd_cli.filters.gaussian import LOG_2PI, heaviest_first
from stbphd_cli.jit import inner, pairwise_sum, thread_clock


class LmbConstants(NamedTuple):
    """The constants of an LMB stream (lmb.Lmb)."""

    kinematic: bool  # B = 0: the force does not drive the prediction
    R: np.ndarray  # (3, 3)
    scales: np.ndarray  # (C,) the noise mixture's scales s_c (R_c = s_c R)
    log_pi: np.ndarray  # (C,) its normalised log weights
    birth_cov: np.ndarray  # (6, 6)
    p_survival: float
    p_detect: float
    log_kappa: float
    birth_r: float
    prune: float
    merge: float
    cap: int  # components per track
    track_prune: float
    extract: float
    gate: float  # chi-square gate on the squared Mahalanobis distance
    max_tracks: int
    max_gated: int


class LmbState(NamedTuple):
    """Per trial (leading axis B): n (B,) tracks; label (B, NT), r (B, NT), J (B, NT) their
    labels, existences and component counts; next_label (B,); w (B, NT cap), m (B, NT cap,
    6), P (B, NT cap, 6, 6) the mixtures (track i at rows i cap ..); last_u (B, 3) the held
    control; anchor (B, 6) the re-acquisition anchor; status (B,) 0 or NOT_PD."""

    n: np.ndarray
    label: np.ndarray
    r: np.ndarray
    J: np.ndarray
    next_label: np.ndarray
    w: np.ndarray
    m: np.ndarray
    P: np.ndarray
    last_u: np.ndarray
    anchor: np.ndarray
    status: np.ndarray


def lmb_state(B: int, k: LmbConstants) -> LmbState:
    """B trials with no track (fill them in, e.g. with lmb_prior)."""
    NT, C = k.max_tracks, k.max_tracks * k.cap
    return LmbState(
        np.zeros(B, dtype=np.int64),
        np.zeros((B, NT), dtype=np.int64),
        np.zeros((B, NT)),
        np.zeros((B, NT), dtype=np.int64),
        np.zeros(B, dtype=np.int64),
        np.zeros((B, C)),
        np.zeros((B, C, 6)),
        np.zeros((B, C, 6, 6)),
        np.zeros((B, 3)),
        np.zeros((B, 6)),
        np.zeros(B, dtype=np.int64),
    )


def lmb_prior(m0: np.ndarray, P0: np.ndarray, k: LmbConstants) -> LmbState:
    """The prior of B trials (lmb.LmbReference.init): one track (label 0, r = 1) of one
    component N(m0 (B, 6), P0 (6, 6)); the held control 0, the anchor m0."""
    st = lmb_state(m0.shape[0], k)
    st.n[:], st.r[:, 0], st.J[:, 0], st.next_label[:] = 1, 1.0, 1, 1
    st.w[:, 0], st.m[:, 0], st.P[:, 0] = 1.0, m0, P0
    st.anchor[:] = m0
    return st


@inner
def logsumexp(a, lo, n, e):
    """scipy.special.logsumexp of a[lo : lo + n] in its operation order: the maxima counted
    apart, log1p(sum exp(a - max) / count) + log(count) + max, the plain log(sum(exp(a)))
    where that is not finite; sums pairwise as numpy's; e (>= n) scratch."""
    top = a[lo]
    for i in range(1, n):
        v = a[lo + i]
        if v > top or v != v:
            top = v
    count = 0.0
    for i in range(n):
        if a[lo + i] == top:
            e[i] = 0.0
            count += 1.0
        else:
            e[i] = np.exp(a[lo + i] - top)
    s = pairwise_sum(e, 0, n)
    if s != 0:
        s = s / count
    out = (np.log1p(s) + np.log(count)) + top
    if not np.isfinite(out):
        for i in range(n):
            e[i] = np.exp(a[lo + i])
        out = np.log(pairwise_sum(e, 0, n))
    return out


@inner
def track_gains(P, base, J, i, C, cap, Rs, S_inv, K, ld, Pu, T, W):
    """The gain terms of track i (rows base .. base + J - 1) under every noise scale c
    (lmb.LmbReference.track_update): S^-1, K, ln det S and the Joseph covariance of
    component j at row (i C + c) cap + j. Returns ok."""
    for c in range(C):
        for j in range(J):
            o = (i * C + c) * cap + j
            ld[o], ok = gain(P, base + j, Rs[c], S_inv, K, o, T)
            if not ok:
                return False
            joseph(P, base + j, K, o, Rs[c], Pu, o, W)
    return True


@inner
def gate_track(w, m, base, J, o, Z0, M, obs, S_inv, gate, G, d2, keep, gated, i, y):
    """The observations obs[Z0 : Z0 + M] inside the gate of the track at rows base ..
    base + J - 1: of its heaviest component (first of equals) under the widest noise scale,
    whose S^-1 is row o + (that component) of S_inv; at most G of them, the nearest (ties:
    the lower index), into gated[i] in index order. d2, keep (>= M), y (3,): scratch.
    Returns the count."""
    jh = 0
    for j in range(1, J):
        if w[base + j] > w[base + jh]:
            jh = j
    count = 0
    for z in range(M):
        for q in range(3):
            y[q] = obs[Z0 + z, q] - m[base + jh, q]
        d2[z] = quad3(y, S_inv, o + jh)
        keep[z] = d2[z] <= gate
        count += keep[z]
    while count > G:  # drop the farthest (of equals, the higher index)
        far = -1
        for z in range(M):
            if keep[z] and (far < 0 or d2[z] >= d2[far]):
                far = z
        keep[far] = False
        count -= 1
    g = 0
    for z in range(M):
        if keep[z]:
            gated[i, g] = Z0 + z
            g += 1
    return count


@inner
def track_likelihoods(w, m, base, J, i, C, cap, G, log_pi, obs, gated, g, S_inv, ld, ll, lq, e,
                      y, logw_j):  # fmt: skip
    """For each of the g gated observations z of track i the row of
    ln(pi_c w_j N(z; H m_j, H P_j H^T + s_c R)) (index c J + j, at ((i G + k) C cap)) and its
    logsumexp ln q(z) at lq[i G + k] (lmb.LmbReference.track_update); y (3,), logw_j (>= J)
    scratch."""
    c3 = 3.0 * LOG_2PI
    for j in range(J):
        logw_j[j] = np.log(w[base + j])
    for kk in range(g):
        z = gated[i, kk]
        row = (i * G + kk) * C * cap
        for c in range(C):
            for j in range(J):
                o = (i * C + c) * cap + j
                for q in range(3):
                    y[q] = obs[z, q] - m[base + j, q]
                v = -0.5 * ((quad3(y, S_inv, o) + ld[o]) + c3)
                ll[row + c * J + j] = (v + logw_j[j]) + log_pi[c]
        lq[i * G + kk] = logsumexp(ll, row, C * J, e)


@inner
def hypotheses(n, ng, gated, G, r, lq, log_pd, miss, log_kappa, M, logw, comb, digits, terms):
    """Every joint hypothesis of the n tracks, in itertools.product's order over the options
    [absent, missed, gated observation ...] of each track (digits 0, 1, 2 + k), skipping
    those that use an observation twice: its log weight into logw and its digits into
    comb (lmb.LmbReference.update); log_pd = ln p_D, miss = ln(1 - p_D); terms (3, >= n)
    scratch. Returns the count."""
    for i in range(n):  # each track's factors, as the reference's sums group them
        digits[i] = 0
        terms[0, i] = np.log1p(-min(r[i], 1.0)) if r[i] < 1.0 else -np.inf
        log_r = np.log(r[i])
        terms[1, i] = log_r + miss
        terms[2, i] = log_r + log_pd
    H = 0
    while True:
        valid = True
        for i in range(n):
            if digits[i] >= 2:
                for i2 in range(i):
                    if digits[i2] >= 2 and gated[i2, digits[i2] - 2] == gated[i, digits[i] - 2]:
                        valid = False
        if valid:
            lw, used = 0.0, 0
            for i in range(n):
                d = digits[i]
                if d < 2:
                    lw += terms[d, i]
                else:
                    lw += terms[2, i] + lq[i * G + d - 2]
                    used += 1
            logw[H] = lw + (M - used) * log_kappa
            for i in range(n):
                comb[H, i] = digits[i]
            H += 1
        i = n - 1
        while i >= 0:
            digits[i] += 1
            if digits[i] < 2 + ng[i]:
                break
            digits[i] = 0
            i -= 1
        if i < 0:
            return H


@inner
def collapse(w, m, P, base, J, i, g, C, cap, G, wopt, rt, obs, gated, K, Pu, ll, lq, cw, cm,
             cP):  # fmt: skip
    """Track i's updated density before reduction (lmb.LmbReference.update): the missed
    components (weight w_j W_missed / r), then per gated observation its posterior mixture
    (weight exp(ll - ln q) W_z / r, mean m_j + K (z - H m_j), the Joseph covariance), into
    (cw, cm, cP). Returns the count."""
    nc = 0
    for j in range(J):
        cw[nc] = (w[base + j] * wopt[0]) / rt
        copy_component(m, P, base + j, cm, cP, nc)
        nc += 1
    for kk in range(g):
        z = gated[i, kk]
        row = (i * G + kk) * C * cap
        for c in range(C):
            for j in range(J):
                o = (i * C + c) * cap + j
                cw[nc] = (np.exp(ll[row + c * J + j] - lq[i * G + kk]) * wopt[kk + 1]) / rt
                for a in range(6):
                    acc = 0.0
                    for q in range(3):
                        acc += K[o, a, q] * (obs[z, q] - m[base + j, q])
                    cm[nc, a] = m[base + j, a] + acc
                    for q in range(6):
                        cP[nc, a, q] = Pu[o, a, q]
                nc += 1
    return nc


@njit(cache=True, nogil=True)
def lmb_advance(b0, b1, tau, st, inp, k, out):
    """Trials b0 .. b1 - 1 through the T steps of `inp` (ChunkInputs) from their state `st`
    (LmbState, updated in place), step t's outputs into row t of `out` (ChunkOutputs).
    Releases the GIL."""
    I0, I1, I2, N3, N6 = SLOTS
    b_pos, b_vel, g_pos, g_vel = cog_structure(tau, k.kinematic)
    NT, cap, C = k.max_tracks, k.cap, k.scales.shape[0]
    Rs = np.empty((C, 3, 3))
    for a in range(3):
        for c in range(3):
            for s in range(C):
                Rs[s, a, c] = k.scales[s] * k.R[a, c]
    widest = np.argmax(k.scales)  # the gate's noise: R max(s_c), the first of equals
    log_pd = np.log(k.p_detect)
    miss = np.log1p(-k.p_detect) if k.p_detect < 1 else -np.inf
    Kb = out.est.shape[2]
    Q, Q_lost = np.empty((1, 6, 6)), np.empty((1, 6, 6))
    for b in range(b0, b1):
        if st.status[b]:
            continue
        t_start = thread_clock()  # the trial's own CPU time (out.seconds)
        T_steps = inp.avail.shape[1]
        m_max = 0
        for t in range(T_steps):
            m_max = max(m_max, inp.off[b, t + 1] - inp.off[b, t])
        G = min(k.max_gated, m_max)
        Nt = NT * C * cap  # gain terms of every track, scale and component
        S_inv, K, ld, Pu = (
            np.empty((Nt, 3, 3)),
            np.empty((Nt, 6, 3)),
            np.empty(Nt),
            np.empty((Nt, 6, 6)),
        )
        ll, lq, e = np.empty(NT * G * C * cap), np.empty(NT * G), np.empty(max(C * cap, 64))
        gated, ng = np.empty((NT, max(G, 1)), dtype=np.int64), np.zeros(NT, dtype=np.int64)
        d2, keep = np.empty(m_max), np.empty(m_max, dtype=np.bool_)
        T, W = np.empty((3, 3, 3)), np.empty((3, 6, 6))
        h_cap = 64
        logw, comb = np.empty(h_cap), np.empty((h_cap, NT), dtype=np.int64)
        digits, order = np.empty(NT, dtype=np.int64), np.empty(NT, dtype=np.int64)
        wopt, terms = np.empty(G + 1), np.empty((3, NT))
        Nc = cap * (1 + G * C)  # one track's updated mixture before reduction
        cw, cm, cP = np.empty(Nc), np.empty((Nc, 6)), np.empty((Nc, 6, 6))
        ow, om, oP, L = np.empty(Nc), np.empty((Nc, 6)), np.empty((Nc, 6, 6)), np.empty((Nc, 6, 6))
        remaining, group = np.empty(Nc, dtype=np.bool_), np.empty(Nc, dtype=np.bool_)
        rorder, dv = np.empty(Nc, dtype=np.int64), np.empty((2, 6))
        rw, rm, rP = np.empty(cap), np.empty((cap, 6)), np.empty((cap, 6, 6))
        Bu, y, lwj = np.empty(6), np.empty(3), np.empty(cap)
        w, m, P, r, J, label = st.w[b], st.m[b], st.P[b], st.r[b], st.J[b], st.label[b]
        last_u, anchor = st.last_u[b], st.anchor[b]
        n, next_label = st.n[b], st.next_label[b]
        process_noise(inp.noise[b, 0], inp.noise[b, 1], g_pos, g_vel, Q[0], Q_lost[0])
        for t in range(T_steps):
            have_u = inp.avail[b, t]
            if have_u:
                for i in range(3):
                    last_u[i] = inp.u[b, t, i]
            control(last_u, b_pos, b_vel, Bu)
            total = 0.0
            for i in range(n):  # lmb.LmbReference.predict
                r[i] = k.p_survival * r[i]
                for j in range(i * cap, i * cap + J[i]):
                    predict_one(m, P, j, Q if have_u else Q_lost, I0, Bu, tau, m, P, j, W)
                total += r[i]
            if n < NT and k.birth_r > 0 and total < k.extract:
                label[n], r[n], J[n], w[n * cap] = next_label, k.birth_r, 1, 1.0
                for a in range(6):
                    m[n * cap, a] = anchor[a]
                    for c in range(6):
                        P[n * cap, a, c] = k.birth_cov[a, c]
                n += 1
                next_label += 1
            ok = True
            if have_u:  # lmb.LmbReference.update
                Z0, M = inp.off[b, t], inp.off[b, t + 1] - inp.off[b, t]
                bound = 1
                for i in range(n):
                    ng[i] = 0
                    if M:  # the gain terms under every scale; the gate under the widest
                        ok = track_gains(P, i * cap, J[i], i, C, cap, Rs, S_inv, K, ld, Pu, T, W)
                        if not ok:
                            break
                        o = (i * C + widest) * cap
                        ng[i] = gate_track(w, m, i * cap, J[i], o, Z0, M, inp.obs, S_inv, k.gate,
                                           G, d2, keep, gated, i, y)  # fmt: skip
                        track_likelihoods(w, m, i * cap, J[i], i, C, cap, G, k.log_pi, inp.obs,
                                          gated, ng[i], S_inv, ld, ll, lq, e, y, lwj)  # fmt: skip
                    bound *= 2 + ng[i]
                if not ok:
                    st.status[b] = NOT_PD
                    break
                if bound > h_cap:
                    h_cap = max(bound, 2 * h_cap)
                    logw, comb = np.empty(h_cap), np.empty((h_cap, NT), dtype=np.int64)
                if e.shape[0] < h_cap:
                    e = np.empty(h_cap)
                H = hypotheses(n, ng, gated, G, r, lq, log_pd, miss, k.log_kappa, M, logw, comb,
                               digits, terms)  # fmt: skip
                top = logsumexp(logw, 0, H, e)
                for h in range(H):
                    logw[h] = np.exp(logw[h] - top)  # now the hypothesis weights
                kept = 0
                for i in range(n):
                    for d in range(ng[i] + 1):
                        wopt[d] = 0.0
                    for h in range(H):
                        if comb[h, i] >= 1:
                            wopt[comb[h, i] - 1] += logw[h]
                    rt = 0.0
                    for d in range(ng[i] + 1):
                        rt += wopt[d]
                    if rt < k.track_prune:
                        continue
                    nc = collapse(w, m, P, i * cap, J[i], i, ng[i], C, cap, G, wopt, rt, inp.obs,
                                  gated, K, Pu, ll, lq, cw, cm, cP)  # fmt: skip
                    Jn, ok = reduce_mixture(
                        cw, cm, cP, nc, k.prune, k.merge, cap, ow, om, oP, L, remaining, group,
                        dv, rorder, rw, rm, rP,
                    )  # fmt: skip
                    if not ok:
                        break
                    if Jn == 0:
                        continue
                    label[kept], r[kept], J[kept] = label[i], min(rt, 1.0), Jn
                    for j in range(Jn):
                        w[kept * cap + j] = rw[j]
                        copy_component(rm, rP, j, m, P, kept * cap + j)
                    kept += 1
                if not ok:
                    st.status[b] = NOT_PD
                    break
                n = kept
            # lmb.LmbReference.step: the tracks with r > threshold, most likely first
            heaviest_first(r, n, order)
            cnt = 0
            for q in range(n):
                i = order[q]
                if r[i] > k.extract:
                    jh = i * cap
                    for j in range(i * cap + 1, i * cap + J[i]):
                        if w[j] > w[jh]:
                            jh = j
                    if cnt < Kb:
                        for a in range(3):
                            out.est[b, t, cnt, a] = m[jh, a]
                    if cnt == 0:
                        for a in range(6):
                            anchor[a] = m[jh, a]
                        for a in range(3):
                            for c in range(3):
                                out.est_cov[b, t, a, c] = P[jh, a, c]
                    cnt += 1
            out.n_est[b, t] = cnt
        st.n[b] = n
        st.next_label[b] = next_label
        out.seconds[b] = thread_clock() - t_start
