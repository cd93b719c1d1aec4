"""`stbphd report`: our numbers beside the paper's, per table and setting, as Markdown and
CSV, with figures, the paper's claims decided by paired statistics (claims.csv) and the map
of where the compensation helps, into one folder (report.md links all). Every sentence is
made from the data it describes."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from stbphd_cli.io import atomic_write_text
from stbphd_cli.report.claims import with_settings
from stbphd_cli.report.claims_text import claims_section, mismatch_map
from stbphd_cli.report.design import load_design
from stbphd_cli.report.figures import all_figures, mismatch_figures
from stbphd_cli.report.tables import TABLES, discover, load_summaries, recordings_table


def footnotes(df: pd.DataFrame, name: str) -> list[str]:
    """Where our definition differs from the paper's, said beside the numbers."""
    dyn = ", ".join(sorted(df["dynamics"].unique())) if "dynamics" in df else "?"
    notes = [
        "OSPA and ATCD %: ours are percent of the OSPA cut-off c (docs/metrics.md); the paper "
        "does not define its normalisation, so compare orderings and trends, not levels."
    ]
    if name in ("table4", "table5", "table7"):
        notes.append(
            f"Comp. Time: ours is the filter loop alone per 100-step trial (dynamics here: {dyn}); "
            "the paper's ~2 s also holds the per-element CoG computation of its FEM body."
        )
    if name in ("table4", "table7"):
        notes.append(
            "TC Time: ours is the settling time within the lift (posture-corrected runs, "
            "successful grasps only, docs/metrics.md); the paper's is the whole task."
        )
    return [f"{i + 1}. {n}" for i, n in enumerate(notes)]


def write_report(paths: list[Path], out: Path) -> list[Path]:
    runs = discover(paths)
    df = load_summaries(runs)
    if df.empty:
        raise FileNotFoundError(f"no complete runs under {', '.join(map(str, paths))}")
    if "tag" not in df:
        df["tag"] = ""
    df = with_settings(df)
    written = []
    worlds = ", ".join(sorted(df["world"].unique()))
    sections = [
        "# stbphd reproduction report",
        "",
        f"{len(runs)} runs, {len(df)} trials, from {', '.join(map(str, paths))}; dynamics "
        f"{', '.join(sorted(df['dynamics'].unique()))}; worlds {worlds}. Our values: mean ± "
        "half-width "
        "of the 95 % t-interval over trials, with N; the paper's (labelled *paper*) from "
        "`data/paper_tables.csv` (Li et al., Symmetry 2025, 17(11), 1857).",
        "",
    ]
    claims, claim_lines, mismatch_lines = claims_section(df, load_design())
    atomic_write_text(out / "claims.csv", claims.to_csv(index=False))
    written.append(out / "claims.csv")
    sections += claim_lines
    for name, fn in TABLES.items():
        md, num = fn(df)
        notes = footnotes(df, name)
        text = md.to_markdown(index=False) if not md.empty else "(no runs)"
        atomic_write_text(out / f"{name}.md", text + "\n\n" + "\n".join(notes) + "\n")
        atomic_write_text(out / f"{name}.csv", num.to_csv(index=False))
        written += [out / f"{name}.md", out / f"{name}.csv"]
        sections += [f"## {name.capitalize()}", "", text, "", *notes, ""]
    if mismatch_lines:
        sections += mismatch_lines
        atomic_write_text(out / "mismatch.md", mismatch_map(claims).to_markdown(index=False) + "\n")
        written.append(out / "mismatch.md")
    rec = df[df["source"] != "simulator"] if "source" in df else df.iloc[0:0]
    if not rec.empty:
        md = recordings_table(rec)
        atomic_write_text(out / "recordings.md", md.to_markdown(index=False) + "\n")
        written.append(out / "recordings.md")
        sections += ["## Recordings", "", md.to_markdown(index=False), ""]
    figs = all_figures(df, out) + mismatch_figures(df, out)
    written += figs
    sections += ["## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figs] + [""]
    atomic_write_text(out / "report.md", "\n".join(sections))
    written.append(out / "report.md")
    return written
