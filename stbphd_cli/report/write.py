"""`stbphd report`: our numbers beside the paper's, per table, as Markdown and CSV, with
figures and a verdict on each of the paper's claims, into one folder (report.md links all)."""

from __future__ import annotations

from pathlib import Path

from stbphd_cli.io import atomic_write_text
from stbphd_cli.report.claims import claims
from stbphd_cli.report.figures import all_figures
from stbphd_cli.report.tables import TABLES, discover, load_summaries, recordings_table


def write_report(paths: list[Path], out: Path) -> list[Path]:
    runs = discover(paths)
    df = load_summaries(runs)
    if df.empty:
        raise FileNotFoundError(f"no complete runs under {', '.join(map(str, paths))}")
    if "tag" not in df:
        df["tag"] = ""
    written = []
    sections = [
        "# stbphd reproduction report",
        "",
        f"{len(runs)} runs, {len(df)} trials, from {', '.join(map(str, paths))}. Our values: "
        "mean ± half-width of the 95 % t-interval over trials, with N. Paper values (labelled "
        "*paper*) come from `data/paper_tables.csv` (Li et al., Symmetry 2025, 17(11), 1857). "
        "Our percentages are of the OSPA cut-off c (docs/metrics.md), the paper does not define "
        "its own: compare trends, not absolute percentages. Dynamics used: "
        + ", ".join(sorted(df["dynamics"].unique()))
        + ".",
        "",
    ]
    for name, fn in TABLES.items():
        md, num = fn(df)
        atomic_write_text(out / f"{name}.md", md.to_markdown(index=False) + "\n")
        atomic_write_text(out / f"{name}.csv", num.to_csv(index=False))
        written += [out / f"{name}.md", out / f"{name}.csv"]
        sections += [f"## {name.capitalize()}", "", md.to_markdown(index=False), ""]
    rec = df[df["source"] != "simulator"] if "source" in df else df.iloc[0:0]
    if not rec.empty:
        md = recordings_table(rec)
        atomic_write_text(out / "recordings.md", md.to_markdown(index=False) + "\n")
        written.append(out / "recordings.md")
        sections += ["## Recordings", "", md.to_markdown(index=False), ""]
    figs = all_figures(df, out)
    written += figs
    sections += ["## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figs] + [""]
    sections += (
        ["## The paper's claims against our runs", ""] + [f"- {c}" for c in claims(df)] + [""]
    )
    atomic_write_text(out / "report.md", "\n".join(sections))
    written.append(out / "report.md")
    return written
