"""Small dense algebra of the compiled filter kernels, written for the CoG model's structure
(F = [[I, tau I], [0, I]], H = [I 0], B = [[b_pos I], [b_vel I]]): the products skip the
structural zeros but keep every rounding in the order the generic loops of gaussian.py do it,
so a kernel built from these gives the generic kernels' numbers bit for bit (tested).

Every matrix buffer is a stack (J, n, n) and the helpers take (buffer, index) rather than a
view: a view costs numba a reference count pair, which at this size is as much as the
arithmetic (measured ~10 ns a call); plain arrays rather than tuples keep compilation short.
For the same reason the helpers are inlined into the kernels that call them (jit.inlined):
a call left the pair for each array argument.
"""

from __future__ import annotations

import numpy as np

from stbphd_cli.jit import inlined

# Constant slot indices and sizes as int64 values: a literal argument would make numba
# compile the callee once more for that literal.
SLOTS = (np.int64(0), np.int64(1), np.int64(2), np.int64(3), np.int64(6))

NOT_PD = 1  # status: a covariance lost positive definiteness (the generic chol raises)


@inlined
def chol(A, ja, L, jl, n):
    """L[jl] = lower Cholesky factor of A[ja, :n, :n] (gaussian.chol); False if A is not
    positive definite (where gaussian.chol raises)."""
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


@inlined
def first_max(w, n):
    """np.argmax(w[:n]) for n >= 1: the first of the largest, or the first NaN (numpy's
    rule), without the view and the library call's reference counts (one step calls it up
    to three times)."""
    best = 0
    for j in range(1, n):
        if np.isnan(w[best]):
            break
        if w[j] > w[best] or np.isnan(w[j]):
            best = j
    return best


@inlined
def tril_inv3(L, jl, X, jx):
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


@inlined
def logdiag3(L, jl):
    """sum_i ln L_ii, summed as np.sum(np.log(np.diag(L))) sums."""
    acc = 0.0
    for i in range(3):
        acc += np.log(L[jl, i, i])
    return acc


@inlined
def gain(P, j, R, S_inv, K, jo, T):
    """gaussian.gain_terms of component P[j] with H = [I 0] and observation covariance R
    (3, 3): S = sym(P_pos + R), S^-1 = L^-T L^-1 into S_inv[jo], K = P H^T S^-1 into K[jo]
    (6, 3); T (3, 3, 3) scratch. Returns (ln det S, ok)."""
    I0, I1, I2, N3, N6 = SLOTS
    for i in range(3):
        for c in range(3):
            T[0, i, c] = 0.5 * ((P[j, i, c] + R[i, c]) + (P[j, c, i] + R[c, i]))
    if not chol(T, I0, T, I1, N3):
        return 0.0, False
    tril_inv3(T, I1, T, I2)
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
    return 2.0 * logdiag3(T, I1), True


@inlined
def joseph(P, j, K, jk, R, out, jo, W):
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


@inlined
def quad3(y, S_inv, j):
    """y^T S_inv[j] y (gaussian.quad)."""
    acc = 0.0
    for i in range(3):
        row = 0.0
        for c in range(3):
            row += S_inv[j, i, c] * y[c]
        acc += y[i] * row
    return acc


@inlined
def predict_one(m, P, j, Q, iq, Bu, tau, om, oP, jo, W):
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


@inlined
def control(u, b_pos, b_vel, Bu):
    """B u for B = [[b_pos I], [b_vel I]] (gaussian.mv)."""
    for i in range(3):
        Bu[i] = b_pos * u[i]
        Bu[i + 3] = b_vel * u[i]


@inlined
def copy_component(m, P, j, om, oP, jo):
    """om[jo], oP[jo] = m[j], P[j]."""
    for a in range(6):
        om[jo, a] = m[j, a]
        for c in range(6):
            oP[jo, a, c] = P[j, a, c]


@inlined
def cog_structure(tau, kinematic):
    """(b_pos, b_vel, g_pos, g_vel) of the CoG model for a step tau (filters/model.py):
    G = [[tau^2 / 2 I], [tau I]], B = G (force-driven) or 0 (kinematic)."""
    g_pos = 0.5 * tau**2
    g_vel = tau
    if kinematic:
        return 0.0, 0.0, g_pos, g_vel
    return g_pos, g_vel, g_pos, g_vel


@inlined
def process_noise(q, q_miss, g_pos, g_vel, Q, Q_lost):
    """Q = q G G^T and Q_lost = Q + q_miss G G^T (6, 6) for G = [[g_pos I], [g_vel I]]: the
    model's white-acceleration noise (filters/model.py; q = sigma_F^2 / M^2 + sigma_a^2, or
    sigma_k^2 for a kinematic model) and a lost step's inflation (q_miss = sigma_miss^2),
    each entry rounded as numpy's q * (G @ G.T) rounds it."""
    for a in range(6):
        for c in range(6):
            Q[a, c] = 0.0
            Q_lost[a, c] = 0.0
    for i in range(3):
        pp, pv, vv = g_pos * g_pos, g_pos * g_vel, g_vel * g_vel
        for a, c, gg in ((i, i, pp), (i, i + 3, pv), (i + 3, i, pv), (i + 3, i + 3, vv)):
            Q[a, c] = q * gg
            Q_lost[a, c] = Q[a, c] + q_miss * gg
