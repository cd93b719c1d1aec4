"""`stbphd report`: aggregation on synthetic runs with known means and intervals, file
round-trips, figures, and incomplete runs."""

import io
import logging
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from test_cli import stbphd

from stbphd_cli.io import write_parquet
from stbphd_cli.report.tables import mean_ci, paper_values
from stbphd_cli.report.write import write_report


def fake_run(root: Path, name: str, tag: str, rows: list[dict], digest: str) -> Path:
    d = root / name
    (d / ".hydra").mkdir(parents=True)
    (d / ".hydra" / "config.yaml").write_text("tag: " + tag + "\n")
    base = {
        "filter": "stb_phd",
        "family": "x",
        "source": "simulator",
        "dynamics": "point_mass",
        "meat": "sim_cut",
        "dropout": "bernoulli",
        "sensor": "ft_camera",
        "loss": 0.05,
        "mass": np.nan,
        "gamma": 0.7,
        "seed": 0,
        "tag": tag,
        "has_truth": True,
        "mass_kg": 29.25,
        "comp_time_s": 0.01,
        "ospa_pct": 1.0,
        "atcd_pct": 1.0,
        "mean_error_cm": 1.0,
    }
    summary = pd.DataFrame([{**base, "trial": i, **r} for i, r in enumerate(rows)])
    n = len(rows)
    steps = pd.DataFrame(
        {
            "trial": np.repeat(np.arange(n), 3),
            "t": np.tile([0.05, 0.1, 0.15], n),
            "error_cm": 1.0,
            "available": True,
        }
    )
    for c in ("true", "est"):
        for a in "xyz":
            steps[f"{c}_{a}_m"] = 0.1
    for a in "xyz":
        steps[f"force_{a}_n"] = 1.0
        steps[f"force_true_{a}_n"] = 1.0
    write_parquet(steps, d / "trials.parquet", "cfg", digest)
    write_parquet(summary, d / "summary.parquet", "cfg", digest)
    return d


def test_mean_and_interval_by_hand():
    v = np.array([1.0, 2.0, 3.0, 4.0])
    m, ci, n = mean_ci(v)
    assert (m, n) == (2.5, 4)
    assert ci == pytest.approx(stats.t.ppf(0.975, 3) * np.std(v, ddof=1) / 2)
    assert mean_ci(np.array([np.nan, 5.0]))[2] == 1 and np.isnan(mean_ci(np.array([5.0]))[1])


def test_report_tables_from_synthetic_runs(tmp_path, caplog):
    root = tmp_path / "runs"
    ospa = {0.0: [10.0, 12.0, 14.0], 0.7: [4.0, 5.0, 6.0], 1.0: [7.0, 7.0, 7.0]}
    for i, (g, vals) in enumerate(ospa.items()):
        fake_run(root, f"g{i}", "table5", [{"gamma": g, "ospa_pct": v} for v in vals], f"h{i}")
    # A re-run of the same config (same hash), newer: it replaces the first.
    fake_run(
        root, "g0_rerun", "table5", [{"gamma": 0.0, "ospa_pct": v} for v in (20.0, 22.0)], "h0"
    )
    # A broken run: its summary is gone.
    broken = fake_run(root, "broken", "table5", [{"gamma": 0.3, "ospa_pct": 1.0}], "hb")
    (broken / "summary.parquet").unlink()
    with caplog.at_level(logging.WARNING, logger="stbphd"):
        written = write_report([root], tmp_path / "report")
    assert any(
        "skipping incomplete run" in r.message and "broken" in r.message for r in caplog.records
    )
    t5 = pd.read_csv(tmp_path / "report" / "table5.csv")
    row = t5.set_index("row")
    assert row.loc["gamma=0.7", "ospa_pct_mean"] == pytest.approx(5.0)
    assert row.loc["gamma=0.7", "ospa_pct_ci95"] == pytest.approx(
        stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3)
    )
    assert row.loc["gamma=0.7", "ospa_pct_n"] == 3
    assert row.loc["gamma=0", "ospa_pct_mean"] == pytest.approx(21.0)  # the re-run, not the first
    assert row.loc["gamma=0.3", "ospa_pct_n"] == 0  # only the broken run had it
    assert (
        row.loc["gamma=0.7", "ospa_pct_paper"] == paper_values("table5")[("gamma=0.7", "ospa_pct")]
    )
    md = (tmp_path / "report" / "table5.md").read_text()
    table = "\n".join(ln for ln in md.splitlines() if ln.startswith("|"))
    parsed = pd.read_csv(io.StringIO(table.replace("|", ",")), skiprows=[1]).iloc[:, 1:-1]
    parsed.columns = [c.strip() for c in parsed.columns]
    assert parsed["OSPA (%) ours"].str.strip().tolist()[3] == "5 ± 2.5 (N=3)"
    assert "n/a: no runs for this row" in md
    assert "percent of the OSPA cut-off" in md  # the footnote on our normalisation
    claims = pd.read_csv(tmp_path / "report" / "claims.csv")
    opt = claims[claims["claim"].str.contains("interior optimum")]
    # One intersection-union claim, on the trials all three gammas have (2: the re-run of
    # gamma = 0 has two): undecided at that N.
    assert opt["verdict"].tolist() == ["undecided"] and opt["n"].tolist() == [2]
    report = (tmp_path / "report" / "report.md").read_text()
    assert "**undecided**" in report and "N = 2" in report
    assert all(p.exists() for p in written)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_figures_are_pngs_of_the_expected_size(tmp_path):
    root = tmp_path / "runs"
    for i, g in enumerate((0.0, 0.5, 1.0)):
        fake_run(root, f"g{i}", "table5", [{"gamma": g, "ospa_pct": 3.0 + i}] * 2, f"h{i}")
    write_report([root], tmp_path / "report")
    assert png_size(tmp_path / "report" / "fig_table5_gamma.png") == (1200, 400)


def test_report_cli_on_nothing_is_a_clear_error(tmp_path):
    r = stbphd("report", str(tmp_path), cwd=tmp_path)
    assert r.returncode == 2 and "no complete runs" in r.stderr
    r = stbphd("report", str(tmp_path / "nope"), cwd=tmp_path)
    assert r.returncode == 2 and "no such directory" in r.stderr


@pytest.mark.slow
def test_reproduce_end_to_end(tmp_path):
    r = stbphd("reproduce", "--trials", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    out = tmp_path / "outputs" / "report"
    for t in ("table3", "table4", "table5", "table7"):
        md = pd.read_csv(out / f"{t}.csv")
        assert len(md) > 0
    t4 = pd.read_csv(out / "table4.csv")
    assert set(t4["setting"]) == {
        f"world={w}, {s} setting" for w in ("ideal", "paper") for s in ("paper", "fair")
    }
    t4 = t4[t4["setting"] == "world=paper, paper setting"].set_index("row")
    assert t4.loc["STB-PHD", "ospa_pct_n"] == 2 and np.isfinite(t4.loc["STB-PHD", "ospa_pct_mean"])
    assert len(list(out.glob("*.png"))) >= 5
    # TC Time and success come from the posture-corrected runs.
    assert t4.loc["STB-PHD", "success_n"] == 2
    claims = pd.read_csv(out / "claims.csv")
    assert {"table4", "table5", "table7"} <= {c.split()[0] for c in claims["claim"]}
    # Every cell has a value or a reason.
    for t in ("table3", "table4", "table5", "table7"):
        text = (out / f"{t}.md").read_text()
        assert "nan" not in text.lower().replace("n/a", "")
