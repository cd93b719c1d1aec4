"""Every claim of the paper, per setting, decided by paired statistics (stats.py).

A claim row: claim, setting, verdict (supported / contradicted / undecided), effect with its
95 % interval, Holm-corrected p, N (paired trials) and n_to_decide. Settings split the runs
by world (ideal, paper), by the prediction of the compared filters (the paper's setting:
baselines kinematic, STB-PHD force-driven; the fair setting: everyone given the force) and
by STB-PHD's reading of Algorithm 1. The paper's targets (its gamma*, the sign of its
trends) are read from data/paper_tables.csv, never typed here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from stbphd_cli.report import stats
from stbphd_cli.report.tables import STB_DEFAULTS, TABLE4_ROWS, paper_table, reading_of, select

CSV_COLUMNS = [
    "claim",
    "setting",
    "verdict",
    "effect",
    "ci_low",
    "ci_high",
    "p",
    "n",
    "n_to_decide",
]
METRIC_WORDS = {"ospa_pct": "OSPA", "atcd_pct": "ATCD", "mean_error_cm": "d̄", "comp_time_s": "time"}
UNITS = {"ospa_pct": "points", "atcd_pct": "points", "mean_error_cm": "cm"}
PAPER_BASELINES = [(lb, n) for lb, n in TABLE4_ROWS if n in ("lmb", "tpmbm", "phd_ha", "smc_phd")]
SANITY = [(lb, n) for lb, n in TABLE4_ROWS if n in ("gm_phd", "kf", "ukf", "starting_point")]
KEYS = ["seed", "trial"]


@dataclass(frozen=True)
class Claim:
    claim: str
    setting: str
    verdict: str
    effect: float
    ci_low: float
    ci_high: float
    p: float
    n: int
    n_to_decide: float
    unit: str = ""
    family: str = ""

    def sentence(self) -> str:
        """One line of the report, every number from this row."""
        unit = f" {self.unit}" if self.unit else ""
        if not np.isfinite(self.effect):
            return f"**{self.claim}** ({self.setting}): no paired data."
        text = (
            f"**{self.claim}** ({self.setting}): **{self.verdict}** — effect "
            f"{self.effect:+.3g}{unit} "
            f"[{self.ci_low:+.3g}, {self.ci_high:+.3g}], p = {self.p:.2g}, N = {self.n}"
        )
        if self.verdict == "undecided":
            if np.isfinite(self.n_to_decide):
                text += f"; undecided at N = {self.n}, N ≈ {int(self.n_to_decide)} would decide it"
            else:
                text += "; no difference at all between the two (identical outputs)"
        return text + "."


def with_settings(df: pd.DataFrame) -> pd.DataFrame:
    """The summary with the columns the settings split on (older runs: ideal, force)."""
    df = df.copy()
    for col, default in (("world", "ideal"), ("prediction", "force"), ("knob", "")):
        df[col] = df[col].fillna(default) if col in df else default
    for col in STB_DEFAULTS:
        if col not in df:
            df[col] = ""
    df["reading"] = [reading_of(r) for r in df.itertuples(index=False)]
    return df


def paired(a: pd.DataFrame, b: pd.DataFrame, metric: str, keys=KEYS) -> np.ndarray:
    """Per-trial differences a - b of `metric` over the trials both have (same seed, trial:
    the same true trajectory)."""
    m = a[keys + [metric]].merge(b[keys + [metric]], on=keys, suffixes=("_a", "_b"))
    return (m[f"{metric}_a"] - m[f"{metric}_b"]).to_numpy(dtype=float)


def decide(family: list[tuple[str, str, stats.Test, int, str]], name: str) -> list[Claim]:
    """Holm across the comparisons of one claim family: (claim, setting, test, sign, unit)."""
    p_adj = stats.holm([t.p for _, _, t, _, _ in family])
    m = sum(np.isfinite(t.p) for _, _, t, _, _ in family) or 1
    out = []
    for (claim, setting, t, sign, unit), p in zip(family, p_adj, strict=True):
        v = stats.verdict(t.effect, p, sign)
        need = float(t.n) if v != "undecided" else stats.n_to_decide(t.effect, t.sd, m)
        out.append(
            Claim(claim, setting, v, t.effect, t.ci_low, t.ci_high, p, t.n, need, unit, name)
        )
    return out


def open_loop(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["controller"] == "none"] if "controller" in df else df


def table4_claims(df: pd.DataFrame) -> list[Claim]:
    """STB-PHD (force-driven, its default reading) against each of the paper's baselines,
    per world, metric and setting; our sanity filters as their own, labelled family."""
    t4 = open_loop(select(df, "table4"))
    out: list[Claim] = []
    if t4.empty:
        return out
    for world in sorted(t4["world"].unique()):
        w = t4[t4["world"] == world]
        stb = w[(w["filter"] == "stb_phd") & (w["prediction"] == "force")]
        if stb.empty:
            continue
        for setting, base_pred, rows, what in (
            ("paper setting: baselines kinematic", "kinematic", PAPER_BASELINES, "table4"),
            ("fair setting: every filter given the force", "force", PAPER_BASELINES, "table4"),
            ("fair setting: our sanity filters", "force", SANITY, "sanity"),
        ):
            for metric in ("ospa_pct", "atcd_pct", "mean_error_cm"):
                family = []
                for label, name in rows:
                    base = w[(w["filter"] == name) & (w["prediction"] == base_pred)]
                    if base.empty:
                        continue
                    t = stats.paired_test(paired(stb, base, metric))
                    claim = f"{what} {METRIC_WORDS[metric]}: STB-PHD lower than {label}"
                    family.append((claim, f"world={world}, {setting}", t, -1, UNITS[metric]))
                out += decide(family, f"{what}/{world}/{setting}/{metric}")
    return out


def slope(x: np.ndarray, y: np.ndarray) -> float:
    """The least-squares slope sum (x - mean x)(y - mean y) / sum (x - mean x)^2 (exactly 0
    for a constant y)."""
    dx = x - x.mean()
    return float(dx @ (y - y.mean()) / (dx @ dx))


def per_trial_slope(df: pd.DataFrame, x: str, metric: str) -> np.ndarray:
    """The least-squares slope of metric on x within each trial (the trials' own trend)."""
    out = []
    for _, g in df.groupby(KEYS):
        g = g[np.isfinite(g[metric].to_numpy(dtype=float))]
        if g[x].nunique() >= 2:
            out.append(slope(g[x].to_numpy(dtype=float), g[metric].to_numpy(dtype=float)))
    return np.asarray(out)


def paper_gamma_star() -> float:
    p = paper_table()
    p = p[(p["table"] == "table5") & (p["metric"] == "ospa_pct")]
    best = p.loc[p["value"].idxmin(), "row"]
    return float(best.split("=")[1])


def paper_trend(metric: str) -> int:
    """The sign of the paper's Table 5 trend of `metric` against gamma (least squares)."""
    p = paper_table()
    p = p[(p["table"] == "table5") & (p["metric"] == metric)]
    g = p["row"].str.split("=").str[1].astype(float).to_numpy()
    return int(np.sign(np.polyfit(g, p["value"].to_numpy(dtype=float), 1)[0]))


def table5_claims(df: pd.DataFrame) -> list[Claim]:
    """The interior optimum (the best interior gamma, ours and the paper's gamma*, better
    than both gamma = 0 and gamma = 1 on OSPA) and the paper's d-bar and ATCD trends, per
    world and reading."""
    t5 = open_loop(select(df, "table5"))
    t5 = t5[t5["filter"] == "stb_phd"]
    out: list[Claim] = []
    g_paper = paper_gamma_star()
    for (world, reading), grp in t5.groupby(["world", "reading"]):
        setting = f"world={world}, reading={reading}"
        gammas = sorted(grp["gamma"].unique())
        by = {g: grp[np.isclose(grp["gamma"], g)] for g in gammas}
        if 0.0 in by and 1.0 in by:
            interior = [g for g in gammas if 0 < g < 1]
            if interior:
                ours = min(interior, key=lambda g: by[g]["ospa_pct"].mean())
                for who, g in (("ours", ours), ("the paper's", g_paper)):
                    if not any(np.isclose(g, x) for x in interior):
                        continue
                    g = next(x for x in interior if np.isclose(g, x))
                    family = [
                        (
                            f"table5 OSPA: γ = {g:g} ({who} γ*) lower than γ = {e:g}",
                            setting,
                            stats.paired_test(paired(by[g], by[e], "ospa_pct")),
                            -1,
                            "points",
                        )
                        for e in (0.0, 1.0)
                    ]
                    out += decide(family, f"table5/{setting}/{who}")
        for metric in ("mean_error_cm", "atcd_pct"):
            if len(gammas) >= 3:
                sign = paper_trend(metric)
                word = "falls" if sign < 0 else "rises"
                t = stats.paired_test(per_trial_slope(grp, "gamma", metric))
                unit = f"{UNITS[metric]} per unit γ"
                out += decide(
                    [
                        (
                            f"table5 {METRIC_WORDS[metric]} {word} with γ (the paper's trend)",
                            setting,
                            t,
                            sign,
                            unit,
                        )
                    ],
                    f"table5/{setting}/{metric}",
                )
    return out


def two_factor(df: pd.DataFrame, metric: str, resamples: int = 2000, seed: int = 0):
    """metric ~ b0 + b_loss loss + b_mass mass by least squares; the effects are the
    changes over the tested ranges, Delta_loss = b_loss (max - min loss) and likewise for
    mass; replicates by a cluster bootstrap over the trial index (a trial's cells share its
    seed). Returns (estimates, replicates (R, 2), partial eta^2 of each factor, N)."""
    d = df[np.isfinite(df[metric].to_numpy(dtype=float))]
    X = np.column_stack([np.ones(len(d)), d["loss"], d["mass"]]).astype(float)
    y = d[metric].to_numpy(dtype=float)
    span = np.array([np.ptp(d["loss"]), np.ptp(d["mass"])])

    def effects(rows: np.ndarray) -> np.ndarray:
        beta = np.linalg.lstsq(X[rows], y[rows], rcond=None)[0]
        return beta[1:] * span

    est = effects(np.arange(len(d)))
    ids = d["trial"].to_numpy()
    uniq = np.unique(ids)
    groups = [np.flatnonzero(ids == u) for u in uniq]
    rng = np.random.default_rng(seed)
    reps = np.array(
        [
            effects(np.concatenate([groups[i] for i in rng.integers(0, len(uniq), len(uniq))]))
            for _ in range(resamples)
        ]
    )
    rss_full = np.sum((y - X @ np.linalg.lstsq(X, y, rcond=None)[0]) ** 2)
    eta = []
    for drop in (1, 2):
        Xr = np.delete(X, drop, axis=1)
        rss = np.sum((y - Xr @ np.linalg.lstsq(Xr, y, rcond=None)[0]) ** 2)
        eta.append((rss - rss_full) / rss if rss > 0 else float("nan"))
    return est, reps, eta, len(uniq)


def table7_claims(df: pd.DataFrame) -> list[Claim]:
    """Table 7 as a two-factor model per world: the loss rate raises OSPA, and more than the
    mass does (over the tested ranges); computation time against mass (what is timed is
    said in the setting)."""
    t7 = open_loop(select(df, "table7"))
    out: list[Claim] = []
    for world, w in t7.groupby("world"):
        if w["loss"].nunique() < 2 or w["mass"].nunique() < 2:
            continue
        est, reps, eta, n = two_factor(w, "ospa_pct")
        setting = (
            f"world={world}, OSPA ~ loss + mass (partial η²: loss {eta[0]:.2f}, mass {eta[1]:.2f})"
        )
        rise = stats.bootstrap_test(est[0], reps[:, 0], n)
        more = stats.bootstrap_test(est[0] - abs(est[1]), reps[:, 0] - np.abs(reps[:, 1]), n)
        out += decide(
            [
                (
                    "table7 OSPA rises with the loss rate (over its tested range)",
                    setting,
                    rise,
                    +1,
                    "points",
                ),
                (
                    "table7 the loss rate raises OSPA more than the mass does",
                    setting,
                    more,
                    +1,
                    "points",
                ),
            ],
            f"table7/{world}",
        )
        cog = w["cog_time_s"].fillna(0.0) if "cog_time_s" in w else pd.Series(0.0, index=w.index)
        with_cog = bool((cog > 0).any())
        what = "the filter loop plus the deformable body's per-element CoG computation"
        if not with_cog:
            what = "the filter loop only (no per-element CoG computation in these runs' timed path)"
        x = w["mass"].to_numpy(dtype=float)
        y = (w["comp_time_s"] + cog).to_numpy(dtype=float) * 1e3
        est = slope(x, y)
        ids = w["trial"].to_numpy()
        uniq = np.unique(ids)
        rng = np.random.default_rng(1)
        reps = []
        for _ in range(2000):
            rows = np.concatenate(
                [np.flatnonzero(ids == uniq[i]) for i in rng.integers(0, len(uniq), len(uniq))]
            )
            reps.append(slope(x[rows], y[rows]))
        t = stats.bootstrap_test(est, np.array(reps), len(uniq))
        out += decide(
            [
                (
                    "table7 computation time rises with the mass",
                    f"world={world}, timed: {what}",
                    t,
                    +1,
                    "ms per kg",
                )
            ],
            f"table7/{world}/time",
        )
    return out


def mismatch_claims(df: pd.DataFrame) -> list[Claim]:
    """Per world knob value and reading: does some gamma > 0 beat gamma = 0 (OSPA, d-bar)?"""
    mm = open_loop(select(df, "mismatch"))
    mm = mm[mm["filter"] == "stb_phd"]
    out: list[Claim] = []
    for (knob, reading), grp in mm.groupby(["knob", "reading"]):
        base = grp[np.isclose(grp["gamma"], 0.0)]
        if base.empty:
            continue
        for metric in ("ospa_pct", "mean_error_cm"):
            family = [
                (
                    f"mismatch {METRIC_WORDS[metric]}: γ = {g:g} lower than γ = 0",
                    f"{knob}, reading={reading}",
                    stats.paired_test(paired(grp[np.isclose(grp["gamma"], g)], base, metric)),
                    -1,
                    UNITS[metric],
                )
                for g in sorted(grp["gamma"].unique())
                if g > 0
            ]
            out += decide(family, f"mismatch/{knob}/{reading}/{metric}")
    return out


def all_claims(df: pd.DataFrame) -> list[Claim]:
    df = with_settings(df)
    return table4_claims(df) + table5_claims(df) + table7_claims(df) + mismatch_claims(df)


def claims_frame(claims: list[Claim]) -> pd.DataFrame:
    """claims.csv: one row per claim and setting."""
    return pd.DataFrame([asdict(c) for c in claims], columns=CSV_COLUMNS + ["unit", "family"])[
        CSV_COLUMNS
    ]
