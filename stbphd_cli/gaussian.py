"""Gaussian algebra, written once and reused by every Gaussian filter.

All functions are pure and work on stacks of J Gaussians: means (J, n), covariances
(J, n, n). Equations follow the standard Kalman filter (e.g. Bar-Shalom, Li & Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, 2001, ch. 5) and the GM-PHD
filter of Vo & Ma, IEEE TSP 54(11), 2006.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


def symmetrize(P: np.ndarray) -> np.ndarray:
    """(P + P^T) / 2 over the last two axes: removes rounding asymmetry."""
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def kf_predict(
    m: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray, Bu: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman prediction with a control term.

    m' = F m + B u                (m: (J, n), Bu: (n,))
    P' = F P F^T + Q              (P: (J, n, n))
    """
    m_pred = m @ F.T
    if Bu is not None:
        m_pred = m_pred + Bu
    P_pred = F @ P @ F.T + Q
    return m_pred, symmetrize(P_pred)


@dataclass(frozen=True)
class UpdateTerms:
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
    """Gain and updated covariance (Joseph form), shared by every measurement.

    S = H P H^T + R
    K = P H^T S^-1
    P+ = (I - K H) P (I - K H)^T + K R K^T   (Joseph: stays symmetric PSD for any gain)
    """
    PHt = P @ H.T  # (J, n, d)
    S = symmetrize(H @ PHt + R)
    S_inv = symmetrize(np.linalg.inv(S))
    K = PHt @ S_inv
    P_upd = joseph(P, K, H, R)
    _, log_det = np.linalg.slogdet(S)
    return UpdateTerms(m @ H.T, S, S_inv, log_det, K, P_upd)


def joseph(P: np.ndarray, K: np.ndarray, H: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Joseph-form covariance update (I - K H) P (I - K H)^T + K R K^T, for any gain K."""
    A = np.eye(P.shape[-1]) - K @ H
    return symmetrize(A @ P @ np.swapaxes(A, -1, -2) + K @ R @ np.swapaxes(K, -1, -2))


def kf_update(
    m: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Single-measurement Kalman update: m+ = m + K (z - H m), P+ by Joseph form."""
    t = kf_update_terms(m, P, H, R)
    innov = z - t.z_pred  # (J, d)
    m_upd = m + np.einsum("jnd,jd->jn", t.K, innov)
    return m_upd, t.P_upd


def log_likelihoods(Z: np.ndarray, terms: UpdateTerms) -> np.ndarray:
    """log N(z_i; H m_j, S_j) for every measurement i and component j.

    Z: (M, d) -> (M, J).
    """
    d = Z.shape[-1]
    innov = Z[:, None, :] - terms.z_pred[None, :, :]  # (M, J, d)
    maha = np.einsum("mjd,jde,mje->mj", innov, terms.S_inv, innov)
    return -0.5 * (maha + terms.log_det_S[None, :] + d * LOG_2PI)


def gaussian_kl(m0: np.ndarray, P0: np.ndarray, m1: np.ndarray, P1: np.ndarray) -> float:
    """Closed-form KL( N(m0, P0) || N(m1, P1) ) in nats (paper Section 3.2, D_KL).

    D = 1/2 [ tr(P1^-1 P0) + (m1 - m0)^T P1^-1 (m1 - m0) - k + ln(det P1 / det P0) ]
    m0, m1: (k,); P0, P1: (k, k).
    """
    k = m0.shape[-1]
    L1 = np.linalg.cholesky(P1)
    # Solve with the Cholesky factor rather than forming P1^-1 (better conditioned).
    A = np.linalg.solve(L1, P0)
    tr = float(np.trace(np.linalg.solve(L1.T, A)))
    y = np.linalg.solve(L1, m1 - m0)
    logdet1 = 2.0 * float(np.sum(np.log(np.diag(L1))))
    _, logdet0 = np.linalg.slogdet(P0)
    return 0.5 * (tr + float(y @ y) - k + logdet1 - float(logdet0))


def prune_merge_cap(
    gm: GaussianMixture, prune: float, merge: float, cap: int
) -> GaussianMixture:
    """Mixture reduction of Vo & Ma (2006), Table II.

    Drop components with w < prune; then repeatedly take the heaviest remaining component
    j and merge every i with (m_i - m_j)^T P_i^-1 (m_i - m_j) <= merge into one moment-matched
    Gaussian:  w = sum w_i,  m = sum w_i m_i / w,  P = sum w_i (P_i + (m - m_i)(m - m_i)^T) / w.
    Keep at most `cap` components, heaviest first.
    """
    keep = gm.weights >= prune
    w, m, P = gm.weights[keep], gm.means[keep], gm.covs[keep]
    if w.size <= 1:
        return GaussianMixture(w, m, P)
    P_inv = np.linalg.inv(P)
    remaining = np.ones(w.size, dtype=bool)
    out_w, out_m, out_P = [], [], []
    while remaining.any():
        idx = np.flatnonzero(remaining)
        j = idx[np.argmax(w[idx])]
        diff = m[idx] - m[j]
        maha = np.einsum("jn,jnk,jk->j", diff, P_inv[idx], diff)
        group = idx[maha <= merge]
        wg = w[group]
        w_sum = wg.sum()
        m_new = wg @ m[group] / w_sum
        dm = m[group] - m_new
        P_new = np.einsum("j,jnk->nk", wg, P[group] + dm[:, :, None] * dm[:, None, :]) / w_sum
        out_w.append(w_sum)
        out_m.append(m_new)
        out_P.append(P_new)
        remaining[group] = False
    order = np.argsort(out_w)[::-1][:cap]
    return GaussianMixture(
        np.asarray(out_w)[order], np.asarray(out_m)[order], symmetrize(np.asarray(out_P)[order])
    )
