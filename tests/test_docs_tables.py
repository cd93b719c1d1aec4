"""docs/method.md's result tables come from scripts/docs_tables.py: the markers of every
table it writes are in the doc, and its formatting is what the doc shows (mean ± t-interval
per group, N)."""

import runpy
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = runpy.run_path(str(ROOT / "scripts" / "docs_tables.py"), run_name="docs_tables")


def test_every_table_has_its_markers_once():
    text = (ROOT / "docs" / "method.md").read_text()
    for name in SCRIPT["TABLES"]:
        assert text.count(f"<!-- docs-tables:{name}:begin -->") == 1
        assert text.count(f"<!-- docs-tables:{name}:end -->") == 1


def test_the_table_format():
    v = np.array([1.0, 2.0, 3.0, 4.0])
    half = stats.t.ppf(0.975, 3) * v.std(ddof=1) / 2
    assert SCRIPT["cell"](v) == f"{2.5:.3g} ± {half:.2g}"
    df = pd.DataFrame(
        {
            "world": "ideal",
            "filter": "kf",
            "controller": ["none"] * 4 + ["posture"] * 4,
            "success": [True, False, True, True] * 2,
            "tc_time_s": np.arange(8.0),
            "peak_moment_nm": 1.0,
            "mean_error_cm": 0.5,
        }
    )
    md = SCRIPT["table"](
        df,
        ["world", "filter", "controller"],
        ["success", "tc_time_s", "peak_moment_nm", "mean_error_cm"],
    )
    lines = md.splitlines()
    header = [c.strip() for c in lines[0].split("|")[1:-1]]
    assert header == [
        "world",
        "filter",
        "controller",
        "success",
        "TC Time s",
        "peak moment N m",
        "d̄ cm",
        "N",
    ]
    assert len(lines) == 4
    row = [c.strip() for c in lines[3].split("|")[1:-1]]
    assert (
        row[2] == "posture"
        and row[3] == SCRIPT["cell"](np.array([1.0, 0, 1, 1]))
        and row[-1] == "4"
    )
    assert row[4] == SCRIPT["cell"](np.arange(4.0, 8.0))


def test_replace_between_markers_and_refuse_a_missing_one():
    text = "a\n<!-- docs-tables:x:begin -->\nold\n<!-- docs-tables:x:end -->\nb"
    out = SCRIPT["replace_between"](text, "x", "new")
    assert "new" in out and "old" not in out and out.startswith("a\n") and out.endswith("\nb")
    with pytest.raises(SystemExit, match="no markers"):
        SCRIPT["replace_between"](text, "y", "new")
