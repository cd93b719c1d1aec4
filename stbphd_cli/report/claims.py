"""Every pre-registered claim (conf/claims.yaml, design.py) decided on the runs (stats.py).

Data flow: summaries -> per claim group and setting, the units (one value per trial: a paired
difference, a within-trial fit, a log ratio of run times) -> coincident methods merged
(`stats.coincide`: they are one method here, said in a note) -> families (claims sharing a
family name and a setting) -> Bonferroni within each family -> one row per claim. The
paper's targets (its gamma*, the sign of its differences and trends) are read from
data/paper_tables.csv, never typed here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from stbphd_cli.report import stats
from stbphd_cli.report.design import ClaimSpec, Design
from stbphd_cli.report.labels import STB_DEFAULTS, reading_of
from stbphd_cli.report.tables import TABLE4_ROWS, paper_table

CSV_COLUMNS = ["claim", "setting", "verdict", "estimand", "effect", "ci_low", "ci_high", "p", "n"]
CSV_COLUMNS += ["sesoi", "level", "m", "family", "direction", "paper", "track_loss_effect"]
CSV_COLUMNS += ["dbar_effect", "unit", "note"]
WORDS = {
    "ospa_pct": "OSPA",
    "gospa_cm": "GOSPA",
    "atcd_pct": "ATCD",
    "mean_error_cm": "d̄",
    "track_loss": "track loss",
    "comp_time_s": "computation time",
    "tc_time_s": "TC Time",
}
UNITS = {
    "ospa_pct": "points",
    "gospa_cm": "cm",
    "atcd_pct": "points",
    "track_loss": "fraction of steps",
    "comp_time_s": "log ratio",
    "tc_time_s": "sign share",
}
LABELS = dict((n, lb) for lb, n in TABLE4_ROWS)
PAPER_KINEMATIC = ("lmb", "tpmbm", "phd_ha", "smc_phd")  # the paper's generic trackers
SETTINGS = {
    "paper": "paper setting: baselines kinematic, STB-PHD given the force",
    "fair": "fair setting: every filter given the force",
}
READINGS = {"default": "default", "reference_init=known+compensation=both+reweight=True": "paper"}
KEYS = ["seed", "trial"]


@dataclass(frozen=True)
class Row:
    """One line of claims.csv (CSV_COLUMNS), with the units it was decided on (not written)."""

    claim: str
    setting: str
    verdict: str
    estimand: str
    effect: float
    ci_low: float
    ci_high: float
    p: float
    n: int
    sesoi: float
    level: float
    m: int
    family: str
    direction: str
    paper: str
    track_loss_effect: float
    dbar_effect: float
    unit: str
    note: str
    id: str = ""
    units: tuple = field(default=(), repr=False)
    per_trial: int = 1  # units per trial index (Table 3: one per volume)

    def sentence(self) -> str:
        """One line of the report, every number from this row."""
        unit = f" {self.unit}" if self.unit else ""
        text = (
            f"**{self.claim}** ({self.setting}): **{self.verdict}** — {self.estimand} "
            f"{self.effect:+.3g}{unit}, {100 * self.level:.4g} % interval "
            f"[{self.ci_low:+.3g}, {self.ci_high:+.3g}] against ±{self.sesoi:g}, "
            f"p = {self.p:.2g} (m = {self.m}), N = {self.n}"
        )
        if np.isfinite(self.track_loss_effect):
            text += f"; track loss {self.track_loss_effect:+.3g}, d̄ {self.dbar_effect:+.3g} cm"
        return text + (f"; {self.note}" if self.note else "") + "."


@dataclass(frozen=True)
class Candidate:
    """A claim before its family is known: the estimate and what the row says beside it."""

    spec: ClaimSpec
    claim: str
    setting: str
    est: object
    sign: int
    units: np.ndarray
    track_loss: float = float("nan")
    dbar: float = float("nan")
    note: str = ""
    scope: str = ""  # the family's setting, when the printed one names the pair compared
    per_trial: int = 1  # units per trial index (Table 3: one per volume)

    @property
    def family_key(self) -> tuple[str, str]:
        return self.spec.family, self.scope or self.setting


def with_settings(df: pd.DataFrame) -> pd.DataFrame:
    """The summary with the columns the settings split on (older runs: ideal, force)."""
    df = df.copy()
    defaults = (("world", "ideal"), ("prediction", "force"), ("knob", ""), ("controller", "none"))
    for col, default in defaults + (("tag", ""),):
        df[col] = df[col].fillna(default) if col in df else default
    for col in STB_DEFAULTS:
        if col not in df:
            df[col] = ""
    df["reading"] = [reading_of(r) for r in df.itertuples(index=False)]
    if "run_dir" not in df:
        df["run_dir"] = ""
    return df


def paper_sign(table: str, subject: str, other: str, metric: str) -> int | None:
    """The sign of the paper's subject - other on metric (None if the paper lacks either)."""
    p = paper_table()
    p = p[(p["table"] == table) & (p["metric"] == metric)].set_index("row")["value"]
    if subject not in p or other not in p:
        return None
    return int(np.sign(p[subject] - p[other]))


def paper_gamma_star() -> float:
    p = paper_table()
    p = p[(p["table"] == "table5") & (p["metric"] == "ospa_pct")]
    return float(p.loc[p["value"].idxmin(), "row"].split("=")[1])


def paper_trend(metric: str) -> int:
    """The sign of the least-squares slope of the paper's Table 5 metric against gamma."""
    p = paper_table()
    p = p[(p["table"] == "table5") & (p["metric"] == metric)]
    g = p["row"].str.split("=").str[1].astype(float).to_numpy()
    return int(np.sign(np.polyfit(g, p["value"].to_numpy(dtype=float), 1)[0]))


def per_trial(arm: pd.DataFrame, metric: str, n: int) -> pd.Series:
    """An arm's value per (seed, trial) for trials < n; run times: the log of the fastest of
    the arm's repeated runs (one per run directory), so no chunk time is ever divided by N.
    The fastest, not the median: what else runs on the machine only ever adds time, so the
    minimum is the estimate of the computation's own cost (timeit's rule; measured on two
    `reproduce --quick` runs, the run-to-run sd of a trial's log time is 0.06-0.11 with the
    minimum of 3 runs against 0.11-0.22 with the median: docs/metrics.md)."""
    a = arm[arm["trial"] < n]
    if metric == "comp_time_s":
        return np.log(a.groupby(KEYS)[metric].min())
    return a.set_index(KEYS)[metric]


def jointly_fastest(arms: list[pd.DataFrame], n: int) -> list[pd.Series]:
    """The log run times of several arms per (seed, trial) for trials < n, all from one
    repeat: the one in which the arms ran fastest together (the least sum of their log
    times). The timing experiments' jobs take turns trial by trial, so within a repeat a
    trial's arms ran milliseconds apart and a slow spell of the machine fell on them alike;
    each arm's own fastest could pair one arm's quiet moment with another's slow spell.
    Without a repeat on every row (runs written before it was a column), each arm's fastest
    (per_trial)."""
    if any("repeat" not in a or a["repeat"].isna().any() for a in arms):
        return [per_trial(a, "comp_time_s", n) for a in arms]
    logs = pd.concat(
        [np.log(a[a["trial"] < n].groupby([*KEYS, "repeat"])["comp_time_s"].min()) for a in arms],
        axis=1,
        join="inner",
        keys=range(len(arms)),
    )
    best = logs.sum(axis=1).groupby(level=KEYS).idxmin()
    picked = logs.loc[list(best)].droplevel("repeat")
    return [picked[i] for i in range(len(arms))]


def tc_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """TC Time a - b with a failed grasp (NaN) later than any completed one; both failed: tie."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    fa, fb = np.isnan(a), np.isnan(b)
    d = np.where(fa | fb, 0.0, a - b)
    return np.where(fa & ~fb, np.inf, np.where(fb & ~fa, -np.inf, d))


def estimate(spec: ClaimSpec, units: np.ndarray):
    if spec.estimand == "sign_share":
        return stats.sign_share(units)
    return stats.trimmed(units)


def side_effects(a: pd.DataFrame, b: pd.DataFrame, n: int) -> tuple[float, float]:
    """Track loss and d-bar beside an error claim: the mean of their paired a - b (descriptive:
    a mean, so that the few trials that lose the target show)."""
    out = []
    for metric in ("track_loss", "mean_error_cm"):
        if metric not in a or metric not in b:
            out.append(float("nan"))
            continue
        d = (per_trial(a, metric, n) - per_trial(b, metric, n)).dropna().to_numpy()
        out.append(float(d.mean()) if d.size else float("nan"))
    return out[0], out[1]


def same_as(a: pd.DataFrame, b: pd.DataFrame, n: int, metric: str) -> float:
    """max |a - b| of metric over the trials < n if the two arms coincide on it (then every
    claim on it would print the same row twice), else NaN."""
    x, y = (
        f[f["trial"] < n].drop_duplicates(KEYS).set_index(KEYS)[[metric]].sort_index()
        for f in (a, b)
    )
    if not x.index.equals(y.index):
        return float("nan")
    return stats.coincide(x.to_numpy(), y.to_numpy())


def paired(spec: ClaimSpec, claim, setting, a, b, sign, n, note="") -> Candidate | None:
    """The comparison a - b of spec.metric over the trials both have (< n)."""
    if a.empty or b.empty or spec.metric not in a or spec.metric not in b:
        return None
    if spec.timing:
        x, y = jointly_fastest([a, b], n)
    else:
        x, y = per_trial(a, spec.metric, n), per_trial(b, spec.metric, n)
    x, y = (v.to_numpy(dtype=float) for v in x.align(y, join="inner"))
    d = tc_difference(x, y) if spec.metric == "tc_time_s" else x - y
    tl, dbar = (
        (np.nan, np.nan) if spec.timing or spec.metric == "tc_time_s" else side_effects(a, b, n)
    )
    return Candidate(spec, claim, setting, estimate(spec, d), sign, d, tl, dbar, note)


def merge_coincident(
    arms: list[tuple[str, pd.DataFrame]], n: int, metric: str, where: str, notes: list
) -> list[tuple[str, pd.DataFrame]]:
    """Arms whose metric coincides on every trial become one (the first keeps its frame, the
    labels join), before any family is formed; the note says by how much they agree."""
    kept: list[tuple[str, pd.DataFrame]] = []
    for label, frame in arms:
        for i, (klabel, kframe) in enumerate(kept):
            gap = np.nan if frame.empty or kframe.empty else same_as(kframe, frame, n, metric)
            if np.isfinite(gap):
                kept[i] = (f"{klabel} = {label}", kframe)
                notes.append(
                    f"{where}: {klabel} and {label} coincide to {gap:.1g} in this scenario "
                    f"({WORDS.get(metric, metric)} on every trial): one comparison"
                )
                break
        else:
            kept.append((label, frame))
    return kept


def sel(df: pd.DataFrame, **eq) -> pd.DataFrame:
    for k, v in eq.items():
        df = df[np.isclose(df[k], v)] if isinstance(v, float) else df[df[k] == v]
    return df


def reading_name(label: str) -> str:
    return READINGS.get(label, label)


def versus(spec: ClaimSpec, df: pd.DataFrame, notes: list) -> list[Candidate]:
    """The subject against each of spec.versus, per world and setting (Table 4)."""
    out = []
    data = sel(df, tag=spec.experiment, controller=spec.controller)
    for world in spec.worlds:
        w = sel(data, world=world)
        for setting in spec.settings:
            pred = {
                nm: "kinematic" if setting == "paper" and nm in PAPER_KINEMATIC else "force"
                for nm in spec.versus
            }
            subject = sel(w, filter=spec.subject, prediction="force", reading="default")
            arms = [
                (LABELS.get(nm, nm), sel(w, filter=nm, prediction=pred[nm])) for nm in spec.versus
            ]
            text = f"world={world}, {SETTINGS[setting]}"
            if spec.controller != "none":
                text += ", posture-corrected runs (failed grasps last)"
            if spec.timing:
                text += ", per-trial CPU time (the repeat in which both ran fastest together)"
            else:  # a method that coincides with the subject or another is one method here
                arms = [(LABELS[spec.subject], subject), *arms]
                arms = merge_coincident(arms, spec.n, spec.metric, text, notes)
                if arms and arms[0][0] != LABELS[spec.subject]:
                    notes.append(f"{text}: no comparison with {arms[0][0].split(' = ', 1)[1]}")
                arms = arms[1:]
            for label, arm in arms:
                sign = spec.sign
                if sign is None:
                    first = label.split(" = ")[0]
                    sign = paper_sign("table4", LABELS[spec.subject], first, spec.paper_metric)
                    if sign is None:
                        continue
                word = {-1: "lower than", 1: "higher than", 0: "no different from"}[sign]
                claim = spec.claim.format(word=word, other=label)
                c = paired(spec, claim, text, subject, arm, sign, spec.n)
                if c is not None and spec.estimand == "sign_share":
                    # A share of a few tied pairs can repeat another pair's numbers exactly:
                    # the printed setting names the pair, the family stays the setting's.
                    pair = f"{text}; pairs {LABELS[spec.subject]} - {label}"
                    c = replace(c, setting=pair, scope=text)
                if c is not None:
                    out.append(c)
    return out


def by_reading(spec: ClaimSpec, df: pd.DataFrame):
    """(world, reading name, frame) of spec's STB-PHD runs, per world and listed reading."""
    data = sel(df, tag=spec.experiment, controller=spec.controller, filter="stb_phd")
    for world in spec.worlds:
        w = sel(data, world=world)
        names = w["reading"].map(reading_name)
        for reading in spec.readings or ("default",):
            yield world, reading, w[names == reading]


def optimum(spec: ClaimSpec, df: pd.DataFrame, notes: list) -> list[Candidate]:
    """The interior optimum as ONE intersection-union claim: metric at gamma* lower than at
    every gamma of spec.against (Table 5)."""
    best = paper_gamma_star() if spec.best == "paper" else float(spec.best)
    out = []
    for world, reading, grp in by_reading(spec, df):
        arm = sel(grp, gamma=best)
        setting = f"world={world}, reading={reading}"
        parts, units = [], []
        for g in spec.against:
            other = sel(grp, gamma=float(g))
            if arm.empty or other.empty:
                break
            c = paired(spec, "", setting, arm, other, -1, spec.n)
            if c is None:
                break
            parts.append(c.est)
            units.append(c.units)
        else:
            if parts:
                est = stats.AllOf(tuple(parts), -1)
                worst = int(np.argmax([p.effect for p in parts]))
                tl, dbar = side_effects(arm, sel(grp, gamma=float(spec.against[worst])), spec.n)
                what = " and ".join(f"γ = {g:g}" for g in spec.against)
                claim = spec.claim.format(best=f"{best:g}", against=what)
                out.append(Candidate(spec, claim, setting, est, -1, units[worst], tl, dbar))
    return out


def fit_effect(g: pd.DataFrame, y: str, factor: str, covariates: tuple, span: float) -> float:
    """Within one trial: the least-squares coefficient of factor in y ~ 1 + factor +
    covariates over the trial's cells, times the factor's tested range."""
    g = g[np.isfinite(g[y].to_numpy(dtype=float))]
    cols = [factor, *[c for c in covariates if g[c].nunique() > 1]]
    if g[factor].nunique() < 2:
        return float("nan")
    v = g[y].to_numpy(dtype=float)
    if np.ptp(v) == 0:
        return 0.0  # exactly: a constant metric has no trend (lstsq would leave ~1e-17)
    X = np.column_stack([np.ones(len(g)), g[cols].to_numpy(dtype=float)])
    return float(np.linalg.lstsq(X, v, rcond=None)[0][1] * span)


def trend_units(spec: ClaimSpec, grp: pd.DataFrame, metric: str) -> np.ndarray:
    """One value per trial < n: the within-trial fitted effect of spec.factor over its range
    (run times: of the log time, every cell's from the repeat in which the trial's cells ran
    fastest together: jointly_fastest; TC Time: the sign of the later-minus-earlier count
    between the highest and the lowest level, failed grasps last)."""
    g = grp[grp["trial"] < spec.n]
    if metric == "comp_time_s":
        cells = [spec.factor, *spec.covariates]
        groups = list(g.groupby(cells))
        times = jointly_fastest([c for _, c in groups], spec.n)
        frames = [
            t.rename(metric).reset_index().assign(**dict(zip(cells, k, strict=True)))
            for (k, _), t in zip(groups, times, strict=True)
        ]
        g = pd.concat(frames, ignore_index=True) if frames else g
    span = float(np.ptp(g[spec.factor])) if len(g) else 0.0
    out = []
    for _, t in g.groupby(KEYS):
        if metric == "tc_time_s":  # highest against lowest level, cell by cell
            ends = [
                t[np.isclose(t[spec.factor], x)].sort_values(list(spec.covariates))[metric]
                for x in (t[spec.factor].max(), t[spec.factor].min())
            ]
            out.append(float(np.sign(np.sign(tc_difference(*ends)).sum())))
        else:
            out.append(fit_effect(t, metric, spec.factor, spec.covariates, span))
    return np.asarray(out, dtype=float)


def trend(spec: ClaimSpec, df: pd.DataFrame, notes: list) -> list[Candidate]:
    """A trend in spec.factor within trials (Tables 5 and 7), per world (and reading)."""
    out = []
    for world, reading, grp in by_reading(spec, df):
        if grp.empty or spec.metric not in grp or grp[spec.factor].nunique() < 2:
            continue
        setting = f"world={world}"
        if spec.readings:
            setting += f", reading={reading}"
        if spec.covariates:
            setting += f", per-trial fit over {spec.factor} × {' × '.join(spec.covariates)}"
        setting += ", open loop" if spec.controller == "none" else ", posture-corrected runs"
        if spec.timing:
            setting += ", per-trial CPU time (the repeat in which they ran fastest together)"
        levels = sorted(grp[spec.factor].unique())
        lo, hi = (sel(grp, **{spec.factor: float(x)}) for x in (levels[0], levels[-1]))
        if not spec.timing and spec.metric != "tc_time_s":
            gap = np.nan if spec.covariates else same_as(lo, hi, spec.n, spec.metric)
            if np.isfinite(gap):
                notes.append(
                    f"{setting}: {spec.factor} changes nothing (outputs coincide to {gap:.1g})"
                )
                continue
        units = trend_units(spec, grp, spec.metric)
        sign = spec.sign if spec.sign is not None else paper_trend(spec.paper_metric)
        word = {-1: "falls", 1: "rises", 0: "does not change materially"}[sign]
        note = ""
        if spec.covariates and spec.metric not in ("comp_time_s", "tc_time_s"):
            g = grp[(grp["trial"] < spec.n) & np.isfinite(grp[spec.metric])]
            fac = [spec.factor, *spec.covariates]
            eta = stats.partial_eta2(g[spec.metric], g[fac].to_numpy(dtype=float), g["trial"])
            note = "partial η² with trial blocks: " + ", ".join(
                f"{f} {e:.3f}" for f, e in zip(fac, eta, strict=True)
            )
        side = {"track_loss": float("nan"), "mean_error_cm": float("nan")}
        if not spec.timing and spec.metric != "tc_time_s":
            for k in side:
                u = trend_units(spec, grp, k) if k in grp else np.zeros(0)
                u = u[np.isfinite(u)]
                side[k] = float(u.mean()) if u.size else float("nan")
        tl, dbar = side["track_loss"], side["mean_error_cm"]
        claim = spec.claim.format(word=word)
        out.append(
            Candidate(spec, claim, setting, estimate(spec, units), sign, units, tl, dbar, note)
        )
    return out


def slope(t: np.ndarray, y: np.ndarray) -> float:
    """The least-squares slope sum (t - mean t)(y - mean y) / sum (t - mean t)^2."""
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    dt = t - t.mean()
    return float(dt @ (y - y.mean()) / (dt @ dt)) if ok.sum() > 1 else float("nan")


def drift(spec: ClaimSpec, df: pd.DataFrame, notes: list) -> list[Candidate]:
    """Table 3's "no drift": the per-trial slope (cm/s) of the reference's distance to the
    truth, or of the per-step OSPA, over the lift, every volume's trials pooled."""
    out = []
    data = sel(df, tag=spec.experiment)
    for world in spec.worlds:
        w = sel(data, world=world)
        units = []
        for run in sorted(w["run_dir"].unique()):
            steps = pd.read_parquet(Path(run) / "trials.parquet")
            steps = steps[steps["trial"] < spec.n]
            for _, s in steps.groupby("trial"):
                if spec.series == "ref":
                    e = (
                        np.linalg.norm(
                            s[[f"ref_{a}_m" for a in "xyz"]].to_numpy()
                            - s[[f"true_{a}_m" for a in "xyz"]].to_numpy(),
                            axis=1,
                        )
                        * 100.0
                    )
                else:
                    e = s["ospa_cm"].to_numpy(dtype=float)
                units.append(slope(s["t"].to_numpy(dtype=float), e))
        if units:
            u = np.asarray(units)
            setting = f"world={world}, {w['meat'].nunique()} volumes pooled"
            c = Candidate(spec, spec.claim, setting, estimate(spec, u), 0, u)
            out.append(replace(c, per_trial=int(w["meat"].nunique())))
    return out


def mismatch(spec: ClaimSpec, df: pd.DataFrame, notes: list) -> list[Candidate]:
    """Per world knob value and reading: each gamma of spec.gammas against gamma = 0 (gammas
    whose metric coincides merged first)."""
    out = []
    mm = sel(df, tag=spec.experiment, controller=spec.controller, filter="stb_phd")
    for (knob, label), grp in mm.groupby(["knob", "reading"], sort=True):
        setting = f"world={grp['world'].iloc[0]}, knob {knob}, reading={reading_name(label)}"
        arms = [(f"γ = {g:g}", sel(grp, gamma=float(g))) for g in (0.0, *spec.gammas)]
        arms = merge_coincident(arms, spec.n, spec.metric, setting, notes)
        base = arms[0][1]  # gammas that give gamma = 0's output joined it (said in the notes)
        for arm_label, arm in arms[1:]:
            claim = spec.claim.format(arm=arm_label)
            out.append(paired(spec, claim, setting, arm, base, spec.sign, spec.n))
    return out


KIND = {"versus": versus, "optimum": optimum, "trend": trend, "drift": drift, "mismatch": mismatch}


def agreement(spec: ClaimSpec, verdict: str, sign: int) -> str:
    """Whether the verdict agrees with the paper's claim ('' for claims the paper does not
    make: our sanity filters, the mismatch map)."""
    if not spec.paper_claim:
        return ""
    if verdict == "undecided":
        return "open"
    ok = {"supported": sign != 0, "equivalent": sign == 0, "contradicted": False}[verdict]
    return "agrees" if ok else "disagrees"


def decide_families(cands: list[Candidate], alpha: float) -> list[Row]:
    """Bonferroni within each family (claims sharing a family name and a setting)."""
    size: dict[tuple[str, str], int] = {}
    for c in cands:
        size[c.family_key] = size.get(c.family_key, 0) + 1
    rows = []
    for c in cands:
        m = size[c.family_key]
        d = stats.decide(c.est, c.sign, c.spec.sesoi, m, alpha)
        direction = {-1: "lower", 1: "higher", 0: "equal"}[c.sign]
        rows.append(
            Row(
                c.claim,
                c.setting,
                d.verdict,
                c.est.estimand,
                float(c.est.effect),
                d.ci_low,
                d.ci_high,
                d.p,
                int(c.est.n),
                float(c.spec.sesoi),
                d.level,
                m,
                f"{c.spec.family}/{c.setting}",
                direction,
                agreement(c.spec, d.verdict, c.sign),
                c.track_loss,
                c.dbar,
                c.spec.unit or UNITS.get(c.spec.metric, ""),
                c.note,
                c.spec.id,
                tuple(c.units),
                c.per_trial,
            )
        )
    return rows


def all_claims(df: pd.DataFrame, design: Design) -> tuple[list[Row], list[str]]:
    """Every claim of the design on the runs in df (with_settings applied), and the notes
    (coincident methods, settings without an effect)."""
    notes: list[str] = []
    cands = []
    for spec in design.claims:
        for c in KIND[spec.kind](spec, df, notes):
            if c is None:
                continue
            u = c.units[~np.isnan(c.units)]
            if u.size and np.all(u == u[0]):  # no spread: nothing to infer, no row
                notes.append(
                    f"{c.setting}: {c.claim}: all {u.size} trials give {u[0]:g} (no spread)"
                )
                continue
            cands.append(c)
    return decide_families(cands, design.alpha), list(dict.fromkeys(notes))


def claims_frame(rows: list[Row]) -> pd.DataFrame:
    """claims.csv: one row per claim and setting."""
    return pd.DataFrame([asdict(replace(r, units=())) for r in rows], columns=CSV_COLUMNS)
