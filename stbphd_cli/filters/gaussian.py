"""Gaussian algebra, written once and reused by every Gaussian filter.

All functions are pure and work on stacks of J Gaussians: means (J, n), covariances
(J, n, n). Equations follow the standard Kalman filter (e.g. Bar-Shalom, Li & Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, 2001, ch. 5) and the GM-PHD
filter of Vo & Ma, IEEE TSP 54(11), 2006. The kernels are compiled with numba (cached on
disk): with 3x3 and 6x6 matrices numpy's per-call overhead, not arithmetic, would dominate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class GaussianMixture:
    """An (unnormalised) Gaussian mixture / PHD intensity: sum_j w_j N(x; m_j, P_j).

    weights (J,), means (J, n), covs (J, n, n).
    """

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray

    @property
    def size(self) -> int:
        return int(self.weights.shape[0])


# Small dense products as loops: numba's `@` calls BLAS, whose per-call overhead is larger
# than the arithmetic of a 3x3 or 6x6 product (measured: ~0.5 us a call against ~0.05 us).
@njit(cache=True)
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B for A (n, k), B (k, p)."""
    n, k, p = A.shape[0], A.shape[1], B.shape[1]
    out = np.zeros((n, p))
    for i in range(n):
        for q in range(k):
            a = A[i, q]
            for j in range(p):
                out[i, j] += a * B[q, j]
    return out


@njit(cache=True)
def mm_t(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B.T for A (n, k), B (p, k)."""
    n, k, p = A.shape[0], A.shape[1], B.shape[0]
    out = np.empty((n, p))
    for i in range(n):
        for j in range(p):
            acc = 0.0
            for q in range(k):
                acc += A[i, q] * B[j, q]
            out[i, j] = acc
    return out


@njit(cache=True)
def mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A @ x for A (n, k), x (k,)."""
    n, k = A.shape
    out = np.empty(n)
    for i in range(n):
        acc = 0.0
        for q in range(k):
            acc += A[i, q] * x[q]
        out[i] = acc
    return out


@njit(cache=True)
def quad(x: np.ndarray, A: np.ndarray) -> float:
    """x^T A x for x (n,), A (n, n)."""
    n = x.shape[0]
    acc = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += A[i, j] * x[j]
        acc += x[i] * row
    return acc


@njit(cache=True)
def _chol(A: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor L (A = L L^T) of a small SPD matrix. Hand-written: LAPACK's
    call overhead is larger than the arithmetic for n <= 6."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if acc <= 0.0:
                    raise np.linalg.LinAlgError("matrix is not positive definite")
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    return L


@njit(cache=True)
def _tril_inv(L: np.ndarray) -> np.ndarray:
    """Inverse of a lower-triangular matrix by forward substitution."""
    n = L.shape[0]
    X = np.zeros((n, n))
    for c in range(n):
        X[c, c] = 1.0 / L[c, c]
        for i in range(c + 1, n):
            acc = 0.0
            for k in range(c, i):
                acc -= L[i, k] * X[k, c]
            X[i, c] = acc / L[i, i]
    return X


@njit(cache=True)
def spd_inv(A: np.ndarray) -> tuple[np.ndarray, float]:
    """A^-1 and ln det A of a small SPD matrix, via A = L L^T: A^-1 = L^-T L^-1."""
    L = _chol(A)
    Li = _tril_inv(L)
    inv = mm(Li.T, Li)
    return 0.5 * (inv + inv.T), 2.0 * np.sum(np.log(np.diag(L)))


@njit(cache=True)
def kf_predict(
    m: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray, Bu: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman prediction with a control term, per component j:

    m_j' = F m_j + B u
    P_j' = F P_j F^T + Q      (upper triangle computed and mirrored: exactly symmetric)
    m (J, n), P (J, n, n), F (n, n), Q (n, n), Bu (n,).
    """
    J, n = m.shape
    m_pred = np.empty_like(m)
    P_pred = np.empty_like(P)
    for j in range(J):
        m_pred[j] = mv(F, m[j]) + Bu
        FP = mm(F, P[j])
        for a in range(n):
            for c in range(a, n):
                acc = Q[a, c]
                for q in range(n):
                    acc += FP[a, q] * F[c, q]
                P_pred[j, a, c] = acc
                P_pred[j, c, a] = acc
    return m_pred, P_pred


@njit(cache=True)
def joseph(P: np.ndarray, K: np.ndarray, H: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Joseph-form covariance update, valid for any gain K_j (Bucy & Joseph 1968):

    P_j+ = (I - K_j H) P_j (I - K_j H)^T + K_j R K_j^T
    P (J, n, n), K (J, n, d), H (d, n), R (d, d). The upper triangle is computed and
    mirrored, so the result is exactly symmetric.
    """
    J, n, d = P.shape[0], P.shape[1], H.shape[0]
    out = np.empty_like(P)
    for j in range(J):
        A = -mm(K[j], H)
        for a in range(n):
            A[a, a] += 1.0
        AP = mm(A, P[j])
        KR = mm(K[j], R)
        for a in range(n):
            for c in range(a, n):
                acc = 0.0
                for q in range(n):
                    acc += AP[a, q] * A[c, q]
                for q in range(d):
                    acc += KR[a, q] * K[j, c, q]
                out[j, a, c] = acc
                out[j, c, a] = acc
    return out


@njit(cache=True)
def gain_terms(m, P, H, R):
    """The measurement-independent Kalman terms of J components, compiled: for m (J, n),
    P (J, n, n), H (d, n), R (d, d) returns z_pred = H m (J, d), S = H P H^T + R (J, d, d),
    S^-1 (J, d, d), ln det S (J,) and the gain K = P H^T S^-1 (J, n, d)."""
    J, d = m.shape[0], H.shape[0]
    z_pred = np.empty((J, d))
    S = np.empty((J, d, d))
    S_inv = np.empty((J, d, d))
    log_det = np.empty(J)
    K = np.empty((J, m.shape[1], d))
    for j in range(J):
        z_pred[j] = mv(H, m[j])
        PHt = mm_t(P[j], H)
        Sj = mm(H, PHt) + R
        Sj = 0.5 * (Sj + Sj.T)
        S[j] = Sj
        S_inv[j], log_det[j] = spd_inv(Sj)
        K[j] = mm(PHt, S_inv[j])
    return z_pred, S, S_inv, log_det, K


class UpdateTerms(NamedTuple):
    """The measurement-independent parts of a Kalman update of J components.

    z_pred (J, d) = H m; S (J, d, d) = H P H^T + R; S_inv (J, d, d); log_det_S (J,);
    K (J, n, d) = P H^T S^-1; P_upd (J, n, n) Joseph form.
    """

    z_pred: np.ndarray
    S: np.ndarray
    S_inv: np.ndarray
    log_det_S: np.ndarray
    K: np.ndarray
    P_upd: np.ndarray


def kf_update_terms(m: np.ndarray, P: np.ndarray, H: np.ndarray, R: np.ndarray) -> UpdateTerms:
    """Gain and updated covariance, shared by every measurement:

    S = H P H^T + R
    K = P H^T S^-1
    P+ = (I - K H) P (I - K H)^T + K R K^T   (Joseph: stays symmetric PSD)
    """
    z_pred, S, S_inv, log_det, K = gain_terms(m, P, H, R)
    return UpdateTerms(z_pred, S, S_inv, log_det, K, joseph(P, K, H, R))


@njit(cache=True)
def updated_means(m: np.ndarray, K: np.ndarray, z_pred: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """m_j|z = m_j + K_j (z - H m_j) for every measurement z (M, d): (M, J, n)."""
    M, J, n = Z.shape[0], m.shape[0], m.shape[1]
    out = np.empty((M, J, n))
    for i in range(M):
        for j in range(J):
            out[i, j] = m[j] + mv(K[j], Z[i] - z_pred[j])
    return out


def kf_update(
    m: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Single-measurement Kalman update of every component: m+ = m + K (z - H m), Joseph P+."""
    t = kf_update_terms(m, P, H, R)
    return updated_means(m, t.K, t.z_pred, z[None, :])[0], t.P_upd


@njit(cache=True)
def _log_likelihoods(Z, z_pred, S_inv, log_det_S):
    M, J, d = Z.shape[0], z_pred.shape[0], Z.shape[1]
    out = np.empty((M, J))
    for i in range(M):
        for j in range(J):
            y = Z[i] - z_pred[j]
            out[i, j] = -0.5 * (quad(y, S_inv[j]) + log_det_S[j] + d * LOG_2PI)
    return out


def log_likelihoods(Z: np.ndarray, terms: UpdateTerms) -> np.ndarray:
    """log N(z_i; H m_j, S_j) for every measurement i and component j: Z (M, d) -> (M, J)."""
    return _log_likelihoods(Z, terms.z_pred, terms.S_inv, terms.log_det_S)


@njit(cache=True)
def gaussian_kl(m0: np.ndarray, P0: np.ndarray, m1: np.ndarray, P1: np.ndarray) -> float:
    """Closed-form KL( N(m0, P0) || N(m1, P1) ) in nats (paper Section 3.2, D_KL):

    D = 1/2 [ tr(P1^-1 P0) + (m1 - m0)^T P1^-1 (m1 - m0) - k + ln(det P1 / det P0) ]
    m0, m1 (k,); P0, P1 (k, k), both symmetric positive definite.
    """
    k = m0.shape[0]
    L1 = _chol(P1)
    L0 = _chol(P0)
    L1i = _tril_inv(L1)
    A = mm(L1i, L0)  # tr(P1^-1 P0) = |L1^-1 L0|_F^2
    y = mv(L1i, m1 - m0)
    logdet = 2.0 * (np.sum(np.log(np.diag(L1))) - np.sum(np.log(np.diag(L0))))
    yy = 0.0  # y . y term by term (BLAS ddot's order for a few terms; no BLAS call)
    for i in range(k):
        yy += y[i] * y[i]
    return 0.5 * (np.sum(A * A) + yy - k + logdet)


@njit(cache=True)
def mahalanobis2_chol(L: np.ndarray, x: np.ndarray) -> float:
    """x^T P^-1 x for P = L L^T: |L^-1 x|^2 by forward substitution (no inverse formed)."""
    n = x.shape[0]
    y = np.empty(n)
    acc = 0.0
    for i in range(n):
        r = x[i]
        for k in range(i):
            r -= L[i, k] * y[k]
        y[i] = r / L[i, i]
        acc += y[i] * y[i]
    return acc


@njit(cache=True)
def heaviest_first(w, n, order):
    """order[:n] = the indices of w[:n] by decreasing weight, ties in index order: a stable
    insertion sort (the order numba's np.argsort(-w) gives below 16 elements, and its
    mergesort always), allocation-free and quick to compile."""
    for i in range(n):
        order[i] = i
    for i in range(1, n):
        r = order[i]
        v = w[r]
        j = i
        while j > 0 and v > w[order[j - 1]]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = r


@njit(cache=True)
def reduce_mixture(w, m, P, prune, merge, cap):
    """The compiled kernel of prune_merge_cap (Vo & Ma 2006, Table II) on the arrays of a
    mixture: w (J,), m (J, n), P (J, n, n) -> (w, m, P) reduced, heaviest first."""
    J, n = m.shape
    remaining = w >= prune
    L = np.empty_like(P)
    for j in range(J):
        if remaining[j]:
            L[j] = _chol(P[j])
    out_w = np.empty(J)
    out_m = np.zeros((J, n))
    out_P = np.zeros((J, n, n))
    group = np.zeros(J, dtype=np.bool_)
    dm = np.empty(n)
    k = 0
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
                for a in range(n):
                    dm[a] = m[i, a] - m[jbest, a]
                if mahalanobis2_chol(L[i], dm) <= merge:
                    group[i] = True
                    w_sum += w[i]
                    for a in range(n):
                        out_m[k, a] += w[i] * m[i, a]
        for a in range(n):
            out_m[k, a] /= w_sum
        for i in range(J):
            if group[i]:
                remaining[i] = False
                for a in range(n):
                    dm[a] = m[i, a] - out_m[k, a]
                for a in range(n):
                    for c in range(n):
                        out_P[k, a, c] += w[i] * (P[i, a, c] + dm[a] * dm[c])
        out_w[k] = w_sum
        for a in range(n):
            for c in range(a, n):
                v = 0.5 * (out_P[k, a, c] + out_P[k, c, a]) / w_sum
                out_P[k, a, c] = v
                out_P[k, c, a] = v
        k += 1
    order = np.empty(k, dtype=np.int64)
    heaviest_first(out_w, k, order)
    order = order[:cap]
    return out_w[order], out_m[order], out_P[order]


def prune_merge_cap(gm: GaussianMixture, prune: float, merge: float, cap: int) -> GaussianMixture:
    """Mixture reduction of Vo & Ma (2006), Table II.

    Drop components with w < prune; then repeatedly take the heaviest remaining component
    j and merge every i with (m_i - m_j)^T P_i^-1 (m_i - m_j) <= merge into one moment-matched
    Gaussian:  w = sum w_i,  m = sum w_i m_i / w,  P = sum w_i (P_i + (m - m_i)(m - m_i)^T) / w.
    Keep at most `cap` components, heaviest first.
    """
    return GaussianMixture(*reduce_mixture(gm.weights, gm.means, gm.covs, prune, merge, cap))


@njit(cache=True)
def gm_phd_predict(w, m, P, F, Q, Bu, p_s, w_b, m_b, P_b):
    """GM-PHD prediction (Vo & Ma 2006, eq. 20-22): survivors p_S w_j N(F m_j + B u,
    F P_j F^T + Q), followed by the birth components (w_b, m_b, P_b). Returns (w, m, P)."""
    m_s, P_s = kf_predict(m, P, F, Q, Bu)
    return (np.concatenate((p_s * w, w_b)), np.concatenate((m_s, m_b)), np.concatenate((P_s, P_b)))


@njit(cache=True)
def gm_phd_update(w, m, P, Z, H, R, p_d, kappa):
    """GM-PHD update (Vo & Ma 2006, eq. 23-26) with observation set Z (M, d):

    missed:    (1 - p_D) w_j N(m_j, P_j)
    detected:  p_D w_j q_j(z) / (kappa + p_D sum_i w_i q_i(z))  N(m_j|z, P_j+),
               q_j(z) = N(z; H m_j, S_j)
    Returns (w, m, P) with the J missed components first, then M x J detected ones."""
    J, n = m.shape
    M = Z.shape[0]
    z_pred, S, S_inv, log_det, K = gain_terms(m, P, H, R)
    P_upd = joseph(P, K, H, R)
    ll = _log_likelihoods(Z, z_pred, S_inv, log_det)
    w_out = np.empty(J * (M + 1))
    m_out = np.empty((J * (M + 1), n))
    P_out = np.empty((J * (M + 1), n, n))
    w_out[:J] = (1.0 - p_d) * w
    m_out[:J] = m
    P_out[:J] = P
    m_det = updated_means(m, K, z_pred, Z)
    for i in range(M):
        num = p_d * w * np.exp(ll[i])
        den = kappa + num.sum()
        a = J * (i + 1)
        w_out[a : a + J] = num / den if den > 0 else 0.0 * num
        m_out[a : a + J] = m_det[i]
        P_out[a : a + J] = P_upd
    return w_out, m_out, P_out


def trajectory_predict(
    m: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray, Bu: np.ndarray, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """Prediction of a Gaussian over a trajectory window [x_{k-l+1}, ..., x_k] (l n,)
    (Garcia-Fernandez et al. 2020): append x_{k+1} = F x_k + B u + w, i.e.

        m' = [m; F m_k + B u],   P' = [[P, P_{:,k} F^T], [F P_{k,:}, F P_kk F^T + Q]],

    then marginalise the oldest state if the window would exceed `window` states. The new
    state is kf_predict's and the new column mm_t's (the compiled loops, not BLAS, whose
    rounding depends on the CPU), the lower block its mirror: P' is exactly symmetric."""
    n = F.shape[0]
    m_k, P_k = kf_predict(m[None, -n:].copy(), np.ascontiguousarray(P[None, -n:, -n:]), F, Q, Bu)
    col = mm_t(np.ascontiguousarray(P[:, -n:]), F)
    m_new = np.concatenate([m, m_k[0]])
    P_new = np.block([[P, col], [col.T, P_k[0]]])
    if m_new.size > window * n:
        m_new, P_new = m_new[n:], P_new[n:, n:]
    return m_new, np.ascontiguousarray(P_new)


def last_state_selector(H: np.ndarray, length: int) -> np.ndarray:
    """H_traj = [0 ... 0 H]: observe the last of `length` states (d, length n)."""
    d, n = H.shape
    out = np.zeros((d, length * n))
    out[:, -n:] = H
    return out


def logsumexp(a, axis: int | None = None):
    """log sum exp(a) over `axis` (scipy.special.logsumexp, imported at first use: scipy's
    import is ~0.1 s of every run's start-up, and only the Python reference filters use it)."""
    from scipy.special import logsumexp as lse

    return lse(a, axis=axis)
