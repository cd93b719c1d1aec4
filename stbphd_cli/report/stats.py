"""Deciding a claim: one estimand, its interval, and four verdicts read off that one interval
(docs/metrics.md, "Deciding a claim").

A claim is decided on n independent units (trials; the arms of a trial share one true
trajectory), each giving one value d_i: a paired difference a_i - b_i, a within-trial contrast
or slope, a log ratio of run times. Two estimands:

- `trimmed`: the 20 % trimmed mean of d (Tukey & McLaughlin 1963), theta_hat = the mean of
  d_(k+1) .. d_(n-k), k = floor(0.2 n), with the percentile bootstrap interval

      [theta*_(j), theta*_(k)],  j = floor(a/2 (B + 1)),  k = ceil((1 - a/2)(B + 1)),

  theta*_(1) <= .. <= theta*_(B) the trimmed means of B = 1999 resamples of the units (a
  fixed generator: the same data give the same interval), the method Wilcox recommends for
  a 20 % trimmed mean ("Introduction to Robust Estimation and Hypothesis Testing", 3rd ed.,
  2012, 4.4). Why: at n >= 10 it holds its level for normal, skewed and outage-type
  differences (a few trials where one filter loses the target), where the mean's t and
  percentile intervals under-cover; the bootstrap-t of the trimmed mean covers too but its
  width is unstable at small n (resamples with almost no spread), the Tukey-McLaughlin t
  interval under-covers skewed differences (measured; docs/metrics.md).
- `sign`: for outcomes on a coarse grid where most pairs tie (TC Time, 0.05 s steps):
  theta = P(d > 0 | d != 0) - P(d < 0 | d != 0) = 2 pi - 1 over the k units that differ, with
  Clopper-Pearson's exact interval of pi mapped to 2 pi - 1.

Verdict of a claim that the effect has sign sigma (+1, -1; 0: "no material effect"), with the
smallest effect of interest s > 0, from the interval at level 1 - alpha / m (Bonferroni over
the m members of the claim's family; the intervals hold simultaneously):

  lo > s or hi < -s        material: `supported` if its sign is sigma, else `contradicted`
  -s < lo and hi < s       `equivalent` (two one-sided tests at alpha / 2m each, TOST)
  otherwise                `undecided`

p is the smallest level a at which the interval reaches the verdict's zone (for an undecided
row the zone nearest its estimate), times m, at most 1: a row is decided iff p <= alpha, and
a decided row's interval never holds 0 or lies on the other side of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
from scipy import stats

ALPHA = 0.05
POWER = 0.8
TRIM = 0.2
BOOTSTRAP = 1999
BOOTSTRAP_SEED = 20250611
VERDICTS = ("supported", "contradicted", "equivalent", "undecided")


class Estimate(Protocol):
    """What a verdict needs: the estimand's name, the estimate, the units, and the interval
    at level 1 - a (nested: a smaller a gives a wider interval)."""

    estimand: str
    effect: float
    n: int
    p_floor: float  # the smallest p the estimand can show (a bootstrap's 1 / (B + 1))

    def interval(self, a: float) -> tuple[float, float]: ...


def _trim_k(n: int, g: float = TRIM) -> int:
    return int(math.floor(g * n))


def trimmed_stats(d: np.ndarray, g: float = TRIM) -> tuple[np.ndarray, np.ndarray]:
    """The g-trimmed mean and its standard error s_w / ((1 - 2g) sqrt(n)) along the last
    axis of d (..., n), s_w the g-winsorized standard deviation (ddof 1)."""
    d = np.sort(np.asarray(d, dtype=float), axis=-1)
    n = d.shape[-1]
    k = _trim_k(n, g)
    est = d[..., k : n - k].mean(axis=-1)
    w = np.clip(d, d[..., k : k + 1], d[..., n - k - 1 : n - k])
    sw = w.std(axis=-1, ddof=1)
    return est, sw / ((1 - 2 * g) * math.sqrt(n))


@dataclass(frozen=True)
class Trimmed:
    """The 20 % trimmed mean with its bootstrap distribution (sorted trimmed means of B
    resamples of the units)."""

    effect: float
    n: int
    boot: np.ndarray
    estimand: str = "trimmed_mean_20"

    @property
    def p_floor(self) -> float:
        return 2.0 / (self.boot.size + 1)

    def interval(self, a: float) -> tuple[float, float]:
        """The percentile interval [theta*_(j), theta*_(k)], j = floor(a/2 (B + 1)),
        k = ceil((1 - a/2)(B + 1)) (clipped to 1..B), widened to hold the estimate."""
        if self.n < 2:
            return float("nan"), float("nan")
        B = self.boot.size
        j = min(B, max(1, math.floor(a / 2 * (B + 1))))
        k = min(B, max(1, math.ceil((1 - a / 2) * (B + 1))))
        return min(float(self.boot[j - 1]), self.effect), max(float(self.boot[k - 1]), self.effect)


def trimmed(d: np.ndarray, resamples: int = BOOTSTRAP, seed: int = BOOTSTRAP_SEED) -> Trimmed:
    """The `trimmed` estimand of the units d (n,) (NaNs dropped)."""
    d = np.asarray(d, dtype=float)
    d = d[np.isfinite(d)]
    n = d.size
    if n < 2:
        return Trimmed(float(d.mean()) if n else float("nan"), n, np.zeros(0))
    idx = np.random.default_rng(seed).integers(0, n, size=(resamples, n))
    return Trimmed(float(trimmed_stats(d)[0]), n, np.sort(trimmed_stats(d[idx])[0]))


@dataclass(frozen=True)
class Sign:
    """theta = 2 pi - 1, pi = P(d > 0 | d != 0), from `positive` of `differing` units."""

    positive: int
    differing: int
    n: int
    estimand: str = "sign_share"
    p_floor: ClassVar[float] = 1e-12  # far below any alpha / m; the beta quantile's range

    @property
    def effect(self) -> float:
        if self.differing == 0:
            return 0.0
        return 2 * self.positive / self.differing - 1

    def interval(self, a: float) -> tuple[float, float]:
        """Clopper-Pearson: pi in [B(a/2; x, k-x+1), B(1-a/2; x+1, k-x)], B the beta quantile."""
        x, k = self.positive, self.differing
        if k == 0:
            return -1.0, 1.0
        lo = stats.beta.ppf(a / 2, x, k - x + 1) if x > 0 else 0.0
        hi = stats.beta.ppf(1 - a / 2, x + 1, k - x) if x < k else 1.0
        return float(2 * lo - 1), float(2 * hi - 1)


def sign_share(d: np.ndarray) -> Sign:
    """The `sign` estimand of d (n,): +inf / -inf count as differing (a failed grasp is
    later than any completed one); NaN (both failed) and exact zeros tie."""
    d = np.asarray(d, dtype=float)
    d = d[~np.isnan(d)]
    return Sign(int((d > 0).sum()), int((d != 0).sum()), int(d.size))


@dataclass(frozen=True)
class AllOf:
    """The intersection-union claim that every component has the claimed sign: theta = the
    least favourable component (max for sigma = -1, min for sigma = +1), its interval the
    same function of the components' intervals at level 1 - a / J (J components, so that it
    holds whenever all of them do)."""

    parts: tuple
    sigma: int
    estimand: str = "all_of"

    @property
    def worst(self):
        return max if self.sigma < 0 else min

    @property
    def effect(self) -> float:
        return float(self.worst(p.effect for p in self.parts))

    @property
    def n(self) -> int:
        return min(p.n for p in self.parts)

    @property
    def p_floor(self) -> float:
        return max(p.p_floor for p in self.parts) * len(self.parts)

    def interval(self, a: float) -> tuple[float, float]:
        ivs = [p.interval(a / len(self.parts)) for p in self.parts]
        return float(self.worst(lo for lo, _ in ivs)), float(self.worst(hi for _, hi in ivs))


@dataclass(frozen=True)
class Decision:
    verdict: str
    ci_low: float
    ci_high: float
    p: float
    level: float


def zone(lo: float, hi: float, sesoi: float) -> int | None:
    """+1 (beyond +s), -1 (beyond -s), 0 (inside +-s) or None (the interval crosses +-s)."""
    s = abs(sesoi)
    if lo > s:
        return 1
    if hi < -s:
        return -1
    if -s < lo and hi < s:
        return 0
    return None


def verdict_of(z: int | None, sigma: int) -> str:
    if z is None:
        return "undecided"
    if z == 0:
        return "equivalent"
    return "supported" if z == sigma else "contradicted"


def zone_p(est: Estimate, target: int, sesoi: float) -> float:
    """The smallest level a in (0, 1] at which the interval lies in zone `target` (1 if it
    never does), by bisection on log a (the intervals are nested)."""

    def inside(a: float) -> bool:
        return zone(*est.interval(a), sesoi) == target

    if not inside(1.0):
        return 1.0
    lo, hi = math.log(est.p_floor), 0.0
    if inside(est.p_floor):
        return est.p_floor
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if inside(math.exp(mid)) else (mid, hi)
    return math.exp(hi)


def decide(est: Estimate, sigma: int, sesoi: float, m: int = 1, alpha: float = ALPHA) -> Decision:
    """The verdict of est for a claimed sign sigma and smallest effect of interest sesoi, in
    a family of m members (Bonferroni): interval at 1 - alpha/m, p = min(1, m p_zone)."""
    a = alpha / max(1, m)
    lo, hi = est.interval(a)
    if np.isnan(lo) or np.isnan(hi):
        return Decision("undecided", lo, hi, float("nan"), 1 - a)
    z = zone(lo, hi, sesoi)
    target = z
    if target is None:  # the nearest zone: where the estimate lies
        target = zone(est.effect, est.effect, sesoi)
    p = zone_p(est, target, sesoi) if target is not None else 1.0
    return Decision(verdict_of(z, sigma), lo, hi, min(1.0, max(1, m) * p), 1 - a)


def coincide(a: np.ndarray, b: np.ndarray, rel: float = 1e-6) -> float:
    """The largest |a - b| over the units and metrics of a, b (n, k) if the two coincide
    (the same NaN pattern and |a - b| <= rel max(1, |a|, |b|) everywhere), else NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.size == 0 or not np.array_equal(np.isnan(a), np.isnan(b)):
        return float("nan")
    ok = ~np.isnan(a)
    if not ok.any():
        return float("nan")
    diff = np.abs(a[ok] - b[ok])
    scale = max(1.0, float(np.abs(a[ok]).max()), float(np.abs(b[ok]).max()))
    return float(diff.max()) if diff.max() <= rel * scale else float("nan")


def planned_n(
    pilot: np.ndarray,
    sesoi: float,
    m: int = 1,
    estimand: str = "trimmed_mean_20",
    alpha: float = ALPHA,
    power: float = POWER,
    n_min: int = 10,
    n_max: int = 200,
) -> int:
    """The units a claim needs, a priori from pilot units (never reused): the smallest n with
    n >= ((q_(1-a/2) + q_power) sd / Delta)^2, a = alpha / m, Delta the distance of the
    pilot's estimate from the nearer edge +-s of its zone, q Student's t quantiles at the
    trimmed mean's n - 2 floor(0.2 n) - 1 degrees of freedom, sd the estimand's: s_w / (1 - 2g)
    raised to the 80 % upper confidence bound of a pilot sd (Browne 1995),
    sqrt((n0 - 1) / chi2_0.2(n0 - 1)); for the sign share, sqrt(1 - theta^2) per differing
    unit (normal quantiles), divided by the pilot's share of differing units. Clamped to
    [n_min, n_max] (n_max when Delta is 0: no N decides an effect on the edge)."""
    d = np.asarray(pilot, dtype=float)
    d = d[~np.isnan(d)]
    n0 = d.size
    if n0 < 3:
        return n_max
    a = alpha / max(1, m)
    s = abs(sesoi)
    if estimand == "sign_share":
        sg = sign_share(d)
        if sg.differing == 0:
            return n_min
        theta, frac = sg.effect, sg.differing / sg.n
        delta = abs(abs(theta) - s)
        if delta == 0:
            return n_max
        z = stats.norm.ppf(1 - a / 2) + stats.norm.ppf(power)
        n = (z * math.sqrt(max(1e-12, 1 - theta**2)) / delta) ** 2 / frac
        return int(min(n_max, max(n_min, math.ceil(n))))
    est, se = (float(x) for x in trimmed_stats(d))
    sd = se * math.sqrt(n0) * math.sqrt((n0 - 1) / stats.chi2.ppf(0.2, n0 - 1))
    delta = abs(abs(est) - s)
    if delta == 0 or not np.isfinite(sd):
        return n_max
    for n in range(n_min, n_max + 1):
        df = n - 2 * _trim_k(n) - 1
        q = stats.t.ppf(1 - a / 2, df) + stats.t.ppf(power, df)
        if n >= (q * sd / delta) ** 2:
            return n
    return n_max


def partial_eta2(y: np.ndarray, factors: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """Partial eta^2 of each column of factors (N, F) in the least-squares model
    y ~ block + factors (a dummy per block: the trials' own levels are removed first):
    SS_f / (SS_f + SS_res), SS_f the rise of the residual sum of squares when factor f is
    dropped from the full model."""
    y = np.asarray(y, dtype=float)
    _, inv = np.unique(blocks, return_inverse=True)
    D = np.eye(inv.max() + 1)[inv]
    X = np.column_stack([D, factors])

    def rss(M: np.ndarray) -> float:
        beta = np.linalg.lstsq(M, y, rcond=None)[0]
        return float(np.sum((y - M @ beta) ** 2))

    full = rss(X)
    out = []
    for f in range(factors.shape[1]):
        ss = rss(np.delete(X, D.shape[1] + f, axis=1)) - full
        out.append(ss / (ss + full) if ss + full > 0 else float("nan"))
    return np.asarray(out)
