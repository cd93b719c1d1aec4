"""The report's figures (matplotlib, PNG): paper Figures 1/3 (3-D trajectories), 4 (error vs
time), 5 (the gamma ablation) and 7-9 (the mass x loss grid with force and loss markers)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from stbphd_cli.io import atomic_write  # noqa: E402
from stbphd_cli.report.tables import TABLE4_ROWS, mean_ci, paper_values, select  # noqa: E402
from stbphd_cli.units import to_cm  # noqa: E402

DPI = 100


def save(fig, path: Path) -> Path:
    """Atomic PNG write."""
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=DPI, format="png"))
    finally:
        plt.close(fig)


def open_loop(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs without posture correction (every method on the same trajectories)."""
    return runs[runs["controller"] == "none"] if "controller" in runs else runs


def steps_of(runs: pd.DataFrame) -> pd.DataFrame:
    return pd.concat(
        [
            pd.read_parquet(Path(d) / "trials.parquet").assign(run_dir=d)
            for d in runs["run_dir"].unique()
        ],
        ignore_index=True,
    )


def trajectories(df: pd.DataFrame, out: Path) -> Path | None:
    t4 = select(df, "table4")
    if t4.empty:
        return None
    fig = plt.figure(figsize=(12, 10))
    for i, (label, name) in enumerate(TABLE4_ROWS):
        runs = open_loop(t4[t4["filter"] == name])
        if runs.empty:
            continue
        s = steps_of(runs.head(1))
        s = s[s["trial"] == s["trial"].min()]
        ax = fig.add_subplot(3, 3, i + 1, projection="3d")
        true = [to_cm(s[f"true_{a}_m"]) for a in "xyz"]
        est = [to_cm(s[f"est_{a}_m"]) for a in "xyz"]
        ax.plot(*true, "b-", label="true")
        ax.scatter(*est, c="r", s=4, label="estimate")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x cm", fontsize=7)
        ax.set_ylabel("y cm", fontsize=7)
        ax.set_zlabel("z cm", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.legend(*fig.axes[0].get_legend_handles_labels(), loc="upper right")
    fig.suptitle("True vs estimated CoG trajectory, first trial (cf. paper Figs. 1, 3)")
    return save(fig, out / "fig_table4_trajectories.png")


def error_vs_time(df: pd.DataFrame, out: Path) -> Path | None:
    t4 = select(df, "table4")
    if t4.empty:
        return None
    fig, ax = plt.subplots(figsize=(9, 5))
    for label, name in TABLE4_ROWS:
        runs = open_loop(t4[t4["filter"] == name])
        if runs.empty:
            continue
        s = steps_of(runs)
        m = s.groupby("t")["error_cm"].mean()
        ax.plot(m.index, m.values, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("mean position error (cm)")
    ax.set_title("Error vs time, mean over trials (cf. paper Fig. 4)")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return save(fig, out / "fig_table4_error_vs_time.png")


def gamma_ablation(df: pd.DataFrame, out: Path) -> Path | None:
    """Table 5 in the ideal world with the default reading (the other settings: table5.md)."""
    t5 = select(df, "table5")
    if "reading" in t5:
        t5 = t5[(t5["world"] == "ideal") & (t5["reading"] == "default")]
    if t5.empty:
        return None
    paper = paper_values("table5")
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    panels = (("ospa_pct", "OSPA (%)"), ("atcd_pct", "ATCD (%)"), ("mean_error_cm", "d̄ (cm)"))
    for ax, (metric, label) in zip(axes, panels, strict=True):
        g = sorted(t5["gamma"].unique())
        stats_ = [mean_ci(t5[t5["gamma"] == x][metric].to_numpy()) for x in g]
        ax.errorbar(
            g,
            [s[0] for s in stats_],
            yerr=[s[1] for s in stats_],
            fmt="o-",
            capsize=3,
            label="ours (95 % CI)",
        )
        pg = [x for x in (0, 0.3, 0.5, 0.7, 1) if (f"gamma={x:g}", metric) in paper]
        ax.plot(pg, [paper[(f"gamma={x:g}", metric)] for x in pg], "s--", label="paper")
        ax.set_xlabel("γ")
        ax.set_title(label)
    axes[0].legend(fontsize=8)
    fig.suptitle("Error-compensation weight ablation (cf. paper Fig. 5, Table 5)")
    fig.tight_layout()
    return save(fig, out / "fig_table5_gamma.png")


def mass_loss_grid(df: pd.DataFrame, out: Path) -> Path | None:
    t7 = select(df, "table7")
    if t7.empty:
        return None
    masses, losses = sorted(t7["mass"].unique()), sorted(t7["loss"].unique())
    fig, axes = plt.subplots(len(masses), len(losses), figsize=(12, 9), sharex=True, squeeze=False)
    for i, m in enumerate(masses):
        for j, lo in enumerate(losses):
            ax = axes[i][j]
            runs = open_loop(t7[np.isclose(t7["mass"], m) & np.isclose(t7["loss"], lo)])
            if runs.empty:
                ax.set_axis_off()
                continue
            s = steps_of(runs.head(1))
            s = s[s["trial"] == s["trial"].min()]
            ax.plot(s["t"], s["force_true_z_n"], "k-", lw=1, label="true F_z")
            ax.plot(s["t"], s["force_z_n"], ".", ms=2, label="measured F_z")
            lost = s.loc[~s["available"], "t"]
            ax.plot(
                lost,
                np.full(len(lost), s["force_true_z_n"].min()),
                "rx",
                ms=4,
                label="lost F/T step",
            )
            o = mean_ci(runs["ospa_pct"].to_numpy())
            ax.set_title(f"{m:g} kg, loss {lo:.0%}: OSPA {o[0]:.1f} %", fontsize=9)
            ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=7)
    fig.supxlabel("time (s)")
    fig.supylabel("grasp force z (N)")
    fig.suptitle("Mass x loss grid: force feedback and data loss (cf. paper Figs. 7-9)")
    fig.tight_layout()
    return save(fig, out / "fig_table7_grid.png")


def posture_correction(df: pd.DataFrame, out: Path) -> Path | None:
    """Paper Fig. 10: measured, predicted, reference and corrected CoG, as the lateral offset
    from the grasp centre (what the correction drives to zero), STB-PHD, first trial."""
    t4 = select(df, "table4")
    if t4.empty or "controller" not in t4:
        return None
    runs = {
        c: t4[(t4["filter"] == "stb_phd") & (t4["controller"] == c)] for c in ("none", "posture")
    }
    if any(r.empty for r in runs.values()):
        return None
    steps = {
        c: (lambda s: s[s["trial"] == s["trial"].min()])(steps_of(r.head(1)))
        for c, r in runs.items()
    }
    on, off = steps["posture"], steps["none"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for ax, a in zip(axes, "xy", strict=True):
        g = on[f"grip_{a}_m"]
        ax.plot(on["t"], to_cm(on[f"obs_{a}_m"] - g), ".", ms=3, color="0.6", label="measured CoG")
        ax.plot(
            on["t"],
            to_cm(on[f"est_{a}_m"] - g),
            "ro",
            ms=3,
            mfc="none",
            label="predicted (STB-PHD)",
        )
        ax.plot(on["t"], to_cm(on[f"ref_{a}_m"] - g), "r--", lw=1, label="reference (dynamics)")
        ax.plot(
            on["t"],
            to_cm(on[f"true_{a}_m"] - g),
            "r*-",
            ms=3,
            lw=0.8,
            label="corrected CoG (true)",
        )
        ax.plot(
            off["t"],
            to_cm(off[f"true_{a}_m"] - off[f"grip_{a}_m"]),
            "b-",
            label="uncorrected CoG (true)",
        )
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel(f"{a} offset from grasp centre (cm)")
    axes[0].legend(fontsize=8, ncol=2)
    axes[1].set_xlabel("time (s)")
    fig.suptitle("Posture correction from the predicted CoG (cf. paper Fig. 10)")
    fig.tight_layout()
    return save(fig, out / "fig_posture_correction.png")


def all_figures(df: pd.DataFrame, out: Path) -> list[Path]:
    figs = [
        f(df, out)
        for f in (trajectories, error_vs_time, gamma_ablation, mass_loss_grid, posture_correction)
    ]
    return [f for f in figs if f is not None]


def mismatch_figures(df: pd.DataFrame, out: Path) -> list[Path]:
    """One figure per world knob of `experiment=mismatch`: OSPA and d-bar against gamma, a
    line per knob value (95 % t-intervals), a row of panels per reading."""
    mm = select(df, "mismatch")
    if mm.empty or "knob" not in mm:
        return []
    mm = mm[mm["filter"] == "stb_phd"]
    figs = []
    knob_of = mm["knob"].str.split("=").str[0]
    for knob in sorted(knob_of.unique()):
        k = mm[knob_of == knob]
        base = mm[mm["knob"] == "none"] if knob != "none" else k.iloc[0:0]
        k = pd.concat([base, k])
        readings = sorted(k["reading"].unique())
        fig, axes = plt.subplots(len(readings), 2, figsize=(11, 3.6 * len(readings)), squeeze=False)
        for row, reading in enumerate(readings):
            r = k[k["reading"] == reading]
            for ax, (metric, label) in zip(
                axes[row], (("ospa_pct", "OSPA (%)"), ("mean_error_cm", "d̄ (cm)")), strict=True
            ):
                for value in sorted(r["knob"].unique()):
                    v = r[r["knob"] == value]
                    g = sorted(v["gamma"].unique())
                    st = [mean_ci(v[v["gamma"] == x][metric].to_numpy()) for x in g]
                    ax.errorbar(
                        g,
                        [s_[0] for s_ in st],
                        yerr=[s_[1] for s_ in st],
                        fmt="o-",
                        capsize=3,
                        label=value.replace(f"{knob}=", "") if value != "none" else "off",
                    )
                ax.set_xlabel("γ")
                ax.set_title(f"{label}, reading={reading}", fontsize=9)
            axes[row][0].legend(fontsize=7, title=knob, title_fontsize=7)
        fig.suptitle(f"Where does the compensation help? {knob} (experiment=mismatch)")
        fig.tight_layout()
        figs.append(save(fig, out / f"fig_mismatch_{knob}.png"))
    return figs
