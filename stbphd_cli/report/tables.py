"""The report's tables: runs (Parquet + .hydra/config.yaml) -> one summary frame -> tables.

- Any runs: a table per sweep (the runs of one directory), one row per setting of the key
  columns that vary across its runs, each metric under its Parquet name with its mean, sd,
  the 95 % percentile-bootstrap interval of the mean and N (sweep_table).
- The paper's Tables 3, 4, 5 and 7 from the runs tagged experiment=tableN, our values beside
  the paper's (data/paper_tables.csv).

Reads only Parquet files and package data.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from stbphd_cli.io import read_metadata
from stbphd_cli.report.labels import (
    STB_DEFAULTS,
    fmt_numbers,
    metric_values,
    missing_reason,
    reading_of,
)

log = logging.getLogger("stbphd")
PAPER_CSV = "paper_tables.csv"  # package data of stbphd_cli.data (the top-level data/ folder)
NOT_IN_PAPER = "— (not in the paper)"

METRICS = {  # column -> label
    "ospa_pct": "OSPA (%)",
    "atcd_pct": "ATCD (%)",
    "mean_error_cm": "d̄ (cm)",
    "comp_time_s": "Comp. Time (s)",
    "tc_time_s": "TC Time (s)",
    "success": "Success rate",
}
TRACKING = ["ospa_pct", "atcd_pct", "mean_error_cm", "comp_time_s"]
GRASPING = ["tc_time_s", "success"]
# Paper's method names -> our registry names (docs/method.md §7).
TABLE4_ROWS = [
    ("MGSTM-LMB", "lmb"),
    ("TPMBM Filter", "tpmbm"),
    ("PHD-HA", "phd_ha"),
    ("DOA-AVS", "smc_phd"),
    ("STB-PHD", "stb_phd"),
    ("Starting Point", "starting_point"),
    ("GM-PHD (ours)", "gm_phd"),
    ("KF (ours)", "kf"),
    ("UKF (ours)", "ukf"),
]
TABLE3_ROWS = [
    (f"Track ({i + 1})", f"sim_v{v}")
    for i, v in enumerate(("020", "025", "030", "035", "040", "045"))
]
LEVEL = 0.95
RESAMPLES = 4000
SEED = 0


@dataclass(frozen=True)
class Run:
    path: Path
    config_hash: str
    mtime: float
    family: str  # hash of the config without its trial count
    trials: int


def config_family(config_yaml: str) -> tuple[str | None, int]:
    """A hash of a run's resolved config without `trials` (and the keys that change how a
    job runs, not what it computes), and its trial count: two runs of one family differ
    only in how many trials they ran, and trial i is the same in both (its own seed)."""
    import hashlib
    import json

    import yaml

    try:
        cfg = yaml.safe_load(config_yaml)
    except yaml.YAMLError:
        cfg = None
    if not isinstance(cfg, dict):
        return None, 0  # not a config we can read: the run is its own family
    trials = int(cfg.pop("trials", 0) or 0)
    for k in ("progress", "force", "fail_fast"):
        cfg.pop(k, None)
    digest = hashlib.sha256(json.dumps(cfg, sort_keys=True, default=str).encode()).hexdigest()[:16]
    return digest, trials


def discover(paths: list[Path]) -> list[Run]:
    """Every complete run under `paths` (a run: a .hydra/config.yaml beside both Parquet
    files written for that config); incomplete ones are skipped with a warning; of the runs
    of one config family (the same config but for the trial count, e.g. a reproduce pilot
    and its extension) the one with the most trials is kept, the newest of equals."""
    found: dict[str, Run] = {}
    for root in paths:
        for cfg in sorted(Path(root).rglob(".hydra/config.yaml")):
            d = cfg.parent.parent
            if d.parts and "report" in d.parts[-1:]:
                continue
            try:
                metas = [read_metadata(d / n) for n in ("trials.parquet", "summary.parquet")]
            except Exception as e:
                log.warning("skipping incomplete run %s: %s", d, " ".join(str(e).split())[:120])
                continue
            hashes = {m.get("stbphd.config_hash") for m in metas}
            if len(hashes) != 1 or None in hashes:
                log.warning(
                    "skipping incomplete run %s: its Parquet files are from different configs", d
                )
                continue
            digest = hashes.pop()
            family, trials = config_family(metas[1].get("stbphd.config", ""))
            family = family or digest
            run = Run(d, digest, (d / "summary.parquet").stat().st_mtime, family, trials)
            old = found.get(family)
            if old is None or (run.trials, run.mtime) > (old.trials, old.mtime):
                found[family] = run
    return sorted(found.values(), key=lambda r: str(r.path))


def load_summaries(runs: list[Run]) -> pd.DataFrame:
    frames = []
    for r in runs:
        df = pd.read_parquet(r.path / "summary.parquet")
        df["run_dir"] = str(r.path)
        frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


@dataclass(frozen=True)
class Interval:
    """A metric over trials (finite values only): mean, sd, the percentile-bootstrap
    interval [lo, hi] of the mean (mean_band) and N; lo, hi, sd NaN for N < 2."""

    mean: float
    lo: float
    hi: float
    sd: float
    n: int


def mean_band(values: np.ndarray, level: float = LEVEL):
    """Per column of values (N trials, ... columns; NaN: undefined): the mean over the
    trials with a value, the percentile-bootstrap interval (lo, hi) of that mean at `level`
    and the count n. The bootstrap: RESAMPLES resamples of the N trials with replacement,
    each a multinomial count vector w, its mean sum_i w_i x_i / sum_i w_i over the trials
    with a value (Efron & Tibshirani 1993, ch. 13); a fixed generator, so the same data give
    the same interval. A percentile interval of a mean lies within [min, max] of the values,
    so it never leaves the metric's range (OSPA >= 0, a rate in [0, 1]), unlike
    mean +- t s / sqrt(n) on skewed data. lo, hi NaN where n < 2. Hand-written rather than
    scipy.stats.bootstrap: that one cannot skip NaN within a resample."""
    v = np.asarray(values, dtype=float)
    shape, rows = v.shape[1:], v.shape[0]
    v = v.reshape(rows, int(np.prod(shape)))
    ok = np.isfinite(v)
    x, n = np.where(ok, v, 0.0), ok.sum(axis=0)
    lo = hi = np.full(v.shape[1], np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = x.sum(axis=0) / n
        if rows and (n >= 2).any():
            rng = np.random.default_rng(SEED)
            w = rng.multinomial(rows, np.full(rows, 1.0 / rows), size=RESAMPLES).astype(float)
            means = (w @ x) / (w @ ok)
            a = 100 * (1 - level) / 2
            with warnings.catch_warnings():  # a column without values: NaN, said by n
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, hi = np.nanpercentile(means, [a, 100 - a], axis=0)
    two = n >= 2
    lo = np.where(two, np.fmin(lo, mean), np.nan)  # the interval holds the estimate
    hi = np.where(two, np.fmax(hi, mean), np.nan)
    return tuple(a.reshape(shape) for a in (mean, lo, hi, n))


def interval(values: np.ndarray) -> Interval:
    """The Interval of a metric's per-trial values (NaN ignored)."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]  # resample the trials that have a value
    mean, lo, hi, n = (float(a) for a in mean_band(v))
    sd = float(np.nanstd(v, ddof=1)) if n >= 2 else float("nan")
    return Interval(mean if n else float("nan"), lo, hi, sd, int(n))


def fmt_interval(iv: Interval, missing: str = "n/a") -> str:
    """`mean [lo, hi] (N=n)`; `mean (N=1, no interval)`; `missing` without values."""
    if iv.n == 0:
        return missing
    if iv.n == 1:
        return f"{fmt_numbers([iv.mean], float('nan'))[0]} (N=1, no interval)"
    m, lo, hi = fmt_numbers([iv.mean, iv.lo, iv.hi], iv.hi - iv.lo)
    return f"{m} [{lo}, {hi}] (N={iv.n})"


def paper_table() -> pd.DataFrame:
    """The paper's values with their sources (data/paper_tables.csv), found through
    importlib.resources so that an installed wheel has them too."""
    from importlib.resources import files

    with files("stbphd_cli.data").joinpath(PAPER_CSV).open("r") as f:
        return pd.read_csv(f)


def paper_values(table: str) -> dict[tuple[str, str], float]:
    p = paper_table()
    p = p[p["table"] == table]
    return {(r.row, r.metric): float(r.value) for r in p.itertuples()}


def stat_columns(metric: str, iv: Interval) -> dict[str, float]:
    """A metric's numeric columns: `metric` (the mean), `_sd`, `_lo`, `_hi` (the interval
    of the mean), `_n`."""
    return {
        metric: iv.mean,
        f"{metric}_sd": iv.sd,
        f"{metric}_lo": iv.lo,
        f"{metric}_hi": iv.hi,
        f"{metric}_n": iv.n,
    }


def build_table(
    rows: list[tuple[str, pd.DataFrame]], metrics: list[str], paper: dict
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Markdown-ready and numeric tables: for each row label and metric, the paper's value
    beside ours (mean [interval] (N)); numeric: stat_columns and `metric_paper`."""
    md, num = [], []
    for label, df in rows:
        m_row, n_row = {"row": label}, {"row": label}
        for metric in metrics:
            name = METRICS.get(metric, metric)
            pv = paper.get((label, metric))
            m_row[f"{name} paper"] = NOT_IN_PAPER if pv is None else f"{pv:g}"
            if df.empty or metric not in df:
                iv, why = interval(np.array([])), "n/a: no runs for this row"
            else:
                iv, why = interval(metric_values(df, metric)), missing_reason(df, metric)
            m_row[f"{name} ours"] = fmt_interval(iv, why)
            n_row.update(stat_columns(metric, iv))
            n_row[f"{metric}_paper"] = np.nan if pv is None else pv
        md.append(m_row)
        num.append(n_row)
    return pd.DataFrame(md), pd.DataFrame(num)


def select(df: pd.DataFrame, tag: str, **eq) -> pd.DataFrame:
    if df.empty:
        return df
    out = df[df["tag"] == tag]
    for k, v in eq.items():
        out = out[np.isclose(out[k], v)] if isinstance(v, float) else out[out[k] == v]
    return out


def tracking_and_grasping(rows: list[tuple[str, pd.DataFrame]], paper: dict):
    """Tracking metrics from the open-loop runs (controller none: every method on the same
    trajectories); TC Time and success from the runs with posture correction (TC Time over
    the successful grasps)."""

    def loop(d: pd.DataFrame, c: str) -> pd.DataFrame:
        return d[d["controller"] == c] if not d.empty and "controller" in d else d.iloc[0:0]

    md1, num1 = build_table([(lb, loop(d, "none")) for lb, d in rows], TRACKING, paper)
    ok = [(lb, loop(d, "posture")) for lb, d in rows]
    ok = [
        (
            lb,
            d.assign(
                tc_time_s=d["tc_time_s"].where(d["success"]), success=d["success"].astype(float)
            ),
        )
        if not d.empty
        else (lb, d)
        for lb, d in ok
    ]
    md2, num2 = build_table(ok, GRASPING, paper)
    return (
        pd.concat([md1, md2.drop(columns="row")], axis=1),
        pd.concat([num1, num2.drop(columns="row")], axis=1),
    )


def with_setting(
    frames: list[tuple[str, pd.DataFrame, pd.DataFrame]],
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Stack per-setting (markdown, numeric) tables with a leading `setting` column."""
    if not frames:
        return pd.DataFrame(), pd.DataFrame()
    md = pd.concat(
        [m.assign(setting=s)[["setting", *m.columns]] for s, m, _ in frames], ignore_index=True
    )
    num = pd.concat(
        [n.assign(setting=s)[["setting", *n.columns]] for s, _, n in frames], ignore_index=True
    )
    return md, num


def worlds_of(df: pd.DataFrame) -> list[str]:
    """The worlds the runs were made in (older runs without the column: ideal)."""
    if df.empty:
        return []
    return sorted(df["world"].fillna("ideal").unique()) if "world" in df else ["ideal"]


def in_world(df: pd.DataFrame, world: str) -> pd.DataFrame:
    return df[df["world"].fillna("ideal") == world] if "world" in df else df


def predicted(df: pd.DataFrame, prediction: str) -> pd.DataFrame:
    return df[df["prediction"].fillna("force") == prediction] if "prediction" in df else df


PAPER_KINEMATIC = ("lmb", "tpmbm", "phd_ha", "smc_phd")  # the paper's generic baselines


def table4(df: pd.DataFrame):
    """Per world, the paper's setting (its four baselines kinematic, STB-PHD, the starting
    point and our sanity filters with the force) and the fair one (every filter given the
    force), every method on the same trajectories."""
    t4 = select(df, "table4")
    frames = []
    for world in worlds_of(t4):
        w = in_world(t4, world)
        for name_, kin in (("paper setting", PAPER_KINEMATIC), ("fair setting", ())):
            rows = [
                (label, predicted(w[w["filter"] == name], "kinematic" if name in kin else "force"))
                for label, name in TABLE4_ROWS
            ]
            frames.append(
                (f"world={world}, {name_}", *tracking_and_grasping(rows, paper_values("table4")))
            )
    return with_setting(frames)


def reading_label(df: pd.DataFrame) -> pd.Series:
    """reading_of every row, computed once per distinct reading (a run has 10^4-10^6 rows and
    a handful of readings)."""
    keys = [k for k in ("filter", *STB_DEFAULTS) if k in df.columns]
    if not keys or df.empty:
        return pd.Series(
            [reading_of(r) for r in df.itertuples(index=False)], index=df.index, dtype=object
        )
    group = df.groupby(keys, dropna=False, sort=False).ngroup()
    first = group.drop_duplicates()
    labels = {
        g: reading_of(r)
        for g, r in zip(first, df.loc[first.index, keys].itertuples(index=False), strict=True)
    }
    return group.map(labels).astype(object)


def table5(df: pd.DataFrame):
    """The gamma ablation per world and reading of Algorithm 1."""
    t5 = select(df, "table5")
    frames = []
    t5 = t5.assign(reading=reading_label(t5) if not t5.empty else "")
    for world in worlds_of(t5) or ["ideal"]:
        w = in_world(t5, world)
        for reading in sorted(w["reading"].unique()) or ["default"]:
            r = w[w["reading"] == reading]
            rows = [(f"gamma={g:g}", r[np.isclose(r["gamma"], g)]) for g in (0, 0.3, 0.5, 0.7, 1)]
            frames.append(
                (
                    f"world={world}, reading={reading}",
                    *build_table(rows, TRACKING, paper_values("table5")),
                )
            )
    return with_setting(frames)


def table7(df: pd.DataFrame):
    t7 = select(df, "table7")
    frames = []
    for world in worlds_of(t7) or ["ideal"]:
        w = in_world(t7, world)
        rows = [
            (
                f"mass={m} loss={lo}",
                w[np.isclose(w["mass"], float(m)) & np.isclose(w["loss"], float(lo))],
            )
            for m in ("5.25", "5.42", "5.74")
            for lo in ("0.05", "0.10", "0.15")
        ]
        frames.append((f"world={world}", *tracking_and_grasping(rows, paper_values("table7"))))
    return with_setting(frames)


def table3(df: pd.DataFrame):
    metrics = [f"{w}_{a}" for w in ("initial", "end") for a in "xyz"]
    renamed = (
        df.rename(
            columns={f"true_start_{a}_cm": f"initial_{a}" for a in "xyz"}
            | {f"true_end_{a}_cm": f"end_{a}" for a in "xyz"}
        )
        if not df.empty
        else df
    )
    rows = [(label, select(renamed, "table3", meat=name)) for label, name in TABLE3_ROWS]
    return build_table(rows, metrics + ["mean_error_cm"], paper_values("table3"))


def recordings_table(rec: pd.DataFrame) -> pd.DataFrame:
    """One row per recorded run: the metrics that need no truth, and the truth-based ones or
    why they are missing."""
    rows = []
    for r in rec.itertuples():
        row = {
            "recording": r.source,
            "filter": r.filter,
            "loss fraction": f"{r.loss_fraction:.3f}",
            "Comp. Time (s)": f"{r.comp_time_s:.4g}",
        }
        for metric in ("ospa_pct", "atcd_pct", "mean_error_cm"):
            v = getattr(r, metric)
            row[METRICS[metric]] = (
                f"{v:.3g}" if np.isfinite(v) else "n/a: the recording has no ground truth"
            )
        rows.append(row)
    return pd.DataFrame(rows)


TABLES = {"table3": table3, "table4": table4, "table5": table5, "table7": table7}
