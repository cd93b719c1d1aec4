"""The claims as text: the one tally `stbphd reproduce` and the report both print, the
report's claims section, the mismatch map (per setting, the four verdict counts with the
track loss beside every effect), and which design the runs are."""

from __future__ import annotations

import pandas as pd

from stbphd_cli.report import stats
from stbphd_cli.report.claims import all_claims, claims_frame
from stbphd_cli.report.design import Design


def tally(frame: pd.DataFrame) -> str:
    """The one tally reproduce and the report print: verdicts over all rows, and the paper's
    claims' agreement."""
    if frame.empty:
        return "0 claim rows"
    counts = frame["verdict"].value_counts()
    text = f"{len(frame)} claim rows: " + ", ".join(
        f"{v} {int(counts.get(v, 0))}" for v in stats.VERDICTS
    )
    paper = frame["paper"].fillna("")
    agree = paper.value_counts()
    text += f"; of the paper's claims ({int((paper != '').sum())} rows): " + ", ".join(
        f"{k} {int(agree.get(k, 0))}" for k in ("agrees", "disagrees", "open")
    )
    return text


def mismatch_map(frame: pd.DataFrame) -> pd.DataFrame:
    """Per mismatch setting: the four verdict counts and each claim's effect with the track
    loss change beside it."""
    mm = frame[frame["claim"].str.startswith("mismatch")]
    rows = []
    for setting, g in mm.groupby("setting", sort=False):
        row = {"setting": setting}
        row.update({v: int((g["verdict"] == v).sum()) for v in stats.VERDICTS})
        for r in g.itertuples():
            row[r.claim.removeprefix("mismatch ")] = (
                f"{r.effect:+.3g} {r.unit} [{r.ci_low:+.3g}, {r.ci_high:+.3g}] {r.verdict}; "
                f"track loss {r.track_loss_effect:+.3g}"
            )
        rows.append(row)
    return pd.DataFrame(rows).fillna("—")


def design_label(df: pd.DataFrame, design: Design) -> str:
    """Which design the runs are: the trials found per experiment against the design's
    counts (`design`, `quick`, `pilot`), said in one sentence."""
    found = {t: int(g["trial"].max()) + 1 for t, g in df.groupby("tag") if t in design.experiments}
    if not found:
        return "no runs of the design's experiments"
    for mode, what in (
        ("design", "the pre-registered design"),
        ("quick", "the quick smoke design (few trials: not the confirmatory one)"),
        ("pilot", "the pilot design (the power analysis' own seed)"),
    ):
        if all(n == design.experiments[t].trials(mode) for t, n in found.items()):
            return f"{what}, conf/claims.yaml"
    return "trial counts outside conf/claims.yaml's design: " + ", ".join(
        f"{t} {n}" for t, n in sorted(found.items())
    )


def claims_section(df: pd.DataFrame, design: Design) -> tuple[pd.DataFrame, list[str], list[str]]:
    """claims.csv's frame, the report's claims section and its mismatch-map section."""
    rows, notes = all_claims(df, design)
    frame = claims_frame(rows)
    lines = ["## The paper's claims, decided by paired statistics", ""]
    if frame.empty:
        return frame, lines + ["No runs of the design's experiments: no claim to decide.", ""], []
    lines += [
        f"{tally(frame)}. Runs: {design_label(df, design)}. Each claim is decided on its own "
        "estimand's interval (20 % trimmed mean with its percentile bootstrap; TC Time: the "
        "sign share with Clopper-Pearson), Bonferroni-adjusted within its family (level "
        f"1 - {design.alpha}/m): supported or contradicted when the interval lies beyond the "
        "smallest effect of interest, equivalent when inside it (docs/metrics.md).",
        "",
        *[f"- {r.sentence()}" for r in rows if not r.claim.startswith("mismatch")],
        "",
    ]
    if notes:
        lines += ["Methods or settings whose outputs coincide (one method here, one row):", ""]
        lines += [f"- {n}" for n in notes] + [""]
    mm = mismatch_map(frame)
    if mm.empty:
        return frame, lines, []
    return (
        frame,
        lines,
        [
            "## Where does the compensation help? (`experiment=mismatch`)",
            "",
            f"{len(mm)} settings (world knob × reading); per setting the verdicts of γ = 0.7 and 1 "
            "against γ = 0 on OSPA and GOSPA, each effect with the change in track loss beside it:",
            "",
            mm.to_markdown(index=False),
            "",
        ],
    )
