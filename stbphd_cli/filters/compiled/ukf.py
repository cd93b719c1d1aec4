"""The unscented Kalman filter (`ukf`) as a compiled kernel over a chunk of trials (the
contract of compiled/__init__.py): filterpy's UKF arithmetic (Julier & Uhlmann 2004; Van der
Merwe's scaled sigma points, filterpy.kalman.MerweScaledSigmaPoints and
unscented_transform) on the CoG model's f(x) = F x + B u and h(x) = H x.

Per step (kalman.Ukf.reference_step, the filterpy oracle), n = 6, lambda = alpha^2 (n +
kappa) - n:
    sigma points  X_0 = m, X_i = m + L_i, X_{n+i} = m - L_i  (L_i column i of the lower
                  Cholesky factor of (n + lambda) P, i.e. row i of scipy's upper one)
    weights       Wm_0 = lambda / (n + lambda), Wc_0 = Wm_0 + 1 - alpha^2 + beta,
                  Wm_i = Wc_i = 1 / (2 (n + lambda))   (given in UkfConstants, filterpy's own)
    predict       Y_i = F X_i + B u (u held over a lost step),  m = sum Wm_i Y_i,
                  P = sum Wc_i (Y_i - m)(Y_i - m)^T + Q   (Q_lost on a lost step)
    update        sigma points of the prediction, Z_i = H X_i, z = sum Wm_i Z_i,
                  S = sum Wc_i (Z_i - z)(Z_i - z)^T + R, the observation nearest to z in
                  Mahalanobis distance under S inside the chi-square gate (none: no update),
                  P_xz = sum Wc_i (X_i - m)(Z_i - z)^T, K = P_xz S^-1,
                  m + K (z_obs - z),  P - K S K^T (symmetrised).
The weights are ~1/alpha^2 (1e6 at the default alpha = 1e-3) and cancel, so the sums above
round at ~1e6 eps of the state's magnitude: this kernel and filterpy add in different orders
and agree to that rounding, not bit for bit (tests/test_compiled_ukf.py derives the bound).

State per trial: KfState (compiled/kf.py), the Gaussian N(m, P) and the held control.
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
    process_noise,
    quad3,
    tril_inv3,
)
from stbphd_cli.filters.compiled.kf import KfState, kf_state
from stbphd_cli.jit import inner, thread_clock

UkfState = KfState  # the Gaussian N(m, P) and the held control, as the Kalman filter's
ukf_state = kf_state


class UkfConstants(NamedTuple):
    """The constants of a UKF stream (kalman.Ukf)."""

    kinematic: bool
    R: np.ndarray  # (3, 3)
    gate: float  # chi-square gate on the squared Mahalanobis distance
    Wm: np.ndarray  # (2 n + 1,) filterpy's mean weights
    Wc: np.ndarray  # (2 n + 1,) filterpy's covariance weights
    scale: float  # n + lambda: the sigma points spread sqrt((n + lambda) P)


@inner
def sigma_points(m, P, j, scale, X, L):
    """MerweScaledSigmaPoints.sigma_points of N(m[j], P[j]) into X (13, 6): X_0 = m,
    X_{1+i} = m + L_i, X_{7+i} = m - L_i, L the lower Cholesky factor of scale P[j]; L (2, 6,
    6) scratch. False if scale P[j] is not positive definite (where scipy's cholesky
    raises)."""
    I0, I1, I2, N3, N6 = SLOTS
    for a in range(6):
        for c in range(6):
            L[0, a, c] = scale * P[j, a, c]
    if not chol(L, I0, L, I1, N6):
        return False
    for a in range(6):
        X[0, a] = m[j, a]
        for i in range(6):
            X[1 + i, a] = m[j, a] + L[1, a, i]
            X[7 + i, a] = m[j, a] - L[1, a, i]
    return True


@inner
def unscented_transform(X, d, Wm, Wc, noise, x, Y, P, jo):
    """filterpy's unscented_transform of the sigma points X[:, :d]: x = sum_i Wm_i X_i,
    P[jo, :d, :d] = sum_i Wc_i (X_i - x)(X_i - x)^T + noise (upper triangle, mirrored); Y
    (13, >= d) scratch: the residuals."""
    ns = X.shape[0]
    for a in range(d):
        acc = 0.0
        for i in range(ns):
            acc += Wm[i] * X[i, a]
        x[a] = acc
    for i in range(ns):
        for a in range(d):
            Y[i, a] = X[i, a] - x[a]
    for a in range(d):
        for c in range(a, d):
            acc = 0.0
            for i in range(ns):
                acc += Y[i, a] * (Wc[i] * Y[i, c])
            v = acc + noise[a, c]
            P[jo, a, c] = v
            P[jo, c, a] = v


@inner
def spd_inverse3(S, j, T, S_inv, jo):
    """S_inv[jo] = S[j]^-1 = L^-T L^-1 (symmetrised) of a 3x3 SPD S[j]; T (3, 3, 3) scratch.
    False if S[j] is not positive definite."""
    I0, I1, I2, N3, N6 = SLOTS
    if not chol(S, j, T, I0, N3):
        return False
    tril_inv3(T, I0, T, I1)
    for i in range(3):
        for c in range(i, 3):
            acc = 0.0
            for q in range(3):
                acc += T[1, q, i] * T[1, q, c]
            S_inv[jo, i, c] = acc
            S_inv[jo, c, i] = acc
    return True


@inner
def mul63(A, ja, B, jb, C, jc):
    """C[jc] = A[ja] B[jb] for A[ja] (6, 3), B[jb] (3, 3)."""
    for a in range(6):
        for c in range(3):
            acc = 0.0
            for q in range(3):
                acc += A[ja, a, q] * B[jb, q, c]
            C[jc, a, c] = acc


@inner
def ukf_update(m, P, k, obs, Z0, Z1, X, Y, L, S, S_inv, T, zp, y, G):
    """The unscented update of N(m[0], P[0]) with the observation of obs[Z0:Z1] nearest in
    Mahalanobis distance under S, if inside the gate, into slot 0 (slot 1 scratch); G (3, 6,
    3) scratch (P_xz, K, K S). Returns False if a covariance is not positive definite."""
    I0, I1, I2, N3, N6 = SLOTS
    if not sigma_points(m, P, I0, k.scale, X, L):
        return False
    unscented_transform(X, 3, k.Wm, k.Wc, k.R, zp, Y, S, I0)
    if not spd_inverse3(S, I0, T, S_inv, I0):
        return False
    best, ibest = np.inf, -1
    for i in range(Z0, Z1):
        for q in range(3):
            y[q] = obs[i, q] - zp[q]
        d2 = quad3(y, S_inv, I0)
        if d2 < best:
            best, ibest = d2, i
    if not best <= k.gate:
        return True
    for a in range(6):  # P_xz, Y holding Z_i - z
        for c in range(3):
            acc = 0.0
            for i in range(X.shape[0]):
                acc += (k.Wc[i] * (X[i, a] - m[0, a])) * Y[i, c]
            G[0, a, c] = acc
    mul63(G, I0, S_inv, I0, G, I1)  # K = P_xz S^-1
    mul63(G, I1, S, I0, G, I2)  # K S
    for q in range(3):
        y[q] = obs[ibest, q] - zp[q]
    for a in range(6):
        acc = 0.0
        for q in range(3):
            acc += G[1, a, q] * y[q]
        m[1, a] = m[0, a] + acc
        for c in range(6):  # K S K^T into P[1], then P - K S K^T symmetrised
            acc = 0.0
            for q in range(3):
                acc += G[2, a, q] * G[1, c, q]
            P[1, a, c] = acc
    for a in range(6):
        for c in range(a, 6):
            v = 0.5 * ((P[0, a, c] - P[1, a, c]) + (P[0, c, a] - P[1, c, a]))
            P[0, a, c] = v
            P[0, c, a] = v
        m[0, a] = m[1, a]
    return True


@njit(cache=True, nogil=True)
def ukf_advance(b0, b1, tau, st, inp, k, out):
    """Trials b0 .. b1 - 1 through the T steps of `inp` from their state `st` (UkfState,
    updated in place), step t's outputs into row t of `out` (one estimate a step). Releases
    the GIL."""
    I0, I1, I2, N3, N6 = SLOTS
    b_pos, b_vel, g_pos, g_vel = cog_structure(tau, k.kinematic)
    ns = k.Wm.shape[0]
    for b in range(b0, b1):
        if st.status[b]:
            continue
        t_start = thread_clock()  # the trial's own CPU time (out.seconds)
        m, P = np.empty((2, 6)), np.empty((2, 6, 6))  # slot 0 the state, slot 1 scratch
        copy_component(st.m, st.P, b, m, P, I0)
        last_u, Bu = st.last_u[b], np.empty(6)
        X, Xf, Y = np.empty((ns, 6)), np.empty((ns, 6)), np.empty((ns, 6))
        L, S, S_inv = np.empty((2, 6, 6)), np.empty((1, 3, 3)), np.empty((1, 3, 3))
        T, G = np.empty((3, 3, 3)), np.empty((3, 6, 3))
        zp, y = np.empty(3), np.empty(3)
        Q = np.empty((2, 6, 6))  # Q, Q_lost
        process_noise(inp.noise[b, 0], inp.noise[b, 1], g_pos, g_vel, Q[0], Q[1])
        for t in range(inp.avail.shape[1]):
            have_u = inp.avail[b, t]
            if have_u:
                for i in range(3):
                    last_u[i] = inp.u[b, t, i]
            control(last_u, b_pos, b_vel, Bu)
            if not sigma_points(m, P, I0, k.scale, X, L):
                st.status[b] = NOT_PD
                break
            for i in range(ns):  # f(X_i) = F X_i + B u
                for a in range(3):
                    Xf[i, a] = (X[i, a] + tau * X[i, a + 3]) + Bu[a]
                    Xf[i, a + 3] = X[i, a + 3] + Bu[a + 3]
            unscented_transform(Xf, 6, k.Wm, k.Wc, Q[0] if have_u else Q[1], m[0], Y, P, I0)
            Z0, Z1 = inp.off[b, t], inp.off[b, t + 1]
            if have_u and Z1 > Z0:
                if not ukf_update(m, P, k, inp.obs, Z0, Z1, X, Y, L, S, S_inv, T, zp, y, G):
                    st.status[b] = NOT_PD
                    break
            for a in range(3):
                out.est[b, t, 0, a] = m[0, a]
                for c in range(3):
                    out.est_cov[b, t, a, c] = P[0, a, c]
            out.n_est[b, t] = 1
        copy_component(m, P, I0, st.m, st.P, b)
        out.seconds[b] = thread_clock() - t_start
