"""Figures of any runs (matplotlib): error vs time, 3-D trajectories and a metric against a
key; the paper's figures (paper_figures.py) are drawn with them.

Every figure is titled with the keys all its curves share (world, filter, prediction,
reading, mass, loss, ...) and its N; a curve is one setting of the keys that vary (never
an average over worlds or predictions); a curve equal to an earlier one says so in the
legend, curves differ in colour, dash and marker (a setting looks the same in every panel)
and points are offset sideways, so none hides another; intervals are the percentile
bootstrap of the mean (tables.mean_band), inside the metric's range (never below zero for
OSPA). Written in every requested format: PNG at the requested dpi, PDF and SVG as vectors.
"""

from __future__ import annotations

import logging
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from stbphd_cli.io import atomic_write  # noqa: E402
from stbphd_cli.report.labels import metric_values  # noqa: E402
from stbphd_cli.report.sweeps import (  # noqa: E402
    NUMERIC_KEYS,
    describe,
    setting_label,
    settings,
    varying,
    with_reading,
)
from stbphd_cli.report.tables import interval, mean_band  # noqa: E402
from stbphd_cli.units import to_cm  # noqa: E402

logging.getLogger("fontTools").setLevel(logging.WARNING)  # its font subsetting (PDF) is chatty
FORMATS = ("png", "pdf", "svg")
DPI = 200
MAX_PANELS = 12  # trajectories: settings drawn in one figure (the title says if more exist)
MAX_CURVES = 12  # the report's sweep figures: more curves than this are not drawn (said)
MARKERS = ("o", "s", "D", "^", "v", "P", "X", "*", "<", ">", "h", "p")
DASHES = ("-", "--", "-.", ":")
VECTOR_TEXT = {"pdf.fonttype": 42, "svg.fonttype": "none"}
MAIN = ("ospa_pct", "atcd_pct", "mean_error_cm")
LABELS = {  # axis labels: the column name and its unit
    "ospa_pct": "ospa_pct (% of c)",
    "atcd_pct": "atcd_pct (% of c)",
    "mean_error_cm": "mean_error_cm (d̄, cm)",
    "error_cm": "error_cm (cm)",
}


@dataclass(frozen=True)
class Output:
    """Where figures go and how: a folder, the formats, the PNG resolution."""

    dir: Path
    formats: tuple[str, ...] = ("png", "pdf")
    dpi: int = DPI


def save(fig, out: Output, stem: str) -> list[Path]:
    """The figure as `stem.<format>` in out.dir for each format, each written atomically;
    text stays text in PDF (TrueType) and SVG, so a paper's editor can change it."""
    try:
        with matplotlib.rc_context(VECTOR_TEXT):
            return [
                atomic_write(
                    out.dir / f"{stem}.{f}",
                    lambda tmp, f=f: fig.savefig(tmp, dpi=out.dpi, format=f),
                )
                for f in out.formats
            ]
    finally:
        plt.close(fig)


def n_text(counts: list[int]) -> str:
    """N per curve (or point): one number, or the range."""
    counts = [int(c) for c in counts if c]
    if not counts:
        return "N=0"
    lo, hi = min(counts), max(counts)
    return f"N={lo}" if lo == hi else f"N={lo}-{hi}"


def title(fig, what: str, df: pd.DataFrame, skip=(), n: str = "") -> None:
    """Suptitle: what the figure shows, the keys its curves share, N."""
    shared = ", ".join(describe(with_reading(df), skip=skip))
    text = f"{what}. {shared}" if shared else what
    fig.suptitle(f"{textwrap.fill(text, 120)}\n{n or n_text([len(df)])}", fontsize=9)


def style(i: int) -> dict:
    """The i-th setting's colour, marker, dash and width, the same in every panel (later
    curves thinner, drawn on top)."""
    return {
        "color": f"C{i % 10}",
        "marker": MARKERS[i % len(MARKERS)],
        "linestyle": DASHES[i % len(DASHES)],
        "linewidth": max(0.9, 2.4 - 0.3 * i),
    }


def legend_labels(curves: list[tuple[str, np.ndarray]]) -> list[str]:
    """The labels, a curve equal (to rounding) to an earlier one saying which."""
    out = []
    for i, (lab, y) in enumerate(curves):
        same = next(
            (
                curves[j][0]
                for j in range(i)
                if np.shape(curves[j][1]) == np.shape(y)
                and np.allclose(curves[j][1], y, rtol=1e-9, atol=1e-12, equal_nan=True)
            ),
            None,
        )
        out.append(f"{lab} (= {same})" if same else lab)
    return out


def legend_outside(ax) -> None:
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


def determined(df: pd.DataFrame, key: str, by: list[str]) -> bool:
    """Whether `key` has one value for each combination of `by` (e.g. the reading, given the
    filter and its prediction)."""
    if not by:
        return False
    groups = df.groupby([df[b].astype(str) for b in by])[key]
    return bool((groups.nunique(dropna=False) <= 1).all())


def curve_keys(df: pd.DataFrame, x: str | None, panel_keys: list[str]) -> list[str]:
    """The keys that split the curves: those that vary but for the x key, the panels' keys
    and the seed, less any the others determine (meat by mass, dropout by loss, the
    reading by filter and prediction): it would split no point, only the curves."""
    df = with_reading(df)
    keys = [k for k in varying(df) if k not in (x, "seed", *panel_keys)]
    for k in keys[::-1]:
        others = [c for c in (x, *panel_keys, *keys) if c is not None and c != k]
        if determined(df, k, others):
            keys.remove(k)
    return keys


def default_panels(df: pd.DataFrame, x: str | None = None) -> list[str]:
    """Panels by world when the runs span several (a curve never mixes worlds)."""
    return ["world"] if "world" in varying(df) and x != "world" else []


def steps_of(runs: pd.DataFrame, columns: list[str] | None = None) -> pd.DataFrame:
    """The per-step rows of the summary rows' trials (trials.parquet of their runs)."""
    frames = []
    for d, g in runs.groupby("run_dir", sort=True):
        s = pd.read_parquet(Path(d) / "trials.parquet", columns=columns)
        frames.append(s[s["trial"].isin(g["trial"])].assign(run_dir=d))
    return pd.concat(frames, ignore_index=True)


def grid(rows: int, cols: int, w: float = 4.2, h: float = 3.2, legend: float = 0.0):
    """Panels of w x h inches (and `legend` inches on the right for the legends)."""
    size = (w * cols + legend, h * rows + 1.0)
    return plt.subplots(rows, cols, figsize=size, squeeze=False, layout="constrained")


def error_vs_time(
    df: pd.DataFrame,
    out: Output,
    stem: str = "error_vs_time",
    panel_keys: list[str] | None = None,
    keys: list[str] | None = None,
    what: str = "Position error vs time, mean over trials (95 % bootstrap band)",
) -> list[Path]:
    """Per panel (a world by default), one curve per setting of `keys` (the varying keys):
    the mean over its trials of error_cm = ||x̂_k - x_k|| at each time, with the percentile
    bootstrap band of that mean."""
    df = with_reading(df)
    panel_keys = default_panels(df) if panel_keys is None else panel_keys
    keys = curve_keys(df, None, panel_keys) if keys is None else keys
    panels = settings(df, panel_keys)
    order = {setting_label(c): i for i, (c, _) in enumerate(settings(df, keys))}
    fig, axes = grid(len(panels), 1, w=8, h=3.4, legend=3.6)
    counts = []
    for ax, (pset, pdf_) in zip(axes[:, 0], panels, strict=True):
        curves = []
        for cset, g in settings(pdf_, keys):
            s = steps_of(g, ["trial", "t", "error_cm"])
            m = s.pivot_table(index=["run_dir", "trial"], columns="t", values="error_cm")
            m = m.reindex(columns=sorted(s["t"].unique()))
            mean, lo, hi, _ = mean_band(m.to_numpy())
            curves.append((setting_label(cset), m.columns.to_numpy(), mean, lo, hi, len(g)))
            counts.append(len(g))
        labels = legend_labels([(c[0], c[2]) for c in curves])
        for (key, t, mean, lo, hi, n), lab in zip(curves, labels, strict=True):
            st = style(order[key])
            every = max(1, len(t) // 12)
            ax.plot(t, mean, label=f"{lab} (N={n})", markevery=every, ms=5, **st)
            ax.fill_between(t, lo, hi, color=st["color"], alpha=0.12, lw=0)
        if not any(np.isfinite(c[2]).any() for c in curves):
            ax.text(0.5, 0.5, "no ground truth: no error", ha="center", transform=ax.transAxes)
        ax.set_title(setting_label(pset) if panel_keys else "", fontsize=9)
        ax.set_ylabel(LABELS["error_cm"])
        ax.set_ylim(bottom=0)
        legend_outside(ax)
    axes[-1, 0].set_xlabel("time t (s)")
    title(fig, what, df, skip=[*panel_keys, *keys], n=n_text(counts) + " trials per curve")
    return save(fig, out, stem)


def trajectories(
    df: pd.DataFrame,
    out: Output,
    stem: str = "trajectories",
    keys: list[str] | None = None,
    what: str = "True, estimated and reference CoG trajectory",
) -> list[Path]:
    """One 3-D panel per setting of `keys` (the varying keys; at most MAX_PANELS, the title
    says how many were left out): truth, estimate, physics reference and observations of
    one trial, the smallest trial number every setting has (else each its own first)."""
    df = with_reading(df)
    keys = curve_keys(df, None, []) if keys is None else keys
    groups = settings(df, keys)
    shown = groups[:MAX_PANELS]
    common = set.intersection(*(set(g["trial"]) for _, g in shown))
    cols = min(3, len(shown))
    rows = -(-len(shown) // cols)
    fig = plt.figure(figsize=(4.6 * cols + 1.5, 4.2 * rows + 1.0), layout="constrained")
    for i, (cset, g) in enumerate(shown):
        trial = min(common) if common else g["trial"].min()
        first = g[g["trial"] == trial].head(1)
        s = steps_of(first)
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        for name, fmt, kw in (
            ("obs", ".", {"color": "0.7", "ms": 2, "label": "observation"}),
            ("true", "-", {"color": "tab:blue", "label": "truth"}),
            ("ref", "--", {"color": "tab:green", "lw": 1, "label": "reference (dynamics)"}),
            ("est", "o", {"color": "tab:red", "ms": 2, "label": "estimate"}),
        ):
            xyz = [to_cm(s[f"{name}_{a}_m"].to_numpy()) for a in "xyz"]
            if np.isfinite(xyz[0]).any():
                ax.plot(*xyz, fmt, **kw)
        ax.set_title(textwrap.fill(f"{setting_label(cset)}; trial {trial}", 50), fontsize=8)
        for setter, a in ((ax.set_xlabel, "x"), (ax.set_ylabel, "y"), (ax.set_zlabel, "z")):
            setter(f"{a} (cm)", fontsize=7)
        ax.tick_params(labelsize=6)
    handles = {h.get_label(): h for a in fig.axes for h in a.get_legend_handles_labels()[0]}
    fig.legend(handles.values(), handles.keys(), loc="outside right upper", fontsize=8)
    left = (
        f" (the first {len(shown)} of {len(groups)} settings)" if len(groups) > len(shown) else ""
    )
    title(fig, what + left, df, skip=keys, n="one trial per panel")
    return save(fig, out, stem)


def x_positions(values: list, numeric: bool) -> tuple[np.ndarray, float]:
    """Where each x value sits, and the step between neighbours (for the sideways offset)."""
    if numeric:
        x = np.array(values, dtype=float)
        span = np.diff(np.unique(x)).min() if np.unique(x).size > 1 else 1.0
        return x, float(span)
    return np.arange(len(values), dtype=float), 1.0


def metric_vs_key(
    df: pd.DataFrame,
    key: str,
    out: Output,
    stem: str | None = None,
    metrics=MAIN,
    panel_keys: list[str] | None = None,
    keys: list[str] | None = None,
    what: str | None = None,
    overlay: Callable | None = None,
) -> list[Path]:
    """Each metric against `key` (a numeric axis for loss, mass, gamma; else one position
    per value): a column of panels per metric, a row per setting of `panel_keys` (a world
    by default), one curve per setting of `keys` (the other varying keys), each point the
    mean over its trials with the percentile bootstrap interval of the mean. overlay(ax,
    metric, panel_setting) may add to a panel (the paper's values)."""
    df = with_reading(df)
    panel_keys = default_panels(df, key) if panel_keys is None else panel_keys
    keys = curve_keys(df, key, panel_keys) if keys is None else keys
    numeric = key in NUMERIC_KEYS or pd.api.types.is_numeric_dtype(df[key])
    xs = sorted(df[key].dropna().unique()) if numeric else sorted(df[key].astype(str).unique())
    pos, step = x_positions(xs, numeric)
    panels = settings(df, panel_keys)
    order = {setting_label(c): i for i, (c, _) in enumerate(settings(df, keys))}
    k = len(order)
    delta = min(0.04, 0.4 / (k - 1)) * step if k > 1 else 0.0  # sideways, per curve
    fig, axes = grid(len(panels), len(metrics), legend=3.6)
    counts = []
    for row, (pset, pdf_) in zip(axes, panels, strict=True):
        curves = []  # (label, {metric: [Interval per x]})
        for cset, g in settings(pdf_, keys):
            col = g[key] if numeric else g[key].astype(str)
            ivs = {m: [interval(metric_values(g[col == x], m)) for x in xs] for m in metrics}
            curves.append((setting_label(cset), ivs))
            counts += [iv.n for iv in ivs[metrics[0]]]
        # a curve coincides with another if it does in every panel of the row
        means = [np.array([iv.mean for m in metrics for iv in c[1][m]]) for c in curves]
        labels = legend_labels([(c[0], y) for c, y in zip(curves, means, strict=True)])
        for ax, metric in zip(row, metrics, strict=True):
            for (name, ivs), lab in zip(curves, labels, strict=True):
                m = np.array([iv.mean for iv in ivs[metric]])
                lo = np.array([iv.lo for iv in ivs[metric]])
                hi = np.array([iv.hi for iv in ivs[metric]])
                i = order[name]
                ax.errorbar(
                    pos + (i - (k - 1) / 2) * delta,
                    m,
                    yerr=[np.nan_to_num(m - lo), np.nan_to_num(hi - m)],
                    capsize=3,
                    ms=5,
                    label=f"{lab} ({n_text([iv.n for iv in ivs[metric]])})",
                    **style(i),
                )
            if overlay is not None:
                overlay(ax, metric, pset)
            ax.set_xlabel(key)
            ax.set_ylabel(LABELS.get(metric, metric))
            if not numeric:
                ax.set_xticks(pos, xs, rotation=30, ha="right", fontsize=7)
            ax.set_title(
                ", ".join(filter(None, (setting_label(pset) if panel_keys else "", metric))),
                fontsize=9,
            )
        legend_outside(row[-1])
    what = what or f"{', '.join(metrics)} against {key} (mean, 95 % bootstrap interval)"
    title(fig, what, df, skip=[key, *panel_keys, *keys], n=n_text(counts) + " trials per point")
    return save(fig, out, stem or f"{'_'.join(metrics)}_vs_{key}")


def sweep_keys(df: pd.DataFrame) -> list[str]:
    """The keys a sweep's metric is drawn against: its varying numeric keys (loss, mass,
    gamma), else its first varying key (a filter, a world...); the seed is a replicate."""
    vary = [k for k in varying(with_reading(df)) if k not in ("seed", "tag")]
    numeric = [k for k in vary if k in NUMERIC_KEYS and df[k].dropna().nunique() > 1]
    return numeric or [k for k in vary if k not in NUMERIC_KEYS][:1]


def sweep_figures(name: str, df: pd.DataFrame, out: Output) -> tuple[list[Path], list[str]]:
    """The metrics against each swept key (sweep_keys) of one sweep; and a line for each
    figure not drawn because it would have more than MAX_CURVES curves per panel."""
    written, skipped = [], []
    for key in sweep_keys(df):
        panel = default_panels(df, key)
        n = len(settings(df, curve_keys(df, key, panel)))
        if n > MAX_CURVES:
            skipped.append(
                f"{name}: {', '.join(MAIN)} against {key} not drawn ({n} curves per panel; "
                "`stbphd plot` a subset of the runs)"
            )
            continue
        written += metric_vs_key(df, key, out, f"fig_sweep_{name}_vs_{key}", panel_keys=panel)
    return written, skipped
