"""Paired statistics for the paper's claims (docs/metrics.md, "Deciding a claim").

Trials with the same (seed, trial) share one true trajectory across filters, gamma, worlds'
readings and predictions, so a claim "A beats B" is decided on the per-trial differences
d_i = a_i - b_i:

- effect: mean(d); its 95 % interval: the percentile bootstrap of the mean (10,000
  resamples of the trials, a fixed generator: the same data give the same interval);
- p: the two-sided Wilcoxon signed-rank test of d (scipy.stats.wilcoxon). Why not the
  paired t-test: OSPA, ATCD and d-bar are bounded below and right-skewed across trials
  (outage trials), so normality of d is not a safe assumption; the signed-rank test needs
  only symmetry of d about its median, and loses little power when d is normal
  (asymptotic relative efficiency 3/pi = 0.955). The two-factor and slope effects are
  bootstrap-tested (their p is the bootstrap's two-sided tail probability);
- Holm's step-down correction across the comparisons of one claim (e.g. STB-PHD against
  each of the four baselines on one metric in one setting);
- verdict: `supported` if the corrected p < alpha and the effect has the claimed sign,
  `contradicted` if p < alpha and the opposite sign, else `undecided`, with n_to_decide the
  number of trials a paired test of this spread would need to reach the corrected alpha at
  80 % power: n = ((z_(1-alpha'/2) + z_0.8) sd(d) / |mean(d)|)^2 / 0.955 (the t
  approximation divided by the signed-rank test's efficiency), alpha' = alpha / m for m
  comparisons (Holm's first step, the strictest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

ALPHA = 0.05
POWER = 0.8
BOOTSTRAP = 10_000
ARE_SIGNED_RANK = 3.0 / math.pi
VERDICTS = ("supported", "contradicted", "undecided")


@dataclass(frozen=True)
class Test:
    """One comparison: effect = mean(d) with its bootstrap interval, raw p, N."""

    effect: float
    ci_low: float
    ci_high: float
    p: float
    n: int
    sd: float


def bootstrap_ci(
    d: np.ndarray, level: float = 0.95, resamples: int = BOOTSTRAP, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of mean(d) (NaN for fewer than 2 values)."""
    d = np.asarray(d, dtype=float)
    if d.size < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, d.size, size=(resamples, d.size))].mean(axis=1)
    a = (1 - level) / 2
    lo, hi = np.quantile(means, [a, 1 - a])
    m = float(d.mean())
    return float(min(lo, m)), float(max(hi, m))  # the interval always holds the estimate


def signed_rank_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of d (1.0 if every difference is zero; NaN for
    fewer than 2 differences)."""
    d = np.asarray(d, dtype=float)
    if d.size < 2:
        return float("nan")
    if not np.any(d != 0):
        return 1.0
    return float(stats.wilcoxon(d, zero_method="wilcox").pvalue)


def paired_test(d: np.ndarray) -> Test:
    """The comparison of one vector of per-trial differences (NaNs dropped)."""
    d = np.asarray(d, dtype=float)
    d = d[np.isfinite(d)]
    lo, hi = bootstrap_ci(d)
    sd = float(d.std(ddof=1)) if d.size > 1 else float("nan")
    return Test(
        float(d.mean()) if d.size else float("nan"), lo, hi, signed_rank_p(d), int(d.size), sd
    )


def bootstrap_test(estimate: float, replicates: np.ndarray, n: int) -> Test:
    """A statistic with bootstrap replicates: the percentile interval and the two-sided
    bootstrap p = 2 min(P(rep <= 0), P(rep >= 0)) (the share of replicates on either side
    of zero), N the number of resampled units."""
    r = np.asarray(replicates, dtype=float)
    if not np.any(r != 0) and estimate == 0:
        return Test(0.0, 0.0, 0.0, 1.0, int(n), 0.0)
    lo, hi = np.quantile(r, [0.025, 0.975])
    p = float(min(1.0, 2 * min((r <= 0).mean(), (r >= 0).mean())))
    p = max(p, 1.0 / r.size)  # a bootstrap p is never exactly 0
    return Test(
        float(estimate),
        float(min(lo, estimate)),
        float(max(hi, estimate)),
        p,
        int(n),
        float(r.std(ddof=1) * math.sqrt(n)),
    )


def holm(pvalues: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values (same order as given; NaN stays NaN)."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.size, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = ok.size
    order = ok[np.argsort(p[ok], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


def min_signed_rank_n(m: int = 1, alpha: float = ALPHA) -> int:
    """The fewest differences with which a two-sided signed-rank test can reach alpha / m at
    all (every difference of one sign: p = 2 / 2^n)."""
    return int(math.floor(1 + math.log2(m / alpha))) + 1


def n_to_decide(
    mean: float, sd: float, m: int = 1, alpha: float = ALPHA, power: float = POWER
) -> float:
    """Trials a paired signed-rank test needs to detect mean/sd at alpha/m (two-sided) with
    the given power: ((z_(1-alpha/2m) + z_power) sd / |mean|)^2 / (3/pi), at least the
    test's minimum (min_signed_rank_n); NaN if there is no difference to detect."""
    if not np.isfinite(mean) or mean == 0:
        return float("nan")
    floor = min_signed_rank_n(m, alpha)
    if not np.isfinite(sd) or sd == 0:
        return float(floor)
    z = stats.norm.ppf(1 - alpha / (2 * m)) + stats.norm.ppf(power)
    return float(max(floor, math.ceil((z * sd / abs(mean)) ** 2 / ARE_SIGNED_RANK)))


def verdict(effect: float, p_adj: float, sign: int, alpha: float = ALPHA) -> str:
    """supported / contradicted / undecided for a claim that the effect has sign `sign`."""
    if not (np.isfinite(p_adj) and np.isfinite(effect)) or p_adj >= alpha or effect == 0:
        return "undecided"
    return "supported" if np.sign(effect) == sign else "contradicted"
