"""`stbphd report`: a table and figures per sweep of any runs; our numbers beside the
paper's, per table and setting, where the runs carry the experiment tags; the paper's claims
decided by paired statistics (claims.csv) and the map of where the compensation helps; all
as Markdown, CSV and figures (PNG beside PDF or SVG) in one folder (report.md links all).
Every sentence is made from the data it describes."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from stbphd_cli.io import atomic_write_text
from stbphd_cli.report import stats
from stbphd_cli.report.claims import all_claims, claims_frame, with_settings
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


def mismatch_table(claims) -> pd.DataFrame:
    """The knob values at which some gamma > 0 beats gamma = 0 significantly, and by how much."""
    rows = [c for c in claims if c.family.startswith("mismatch/") and c.verdict == "supported"]
    return pd.DataFrame(
        [
            {
                "knob, reading": c.setting,
                "comparison": c.claim.split(": ", 1)[1],
                "effect": f"{c.effect:+.3g} {c.unit} [{c.ci_low:+.3g}, {c.ci_high:+.3g}]",
                "p (Holm)": f"{c.p:.2g}",
                "N": c.n,
            }
            for c in rows
        ]
    )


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
    claims = all_claims(df)
    cf = claims_frame(claims)
    atomic_write_text(out / "claims.csv", cf.to_csv(index=False))
    written.append(out / "claims.csv")
    counts = (
        cf["verdict"].value_counts().reindex(list(stats.VERDICTS), fill_value=0)
        if len(cf)
        else None
    )
    sections += ["## The paper's claims, decided by paired statistics", ""]
    if counts is not None:
        sections += [
            f"{len(cf)} claim rows (claims.csv): "
            + ", ".join(f"{v} {counts[v]}" for v in stats.VERDICTS)
            + ". Paired over trials that share a true trajectory; Wilcoxon signed-rank "
            "(bootstrap for "
            "the two-factor and slope effects), Holm across the comparisons of a claim, α = "
            f"{stats.ALPHA}; "
            "`undecided` rows say how many trials would decide them (docs/metrics.md).",
            "",
        ]
        sections += [
            f"- {c.sentence()}" for c in claims if not c.family.startswith("mismatch/")
        ] + [""]
    else:
        sections += ["No runs with a table tag: no claim to decide.", ""]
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
    mm = [c for c in claims if c.family.startswith("mismatch/")]
    if mm:
        table = mismatch_table(claims)
        knobs = sorted({c.setting for c in mm})
        sections += [
            "## Where does the compensation help? (`experiment=mismatch`)",
            "",
            f"{len(knobs)} knob settings × readings; {len(table)} of them have some γ > 0 "
            "significantly better than γ = 0 on OSPA or d̄:",
            "",
            table.to_markdown(index=False) if not table.empty else "(none)",
            "",
        ]
        atomic_write_text(
            out / "mismatch.md",
            table.to_markdown(index=False) + "\n" if not table.empty else "none\n",
        )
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
