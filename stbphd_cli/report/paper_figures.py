"""The paper's figures from its experiments (runs tagged experiment=tableN or mismatch),
drawn with figures.py: paper Figures 1/3 (3-D trajectories), 4 (error vs time), 5 (the
gamma ablation), 7-9 (the mass x loss grid) and 10 (posture correction). One figure (or
panel) per world and setting; every curve one filter in one prediction and reading."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from stbphd_cli.report.figures import (
    Output,
    error_vs_time,
    grid,
    metric_vs_key,
    save,
    steps_of,
    title,
    trajectories,
)
from stbphd_cli.report.sweeps import varying
from stbphd_cli.report.tables import (
    PAPER_KINEMATIC,
    fmt_interval,
    in_world,
    interval,
    paper_values,
    predicted,
    select,
    worlds_of,
)
from stbphd_cli.units import to_cm


def open_loop(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs without posture correction (every method on the same trajectories)."""
    return runs[runs["controller"] == "none"] if "controller" in runs else runs


def table4_settings(t4: pd.DataFrame) -> pd.DataFrame:
    """Table 4's open-loop runs in its two settings (column `setting`): the paper's (its
    four baselines kinematic, everyone else given the force) and the fair one (everyone
    given the force); STB-PHD in its default reading."""
    t4 = open_loop(t4)
    if "reading" in t4:
        t4 = t4[(t4["filter"] != "stb_phd") | (t4["reading"] == "default")]
    frames = []
    for name, kin in (("paper", PAPER_KINEMATIC), ("fair", ())):
        for f, g in t4.groupby("filter"):
            frames.append(predicted(g, "kinematic" if f in kin else "force").assign(setting=name))
    return pd.concat(frames, ignore_index=True) if frames else t4.iloc[0:0]


def table4_figures(df: pd.DataFrame, out: Output) -> list[Path]:
    """Error vs time (a panel per world and setting) and the trajectories (a figure per
    world and setting), cf. paper Figs. 1, 3 and 4."""
    t4 = table4_settings(select(df, "table4"))
    if t4.empty:
        return []
    written = error_vs_time(
        t4,
        out,
        "fig_table4_error_vs_time",
        panel_keys=["world", "setting"],
        keys=["filter", "prediction"],
        what="Table 4: position error vs time, mean over trials, 95 % bootstrap band "
        "(cf. paper Fig. 4)",
    )
    for (world, setting), g in t4.groupby(["world", "setting"]):
        written += trajectories(
            g,
            out,
            f"fig_table4_trajectories_{world}_{setting}",
            keys=["filter", "prediction"],
            what=f"Table 4, {setting} setting: true vs estimated CoG (cf. paper Figs. 1, 3)",
        )
    return written


def gamma_ablation(df: pd.DataFrame, out: Output) -> list[Path]:
    """Table 5: OSPA, ATCD and d-bar against gamma, a curve per reading, a row per world;
    the paper's values (Table 5) beside ours."""
    t5 = select(df, "table5")
    if t5.empty:
        return []
    paper = paper_values("table5")

    def overlay(ax, metric, _setting):
        g = [x for x in (0, 0.3, 0.5, 0.7, 1) if (f"gamma={x:g}", metric) in paper]
        ax.plot(g, [paper[(f"gamma={x:g}", metric)] for x in g], "ks:", label="paper (Table 5)")

    return metric_vs_key(
        t5,
        "gamma",
        out,
        "fig_table5_gamma",
        what="Error-compensation weight ablation (cf. paper Fig. 5, Table 5)",
        overlay=overlay,
    )


def mass_loss_grid(df: pd.DataFrame, out: Output) -> list[Path]:
    """Per world: the measured and true grasp force and the lost F/T steps of one trial per
    mass x loss cell, with the cell's OSPA (cf. paper Figs. 7-9)."""
    written = []
    t7 = open_loop(select(df, "table7"))
    for world in worlds_of(t7):
        w = in_world(t7, world)
        masses, losses = sorted(w["mass"].unique()), sorted(w["loss"].unique())
        fig, axes = grid(len(masses), len(losses), w=4, h=2.8)
        for i, m in enumerate(masses):
            for j, lo in enumerate(losses):
                ax, runs = axes[i][j], w[np.isclose(w["mass"], m) & np.isclose(w["loss"], lo)]
                trial = runs["trial"].min()
                s = steps_of(runs[runs["trial"] == trial].head(1))
                ax.plot(s["t"], s["force_true_z_n"], "k-", lw=1, label="true F_z")
                ax.plot(s["t"], s["force_z_n"], ".", ms=2, label="measured F_z")
                lost = s.loc[~s["available"].astype(bool), "t"]
                low = np.full(len(lost), s["force_true_z_n"].min())
                ax.plot(lost, low, "rx", ms=4, label="lost F/T step")
                ospa = fmt_interval(interval(runs["ospa_pct"].to_numpy()))
                ax.set_title(f"{m:g} kg, loss {lo:g}, trial {trial}\nospa_pct {ospa}", fontsize=8)
                ax.tick_params(labelsize=7)
        axes[0][0].legend(fontsize=7)
        fig.supxlabel("time t (s)")
        fig.supylabel("grasp force z (N)")
        title(
            fig,
            "Mass x loss grid: force feedback and data loss (cf. paper Figs. 7-9)",
            w,
            skip=["mass", "loss"],
            n=f"N={len(w)} trials in {len(masses) * len(losses)} cells",
        )
        written += save(fig, out, f"fig_table7_grid_{world}")
    return written


def posture_correction(df: pd.DataFrame, out: Output) -> list[Path]:
    """Per world (paper Fig. 10): measured, predicted, reference and corrected CoG as the
    lateral offset from the grasp centre (what the correction drives to zero), STB-PHD
    force-driven in its default reading, one trial with and without the correction."""
    t4 = select(df, "table4")
    if t4.empty or "controller" not in t4:
        return []
    t4 = predicted(t4[t4["filter"] == "stb_phd"], "force")
    t4 = t4[t4["reading"] == "default"] if "reading" in t4 else t4
    written = []
    for world in worlds_of(t4):
        w = in_world(t4, world)
        runs = {c: w[w["controller"] == c] for c in ("none", "posture")}
        if any(r.empty for r in runs.values()):
            continue
        trial = min(set(runs["none"]["trial"]) & set(runs["posture"]["trial"]), default=None)
        if trial is None:
            continue
        off, on = (steps_of(r[r["trial"] == trial].head(1)) for r in runs.values())
        fig, axes = grid(2, 1, w=9, h=3.4)
        for ax, a in zip(axes[:, 0], "xy", strict=True):
            g = on[f"grip_{a}_m"]
            ax.plot(on["t"], to_cm(on[f"obs_{a}_m"] - g), ".", ms=3, color="0.6", label="measured")
            ax.plot(
                on["t"],
                to_cm(on[f"est_{a}_m"] - g),
                "ro",
                ms=3,
                mfc="none",
                label="predicted (STB-PHD)",
            )
            ax.plot(on["t"], to_cm(on[f"ref_{a}_m"] - g), "r--", lw=1, label="reference")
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
        axes[0, 0].legend(fontsize=8, ncol=2)
        axes[1, 0].set_xlabel("time t (s)")
        title(
            fig,
            f"Posture correction from the predicted CoG, trial {trial} (cf. paper Fig. 10)",
            w,
            skip=["controller"],
            n="one trial with and one without the correction",
        )
        written += save(fig, out, f"fig_posture_correction_{world}")
    return written


def all_figures(df: pd.DataFrame, out: Output) -> list[Path]:
    return [
        p
        for f in (table4_figures, gamma_ablation, mass_loss_grid, posture_correction)
        for p in f(df, out)
    ]


def mismatch_figures(df: pd.DataFrame, out: Output) -> list[Path]:
    """One figure per world knob of `experiment=mismatch`: OSPA and d-bar against gamma, a
    curve per knob value (and the knob off), a row of panels per reading (and world)."""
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
        figs += metric_vs_key(
            k,
            "gamma",
            out,
            f"fig_mismatch_{knob}",
            metrics=("ospa_pct", "mean_error_cm"),
            panel_keys=[c for c in ("world", "reading") if c in varying(k)],
            keys=["knob"],
            what=f"Where does the compensation help? {knob} (experiment=mismatch)",
        )
    return figs
