"""Recordings as a measurement source: round trip, validation, no-truth runs, the wrench CoG."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_cli import run_dirs, stbphd

from stbphd_cli.recordings.export import bag_overrides, export
from stbphd_cli.recordings.readers import COG, TRUE, wrench_cog
from stbphd_cli.run import run_job
from stbphd_cli.trial import run_trial

DATA = Path(__file__).resolve().parent.parent / "data" / "recordings"


@pytest.fixture(scope="module")
def simulated(tmp_path_factory, make_cfg):
    run_dir = tmp_path_factory.mktemp("sim")
    cfg = make_cfg("trials=1", "progress=false", "sensor.clutter_rate=0", "loss=0.1")
    run_job(cfg, run_dir)
    est = pd.read_parquet(run_dir / "trials.parquet")[["est_x_m", "est_y_m", "est_z_m"]].to_numpy()
    return run_dir, est


@pytest.mark.parametrize(
    "fmt, name", [("csv", "r.csv"), ("parquet", "r.parquet"), ("rosbag", "r_bag")]
)
def test_round_trip_gives_the_same_estimates(simulated, tmp_path, make_cfg, fmt, name):
    run_dir, est = simulated
    out = export(run_dir, 0, fmt, tmp_path / name)
    extra = bag_overrides(run_dir, 0) if fmt == "rosbag" else []
    cfg = make_cfg("source=recording", f"recording.path={out}", *extra)
    truth, meas, trace, summary, _ = run_trial(cfg, 0)
    assert meas.available.size == est.shape[0]
    np.testing.assert_allclose(np.nan_to_num(trace.first), np.nan_to_num(est), atol=1e-12)
    assert summary["has_truth"] and np.isfinite(summary["ospa_pct"])
    assert summary["loss_fraction"] == pytest.approx(1 - meas.available.mean())


def write_variant(tmp_path, change, name="bad.csv"):
    df = pd.read_csv(DATA / "synthetic_grasp.csv")
    df = change(df)
    path = tmp_path / name
    if df is not None:
        df.to_csv(path, index=False)
    else:
        path.write_text("")
    return path


def nan_at(col, row):
    def f(d):
        d.loc[row, col] = np.nan
        return d

    return f


def set_time(row, src):
    def f(d):
        d.loc[row, "time"] = d.loc[src, "time"]
        return d

    return f


def scale_force(k):
    def f(d):
        d[["fx", "fy", "fz"]] *= k
        return d

    return f


def shift_time(d):
    d.loc[20:, "time"] += 0.013
    return d


def inf_cog(d):
    d.loc[3, "cog_y"] = np.inf
    return d


@pytest.mark.parametrize(
    "change, needle",
    [
        (lambda d: d.rename(columns={"fx": "Fx"}), "missing column(s) fx (found: time, Fx"),
        (
            lambda d: d.drop(columns=["cog_x", "cog_y", "cog_z", "grip_x", "grip_y", "grip_z"]),
            "no CoG observation",
        ),
        (nan_at("fy", 17), "non-finite value nan in column 'fy' at row 18"),
        (inf_cog, "infinite value in column 'cog_y' at row 4"),
        (set_time(11, 9), "time goes backwards at row 12"),
        (set_time(11, 10), "duplicate timestamp"),
        (scale_force(1000.0), "looks like mN: divide by 1000"),
        (scale_force(0.001), "looks like kN"),
        (lambda d: None, "the file is empty"),
        (lambda d: d.iloc[0:0], "the file has no rows"),
        (shift_time, "irregular sampling at row 21"),
    ],
)
def test_malformed_recording_is_one_line_exit_2(tmp_path, change, needle):
    path = write_variant(tmp_path, change)
    work = tmp_path / "work"
    work.mkdir()
    r = stbphd("run", "source=recording", f"recording.path={path}", cwd=work)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and needle in lines[0], r.stderr
    assert not any(work.iterdir())


def test_bag_without_the_named_topic(tmp_path):
    r = stbphd(
        "run",
        "source=recording",
        f"recording.path={DATA / 'synthetic_grasp_bag'}",
        "recording.cog_topic=/camera/cog",
        cwd=tmp_path,
    )
    assert r.returncode == 2 and "topic '/camera/cog' (cog) is not in the bag" in r.stderr
    assert not any(tmp_path.iterdir())


def test_irregular_sampling_can_be_resampled(tmp_path, make_cfg):
    """Rows 20 on are 13 ms off the grid: with resample every grid point between two rows
    less than 1.5 tau apart is the linear interpolation of its neighbours (checked here
    against np.interp of the raw columns), and only the grid points without such a pair
    are lost. Catches a resampler that drops, shifts or nearest-neighbours the samples."""
    path = write_variant(tmp_path, shift_time, "irregular.csv")
    raw = pd.read_csv(path)
    truth, meas, trace, summary, _ = run_trial(
        make_cfg("source=recording", f"recording.path={path}", "recording.resample=true"), 0
    )
    t_raw = raw["time"].to_numpy()
    t0 = float(raw["prior_t"].iloc[0])
    grid = t0 + 0.05 * (np.arange(meas.available.size) + 1)
    i = np.searchsorted(t_raw, grid - 1e-9)
    exact = (i < t_raw.size) & np.isclose(
        t_raw[np.minimum(i, t_raw.size - 1)], grid, atol=1e-9, rtol=0
    )
    inside = (i > 0) & (i < t_raw.size)
    gap = np.where(
        inside, t_raw[np.minimum(i, t_raw.size - 1)] - t_raw[np.maximum(i - 1, 0)], np.inf
    )
    expect_avail = exact | (inside & (gap < 1.5 * 0.05))
    np.testing.assert_array_equal(meas.available, expect_avail)
    assert meas.available.mean() > 0.9  # interpolated, not dropped
    for j, col in enumerate(("fx", "fy", "fz")):
        want = np.interp(grid, t_raw, raw[col].to_numpy())
        np.testing.assert_allclose(meas.force[meas.available, j], want[meas.available], rtol=1e-12)
    assert np.isfinite(summary["ospa_pct"])


def test_recording_without_truth_gives_estimates_and_marks_metrics_unavailable(tmp_path):
    r = stbphd(
        "run",
        "source=recording",
        f"recording.path={DATA / 'synthetic_grasp_no_truth.csv'}",
        "progress=false",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert "n/a (no ground truth)" in r.stderr
    (d,) = run_dirs(tmp_path)
    s = pd.read_parquet(d / "summary.parquet").iloc[0]
    assert not s["has_truth"] and np.isnan(s["ospa_pct"]) and np.isnan(s["mean_error_cm"])
    assert np.isfinite(s["comp_time_s"])
    steps = pd.read_parquet(d / "trials.parquet")
    assert steps["est_x_m"].notna().mean() > 0.9 and steps["true_x_m"].isna().all()
    r = stbphd("report", str(tmp_path / "outputs"), "--out", str(tmp_path / "rep"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "rep" / "recordings.md").read_text()
    assert (
        "synthetic_grasp_no_truth.csv" in text and "n/a: the recording has no ground truth" in text
    )


def test_wrench_cog_by_hand():
    F = np.array([[0.3, -0.2, 55.0]])
    d = np.array([0.01, -0.02, -0.03])
    tq = np.cross(d, F[0])[None]
    along = d @ F[0] / np.linalg.norm(F[0])
    np.testing.assert_allclose(
        wrench_cog(F, tq, np.array([[0.2, 0.1, 0.3]]), along)[0],
        np.array([0.2, 0.1, 0.3]) + d,
        atol=1e-15,
    )


def test_tare_removes_the_sensor_bias(tmp_path, make_cfg):
    df = pd.read_csv(DATA / "synthetic_grasp.csv")
    bias_f, bias_t = np.array([1.5, -0.7, 2.0]), np.array([0.05, 0.02, -0.01])
    tared = df.copy()
    tared[["fx", "fy", "fz"]] += bias_f
    tared[["tx", "ty", "tz"]] += bias_t
    pre = pd.DataFrame({c: np.nan for c in df.columns}, index=range(5))
    pre["time"] = -0.3 + 0.05 * np.arange(5)
    pre[["fx", "fy", "fz"]] = bias_f
    pre[["tx", "ty", "tz"]] = bias_t
    pre[["grip_x", "grip_y", "grip_z"]] = df.loc[0, ["grip_x", "grip_y", "grip_z"]].to_numpy()
    pd.concat([pre, tared]).to_csv(tmp_path / "tare.csv", index=False, float_format="%.17g")
    a = run_trial(
        make_cfg("source=recording", f"recording.path={DATA / 'synthetic_grasp.csv'}"), 0
    )[2]
    b = run_trial(
        make_cfg(
            "source=recording", f"recording.path={tmp_path / 'tare.csv'}", "recording.tare_s=0.26"
        ),
        0,
    )[2]
    np.testing.assert_allclose(np.nan_to_num(b.first), np.nan_to_num(a.first), atol=1e-9)


def test_sample_recordings_are_the_export_of_a_simulated_trial(tmp_path):
    """scripts/make_sample_recordings.py, re-run into a temporary folder, writes the
    committed sample files (every number of the CSV, the Parquet and the bag read back, to
    1e-12 relative: BLAS kernels differ by CPU in the last bits; the load file identified
    from the pose sample): catches a sample that is stale or was not made by the simulator,
    `stbphd export` and `stbphd identify`."""
    import runpy

    script = DATA.parent.parent / "scripts" / "make_sample_recordings.py"
    runpy.run_path(str(script), run_name="sample")["main"](tmp_path)
    same = {"check_exact": False, "rtol": 1e-12, "atol": 1e-15}
    for name in (
        "synthetic_grasp.csv",
        "synthetic_grasp_no_truth.csv",
        "synthetic_grasp_wrench_only.csv",
        "synthetic_poses.csv",
    ):
        pd.testing.assert_frame_equal(
            pd.read_csv(tmp_path / name), pd.read_csv(DATA / name), **same
        )
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "synthetic_grasp.parquet"),
        pd.read_parquet(DATA / "synthetic_grasp.parquet"),
        **same,
    )
    from omegaconf import OmegaConf

    from stbphd_cli.recordings.readers import read_bag

    rc = OmegaConf.create(
        {
            "wrench_topic": "/ft_sensor/wrench",
            "cog_topic": "/cog",
            "truth_topic": "/cog_truth",
            "pose_topic": None,
        }
    )
    pd.testing.assert_frame_equal(
        read_bag(tmp_path / "synthetic_grasp_bag", rc),
        read_bag(DATA / "synthetic_grasp_bag", rc),
        **same,
    )
    assert set(COG + TRUE) <= set(pd.read_csv(DATA / "synthetic_grasp.csv").columns)
    assert "SYNTHETIC" in (DATA / "README.md").read_text()
    import yaml

    for name in ("load.yaml", "synthetic_poses.truth.yaml"):  # the load identified, its truth
        made, shipped = (yaml.safe_load((d / name).read_text()) for d in (tmp_path, DATA))
        assert made.keys() == shipped.keys()
        for k in ("mass_kg", "cog_m", "force_bias_n", "torque_bias_nm"):
            np.testing.assert_allclose(made[k], shipped[k], rtol=1e-9, atol=1e-12)
