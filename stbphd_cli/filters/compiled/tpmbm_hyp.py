"""The global hypotheses and the Poisson part of the compiled TPMBM kernel (compiled/tpmbm.py):
scipy's logsumexp, the new Bernoullis the observations start from the PPP, the enumeration
of every hypothesis' assignments (the cap heaviest kept) and their admission into a pool of
Bernoullis of fixed capacity -- each as tpmbm.TpmbmReference computes it, in its order.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from stbphd_cli.filters.common import LOG_TINY
from stbphd_cli.filters.compiled.algebra import gain, joseph, quad3
from stbphd_cli.filters.gaussian import LOG_2PI
from stbphd_cli.jit import inner, pairwise_sum


@inner
def logsumexp(a, n, tmp):
    """scipy.special.logsumexp of a[:n] in its arithmetic: the maxima taken out,
    log1p(sum exp(a - max) / count) + log(count) + max; log(sum exp(a)) where that is not
    finite. tmp (>= n,) scratch."""
    top = -np.inf
    for i in range(n):
        top = max(top, a[i])
    count = 0.0
    for i in range(n):
        if a[i] == top:
            count += 1.0
            tmp[i] = 0.0
        else:
            tmp[i] = np.exp(a[i] - top)
    s = pairwise_sum(tmp, 0, n)
    if s != 0:
        s = s / count
    out = np.log1p(s) + np.log(count) + top
    if not np.isfinite(out):
        for i in range(n):
            tmp[i] = np.exp(a[i])
        out = np.log(pairwise_sum(tmp, 0, n))
    return out


@njit(cache=True)
def moment_match(a, m, P, J, out_m, out_P, i):
    """The moments of sum_j a_j N(m_j, P_j) over j < J (weights summing to one), into
    out_m[i] (6,) and out_P[i] (6, 6): mean = sum_j a_j m_j, cov = sum_j a_j (P_j + d_j
    d_j^T), d_j = m_j - mean (exactly symmetric: each term is). Shared with the reference."""
    for x in range(6):
        acc = 0.0
        for j in range(J):
            acc += a[j] * m[j, x]
        out_m[i, x] = acc
    for x in range(6):
        for c in range(6):
            acc = 0.0
            for j in range(J):
                acc += a[j] * (P[j, x, c] + (m[j, x] - out_m[i, x]) * (m[j, c] - out_m[i, c]))
            out_P[i, x, c] = acc


@inner
def new_bernoullis(J, qw, qm, qP, obs, z0, M, k, ld, S_inv, K, Pu, T, W, y, lq, mij, tmp,
                   log_f, rn, mn, Pn):  # fmt: skip
    """TpmbmReference.new_bernoullis: per observation i, log(kappa + e(z_i)) into log_f[i]
    and (J > 0) the Bernoulli it would start, r = e / (kappa + e) with the moment-matched
    PPP posterior (rn, mn, Pn); the rest scratch. Returns ok."""
    log_k = np.log(k.kappa) if k.kappa > 0 else LOG_TINY
    for j in range(J):
        ld[j], ok = gain(qP, j, k.R, S_inv, K, j, T)
        if not ok:
            return False
        joseph(qP, j, K, j, k.R, Pu, j, W)
    c3 = 3.0 * LOG_2PI
    for i in range(M):
        log_f[i] = log_k
        if J == 0:
            continue
        for j in range(J):
            for q in range(3):
                y[q] = obs[z0 + i, q] - qm[j, q]
            lq[j] = (-0.5 * ((quad3(y, S_inv, j) + ld[j]) + c3) + np.log(qw[j])) + np.log(
                k.p_detect
            )
            for a in range(6):
                acc = 0.0
                for q in range(3):
                    acc += K[j, a, q] * y[q]
                mij[j, a] = qm[j, a] + acc
        log_e = logsumexp(lq, J, tmp)
        log_f[i] = np.logaddexp(log_k, log_e) if k.kappa > 0 else log_e
        rn[i] = np.exp(log_e - log_f[i])
        for j in range(J):
            lq[j] = np.exp(lq[j] - log_e)
        moment_match(lq, mij, Pu, J, mn, Pn, i)
    return True


@inner
def top_insert(lw, h, choice, n, c_lw, c_h, c_opt, c_ord, n_c, cap):
    """Insert candidate (lw, hypothesis h, choice[:n]) into the cap heaviest so far (rows
    c_ord[:n_c] by descending c_lw), after those of equal weight (a stable sort then
    truncation, as the Python filter does it). Returns the new count."""
    p = n_c
    while p > 0 and c_lw[c_ord[p - 1]] < lw:
        p -= 1
    if p >= cap:
        return n_c
    row = c_ord[cap - 1] if n_c == cap else n_c  # the evicted candidate's row, or a free one
    for q in range(min(n_c, cap - 1), p, -1):
        c_ord[q] = c_ord[q - 1]
    c_ord[p], c_lw[row], c_h[row] = row, lw, h
    for d in range(n):
        c_opt[row, d] = choice[d]
    return min(n_c + 1, cap)


@inner
def enumerate_hypotheses(n_hyp, log_w, n_in, slots, M, lmiss, ldet, ll, gated, log_f, cap,
                         j, choice, part, used, c_lw, c_h, c_opt, c_ord):  # fmt: skip
    """Every global hypothesis of every hypothesis h: each Bernoulli missed (factor
    lmiss) or taking a distinct gated observation (ldet + ll), the other observations
    new (log_f); depth first in itertools.product's order (the first Bernoulli slowest,
    missed before the observations in index order), the weights summed in the Python
    filter's order, the cap heaviest kept (rows c_ord of c_lw, c_h, c_opt: the choice per
    Bernoulli, -1 missed). Returns how many."""
    n_c = 0
    for i in range(M):
        used[i] = False
    for h in range(n_hyp):
        n = n_in[h]
        if n == 0:
            lw = log_w[h] + 0.0
            for i in range(M):
                lw += log_f[i]
            if np.isfinite(lw):
                n_c = top_insert(lw, h, choice, 0, c_lw, c_h, c_opt, c_ord, n_c, cap)
            continue
        d, j[0], part[0] = 0, 0, 0.0
        while d >= 0:
            if j[d] > M:  # depth d exhausted: back to its parent's next option
                d -= 1
                if d >= 0:
                    if choice[d] >= 0:
                        used[choice[d]] = False
                    j[d] += 1
                continue
            s, o = slots[h, d], j[d]
            if o == 0:
                f, c = lmiss[s], -1
            else:
                c = o - 1
                if used[c] or not gated[s, c]:
                    j[d] += 1
                    continue
                f = ldet[s] + ll[s, c]
            choice[d] = c
            part[d + 1] = part[d] + f
            if part[d + 1] == -np.inf:  # no completion is finite
                j[d] += 1
                continue
            if d < n - 1:
                if c >= 0:
                    used[c] = True
                d += 1
                j[d] = 0
                continue
            lw = log_w[h] + part[n]
            for i in range(M):
                if not used[i] and i != c:
                    lw += log_f[i]
            if np.isfinite(lw):
                n_c = top_insert(lw, h, choice, n, c_lw, c_h, c_opt, c_ord, n_c, cap)
            j[d] += 1
    return n_c


@inner
def admit(n_c, c_lw, c_h, c_opt, c_ord, n_in, slots, n_pool, M, news, rmiss, rn, k, child_of,
          new_of, src, opt, mem_s, mem_o, mem_r, used, lw2, nin2, slots2):  # fmt: skip
    """The kept candidates, heaviest first, as hypotheses over a new pool (TpmbmReference.
    admit): each holds its Bernoullis with r >= track_prune (children of its parent's, then
    the new ones of the observations it leaves), at most max_bernoullis, the least likely
    dropped (ties: the later); it is kept if the children not yet in the pool fit. A child
    (src parent slot or -1 for a new one, opt the observation or -1 missed) is allocated
    once. Returns (hypotheses, pool slots)."""
    NB = k.max_bernoullis
    for s in range(n_pool):
        for o in range(M + 1):
            child_of[s, o] = -1
    for i in range(M):
        new_of[i] = -1
    n2, kept = 0, 0
    for rank in range(n_c):
        c = c_ord[rank]
        h, cnt = c_h[c], 0
        for i in range(M):
            used[i] = False
        for d in range(n_in[h]):
            s, o = slots[h, d], c_opt[c, d]
            if o >= 0:
                used[o] = True
            rr = rmiss[s] if o < 0 else 1.0
            if rr >= k.track_prune:
                mem_s[cnt], mem_o[cnt], mem_r[cnt] = s, o, rr
                cnt += 1
        for i in range(M):
            if news and not used[i] and rn[i] >= k.track_prune:
                mem_s[cnt], mem_o[cnt], mem_r[cnt] = -1, i, rn[i]
                cnt += 1
        while cnt > NB:  # drop the last of the least likely
            w = cnt - 1
            for q in range(cnt - 2, -1, -1):
                if mem_r[q] < mem_r[w]:
                    w = q
            for q in range(w, cnt - 1):
                mem_s[q], mem_o[q], mem_r[q] = mem_s[q + 1], mem_o[q + 1], mem_r[q + 1]
            cnt -= 1
        need = 0
        for q in range(cnt):
            key = child_of[mem_s[q], mem_o[q] + 1] if mem_s[q] >= 0 else new_of[mem_o[q]]
            need += key < 0
        if n2 + need > NB:
            continue
        for q in range(cnt):
            s, o = mem_s[q], mem_o[q]
            key = child_of[s, o + 1] if s >= 0 else new_of[o]
            if key < 0:
                key, src[n2], opt[n2] = n2, s, o
                if s >= 0:
                    child_of[s, o + 1] = n2
                else:
                    new_of[o] = n2
                n2 += 1
            slots2[kept, q] = key
        lw2[kept], nin2[kept] = c_lw[c], cnt
        kept += 1
    return kept, n2
