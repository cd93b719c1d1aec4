"""Calibrate the claims' decisions on synthetic paired data with a known truth.

Runs the claims pipeline's own functions (stbphd_cli.report.stats: `trimmed`, `sign_share`,
`AllOf`, `decide`) at the N of the design (conf/claims.yaml: every distinct n of the claims
that use each estimand) on:

- trimmed mean (error and timing claims): normal, skewed (lognormal, sigma 1) and
  outage-type differences (10 % of the trials 8 units away: one method lost the target),
  each shifted so that its population 20 % trimmed mean is the truth theta, scaled so that
  the estimate's standard error is s / 2.9 (the design's 80 % power at 2 s);
- sign share (TC Time): half the pairs tie, the others later with probability (theta + 1) / 2;
- the intersection-union claim (Table 5's optimum): two components sharing a trial effect.

Truths: the null (theta = 0), an effect inside the smallest effect of interest s (0.5 s),
and effects beyond it on either side (2 s along and against the claimed direction; the
sign share: 0.6). A false decision is a verdict the truth contradicts: supported or
contradicted under the null or inside s, equivalent beyond it, the wrong direction anywhere.
Coverage: how often the printed interval holds the true effect. Power: how often an effect
beyond s is decided in its true direction. Prints one line per estimand and

    calibration: false_decision_rate=<x> coverage=<y> power=<z> replications=<n>

Targets: false-decision rate <= 0.06 and coverage >= 0.93. Usage:
    python scripts/calibrate_claims.py [--replications 150] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stbphd_cli.report import stats
from stbphd_cli.report.design import load_design

SIGMA = -1  # every synthetic claim says "lower"


def standardised(kind: str, rng: np.random.Generator, size) -> np.ndarray:
    """Draws whose population 20 % trimmed mean is 0 and whose trimmed-mean standard-error
    factor s_w / (1 - 2g) is 1 (computed once from 4 million draws)."""
    x = raw(kind, rng, size)
    centre, scale = CAL[kind]
    return (x - centre) / scale


def raw(kind: str, rng: np.random.Generator, size) -> np.ndarray:
    if kind == "normal":
        return rng.standard_normal(size)
    if kind == "skewed":
        return rng.lognormal(0.0, 1.0, size)
    return np.where(
        rng.random(size) < 0.1, 8.0 + rng.standard_normal(size), rng.standard_normal(size)
    )


CAL: dict[str, tuple[float, float]] = {}


def calibrate_noise(rng: np.random.Generator) -> None:
    for kind in ("normal", "skewed", "outage"):
        big = np.sort(raw(kind, rng, 4_000_000))
        k = int(0.2 * big.size)
        w = np.clip(big, big[k], big[-k - 1])
        CAL[kind] = (float(big[k:-k].mean()), float(w.std() / 0.6))


def judge(verdict: str, theta: float, s: float, lo: float, hi: float) -> tuple[bool, bool, bool]:
    """(false decision, interval holds theta, correct directional decision)."""
    material = abs(theta) > s
    if not material:
        false = verdict in ("supported", "contradicted")
    else:
        along = np.sign(theta) == SIGMA
        false = verdict == "equivalent" or verdict == ("contradicted" if along else "supported")
    correct = material and verdict == ("supported" if np.sign(theta) == SIGMA else "contradicted")
    return bool(false), bool(lo <= theta <= hi), bool(correct)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--replications", type=int, default=150, help="per cell (default 150)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    calibrate_noise(rng)
    design = load_design()
    ns = {
        est: sorted({c.n for c in design.claims if c.estimand == est and c.kind != "optimum"})
        for est in ("trimmed_mean_20", "sign_share")
    }
    ns["all_of"] = sorted({c.n for c in design.claims if c.kind == "optimum"})
    s, R = 1.0, args.replications
    t0 = time.perf_counter()
    results: dict[str, list[tuple[bool, bool, bool, bool]]] = {k: [] for k in ns}
    worst: dict[str, float] = {}

    def record(kind: str, cell: str, dec: stats.Decision, theta: float, sesoi: float) -> None:
        f, c, ok = judge(dec.verdict, theta, sesoi, dec.ci_low, dec.ci_high)
        results[kind].append((f, c, ok, abs(theta) > sesoi))
        worst.setdefault(cell, 0.0)
        worst[cell] += c / R

    for n in ns["trimmed_mean_20"]:
        se = s / 2.9
        for kind in ("normal", "skewed", "outage"):
            for theta in (0.0, 0.5 * s, 2.0 * s * SIGMA, -2.0 * s * SIGMA):
                for _ in range(R):
                    d = theta + se * np.sqrt(n) * standardised(kind, rng, n)
                    dec = stats.decide(stats.trimmed(d), SIGMA, s)
                    record(
                        "trimmed_mean_20", f"trimmed {kind} n={n} theta={theta:g}", dec, theta, s
                    )
    for n in ns["sign_share"]:
        s_sign = 0.25
        for theta in (0.0, 0.5 * s_sign, 0.6 * SIGMA, -0.6 * SIGMA):
            for _ in range(R):
                tie = rng.random(n) < 0.5
                d = np.where(tie, 0.0, np.where(rng.random(n) < (theta + 1) / 2, 1.0, -1.0))
                dec = stats.decide(stats.sign_share(d), SIGMA, s_sign)
                record("sign_share", f"sign n={n} theta={theta:g}", dec, theta, s_sign)
    for n in ns["all_of"]:
        se = s / 2.9
        for pair in ((-2.0, -2.0), (-2.0, 0.0), (-2.0, 2.0)):
            theta = max(pair)  # the least favourable component of a "lower than both" claim
            for _ in range(R):
                trial = rng.standard_normal(n)  # shared by both comparisons
                parts = []
                for th in pair:
                    e = standardised("skewed", rng, n) + 0.5 * trial
                    parts.append(stats.trimmed(th * s + se * np.sqrt(n) * e / np.sqrt(1.25)))
                dec = stats.decide(stats.AllOf(tuple(parts), SIGMA), SIGMA, s)
                record("all_of", f"all_of n={n} theta={theta:g}", dec, theta * s, s)

    def line(rows: list) -> str:
        a = np.array(rows, dtype=bool)
        power = a[a[:, 3], 2].mean() if a[:, 3].any() else float("nan")
        return (
            f"false_decision_rate={a[:, 0].mean():.4f} coverage={a[:, 1].mean():.4f} "
            f"power={power:.3f} replications={len(a)}"
        )

    for kind, rows in results.items():
        if rows:
            print(f"{kind} (n in {ns[kind]}): {line(rows)}")
    low = sorted(worst.items(), key=lambda kv: kv[1])[:3]
    print("lowest-coverage cells: " + ", ".join(f"{k} {v:.3f}" for k, v in low))
    print(f"{time.perf_counter() - t0:.0f} s; nominal interval level 95 % (m = 1)")
    everything = [r for rows in results.values() for r in rows]
    print(f"calibration: {line(everything)}")


if __name__ == "__main__":
    main()
