"""The tables of docs/method.md §6-§8, from runs: each experiment is run (resuming: finished
jobs are kept), its summaries aggregated (mean ± 95 % t-interval, N) and the Markdown table
written into the file between its markers

    <!-- docs-tables:NAME:begin -->  ...  <!-- docs-tables:NAME:end -->

so the numbers in the docs are what the code produces, never typed by hand.

    make docs-tables                     # = .venv/bin/python scripts/docs_tables.py
    .venv/bin/python scripts/docs_tables.py --trials 50 --only gamma
"""

from __future__ import annotations

import argparse
import datetime
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "method.md"
OUT = ROOT / "outputs" / "docs"
READINGS = "default,kinematic,known,likelihood,both,reweight,paper"
FILTERS = "stb_phd,gm_phd,kf,ukf,lmb,tpmbm,phd_ha,smc_phd,starting_point"
# name -> (sweep overrides, grouping columns, metrics, what the table is)
TABLES = {
    "gamma": (
        ["experiment=table5", "world=ideal,paper", f"reading={READINGS}"],
        ["world", "reading", "gamma"],
        ["ospa_pct", "atcd_pct", "mean_error_cm", "ref_error_cm", "compensated_fraction"],
        "STB-PHD's γ ablation per world and reading",
    ),
    "filters": (
        [f"filter={FILTERS}", "filter.prediction=force,kinematic", "world=ideal,paper"],
        ["world", "prediction", "filter"],
        ["ospa_pct", "atcd_pct", "mean_error_cm", "track_loss", "nees", "comp_time_s"],
        "every filter, force-driven and kinematic, ideal and paper world",
    ),
    "closed_loop": (
        ["filter=stb_phd,kf", "controller=none,posture", "world=ideal,paper"],
        ["world", "filter", "controller"],
        ["success", "tc_time_s", "peak_moment_nm", "mean_error_cm"],
        "grasp success and TC Time with and without posture correction",
    ),
}
LABELS = {
    "ospa_pct": "OSPA %",
    "atcd_pct": "ATCD %",
    "mean_error_cm": "d̄ cm",
    "ref_error_cm": "ref err cm",
    "compensated_fraction": "comp. frac",
    "track_loss": "track loss",
    "nees": "NEES",
    "comp_time_s": "time/trial s",
    "success": "success",
    "tc_time_s": "TC Time s",
    "peak_moment_nm": "peak moment N m",
}


def reading(row) -> str:
    """STB-PHD's reading preset name from its options (the conf/reading/ presets)."""
    if row.get("filter") != "stb_phd":
        return ""
    opts = (
        row.get("prediction"),
        row.get("reference_init"),
        row.get("compensation"),
        str(row.get("reweight")),
    )
    return {
        ("force", "prior", "pseudo_measurement", "False"): "default",
        ("kinematic", "prior", "pseudo_measurement", "False"): "kinematic",
        ("force", "known", "pseudo_measurement", "False"): "known",
        ("force", "prior", "likelihood", "False"): "likelihood",
        ("force", "prior", "both", "False"): "both",
        ("force", "prior", "pseudo_measurement", "True"): "reweight",
        ("force", "known", "both", "True"): "paper",
    }.get(opts, "+".join(map(str, opts)))


def cell(v: np.ndarray) -> str:
    """mean ± half-width of the 95 % t-interval (finite values)."""
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "n/a"
    if v.size == 1:
        return f"{v[0]:.3g}"
    half = stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size)
    return f"{v.mean():.3g} ± {half:.2g}"


def table(df: pd.DataFrame, by: list[str], metrics: list[str]) -> str:
    """The Markdown table of `df` grouped by `by`: one column per metric, and N."""
    df = df.assign(
        reading=[reading(r) for r in df.to_dict("records")], success=df["success"].astype(float)
    )
    rows = []
    for key, g in df.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        rows.append(
            {
                **dict(zip(by, key, strict=True)),
                **{LABELS[m]: cell(g[m]) for m in metrics},
                "N": len(g),
            }
        )
    return pd.DataFrame(rows).to_markdown(index=False)


def replace_between(text: str, name: str, body: str) -> str:
    """The doc with the block between the markers of `name` replaced by body."""
    begin, end = f"<!-- docs-tables:{name}:begin -->", f"<!-- docs-tables:{name}:end -->"
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no markers {begin} ... {end}")
    return pattern.sub(lambda _: f"{begin}\n{body}\n{end}", text)


def run(name: str, trials: int) -> pd.DataFrame:
    overrides, *_ = TABLES[name]
    sweep = OUT / name
    cmd = [
        sys.executable,
        "-m",
        "stbphd_cli",
        "run",
        "-m",
        *overrides,
        f"trials={trials}",
        "progress=false",
        f"hydra.sweep.dir={sweep}",
    ]
    subprocess.run(cmd, check=True)
    return pd.concat(
        [pd.read_parquet(p) for p in sorted(sweep.glob("*/summary.parquet"))], ignore_index=True
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--only", nargs="*", choices=sorted(TABLES), default=sorted(TABLES))
    args = ap.parse_args()
    text = DOC.read_text()
    for name in args.only:
        _, by, metrics, what = TABLES[name]
        df = run(name, args.trials)
        stamp = (
            f"*{what}: generated by `scripts/docs_tables.py` on {datetime.date.today()}, "
            f"{args.trials} trials per row, mean ± 95 % t-interval.*"
        )
        text = replace_between(text, name, stamp + "\n\n" + table(df, by, metrics))
        print(f"{name}: {len(df)} trials", flush=True)
    DOC.write_text(text)


if __name__ == "__main__":
    main()
