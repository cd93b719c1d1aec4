"""Tracking metrics (paper Section 4.2; formulas and normalisations in docs/metrics.md).
Pure functions over arrays; positions in metres unless a name says cm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.units import pct, to_cm


@dataclass
class MetricsParams:
    ospa_c_cm: float = param(5.0, gt=0, unit="cm", doc="OSPA cut-off c; percentages are of c")
    ospa_p: float = param(2.0, ge=1, doc="OSPA order p")
    atcd_window: int = param(10, ge=1, unit="steps", doc="ATCD interval")


def ospa(X: np.ndarray, Y: np.ndarray, c: float, p: float = 2.0) -> float:
    """OSPA distance (Schuhmacher, Vo & Vo, IEEE TSP 56(8), 2008) between point sets
    X (m, k) and Y (n, k), m <= n after swapping:

        d_p^c(X, Y) = ( (1/n) ( min_pi sum_{i<=m} min(c, |x_i - y_pi(i)|)^p + c^p (n - m) ) )^(1/p)

    0 for two empty sets; c for one empty set. The assignment pi is optimal on the
    cut-off distances to the power p (scipy.optimize.linear_sum_assignment)."""
    m, n = X.shape[0], Y.shape[0]
    if m == 0 and n == 0:
        return 0.0
    if m == 0 or n == 0:
        return float(c)
    if m > n:
        X, Y, m, n = Y, X, n, m
    from scipy.optimize import linear_sum_assignment

    D = np.minimum(c, np.linalg.norm(X[:, None, :] - Y[None, :, :], axis=-1)) ** p
    rows, cols = linear_sum_assignment(D)
    return float(((D[rows, cols].sum() + c**p * (n - m)) / n) ** (1.0 / p))


def gospa(X: np.ndarray, Y: np.ndarray, c: float, p: float = 2.0) -> float:
    """Generalised OSPA with alpha = 2 (Rahmathullah, Garcia-Fernandez & Svensson, FUSION
    2017), unnormalised:

        d = ( min_gamma sum_{(i,j) in gamma} |x_i - y_j|^p + c^p / 2 (|X| + |Y| - 2 |gamma|) )^(1/p)

    over partial assignments gamma of pairs closer than c; equivalently the optimal full
    assignment on min(c, d)^p plus c^p / 2 per unmatched point."""
    m, n = X.shape[0], Y.shape[0]
    if m == 0 or n == 0:
        return float((c**p / 2 * (m + n)) ** (1.0 / p))
    from scipy.optimize import linear_sum_assignment

    D = np.minimum(c, np.linalg.norm(X[:, None, :] - Y[None, :, :], axis=-1)) ** p
    rows, cols = linear_sum_assignment(D)
    return float((D[rows, cols].sum() + c**p / 2 * abs(m - n)) ** (1.0 / p))


def set_distance(A: np.ndarray, B: np.ndarray, p: float = 2.0) -> float:
    """The paper's trajectory-set distance (Section 4.2.1, printed as "OSPA"):

        D(A, B) = ( (1/|A|) sum_{a in A} d(a, B)^p + (1/|B|) sum_{b in B} d(b, A)^p )^(1/p),
        d(a, B) = min_{b in B} |a - b|,

    between the predicted trajectory points A (m, k) and the true ones B (n, k). NaN if
    either set is empty (the formula is undefined)."""
    if A.shape[0] == 0 or B.shape[0] == 0:
        return float("nan")
    D = np.linalg.norm(A[:, None, :] - B[None, :, :], axis=-1)
    return float((np.mean(D.min(axis=1) ** p) + np.mean(D.min(axis=0) ** p)) ** (1.0 / p))


def errors(est_first: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """|x_hat_t - x_t| per step (N,), NaN where no estimate was extracted."""
    return np.linalg.norm(est_first - truth, axis=-1)


def atcd(est_first: np.ndarray, truth: np.ndarray, window: int) -> float:
    """Average tracking consistency deviation (our reading of Section 4.2.2, docs/metrics.md):
    the mean over t of |(x_hat_t - x_hat_{t-w}) - (x_t - x_{t-w})|, the error in the
    displacement over w steps; pairs with a missing estimate are skipped. NaN if none."""
    if truth.shape[0] <= window:
        return float("nan")
    d = (est_first[window:] - est_first[:-window]) - (truth[window:] - truth[:-window])
    dev = np.linalg.norm(d, axis=-1)
    dev = dev[np.isfinite(dev)]
    return float(dev.mean()) if dev.size else float("nan")


def nees(est_first: np.ndarray, est_cov: np.ndarray, truth: np.ndarray) -> float:
    """Mean normalised estimation error squared e^T P^-1 e over steps with an estimate
    (Bar-Shalom et al. 2001, Sec. 5.4): 3 for a consistent 3-D position estimate. Steps whose
    covariance is not positive definite (a filter reporting zero uncertainty) are left out:
    their NEES is undefined."""
    ok = np.isfinite(est_first).all(axis=1)
    if ok.any():
        ok[ok] = np.linalg.eigvalsh(est_cov[ok]).min(axis=1) > 0
    if not ok.any():
        return float("nan")
    e = est_first[ok] - truth[ok]
    return float(
        np.mean(np.einsum("ni,ni->n", e, np.linalg.solve(est_cov[ok], e[..., None])[..., 0]))
    )


def summarize(
    est: np.ndarray,
    n_est: np.ndarray,
    est_cov: np.ndarray,
    truth: np.ndarray,
    c: float,
    p: float,
    window: int,
) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Every per-trial metric (distances in cm, percentages of the OSPA cut-off c, given in
    m), and the per-step error and OSPA (cm). Steps whose truth is NaN (a recording without
    ground truth there) are not scored; with no truth at all every metric is NaN."""
    scored = np.isfinite(truth).all(axis=1)
    first = est[:, 0, :]
    err = errors(first, truth)
    o = np.full(truth.shape[0], np.nan)
    g = np.full(truth.shape[0], np.nan)
    for k in np.flatnonzero(scored):
        o[k] = ospa(est[k, : n_est[k]], truth[k : k + 1], c, p)
        g[k] = gospa(est[k, : n_est[k]], truth[k : k + 1], c, p)
    if not scored.any():
        nan = float("nan")
        keys = (
            "ospa_cm",
            "ospa_pct",
            "gospa_cm",
            "set_distance_cm",
            "set_distance_pct",
            "atcd_cm",
            "atcd_pct",
            "mean_error_cm",
            "rmse_cm",
            "track_loss",
            "nees",
        )
        return {k: nan for k in keys}, {"error_cm": to_cm(err), "ospa_cm": o}
    est, n_est, est_cov, truth, first, err = (
        a[scored] for a in (est, n_est, est_cov, truth, first, err)
    )
    o, g = o[scored], g[scored]
    have = np.isfinite(err)
    pts = est[np.isfinite(est).all(axis=-1)]
    sd = set_distance(pts, truth, p)
    a = atcd(first, truth, window)
    lost = ~have
    lost[have] = err[have] > c
    per_step = {"error_cm": np.full(scored.size, np.nan), "ospa_cm": np.full(scored.size, np.nan)}
    per_step["error_cm"][scored] = to_cm(err)
    per_step["ospa_cm"][scored] = to_cm(o)
    return {
        "ospa_cm": to_cm(float(o.mean())),
        "ospa_pct": pct(float(o.mean()), c),
        "gospa_cm": to_cm(float(g.mean())),
        "set_distance_cm": to_cm(sd),
        "set_distance_pct": pct(sd, c),
        "atcd_cm": to_cm(a),
        "atcd_pct": pct(a, c),
        "mean_error_cm": to_cm(float(err[have].mean())) if have.any() else float("nan"),
        "rmse_cm": to_cm(float(np.sqrt(np.mean(err[have] ** 2)))) if have.any() else float("nan"),
        "track_loss": float(lost.mean()),
        "nees": nees(first, est_cov, truth),
    }, per_step
