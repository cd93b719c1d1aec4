"""Tracking metrics (paper Section 4.2; formulas and normalisations in docs/metrics.md).
Pure functions over arrays; positions in metres unless a name says cm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.units import pct, to_cm


@dataclass
class MetricsParams:
    ospa_c_cm: float = param(
        5.0, gt=0, le=1000, unit="cm", doc="OSPA cut-off c; percentages are of c"
    )
    ospa_p: float = param(2.0, ge=1, le=100, doc="OSPA order p")
    atcd_window: int = param(
        10,
        ge=1,
        le=1_000_000,
        unit="steps",
        doc="ATCD interval (at most the trial's T / tau steps: config.derived_checks)",
    )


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
    (Bar-Shalom et al. 2001, Sec. 5.4): 3 for a consistent 3-D position estimate. est_first
    (N, 3), est_cov (N, 3, 3), truth (N, 3). Steps whose covariance is not positive definite
    (a filter reporting zero uncertainty) are left out: their NEES is undefined."""
    return float(nees_batch(est_first[None], est_cov[None], truth[None])[0])


SUMMARY = (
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


def nees_batch(first: np.ndarray, est_cov: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """`nees` of B trials at once (scoring/kernels.trial_nees): first (B, N, 3), est_cov
    (B, N, 3, 3), truth (B, N, 3) -> (B,). The steps without a truth are left out, as
    summarize does."""
    from stbphd_cli.jit import on_threads
    from stbphd_cli.scoring.kernels import trial_nees

    out = np.empty(first.shape[0])
    on_threads(
        trial_nees,
        first.shape[0],
        np.ascontiguousarray(first),
        np.ascontiguousarray(est_cov),
        np.ascontiguousarray(truth),
        out,
    )
    return out


def summarize_batch(
    est: np.ndarray,
    n_est: np.ndarray,
    est_cov: np.ndarray,
    truth: np.ndarray,
    c: float,
    p: float,
    window: int,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Every per-trial metric of B trials (each (B,); distances in cm, percentages of the
    OSPA cut-off c, given in m) and the per-step error and OSPA in cm ((B, N), NaN where
    not scored). est (B, N, K, 3) NaN-padded, n_est (B, N), est_cov (B, N, 3, 3), truth
    (B, N, 3). Steps whose truth is NaN (a recording without ground truth there) are not
    scored; with no truth at all every metric is NaN. The same numbers as the formulas
    above, step by step (scoring/kernels.py)."""
    from stbphd_cli.jit import on_threads
    from stbphd_cli.scoring.kernels import trial_metrics

    B, N = n_est.shape
    err, o, g = np.empty((B, N)), np.full((B, N), np.nan), np.full((B, N), np.nan)
    out = np.empty((B, 7))
    on_threads(
        trial_metrics,
        B,
        np.ascontiguousarray(est),
        np.ascontiguousarray(n_est, dtype=np.int64),
        np.ascontiguousarray(truth),
        float(c),
        float(p),
        int(window),
        err,
        o,
        g,
        out,
    )
    o_mean, g_mean, sd, a, e_mean, rmse, lost = out.T
    scored = np.isfinite(truth).all(axis=2)
    summary = {
        "ospa_cm": to_cm(o_mean),
        "ospa_pct": pct(o_mean, c),
        "gospa_cm": to_cm(g_mean),
        "set_distance_cm": to_cm(sd),
        "set_distance_pct": pct(sd, c),
        "atcd_cm": to_cm(a),
        "atcd_pct": pct(a, c),
        "mean_error_cm": to_cm(e_mean),
        "rmse_cm": to_cm(rmse),
        "track_loss": lost,
        "nees": nees_batch(est[:, :, 0, :], est_cov, truth),
    }
    return summary, {"error_cm": np.where(scored, to_cm(err), np.nan), "ospa_cm": to_cm(o)}


def summarize(
    est: np.ndarray,
    n_est: np.ndarray,
    est_cov: np.ndarray,
    truth: np.ndarray,
    c: float,
    p: float,
    window: int,
) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """summarize_batch of one trial: est (N, K, 3), n_est (N,), est_cov (N, 3, 3), truth
    (N, 3) -> the metrics as floats and the per-step series (N,)."""
    s, steps = summarize_batch(est[None], n_est[None], est_cov[None], truth[None], c, p, window)
    return {k: float(v[0]) for k, v in s.items()}, {k: v[0] for k, v in steps.items()}
