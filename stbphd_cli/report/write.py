"""`stbphd report`: a table and figures per sweep of any runs; our numbers beside the
paper's, per table and setting, where the runs carry the experiment tags; the paper's claims
decided by paired statistics (claims.csv) and the map of where the compensation helps; all
as Markdown, CSV and figures (PNG beside PDF or SVG) in one folder (report.md links all).
Every sentence is made from the data it describes."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from stbphd_cli.io import atomic_write_text
from stbphd_cli.report.claims import with_settings
from stbphd_cli.report.claims_text import claims_section, mismatch_map
from stbphd_cli.report.design import load_design
from stbphd_cli.report.figures import Output, sweep_figures
from stbphd_cli.report.paper_figures import all_figures, mismatch_figures
from stbphd_cli.report.sweeps import describe, sweep_groups, sweep_table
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


def load(paths: list[Path]) -> tuple[list, pd.DataFrame]:
    """The complete runs under `paths` and their summaries, with the settings' columns
    (world, prediction, reading, ...); FileNotFoundError if there is none."""
    runs = discover(paths)
    df = load_summaries(runs)
    if df.empty:
        raise FileNotFoundError(f"no complete runs under {', '.join(map(str, paths))}")
    if "tag" not in df:
        df["tag"] = ""
    return runs, with_settings(df)


def sweep_sections(df: pd.DataFrame, paths: list[Path], out: Output):
    """A table (Markdown, CSV) and figures per sweep: the files and the report's lines."""
    written, lines = [], ["## Sweeps", ""]
    for name, g in sweep_groups(df, paths):
        md, csv, keys = sweep_table(g)
        fixed = ", ".join(describe(g, skip=keys)) or "nothing"
        head = [
            f"### `{name}`: {len(md)} settings of {', '.join(keys)}, {len(g)} trials",
            "",
            f"Shared by every row: {fixed}. Each metric (its column in summary.parquet, "
            "docs/metrics.md): mean [95 % percentile-bootstrap interval of the mean] (N "
            f"trials); `sweep_{name}.csv` adds its sd.",
            "",
        ]
        text = md.to_markdown(index=False)
        written.append(
            atomic_write_text(out.dir / f"sweep_{name}.md", "\n".join(head + [text, ""]))
        )
        written.append(atomic_write_text(out.dir / f"sweep_{name}.csv", csv.to_csv(index=False)))
        figs, skipped = sweep_figures(name, g, out)
        written += figs
        pngs = [f for f in figs if f.suffix == ".png"] or figs
        lines += head + [text, ""] + [f"![{f.stem}]({f.name})" for f in pngs]
        lines += [f"- {s}" for s in skipped] + [""]
    return written, lines


def write_report(
    paths: list[Path], out: Path, formats: tuple[str, ...] = ("png", "pdf"), dpi: int = 200
) -> list[Path]:
    runs, df = load(paths)
    fig_out = Output(Path(out), tuple(formats), int(dpi))
    written = []
    worlds = ", ".join(sorted(df["world"].unique()))
    sections = [
        "# stbphd report",
        "",
        f"{len(runs)} runs, {len(df)} trials, from {', '.join(map(str, paths))}; dynamics "
        f"{', '.join(sorted(df['dynamics'].unique()))}; worlds {worlds}. Our values: mean "
        "[95 % percentile-bootstrap interval of the mean] over trials, with N; the paper's "
        "(labelled *paper*) from `data/paper_tables.csv` (Li et al., Symmetry 2025, 17(11), "
        "1857).",
        "",
    ]
    files, sweep_lines = sweep_sections(df, paths, fig_out)
    written += files
    tagged = df["tag"].isin([*TABLES, "mismatch"]).any()
    if not tagged:  # ad-hoc runs: their tables first; else after the paper's
        sections += sweep_lines
    claims, claim_lines, mismatch_lines = claims_section(df, load_design())
    atomic_write_text(out / "claims.csv", claims.to_csv(index=False))
    written.append(out / "claims.csv")
    sections += claim_lines
    for name, fn in TABLES.items():
        if not (df["tag"] == name).any():
            continue  # the paper's tables only where the experiment's runs exist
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
    figs = all_figures(df, fig_out) + mismatch_figures(df, fig_out)
    written += figs
    pngs = [f for f in figs if f.suffix == ".png"] or figs
    if pngs:
        sections += ["## The paper's figures", ""] + [f"![{f.stem}]({f.name})" for f in pngs]
        sections += [""]
    if tagged:
        sections += sweep_lines
    atomic_write_text(out / "report.md", "\n".join(sections))
    written.append(out / "report.md")
    return written
