"""Compiled per-trial reductions of the metrics and the grasp outcome, batched over trials.

metrics.summarize_batch and grasp.outcome_batch call these; one trial's numbers do not
depend on the batch it is scored in (trial b reads and writes row b only). Every sum is
numpy's: `pairwise_sum` is numpy's pairwise summation (the order np.sum and np.mean add
in, tested against them), norms of 2- and 3-vectors add their squares left to right (what
np.linalg.norm does along a short last axis), and powers with a run-time exponent call the
C library's pow, as a numpy scalar's ** does; so the batched scores equal those of the
per-step numpy formulas in metrics.py (ospa, gospa, set_distance, atcd) bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from stbphd_cli.jit import borrowed, inlined, inner, pairwise_sum


@inlined
def _finite3(est, b, t, j):
    """Whether the point est[b, t, j] (3,) is finite (an extracted estimate)."""
    return (
        np.isfinite(est[b, t, j, 0])
        and np.isfinite(est[b, t, j, 1])
        and np.isfinite(est[b, t, j, 2])
    )


@inlined
def _dist3(x, i, y, j):
    """|x[i] - y[j]| for rows of (., 3) arrays, as np.linalg.norm(axis=-1) computes it."""
    d0 = x[i, 0] - y[j, 0]
    d1 = x[i, 1] - y[j, 1]
    d2 = x[i, 2] - y[j, 2]
    return np.sqrt((d0 * d0 + d1 * d1) + d2 * d2)


@inner
def _pow(x, p):
    """x ** p of an array element as numpy computes it: p = 2 squares (numpy's fast path
    for ** 2), any other p calls pow."""
    return x * x if p == 2.0 else x**p


# A pair is skipped when its distance along the search axis, times this, exceeds the nearest
# distance found so far. The computed distance of a pair is at least |d_k| (1 - 3u), u = 2^-53
# (one rounding in a square, in each of two sums and in the root), so no pair whose distance
# could be the minimum is skipped: the minima are those of every pair.
SLACK = 1.0 - 1e-12


@inlined
def _nearest(P, T, dP, dT):
    """dP[a] = min_i |P[a] - T[i]| and dT[i] = min_a |P[a] - T[i]| (P (n, 3), T (m, 3)),
    each distance as _dist3(P, a, T, i) computes it, so the minima equal those of the full
    n x m matrix bit for bit. Each point searches the other set in sorted order along the
    axis where T spreads most (a lift: the vertical), outwards from its own place, and stops
    on each side once the distance along the axis alone exceeds the nearest so far (SLACK).
    The estimates search first, and every distance they measure bounds the true point's
    nearest too, so the true points' searches start from a bound: a lift measures a few
    pairs a point instead of n m; a cut held still, whose true points all lie within the
    estimates' spread, measures about the n m pairs of the full matrix, once."""
    n, m = P.shape[0], T.shape[0]
    k, spread = 0, -1.0
    for x in range(3):
        lo, hi = np.inf, -np.inf
        for i in range(m):
            lo, hi = min(lo, T[i, x]), max(hi, T[i, x])
        if hi - lo > spread:
            k, spread = x, hi - lo
    oT, oP = np.argsort(T[:, k]), np.argsort(P[:, k])
    Ts, Ps = T[oT], P[oP]  # both sets in that order (copies: the same numbers)
    near = np.full(m, np.inf)  # the true points' nearest so far, in Ts's order
    # each set is searched in the other's order, so a point's place in the other set (where
    # np.searchsorted would put it) is found by walking on from the last point's place,
    # not by a bisection whose branches the processor cannot predict
    pos = 0
    for q in range(n):  # every pair it measures also bounds its true point's nearest
        a = oP[q]
        v, best = Ps[q, k], np.inf
        while pos < m and Ts[pos, k] < v:
            pos += 1
        for j in range(pos, m):
            if (Ts[j, k] - v) * SLACK > best:
                break
            d = _dist3(Ps, q, Ts, j)
            best = min(best, d)
            near[j] = min(near[j], d)
        for j in range(pos - 1, -1, -1):
            if (v - Ts[j, k]) * SLACK > best:
                break
            d = _dist3(Ps, q, Ts, j)
            best = min(best, d)
            near[j] = min(near[j], d)
        dP[a] = best
    pos = 0
    for j in range(m):  # from that bound: few pairs left to measure
        v, best = Ts[j, k], near[j]
        while pos < n and Ps[pos, k] < v:
            pos += 1
        for q in range(pos, n):
            if (Ps[q, k] - v) * SLACK > best:
                break
            best = min(best, _dist3(Ps, q, Ts, j))
        for q in range(pos - 1, -1, -1):
            if (v - Ps[q, k]) * SLACK > best:
                break
            best = min(best, _dist3(Ps, q, Ts, j))
        dT[oT[j]] = best


@njit(cache=True, nogil=True)
def trial_metrics(b0, b1, est, n_est, truth, c, p, window, err, o, g, out):
    """Trials b0 .. b1 - 1 (jit.on_threads' blocks). Per step (B, N): err |x_hat - x| (NaN
    without an estimate), o OSPA and g GOSPA (NaN where the truth is NaN), each against the
    one true CoG (metrics.ospa / gospa with |Y| = 1: the best estimate is matched, every
    other one costs c^p). Per trial out (B, 7):
    mean OSPA, mean GOSPA, set distance, ATCD, mean error, RMSE and track-loss fraction over
    the steps with a truth (NaN if none), as metrics.summarize defines them.
    est (B, N, K, 3) NaN-padded with n_est (B, N); truth (B, N, 3)."""
    # the chunk's arrays borrowed (jit.borrowed): the steps' views of them count no references
    est, n_est, truth = borrowed(est), borrowed(n_est), borrowed(truth)
    err, o, g, out = borrowed(err), borrowed(o), borrowed(g), borrowed(out)
    N, K = est.shape[1], est.shape[2]
    cp = c**p
    q = 1.0 / p
    for b in range(b0, b1):
        idx = np.empty(N, dtype=np.int64)
        ns = 0
        for t in range(N):
            if (
                np.isfinite(truth[b, t, 0])
                and np.isfinite(truth[b, t, 1])
                and np.isfinite(truth[b, t, 2])
            ):
                idx[ns] = t
                ns += 1
        first = est[b, :, 0, :]
        tb = truth[b]
        for t in range(N):
            err[b, t] = _dist3(first, t, tb, t)
        oc, gc, ec = np.empty(ns), np.empty(ns), np.empty(ns)
        for i in range(ns):
            t = idx[i]
            m = n_est[b, t]
            if m == 0:
                o[b, t] = c
                g[b, t] = (cp / 2 * 1) ** q
            else:
                dmin = np.inf
                for j in range(m):
                    dmin = min(dmin, _pow(min(c, _dist3(est[b, t], j, tb, t)), p))
                o[b, t] = ((dmin + cp * (m - 1)) / m) ** q
                g[b, t] = (dmin + cp / 2 * abs(m - 1)) ** q
            oc[i], gc[i], ec[i] = o[b, t], g[b, t], err[b, t]
        for k in range(7):
            out[b, k] = np.nan
        if ns == 0:
            continue
        out[b, 0] = pairwise_sum(oc, 0, ns) / ns
        out[b, 1] = pairwise_sum(gc, 0, ns) / ns
        # errors of the steps with an estimate; the rest count as lost
        eh = np.empty(ns)
        nh = 0
        lost = 0
        for i in range(ns):
            if np.isfinite(ec[i]):
                eh[nh] = ec[i]
                nh += 1
                lost += ec[i] > c
            else:
                lost += 1
        if nh:
            out[b, 4] = pairwise_sum(eh, 0, nh) / nh
            for i in range(nh):
                eh[i] = eh[i] * eh[i]
            out[b, 5] = np.sqrt(pairwise_sum(eh, 0, nh) / nh)
        out[b, 6] = lost / ns
        # ATCD over the scored steps, window w apart
        if ns > window:
            dev = np.empty(ns - window)
            nd = 0
            for i in range(window, ns):
                t1, t0 = idx[i], idx[i - window]
                d0 = (first[t1, 0] - first[t0, 0]) - (tb[t1, 0] - tb[t0, 0])
                d1 = (first[t1, 1] - first[t0, 1]) - (tb[t1, 1] - tb[t0, 1])
                d2 = (first[t1, 2] - first[t0, 2]) - (tb[t1, 2] - tb[t0, 2])
                v = np.sqrt((d0 * d0 + d1 * d1) + d2 * d2)
                if np.isfinite(v):
                    dev[nd] = v
                    nd += 1
            if nd:
                out[b, 3] = pairwise_sum(dev, 0, nd) / nd
        # set distance between every extracted point (step by step, slot by slot) and the
        # true points of the scored steps
        na = 0
        for i in range(ns):
            t = idx[i]
            for j in range(K):
                if _finite3(est, b, t, j):
                    na += 1
        if na:
            pts = np.empty((na, 3))
            a = 0
            for i in range(ns):
                t = idx[i]
                for j in range(K):
                    if _finite3(est, b, t, j):
                        for x in range(3):
                            pts[a, x] = est[b, t, j, x]
                        a += 1
            ts = np.empty((ns, 3))
            for i in range(ns):
                for x in range(3):
                    ts[i, x] = tb[idx[i], x]
            da, dt = np.empty(na), np.empty(ns)
            _nearest(pts, ts, da, dt)
            for a in range(na):
                da[a] = _pow(da[a], p)
            for i in range(ns):
                dt[i] = _pow(dt[i], p)
            out[b, 2] = (pairwise_sum(da, 0, na) / na + pairwise_sum(dt, 0, ns) / ns) ** q


@njit(cache=True, nogil=True)
def trial_nees(b0, b1, first, cov, truth, out):
    """Trials b0 .. b1 - 1: out[b] the mean over trial b's steps with a finite estimate and
    truth of e^T P^-1 e (e = first - truth), P = cov[b, t] (its lower triangle) by its
    Cholesky factor L: e^T P^-1 e = |L^-1 e|^2 (Golub & Van Loan 2013, Sec. 4.2). A step
    whose P has no Cholesky factor (not positive definite: a pivot <= 0 or NaN) is left out;
    NaN if no step is left. first, truth (B, N, 3), cov (B, N, 3, 3), out (B,)."""
    N = first.shape[1]
    r = np.empty(N)
    for b in range(b0, b1):
        n = 0
        for t in range(N):
            e0 = first[b, t, 0] - truth[b, t, 0]
            e1 = first[b, t, 1] - truth[b, t, 1]
            e2 = first[b, t, 2] - truth[b, t, 2]
            if not (np.isfinite(e0) and np.isfinite(e1) and np.isfinite(e2)):
                continue
            P = cov[b, t]
            if not P[0, 0] > 0:
                continue
            l00 = np.sqrt(P[0, 0])
            l10, l20 = P[1, 0] / l00, P[2, 0] / l00
            d11 = P[1, 1] - l10 * l10
            if not d11 > 0:
                continue
            l11 = np.sqrt(d11)
            l21 = (P[2, 1] - l20 * l10) / l11
            d22 = P[2, 2] - l20 * l20 - l21 * l21
            if not d22 > 0:
                continue
            y0 = e0 / l00
            y1 = (e1 - l10 * y0) / l11
            y2 = (e2 - l20 * y0 - l21 * y1) / np.sqrt(d22)
            r[n] = y0 * y0 + y1 * y1 + y2 * y2
            n += 1
        out[b] = pairwise_sum(r, 0, n) / n if n else np.nan


@njit(cache=True)
def grouped_means(values, offsets):
    """Mean of values[offsets[i] : offsets[i + 1]] in numpy's order (NaN if empty): (G,)."""
    G = offsets.shape[0] - 1
    out = np.full(G, np.nan)
    for i in range(G):
        n = offsets[i + 1] - offsets[i]
        if n:
            out[i] = pairwise_sum(values, offsets[i], n) / n
    return out


@njit(cache=True)
def nan_means(x):
    """np.nanmean of each row of x (B, N): NaNs count as 0 in numpy's sum, divided by the
    number of the others (NaN if none)."""
    B, N = x.shape
    out = np.full(B, np.nan)
    buf = np.empty(N)
    for b in range(B):
        n = 0
        for t in range(N):
            v = x[b, t]
            if np.isnan(v):
                buf[t] = 0.0
            else:
                buf[t] = v
                n += 1
        if n:
            out[b] = pairwise_sum(buf, 0, N) / n
    return out


@njit(cache=True, nogil=True)
def grasp_outcomes(t, cog, vel, grip, grip_vel, mg, claws, mu_n, m_thr, s_thr, dwell, moment, out):
    """grasp.outcome of B trials: t (N+1,); cog, vel, grip, grip_vel (B, N+1, 3); mg (B,)
    = M |g|; claws (B, n, 3); mu_n = mu N; m_thr (B,) the moment threshold, s_thr the
    speed threshold, dwell in steps. Writes the moment series (B, N+1) and out (B, 4):
    TC time (NaN if never), the first slip step (-1 if none), the peak moment and the
    friction capacity T_f."""
    B, n1 = cog.shape[0], cog.shape[1]
    nc = claws.shape[1]
    ok = np.empty(n1, dtype=np.bool_)
    rho = np.empty(nc)
    for b in range(B):
        # T_f = mu N sum_i rho_i around the mean claw point (claws.mean(axis=0) adds rows
        # in order)
        cx, cy = claws[b, 0, 0], claws[b, 0, 1]
        for i in range(1, nc):
            cx += claws[b, i, 0]
            cy += claws[b, i, 1]
        cx, cy = cx / nc, cy / nc
        for i in range(nc):
            dx, dy = claws[b, i, 0] - cx, claws[b, i, 1] - cy
            rho[i] = np.sqrt(dx * dx + dy * dy)
        cap = mu_n * pairwise_sum(rho, 0, nc)
        slip = -1
        peak = -np.inf
        for k in range(n1):
            dx, dy = cog[b, k, 0] - grip[b, k, 0], cog[b, k, 1] - grip[b, k, 1]
            mk = mg[b] * np.sqrt(dx * dx + dy * dy)
            moment[b, k] = mk
            peak = max(peak, mk)
            if slip < 0 and mk > cap:
                slip = k
            v0 = vel[b, k, 0] - grip_vel[b, k, 0]
            v1 = vel[b, k, 1] - grip_vel[b, k, 1]
            v2 = vel[b, k, 2] - grip_vel[b, k, 2]
            ok[k] = (mk < m_thr[b]) and (np.sqrt((v0 * v0 + v1 * v1) + v2 * v2) < s_thr)
        tc = np.nan
        run = 0
        for k in range(n1):
            run = run + 1 if (ok[k] and (slip < 0 or k < slip)) else 0
            if run == dwell:
                tc = t[k - dwell + 1]
                break
        out[b, 0], out[b, 1], out[b, 2], out[b, 3] = tc, slip, peak, cap
