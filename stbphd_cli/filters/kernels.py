"""Compiled stream kernels of the Gaussian filters, batched over trials.

One serial loop per trial (`_phd_trial`, `_kf_trial`) runs a whole measurement stream in
preallocated buffers; `phd_streams` / `kf_streams` run B trials in parallel (numba prange),
trial b writing only row b of the outputs, so a trial's numbers do not depend on the batch
it runs in. `GmPhd.run`, `StbPhd.run`, `Kf.run` and `StartingPoint.run` call them with
B = 1; the batched engine (engine.py) with a chunk of trials.

The arithmetic is that of the shared kernels (gaussian.py, gm_phd.py, stb_phd.py) written
for the CoG model's structure, F = [[I, tau I], [0, I]], H = [I 0], B = diag-block
(b_pos I, b_vel I): the products skip the structural zeros but keep every rounding in the
order the generic loops do it, so GM-PHD and STB-PHD give the generic kernels' numbers bit
for bit (tests/test_filter_contract.py compares them with `step`). Where the generic code
calls BLAS (`y @ y` in the KL divergence) or numpy's sorts, so does this.

Input layout of B trials of N steps: u (B, N, 3) the control of every step; avail (B, N);
the observations flat, obs (K, 3), step t of trial b owning rows off[b, t] : off[b, t + 1]
(off (B, N + 1)); m0 (B, 6) the priors, P0 (6, 6); Q, Q_lost (B, 6, 6) (the filter's mass
may differ per trial). Outputs: est (B, N, Kb, 3) NaN-padded, n_est (B, N) the number of
extracted estimates (which may exceed Kb: `overflow`), est_cov (B, N, 3, 3), kl (B, N),
fired (B, N), refs (B, N, 3), status (B,) 0 or NOT_PD.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.filters.gaussian import LOG_2PI, heaviest_first
from stbphd_cli.jit import inner, on_threads

# Constant slot indices and sizes as int64 values: a literal argument would make numba
# compile the callee once more for that literal.
_SLOTS = (np.int64(0), np.int64(1), np.int64(2), np.int64(3), np.int64(6))

NOT_PD = 1  # status: a covariance lost positive definiteness (the generic _chol raises)


class StructuredModel(NamedTuple):
    """The structure constants of the CoG model (filters/model.py): F[0, 3] = tau, B[0, 0]
    = b_pos, B[3, 0] = b_vel (0 for a kinematic model), G likewise for the reference."""

    tau: float
    b_pos: float
    b_vel: float
    g_pos: float
    g_vel: float


def structured(model) -> StructuredModel:
    """The structure constants of a LinearModel; ValueError if it is not of that form (the
    generic kernels are then the only path)."""
    tau = float(model.F[0, 3])
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    F = np.block([[I3, tau * I3], [Z3, I3]])
    H = np.hstack([I3, Z3])

    def blocks(Bm):
        return float(Bm[0, 0]), float(Bm[3, 0])

    bp, bv = blocks(model.B)
    gp, gv = blocks(model.G)
    ok = (
        np.array_equal(model.F, F)
        and np.array_equal(model.H, H)
        and np.array_equal(model.B, np.vstack([bp * I3, bv * I3]))
        and np.array_equal(model.G, np.vstack([gp * I3, gv * I3]))
    )
    if not ok:
        raise ValueError("the model is not the CoG model's F = [[I, tau I], [0, I]], H = [I 0]")
    return StructuredModel(tau, bp, bv, gp, gv)


# --- small dense algebra, in the operation order of gaussian.py ----------------------------
# Every matrix buffer is a stack (J, n, n) and helpers take (buffer, index) rather than a
# view: a view costs numba a reference count pair, which at this size is as much as the
# arithmetic (measured ~10 ns a call); and plain arrays rather than tuples of them keep
# compilation short.


@inner
def _chol(A, ja, L, jl, n):
    """L[jl] = lower Cholesky factor of A[ja, :n, :n] (gaussian._chol); False if A is not
    positive definite (where gaussian._chol raises)."""
    for i in range(n):
        for j in range(n):
            L[jl, i, j] = 0.0
    for i in range(n):
        for j in range(i + 1):
            acc = A[ja, i, j]
            for k in range(j):
                acc -= L[jl, i, k] * L[jl, j, k]
            if i == j:
                if acc <= 0.0:
                    return False
                L[jl, i, i] = np.sqrt(acc)
            else:
                L[jl, i, j] = acc / L[jl, j, j]
    return True


@inner
def _tril_inv3(L, jl, X, jx):
    """X[jx] = L[jl]^-1 of a lower-triangular 3x3 (gaussian._tril_inv)."""
    for i in range(3):
        for j in range(3):
            X[jx, i, j] = 0.0
    for c in range(3):
        X[jx, c, c] = 1.0 / L[jl, c, c]
        for i in range(c + 1, 3):
            acc = 0.0
            for k in range(c, i):
                acc -= L[jl, i, k] * X[jx, k, c]
            X[jx, i, c] = acc / L[jl, i, i]


@inner
def _logdiag3(L, jl):
    """sum_i ln L_ii, summed as np.sum(np.log(np.diag(L))) sums."""
    acc = 0.0
    for i in range(3):
        acc += np.log(L[jl, i, i])
    return acc


@inner
def _gain(P, j, R, S_inv, K, jo, T):
    """gaussian.gain_terms of component P[j] with H = [I 0] and observation covariance R
    (3, 3): S = sym(P_pos + R), S^-1 = L^-T L^-1 into S_inv[jo], K = P H^T S^-1 into K[jo]
    (6, 3); T (3, 3, 3) scratch. Returns (ln det S, ok)."""
    I0, I1, I2, N3, N6 = _SLOTS
    for i in range(3):
        for c in range(3):
            T[0, i, c] = 0.5 * ((P[j, i, c] + R[i, c]) + (P[j, c, i] + R[c, i]))
    if not _chol(T, I0, T, I1, N3):
        return 0.0, False
    _tril_inv3(T, I1, T, I2)
    for i in range(3):
        for c in range(3):
            acc = 0.0
            for q in range(3):
                acc += T[2, q, i] * T[2, q, c]
            S_inv[jo, i, c] = acc
    for i in range(3):
        for c in range(i + 1, 3):
            v = 0.5 * (S_inv[jo, i, c] + S_inv[jo, c, i])
            S_inv[jo, i, c] = v
            S_inv[jo, c, i] = v
    for a in range(6):
        for c in range(3):
            acc = 0.0
            for q in range(3):
                acc += P[j, a, q] * S_inv[jo, q, c]
            K[jo, a, c] = acc
    return 2.0 * _logdiag3(T, I1), True


@inner
def _joseph(P, j, K, jk, R, out, jo, W):
    """gaussian.joseph of P[j] with gain K[jk] and H = [I 0]: A = I - K H, out[jo] =
    A P A^T + K R K^T (upper triangle, mirrored); W (3, 6, 6) scratch (A, A P, K R)."""
    for a in range(6):
        for c in range(3):
            W[0, a, c] = -K[jk, a, c]
        if a < 3:
            W[0, a, a] = 1.0 - K[jk, a, a]
    for a in range(6):
        for c in range(6):
            acc = (W[0, a, 0] * P[j, 0, c] + W[0, a, 1] * P[j, 1, c]) + W[0, a, 2] * P[j, 2, c]
            if a >= 3:
                acc = acc + P[j, a, c]
            W[1, a, c] = acc
        for c in range(3):
            acc = 0.0
            for q in range(3):
                acc += K[jk, a, q] * R[q, c]
            W[2, a, c] = acc
    for a in range(6):
        for c in range(a, 6):
            acc = (W[1, a, 0] * W[0, c, 0] + W[1, a, 1] * W[0, c, 1]) + W[1, a, 2] * W[0, c, 2]
            if c >= 3:
                acc = acc + W[1, a, c]
            for q in range(3):
                acc += W[2, a, q] * K[jk, c, q]
            out[jo, a, c] = acc
            out[jo, c, a] = acc


@inner
def _quad3(y, S_inv, j):
    """y^T S_inv[j] y (gaussian.quad)."""
    acc = 0.0
    for i in range(3):
        row = 0.0
        for c in range(3):
            row += S_inv[j, i, c] * y[c]
        acc += y[i] * row
    return acc


@inner
def _predict_one(m, P, j, Q, iq, Bu, tau, om, oP, jo, W):
    """gaussian.kf_predict of component j with F = [[I, tau I], [0, I]] and noise Q[iq]:
    om[jo] = F m + B u, oP[jo] = F P F^T + Q (upper triangle, mirrored); W[0] scratch."""
    for i in range(3):
        om[jo, i] = (m[j, i] + tau * m[j, i + 3]) + Bu[i]
        om[jo, i + 3] = m[j, i + 3] + Bu[i + 3]
    for a in range(3):
        for c in range(6):
            W[0, a, c] = P[j, a, c] + tau * P[j, a + 3, c]
            W[0, a + 3, c] = P[j, a + 3, c]
    for a in range(6):
        for c in range(a, 6):
            if c < 3:
                v = (Q[iq, a, c] + W[0, a, c]) + W[0, a, c + 3] * tau
            else:
                v = Q[iq, a, c] + W[0, a, c]
            oP[jo, a, c] = v
            oP[jo, c, a] = v


@inner
def _control(u, b_pos, b_vel, Bu):
    """B u for B = [[b_pos I], [b_vel I]] (gaussian.mv)."""
    for i in range(3):
        Bu[i] = b_pos * u[i]
        Bu[i + 3] = b_vel * u[i]


@inner
def _copy_component(m, P, j, om, oP, jo):
    """om[jo], oP[jo] = m[j], P[j]."""
    for a in range(6):
        om[jo, a] = m[j, a]
        for c in range(6):
            oP[jo, a, c] = P[j, a, c]


# --- GM-PHD and STB-PHD ------------------------------------------------------------------------


class PhdBatchKernel(NamedTuple):
    """The constants of a GM-PHD / STB-PHD stream (gm_phd.PhdKernel, stb_phd.StbKernel)."""

    tau: float
    b_pos: float
    b_vel: float
    g_pos: float
    g_vel: float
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


@inner
def _phd_update(
    J, Z0, Z1, obs, R, p_d, kappa, pw, pm, pP, uw, um, uP, S_inv, K, ld, Pu, T, W, y, num
):
    """gaussian.gm_phd_update of the J predicted components (pw, pm, pP) with the
    observations obs[Z0:Z1] under R, into (uw, um, uP): the J missed components, then J per
    observation. S_inv, K, ld, Pu (per component), T, W, y, num: scratch. Returns (count,
    ok)."""
    for j in range(J):
        ld[j], ok = _gain(pP, j, R, S_inv, K, j, T)
        if not ok:
            return 0, False
        _joseph(pP, j, K, j, R, Pu, j, W)
    c3 = 3.0 * LOG_2PI
    for j in range(J):
        _copy_component(pm, pP, j, um, uP, j)
        uw[j] = (1.0 - p_d) * pw[j]
    for i in range(Z1 - Z0):
        z = Z0 + i
        den = 0.0
        for j in range(J):
            for q in range(3):
                y[q] = obs[z, q] - pm[j, q]
            ll = -0.5 * ((_quad3(y, S_inv, j) + ld[j]) + c3)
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


@inner
def _reduce(w, m, P, J, prune, merge, cap, ow, om, oP, L, remaining, group, dv, order, rw, rm, rP):
    """gaussian.reduce_mixture of the J components (w, m, P) into (rw, rm, rP), heaviest
    first, at most cap; ow/om/oP, L, remaining, group, dv (2, 6), order: scratch. Returns
    (count, ok)."""
    I0, I1, I2, N3, N6 = _SLOTS
    for j in range(J):
        remaining[j] = w[j] >= prune
        if remaining[j] and not _chol(P, j, L, j, N6):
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
        _copy_component(om, oP, order[r], rm, rP, r)
    return kept, True


@inner
def _kl_to_reference(m, P, j, ref, RF, logdiag_R, T, y, d):
    """stb_phd's D = KL(N(m_pre, P_pre) || N(ref, R)) of component j's position part
    (gaussian.gaussian_kl); RF[1] = L_R^-1 and logdiag_R = sum ln diag L_R, the constant
    reference covariance's factor; T, y, d scratch. Returns (D, ok)."""
    I0, I1, I2, N3, N6 = _SLOTS
    if not _chol(P, j, T, I0, N3):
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
    logdet = 2.0 * (logdiag_R - _logdiag3(T, I0))
    sAA = 0.0
    for i in range(3):
        for c in range(3):
            sAA += T[1, i, c] * T[1, i, c]
    return 0.5 * (((sAA + np.dot(y, y)) - 3) + logdet), True


@inner
def _compensation_covariance(R_t, resid, n, gamma, floor, C):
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
def _reweight(J, ref, R_t, gamma, w, m, P, S_inv, K, T, y, order, ow, om, oP):
    """stb_phd.agreement_reweight of the J components (w, m, P), in place."""
    for j in range(J):
        _, ok = _gain(P, j, R_t, S_inv, K, j, T)
        if not ok:
            return False
        for q in range(3):
            y[q] = ref[q] - m[j, q]
        w[j] = w[j] * np.exp(-0.5 * gamma * _quad3(y, S_inv, j))
    heaviest_first(w, J, order)
    for r in range(J):
        ow[r] = w[order[r]]
        _copy_component(m, P, order[r], om, oP, r)
    for r in range(J):
        w[r] = ow[r]
        _copy_component(om, oP, r, m, P, r)
    return True


@inner
def _compensate(J, ref, R_t, R_gain, gamma, m, P, S_inv, K, T, W, y, tP):
    """stb_phd.compensate: the gamma-weighted pseudo-measurement correction of the J
    components (m, P), in place; tP (>= 1, 6, 6) scratch."""
    I0, I1, I2, N3, N6 = _SLOTS
    g = (1.0 - gamma) / gamma
    for a in range(3):
        for c in range(3):
            R_gain[a, c] = g * R_t[a, c]
    for j in range(J):
        _, ok = _gain(P, j, R_gain, S_inv, K, j, T)
        if not ok:
            return False
        for q in range(3):
            y[q] = ref[q] - m[j, q]
        for a in range(6):
            acc = 0.0
            for q in range(3):
                acc += K[j, a, q] * y[q]
            m[j, a] = m[j, a] + acc
        _joseph(P, j, K, j, R_t, tP, I0, W)
        for a in range(6):
            for c in range(6):
                P[j, a, c] = tP[0, a, c]
    return True


@njit(cache=True, nogil=True)
def phd_streams(
    b0,
    b1,
    u,
    avail,
    obs,
    off,
    m0,
    P0,
    Q,
    Q_lost,
    ref0,
    k,
    est,
    n_est,
    est_cov,
    kl,
    fired,
    refs,
    status,
):
    """Trials b0 .. b1 - 1 of a batch, each its whole GM-PHD / STB-PHD stream (gm_phd.phd_step,
    stb_phd.stb_step, one step after the other; layout: the module docstring); status[b]
    NOT_PD where a covariance lost positive definiteness. Releases the GIL: phd_run runs
    slices of the batch on threads."""
    I0, I1, I2, N3, N6 = _SLOTS
    for b in range(b0, b1):
        N = avail.shape[1]
        m_max = 0
        for t in range(N):
            m_max = max(m_max, off[b, t + 1] - off[b, t])
        Jp = k.cap + 1
        Ju = Jp * (m_max + 1)
        w, m, P = np.empty(Jp), np.empty((Jp, 6)), np.empty((Jp, 6, 6))  # the posterior
        pw, pm, pP = np.empty(Jp), np.empty((Jp, 6)), np.empty((Jp, 6, 6))  # the prediction
        uw, um, uP = np.empty(Ju), np.empty((Ju, 6)), np.empty((Ju, 6, 6))  # the update
        ow, om, oP = np.empty(Ju), np.empty((Ju, 6)), np.empty((Ju, 6, 6))  # merging
        L = np.empty((Ju, 6, 6))
        remaining, group = np.empty(Ju, dtype=np.bool_), np.empty(Ju, dtype=np.bool_)
        order = np.empty(Ju, dtype=np.int64)
        S_inv, K, ld, Pu = (
            np.empty((Jp, 3, 3)),
            np.empty((Jp, 6, 3)),
            np.empty(Jp),
            np.empty((Jp, 6, 6)),
        )
        num = np.empty(Jp)
        T, W, dv = np.empty((3, 3, 3)), np.empty((3, 6, 6)), np.empty((2, 6))
        y, d, Bu = np.empty(3), np.empty(3), np.empty(6)
        last_u, anchor, ref, base = np.zeros(3), np.empty(6), np.empty(6), np.empty(6)
        R_t, R_gain, C = k.R.copy(), np.empty((3, 3)), np.empty((3, 3))
        resid = np.zeros((k.window, 3))
        n_res = 0
        # the prior, one component of weight 1 (GmPhd.init), and the reference's start
        J = 1
        w[0] = 1.0
        for a in range(6):
            m[0, a] = m0[b, a]
            anchor[a] = m0[b, a]
            ref[a] = ref0[b, a]
            for c in range(6):
                P[0, a, c] = P0[a, c]
        # the reference covariance's factor, constant (gaussian_kl recomputes it every step)
        RF = np.empty((3, 3, 3))
        for a in range(3):
            for c in range(3):
                RF[2, a, c] = k.R[a, c]
        _chol(RF, I2, RF, I0, N3)
        _tril_inv3(RF, I0, RF, I1)
        logdiag_R = _logdiag3(RF, I0)
        Kb = est.shape[2]
        for t in range(N):
            have_u = avail[b, t]
            if k.stb:  # the reference's base: the previous estimate (one_step) or its own state
                jb = np.argmax(w[:J]) if (k.one_step and J > 0) else -1
                for a in range(6):
                    base[a] = m[jb, a] if jb >= 0 else ref[a]
            # gm_phd.prediction_terms
            if have_u:
                for i in range(3):
                    last_u[i] = u[b, t, i]
            total = 0.0
            for j in range(J):
                total += w[j]
            if J > 0:
                for a in range(6):
                    anchor[a] = m[0, a]
            _control(last_u, k.b_pos, k.b_vel, Bu)
            for j in range(J):
                pw[j] = k.p_survival * w[j]
                _predict_one(m, P, j, Q if have_u else Q_lost, b, Bu, k.tau, pm, pP, j, W)
            Jp_t = J
            if k.birth_weight > 0 and total < k.extract:
                pw[Jp_t] = k.birth_weight
                for a in range(6):
                    pm[Jp_t, a] = anchor[a]
                    for c in range(6):
                        pP[Jp_t, a, c] = k.birth_cov[a, c]
                Jp_t += 1
            if have_u:
                R_lik = R_t if (k.stb and k.likelihood) else k.R
                Ju_t, ok = _phd_update(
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
            J, ok = _reduce(
                sw,
                sm,
                sP,
                n_src,
                k.prune,
                k.merge,
                k.cap,
                ow,
                om,
                oP,
                L,
                remaining,
                group,
                dv,
                order,
                w,
                m,
                P,
            )
            if not ok:
                status[b] = NOT_PD
                break
            if k.stb:
                # the reference F base + G u (u held over a lost step)
                for i in range(3):
                    ref[i] = (base[i] + k.tau * base[i + 3]) + k.g_pos * last_u[i]
                    ref[i + 3] = base[i + 3] + k.g_vel * last_u[i]
                    refs[b, t, i] = ref[i]
                if J > 0:
                    j = np.argmax(w[:J])
                    D, ok = _kl_to_reference(m, P, j, ref, RF, logdiag_R, T, y, d)
                    if not ok:
                        status[b] = NOT_PD
                        break
                    kl[b, t] = D
                    for q in range(3):
                        resid[n_res % k.window, q] = m[j, q] - ref[q]
                    n_res += 1
                    fire = have_u and k.gamma > 0 and D > k.kl_threshold
                    fired[b, t] = fire
                    if fire:
                        _compensation_covariance(
                            R_t, resid, min(n_res, k.window), k.gamma, k.floor, C
                        )
                        if k.reweight and not _reweight(
                            J, ref, R_t, k.gamma, w, m, P, S_inv, K, T, y, order, ow, om, oP
                        ):
                            status[b] = NOT_PD
                            break
                        if k.pseudo and not _compensate(
                            J, ref, R_t, R_gain, k.gamma, m, P, S_inv, K, T, W, y, pP
                        ):
                            status[b] = NOT_PD
                            break
            # gm_phd.write_estimate: components above the threshold, heaviest first
            n = 0
            for j in range(J):
                if w[j] > k.extract:
                    if n < Kb:
                        for q in range(3):
                            est[b, t, n, q] = m[j, q]
                    n += 1
            n_est[b, t] = n
            if n:
                for a in range(3):
                    for c in range(3):
                        est_cov[b, t, a, c] = P[0, a, c]


# --- single Gaussian: kf and starting_point -------------------------------------------------


class KfBatchKernel(NamedTuple):
    """The constants of a Kalman (update True) or dead-reckoning (update False) stream."""

    tau: float
    b_pos: float
    b_vel: float
    R: np.ndarray  # (3, 3)
    gate: float  # chi-square gate on the squared Mahalanobis distance
    update: bool


@njit(cache=True, nogil=True)
def kf_streams(
    b0,
    b1,
    u,
    avail,
    obs,
    off,
    m0,
    P0,
    Q,
    Q_lost,
    u_prev,
    k,
    est,
    n_est,
    est_cov,
    m_end,
    P_end,
    status,
):
    """Trials b0 .. b1 - 1 of a batch, each its Kalman stream (kalman.SingleGaussian.step):
    predict with the control (held over a lost step, Q_lost), then, if the F/T sample
    arrived, the update with the observation nearest in Mahalanobis distance inside the gate
    (Joseph form). Releases the GIL."""
    I0, I1, I2, N3, N6 = _SLOTS
    for b in range(b0, b1):
        N = avail.shape[1]
        m, P = np.empty((2, 6)), np.empty((2, 6, 6))  # slot 0 the state, slot 1 the new one
        for a in range(6):
            m[0, a] = m0[b, a]
            for c in range(6):
                P[0, a, c] = P0[a, c]
        last_u, Bu = u_prev[b].copy(), np.empty(6)
        S_inv, K, T, W, y = (
            np.empty((1, 3, 3)),
            np.empty((1, 6, 3)),
            np.empty((3, 3, 3)),
            np.empty((3, 6, 6)),
            np.empty(3),
        )
        for t in range(N):
            have_u = avail[b, t]
            if have_u:
                for i in range(3):
                    last_u[i] = u[b, t, i]
            _control(last_u, k.b_pos, k.b_vel, Bu)
            _predict_one(m, P, I0, Q if have_u else Q_lost, b, Bu, k.tau, m, P, I1, W)
            _copy_component(m, P, I1, m, P, I0)
            if have_u and k.update and off[b, t + 1] > off[b, t]:
                _, ok = _gain(P, I0, k.R, S_inv, K, I0, T)
                if not ok:
                    status[b] = NOT_PD
                    break
                best, ibest = np.inf, -1
                for i in range(off[b, t], off[b, t + 1]):
                    for q in range(3):
                        y[q] = obs[i, q] - m[0, q]
                    d2 = _quad3(y, S_inv, I0)
                    if d2 < best:
                        best, ibest = d2, i
                if best <= k.gate:
                    for q in range(3):
                        y[q] = obs[ibest, q] - m[0, q]
                    for a in range(6):
                        acc = 0.0
                        for q in range(3):
                            acc += K[0, a, q] * y[q]
                        m[1, a] = m[0, a] + acc
                    _joseph(P, I0, K, I0, k.R, P, I1, W)
                    _copy_component(m, P, I1, m, P, I0)
            for q in range(3):
                est[b, t, 0, q] = m[0, q]
                for c in range(3):
                    est_cov[b, t, q, c] = P[0, q, c]
            n_est[b, t] = 1
        for a in range(6):
            m_end[b, a] = m[0, a]
            for c in range(6):
                P_end[b, a, c] = P[0, a, c]


# --- drivers: allocate the outputs, run, refuse a lost positive definiteness -----------------


def stream_args(u, batch, m0, P0, Q, Q_lost) -> tuple:
    """The per-trial inputs every driver takes, contiguous as the kernels' signatures ask:
    u (B, N, 3), available (B, N), the flat observations and offsets, m0 (B, 6), P0, Q and
    Q_lost (B, 6, 6)."""
    c = np.ascontiguousarray
    B = u.shape[0]
    Q, Q_lost = (np.broadcast_to(x, (B, 6, 6)) for x in (Q, Q_lost))
    return c(u), c(batch.available), batch.obs, batch.off, c(m0), c(P0), c(Q), c(Q_lost)


def _outputs(B: int, N: int, slots: int) -> dict:
    return {
        "est": np.full((B, N, slots, 3), np.nan),
        "n_est": np.zeros((B, N), dtype=np.int64),
        "est_cov": np.full((B, N, 3, 3), np.nan),
    }


def _check(status: np.ndarray) -> None:
    if status.any():
        # what the generic kernels raise (gaussian._chol)
        raise np.linalg.LinAlgError("matrix is not positive definite")


def phd_run(k: PhdBatchKernel, u, avail, obs, off, m0, P0, Q, Q_lost, ref0, slots: int) -> dict:
    """phd_streams over B trials with `slots` estimate slots per step; a trial that extracts
    more estimates than that at some step is run again with k.cap slots (the same numbers).
    Returns est, n_est, est_cov, kl, fired, refs as the module docstring says."""
    B, N = avail.shape
    out = _outputs(B, N, slots)
    out.update(
        kl=np.full((B, N), np.nan),
        fired=np.zeros((B, N), dtype=np.bool_),
        refs=np.full((B, N, 3), np.nan),
    )
    status = np.zeros(B, dtype=np.int64)
    args = (u, avail, obs, off, m0, P0, Q, Q_lost, ref0, k)
    on_threads(
        phd_streams,
        B,
        *args,
        out["est"],
        out["n_est"],
        out["est_cov"],
        out["kl"],
        out["fired"],
        out["refs"],
        status,
    )
    _check(status)
    over = np.flatnonzero((out["n_est"] > slots).any(axis=1))
    if over.size:
        again = phd_run(
            k,
            *(a[over] for a in (u, avail)),
            obs,
            off[over],
            m0[over],
            P0,
            Q[over],
            Q_lost[over],
            ref0[over],
            k.cap,
        )
        est = np.full((B, N, k.cap, 3), np.nan)
        est[:, :, :slots] = out["est"]
        est[over] = again["est"]
        out["est"] = est
    return out


def kf_run(k: KfBatchKernel, u, avail, obs, off, m0, P0, Q, Q_lost, u_prev) -> dict:
    """kf_streams over B trials (one estimate per step), the control held before the first
    sample u_prev (B, 3). Returns est, n_est, est_cov and the final state m_end (B, 6),
    P_end (B, 6, 6)."""
    B, N = avail.shape
    out = _outputs(B, N, 1)
    out.update(m_end=np.empty((B, 6)), P_end=np.empty((B, 6, 6)))
    status = np.zeros(B, dtype=np.int64)
    on_threads(
        kf_streams,
        B,
        u,
        avail,
        obs,
        off,
        m0,
        P0,
        Q,
        Q_lost,
        u_prev,
        k,
        out["est"],
        out["n_est"],
        out["est_cov"],
        out["m_end"],
        out["P_end"],
        status,
    )
    _check(status)
    return out
