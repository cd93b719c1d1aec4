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
from stbphd_cli.report.labels import fmt_spread
from stbphd_cli.report.tables import (
    fmt_interval,
    interval,
    mean_band,
    paper_values,
)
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
    for c in ("true", "est", "ref", "obs", "grip"):
        for a in "xyz":
            steps[f"{c}_{a}_m"] = 0.1
    for a in "xyz":
        steps[f"force_{a}_n"] = 1.0
        steps[f"force_true_{a}_n"] = 1.0
    write_parquet(steps, d / "trials.parquet", "cfg", digest)
    write_parquet(summary, d / "summary.parquet", "cfg", digest)
    return d


def test_interval_is_the_percentile_bootstrap_of_the_mean():
    """Against scipy's percentile bootstrap (Monte Carlo tolerance), deterministic, NaN
    ignored, no interval below two values."""
    v = np.random.default_rng(1).gamma(2.0, 3.0, size=40)
    iv = interval(v)
    ref = stats.bootstrap(
        (v,),
        np.mean,
        method="percentile",
        n_resamples=20_000,
        random_state=np.random.default_rng(0),
    ).confidence_interval
    assert iv.mean == pytest.approx(v.mean()) and iv.n == 40
    assert iv.lo == pytest.approx(ref.low, abs=0.1) and iv.hi == pytest.approx(ref.high, abs=0.1)
    assert iv.sd == pytest.approx(v.std(ddof=1))
    assert interval(v) == iv
    assert interval(np.r_[v, np.nan, np.nan]) == iv
    one = interval(np.array([np.nan, 5.0]))
    assert (one.mean, one.n) == (5.0, 1) and np.isnan(one.lo) and np.isnan(one.hi)
    assert interval(np.array([])).n == 0


def test_intervals_stay_in_the_metric_range_on_skewed_data():
    """OSPA-like data (non-negative, one outage trial): the t-interval goes below zero, the
    bootstrap interval stays inside [min, max]; a success rate stays inside [0, 1]."""
    v = np.array([0.0] * 7 + [100.0])
    t_low = v.mean() - stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size)
    assert t_low < 0  # what the old interval did
    iv = interval(v)
    assert 0.0 <= iv.lo <= iv.mean <= iv.hi <= 100.0
    rate = interval(np.array([1.0, 0, 0, 0, 0]))
    assert 0.0 <= rate.lo and rate.hi <= 1.0
    # per time step (columns), NaN where a trial has no estimate
    m = np.random.default_rng(2).exponential(size=(6, 50)) ** 3
    m[0, :10] = np.nan
    mean, lo, hi, n = mean_band(m)
    assert (lo >= np.nanmin(m, axis=0) - 1e-12).all() and (hi <= np.nanmax(m, axis=0)).all()
    assert (lo <= mean).all() and (mean <= hi).all()
    assert n[:10].tolist() == [5] * 10 and mean[0] == pytest.approx(np.nanmean(m[:, 0]))


def test_numbers_are_printed_to_their_spread():
    assert fmt_spread(14.1096, 3.07) == "14.1 ± 3.1"
    assert fmt_spread(0.000273, 5.6e-20) == "0.000273 ± 0"
    assert fmt_spread(125.2, 212.0) == "125 ± 210" or fmt_spread(125.2, 212.0) == "125 ± 212"
    iv = interval(np.array([4.0, 5.0, 6.0]))
    assert fmt_interval(iv) == "5.0 [4.0, 6.0] (N=3)"
    assert fmt_interval(interval(np.array([])), "n/a (no ground truth)") == "n/a (no ground truth)"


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
    assert row.loc["gamma=0.7", "ospa_pct"] == pytest.approx(5.0)
    iv = interval(np.array([4.0, 5.0, 6.0]))
    assert (row.loc["gamma=0.7", "ospa_pct_lo"], row.loc["gamma=0.7", "ospa_pct_hi"]) == (
        pytest.approx(iv.lo),
        pytest.approx(iv.hi),
    )
    assert row.loc["gamma=0.7", "ospa_pct_n"] == 3
    assert row.loc["gamma=0.7", "ospa_pct_sd"] == pytest.approx(1.0)
    assert row.loc["gamma=0", "ospa_pct"] == pytest.approx(21.0)  # the re-run, not the first
    assert row.loc["gamma=0.3", "ospa_pct_n"] == 0  # only the broken run had it
    assert (
        row.loc["gamma=0.7", "ospa_pct_paper"] == paper_values("table5")[("gamma=0.7", "ospa_pct")]
    )
    md = (tmp_path / "report" / "table5.md").read_text()
    table = "\n".join(ln for ln in md.splitlines() if ln.startswith("|"))
    parsed = pd.read_csv(io.StringIO(table), sep="|", skiprows=[1]).iloc[:, 1:-1]
    parsed.columns = [c.strip() for c in parsed.columns]
    assert parsed["OSPA (%) ours"].str.strip().tolist()[3] == "5.0 [4.0, 6.0] (N=3)"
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


def test_figures_are_written_in_every_format_at_the_dpi(tmp_path):
    root = tmp_path / "runs"
    for i, g in enumerate((0.0, 0.5, 1.0)):
        fake_run(root, f"g{i}", "table5", [{"gamma": g, "ospa_pct": 3.0 + i}] * 2, f"h{i}")
    write_report([root], tmp_path / "report", formats=("png", "svg", "pdf"), dpi=80)
    rep = tmp_path / "report"
    assert png_size(rep / "fig_table5_gamma.png") == (round((3 * 4.2 + 3.6) * 80), round(4.2 * 80))
    assert (rep / "fig_table5_gamma.pdf").read_bytes()[:5] == b"%PDF-"
    svg = (rep / "fig_table5_gamma.svg").read_text()
    # titled with the setting every curve shares, and N; the paper's values beside ours
    for text in ("world=ideal", "filter=stb_phd", "N=2 trials per point", "paper (Table 5)"):
        assert text in svg, text


def test_report_cli_on_nothing_is_a_clear_error(tmp_path):
    r = stbphd("report", str(tmp_path), cwd=tmp_path)
    assert r.returncode == 2 and "no complete runs" in r.stderr
    r = stbphd("report", str(tmp_path / "nope"), cwd=tmp_path)
    assert r.returncode == 2 and "no such directory" in r.stderr


@pytest.mark.slow
def test_reproduce_end_to_end(tmp_path):
    # every experiment of the design at 2 trials: ~500 jobs, 10-20 min on 2 cores
    r = stbphd("reproduce", "--trials", "2", cwd=tmp_path, timeout=2700)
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
    assert t4.loc["STB-PHD", "ospa_pct_n"] == 2 and np.isfinite(t4.loc["STB-PHD", "ospa_pct"])
    paper_figs = [
        p for p in out.glob("fig_*.png") if not p.name.startswith(("fig_sweep_", "fig_mismatch_"))
    ]
    # error, 2 x 2 trajectories, gamma, a grid per world, a posture figure per world
    assert len(paper_figs) == 1 + 4 + 1 + 2 + 2
    assert len(list(out.glob("fig_mismatch_*.png"))) >= 10  # one per world knob
    assert {p.with_suffix(".pdf") for p in paper_figs} <= set(out.glob("*.pdf"))
    # TC Time and success come from the posture-corrected runs.
    assert t4.loc["STB-PHD", "success_n"] == 2
    claims = pd.read_csv(out / "claims.csv")
    assert {"table4", "table5", "table7"} <= {c.split()[0] for c in claims["claim"]}
    # Every cell has a value or a reason.
    for t in ("table3", "table4", "table5", "table7"):
        text = (out / f"{t}.md").read_text()
        assert "nan" not in text.lower().replace("n/a", "")


def sweep_runs(root: Path, values=(0.05, 0.15), filters=("kf", "stb_phd"), n=4) -> Path:
    """A sweep directory of fake jobs 0, 1, ... over filter x loss, skewed metrics."""
    rng = np.random.default_rng(0)
    j = 0
    for f in filters:
        for loss in values:
            x = rng.exponential(size=(n, 2)) ** 2 * 10
            rows = [
                {"filter": f, "loss": loss, "ospa_pct": a, "mean_error_cm": b, "world": "ideal"}
                for a, b in x
            ]
            fake_run(root, str(j), "", rows, f"h{j}")
            j += 1
    return root


def test_a_sweep_is_a_table_of_its_swept_keys_with_the_means(tmp_path):
    """Untagged runs: a table of the keys that vary, the metrics under their Parquet names,
    the means pandas gives on the summary files, intervals inside the metric's range; a
    figure against the swept key as PNG and PDF; no paper table without its runs."""
    sw = sweep_runs(tmp_path / "sw")
    write_report([sw], tmp_path / "rep")
    rep = tmp_path / "rep"
    csv = pd.read_csv(rep / "sweep_sw.csv")
    # reading: STB-PHD's (default) against none for the Kalman filter
    assert list(csv.columns[:5]) == ["filter", "reading", "loss", "trials", "ospa_pct"]
    summaries = pd.concat([pd.read_parquet(p) for p in sorted(sw.glob("*/summary.parquet"))])
    want = summaries.groupby(["filter", "loss"])[["ospa_pct", "mean_error_cm"]].agg(["mean", "std"])
    got = csv.set_index(["filter", "loss"]).loc[want.index]
    for m in ("ospa_pct", "mean_error_cm"):
        np.testing.assert_allclose(got[m], want[(m, "mean")], rtol=1e-12)
        np.testing.assert_allclose(got[f"{m}_sd"], want[(m, "std")], rtol=1e-12)
        assert (got[f"{m}_n"] == 4).all()
        assert (got[f"{m}_lo"] >= 0).all() and (got[f"{m}_lo"] <= got[m]).all()
        assert (got[m] <= got[f"{m}_hi"]).all()
    assert set(csv["world"]) == {"ideal"} and set(csv["trials"]) == {4}  # a shared key, after
    md = (rep / "sweep_sw.md").read_text()
    assert "| filter   | reading   |   loss |" in md and "Shared by every row: world=ideal" in md
    for ext in ("png", "pdf"):
        assert (rep / f"fig_sweep_sw_vs_loss.{ext}").stat().st_size > 1000
    assert not list(rep.glob("table*.md"))
    assert "fig_sweep_sw_vs_loss.png" in (rep / "report.md").read_text()


def summary_frame(**over) -> pd.DataFrame:
    from stbphd_cli.report.console import SHOWN

    rng = np.random.default_rng(3)
    df = pd.DataFrame({c: rng.uniform(1, 2, 5) for c, _ in SHOWN})
    keys = {
        "filter": "stb_phd",
        "world": "paper",
        "prediction": "kinematic",
        "reference": "dead_reckoning",
        "reference_init": "prior",
        "compensation": "pseudo_measurement",
        "reweight": "False",
        "mass": 5.74,
        "loss": 0.15,
        "gamma": 0.3,
        "meat": "pork_5_74",
        "source": "simulator",
        "dynamics": "fem",
        "controller": "posture",
        "has_truth": True,
    }
    return df.assign(**keys).assign(**over)


def cells(table, i: int) -> list[str]:
    return [str(c) for c in table.columns[i]._cells]


def test_console_labels_are_the_column_names_they_show():
    from stbphd_cli.report.console import summary_table

    df = summary_frame(success=[True, False, True, True, False])
    table = summary_table(df)
    docs = (Path(__file__).resolve().parent.parent / "docs" / "metrics.md").read_text()
    for label, text, n in zip(cells(table, 0), cells(table, 1), cells(table, 2), strict=True):
        assert label in df.columns and f"`{label}`" in docs, label
        v = df[label].to_numpy(dtype=float)
        assert text == fmt_spread(v.mean(), v.std(ddof=1)) and n == "5", label
    for key in (
        "filter=stb_phd",
        "world=paper",
        "prediction=kinematic",
        "reading=prediction=kinematic",
        "mass=5.74 kg",
        "loss=0.15",
        "source=simulator",
        "dynamics=fem",
        "controller=posture",
    ):
        assert key in table.title, key


def test_console_says_na_without_truth_and_times_per_trial():
    """A recording without truth: n/a (no ground truth) for every truth-based metric and
    for success (never `0 ± 0`); times are per trial, spread over the trials like every
    metric (each trial is timed on its own, issue 24)."""
    from stbphd_cli.report.console import summary_table

    nan = np.full(5, np.nan)
    df = summary_frame(
        has_truth=False,
        source="/data/cell.csv",
        success=False,
        comp_time_s=0.000273,
        comp_time_per_step_us=2.73,
        **{c: nan for c in ("ospa_pct", "atcd_pct", "mean_error_cm", "rmse_cm", "nees")},
        **{c: nan for c in ("track_loss", "tc_time_s", "peak_moment_nm")},
    )
    rows = dict(zip(cells(summary_table(df), 0), cells(summary_table(df), 1), strict=True))
    for c in ("ospa_pct", "success", "tc_time_s", "peak_moment_nm", "nees"):
        assert rows[c] == "n/a (no ground truth)", c
    assert rows["comp_time_s"].startswith("0.000273 ± 0") and "e-" not in rows["comp_time_s"]
    assert "±" in rows["loss_fraction"]
    assert "source=cell.csv" in summary_table(df).title
    two = summary_frame(comp_time_s=[1e-3, 1e-3, 1e-3, 2e-3, 2e-3])
    text = dict(zip(cells(summary_table(two), 0), cells(summary_table(two), 1), strict=True))
    assert text["comp_time_s"] == "0.00140 ± 0.00055"  # the sd over the five trials


def test_jobs_table_has_one_row_per_job(tmp_path):
    from stbphd_cli.report.console import jobs_table

    sw = sweep_runs(tmp_path / "sw", values=(0.05,), filters=("kf", "stb_phd", "ukf"))
    statuses = [
        {"dir": str(sw / str(j)), "state": s, "overrides": [f"filter={f}", "trials=4"]}
        for j, (f, s) in enumerate((("kf", "ran"), ("stb_phd", "skipped"), ("ukf", "failed")))
    ]
    statuses[2]["detail"] = "ValueError: boom"
    table = jobs_table(statuses[::-1], str(sw))
    assert [c.header for c in table.columns][:4] == ["job", "overrides", "state", "N"]
    assert cells(table, 0) == ["0", "1", "2"] and cells(table, 2) == ["ran", "skipped", "failed"]
    assert cells(table, 1)[:2] == ["filter=kf", "filter=stb_phd"] and "boom" in cells(table, 1)[2]
    assert "every job: trials=4" in table.title
    ospa = pd.read_parquet(sw / "1" / "summary.parquet")["ospa_pct"].mean()
    assert cells(table, 4)[1] == f"{ospa:.4g}" and cells(table, 4)[2] == ""


def test_one_run_given_alone_is_a_table_named_after_it(tmp_path):
    sw = sweep_runs(tmp_path / "sw", values=(0.05,), filters=("kf",), n=3)
    write_report([sw / "0"], tmp_path / "rep")
    csv = pd.read_csv(tmp_path / "rep" / "sweep_0.csv")
    want = pd.read_parquet(sw / "0" / "summary.parquet")["ospa_pct"].mean()
    assert len(csv) == 1 and csv.loc[0, "filter"] == "kf" and csv.loc[0, "ospa_pct"] == want
