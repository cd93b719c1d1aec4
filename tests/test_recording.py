"""Recordings as a measurement source: round trip, validation, no-truth runs, the wrench CoG."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_cli import run_dirs, stbphd

from stbphd_cli.pipeline.single import run_trial
from stbphd_cli.recordings.export import bag_overrides, export
from stbphd_cli.recordings.readers import COG, TRUE, wrench_cog
from stbphd_cli.run import run_job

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
    assert meas.available.sum() >= len(raw) - 5  # interpolated, not dropped (rows were lost too)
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
    """Five rows of the unloaded gripper before the lift (the log starts at 0, the lift
    0.3 s later): removing their mean gives the estimates of the bias-free recording."""
    df = pd.read_csv(DATA / "synthetic_grasp.csv")
    bias_f, bias_t = np.array([1.5, -0.7, 2.0]), np.array([0.05, 0.02, -0.01])
    tared = df.copy()
    tared[["fx", "fy", "fz"]] += bias_f
    tared[["tx", "ty", "tz"]] += bias_t
    pre = pd.DataFrame({c: np.nan for c in df.columns}, index=range(5))
    pre["time"] = 0.05 * np.arange(5)
    tared[["time", "prior_t"]] += 0.3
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
    from stbphd_cli.recordings.readers import RecordingParams, read_bag

    rc = RecordingParams(cog_topic="/cog", truth_topic="/cog_truth")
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


# --- real cells: topics at their own rates, fast F/T logs ---------------------------------


def test_join_nearest_by_hand():
    """Each base stamp takes the message nearest to it (the earlier on a tie), none where
    the nearest is farther than max_skew."""
    from stbphd_cli.recordings.bags import join

    stamps = np.array([100, 200, 300])
    values = np.array([[1.0], [2.0], [3.0]])
    base = np.array([90, 149, 150, 151, 260, 330, 341])
    out, skew = join(base, stamps, values, "nearest", 40)
    np.testing.assert_array_equal(skew, [10, 49, 50, 49, 40, 30, 41])
    np.testing.assert_array_equal(out[:, 0], [1.0, np.nan, np.nan, np.nan, 3.0, 3.0, np.nan])
    out, _ = join(base, stamps, values, "nearest", 50)
    np.testing.assert_array_equal(out[:, 0], [1.0, 1.0, 1.0, 2.0, 3.0, 3.0, 3.0])


def test_join_interpolate_by_hand():
    """Between two messages: (1 - a) v_lo + a v_hi, a = (b - s_lo) / (s_hi - s_lo); the
    quaternion columns by slerp (90 deg about z at a = 1/3 is 30 deg about z); on a stamp
    or outside the topic's span: the nearest message; beyond max_skew: none."""
    from stbphd_cli.recordings.bags import join

    h = np.sqrt(0.5)
    stamps = np.array([0, 300, 600])
    values = np.array([[0.0, 0, 0, 0, 1], [3.0, 0, 0, h, h], [9.0, 0, 0, h, h]])
    base = np.array([100, 300, 400, 650, 850])
    out, _ = join(base, stamps, values, "interpolate", 200, quat=slice(1, 5))
    c, s = np.cos(np.radians(15)), np.sin(np.radians(15))
    np.testing.assert_allclose(out[0], [1.0, 0, 0, s, c], atol=1e-12)  # a = 1/3
    np.testing.assert_array_equal(out[1], values[1])
    np.testing.assert_allclose(out[2], [5.0, 0, 0, h, h], atol=1e-12)  # a = 1/3
    np.testing.assert_array_equal(out[3], values[2])  # after the last: nearest
    assert np.isnan(out[4]).all()  # 250 ns from the last


def fast_log(n=1000, dt=0.001, seed=0, truth=False):
    """A 5.74 kg cut lifted at 0.02 m/s^2, logged at 1/dt: the force that lifts it and
    its CoG (world = sensor axes), with noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    d = pd.DataFrame({"time": t})
    for c, mean, std in (("fx", 0.0, 0.5), ("fy", 0.0, 0.5), ("fz", 5.74 * 9.83, 0.5)):
        d[c] = mean + rng.normal(0, std, n)
    for c in ("tx", "ty", "tz"):
        d[c] = rng.normal(0, 0.01, n)
    cog = np.column_stack([0.25 + 0 * t, 0.2 + 0 * t, 0.075 + 0.01 * t**2])
    for i, a in enumerate("xyz"):
        d[f"cog_{a}"] = cog[:, i] + rng.normal(0, 0.005, n)
        if truth:
            d[f"true_{a}"] = cog[:, i]
    return d


@pytest.mark.parametrize("how", ["mean", "last"])
def test_fast_log_is_decimated_per_step(tmp_path, how):
    """A 1 kHz log with tau = 0.05 s: the steps start a sample period before the first
    sample, so block j is rows 50 j .. 50 j + 49; its force, torque and CoG are np.mean
    over the block (mean) or its last row (last), its truth the last row's, its time the
    last row's. Block 0 initialises the filter (its CoG the prior's)."""
    from stbphd_cli.recordings.readers import RecordingParams, load

    d = fast_log(n=1000, truth=True)
    d.loc[[7, 300], ["cog_x", "cog_y", "cog_z"]] = np.nan  # a camera frame missing
    d.to_csv(tmp_path / "khz.csv", index=False, float_format="%.17g")
    rec = load(RecordingParams(path=str(tmp_path / "khz.csv"), decimate=how), 0.05, 5.74, 2.0)
    raw = pd.read_csv(tmp_path / "khz.csv")
    blocks = [raw.iloc[50 * j : 50 * (j + 1)] for j in range(20)]
    want = {
        "mean": lambda b, cols: b[cols].mean().to_numpy(),  # pandas skips NaN, as documented
        "last": lambda b, cols: b[cols].dropna().iloc[-1].to_numpy(),
    }[how]
    assert rec.meas.available.all() and rec.t.size == 19
    np.testing.assert_allclose(rec.t, [b["time"].iloc[-1] for b in blocks[1:]], atol=1e-12)
    np.testing.assert_allclose(rec.prior[:3], want(blocks[0], COG), rtol=1e-12)
    for j, b in enumerate(blocks[1:]):
        np.testing.assert_allclose(rec.meas.force[j], want(b, FORCE_COLS), rtol=1e-12)
        np.testing.assert_allclose(rec.meas.torque[j], want(b, TORQUE_COLS), rtol=1e-12)
        np.testing.assert_allclose(rec.meas.obs[j, 0], want(b, COG), rtol=1e-12)
        np.testing.assert_allclose(rec.truth[j], b[TRUE].iloc[-1].to_numpy(), rtol=1e-12)


FORCE_COLS, TORQUE_COLS = ["fx", "fy", "fz"], ["tx", "ty", "tz"]


def test_fast_log_incomplete_last_step_is_left_out(tmp_path):
    """1,025 samples at 1 kHz: 20 steps of 50 are complete (the first initialises), the
    last 25 samples make no step (a driver hands over complete steps only)."""
    from stbphd_cli.recordings.readers import RecordingParams, load

    fast_log(n=1025).to_csv(tmp_path / "r.csv", index=False)
    rec = load(RecordingParams(path=str(tmp_path / "r.csv")), 0.05, 5.74, 2.0)
    assert rec.t.size == 19 and rec.t[-1] == pytest.approx(0.999)


def test_a_1khz_log_tracks_as_well_as_its_20hz_decimation(tmp_path, make_cfg):
    """5,000 rows at 1 kHz with truth: decimated by the mean the filter tracks (OSPA well
    under 50 %) and gives exactly the estimates of the same log averaged to 20 Hz by hand
    (the samples' mean per step), so nothing but the mean reaches it."""
    d = fast_log(n=5000, truth=True)
    d.to_csv(tmp_path / "khz.csv", index=False, float_format="%.17g")
    block = np.arange(d.shape[0]) // 50
    slow = d.groupby(block).mean()
    slow["time"] = d.groupby(block)["time"].last()
    slow[TRUE] = d.groupby(block)[TRUE].last()
    slow.to_csv(tmp_path / "slow.csv", index=False, float_format="%.17g")
    runs = {
        k: run_trial(make_cfg("source=recording", f"recording.path={tmp_path / k}", "mass=5.74"), 0)
        for k in ("khz.csv", "slow.csv")
    }
    fast, hand = runs["khz.csv"], runs["slow.csv"]
    assert fast[3]["ospa_pct"] < 25, fast[3]["ospa_pct"]
    assert fast[1].available.size == hand[1].available.size == 99
    np.testing.assert_allclose(fast[2].first, hand[2].first, rtol=1e-9, atol=1e-12)


def cell_bag(path, wrench, pose=None, cog=None, wrench_type="geometry_msgs/msg/WrenchStamped"):
    """A ROS 2 bag as a cell records it: /wrench (WrenchStamped) messages (stamps ns,
    rows fx..tz), /pose (PoseStamped: stamps, rows x, y, z, qx, qy, qz, qw) and /cog
    (PointStamped), each on its own stamps."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Vec, Pt, Q = (T[f"geometry_msgs/msg/{k}"] for k in ("Vector3", "Point", "Quaternion"))

    def header(ns):
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id="world")

    def msg_wrench(ns, v):
        w = T["geometry_msgs/msg/Wrench"](force=Vec(*v[:3]), torque=Vec(*v[3:]))
        return T["geometry_msgs/msg/WrenchStamped"](header=header(ns), wrench=w)

    def msg_pose(ns, v):
        p = T["geometry_msgs/msg/Pose"](position=Pt(*v[:3]), orientation=Q(*v[3:]))
        return T["geometry_msgs/msg/PoseStamped"](header=header(ns), pose=p)

    def msg_point(ns, v):
        return T["geometry_msgs/msg/PointStamped"](header=header(ns), point=Pt(*v))

    with Writer(path, version=8) as w:
        for topic, data, make, kind in (
            ("/wrench", wrench, msg_wrench, "geometry_msgs/msg/WrenchStamped"),
            ("/pose", pose, msg_pose, "geometry_msgs/msg/PoseStamped"),
            ("/cog", cog, msg_point, "geometry_msgs/msg/PointStamped"),
        ):
            if data is None:
                continue
            conn = w.add_connection(
                topic, wrench_type if topic == "/wrench" else kind, typestore=ts
            )
            for ns, v in zip(*data, strict=True):
                m = make(int(ns), [float(x) for x in v])
                w.write(conn, int(ns), ts.serialize_cdr(m, kind))
    return path


def tilted_cell(n=40, tilt_deg=30.0, lag_ns=1_000_000):
    """A wrist tilted tilt_deg about x holding a 5.74 kg cut whose CoG is d = (0.01, -0.02, 0)
    m off the sensor (perpendicular to the force): the wrench in the sensor's axes at 20 Hz
    from 1 s, the pose lag_ns later on its own stamps, the gripper rising 2 cm/s."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("x", tilt_deg, degrees=True)
    F_w, d = np.array([0.0, 0.0, 5.74 * 9.81]), np.array([0.01, -0.02, 0.0])
    F_s, T_s = R.inv().apply(F_w), R.inv().apply(np.cross(d, F_w))
    w_ns = 10**9 + np.arange(n) * 50_000_000
    p_ns = w_ns + lag_ns
    z = 0.1 + 0.02 * p_ns * 1e-9
    pose = np.column_stack([0.25 + 0 * z, 0.2 + 0 * z, z, np.tile(R.as_quat(), (n, 1))])
    return (w_ns, np.tile(np.r_[F_s, T_s], (n, 1))), (p_ns, pose), d


@pytest.mark.parametrize("sync", ["nearest", "interpolate"])
def test_bag_pose_is_the_gripper_position(tmp_path, sync):
    """A bag with a wrench and a wrist pose 1 ms later and no CoG topic: the pose turns
    the wrench into world axes and its position is the gripper's, so the observation is
    the wrench-derived CoG grip + d; nearest takes the pose 1 ms later (z 2e-5 m higher),
    interpolate the gripper exactly at the wrench stamp (the first: nearest, outside the
    pose's span)."""
    from stbphd_cli.recordings.readers import RecordingParams, load

    wrench, pose, d = tilted_cell()
    bag = cell_bag(tmp_path / "bag", wrench, pose)
    rc = RecordingParams(
        path=str(bag), wrench_topic="/wrench", pose_topic="/pose", sync=sync, max_skew_s=0.005
    )
    rec = load(rc, 0.05, 5.74, 2.0)
    t_w = wrench[0] * 1e-9
    z = 0.1 + 0.02 * (t_w + (0.001 if sync == "nearest" else 0.0))
    z[0] = 0.1 + 0.02 * (t_w[0] + 0.001)
    want = np.column_stack([0.25 + d[0] + 0 * z, 0.2 + d[1] + 0 * z, z])
    np.testing.assert_allclose(rec.prior[:3], want[0], atol=1e-12)
    np.testing.assert_allclose(rec.meas.obs[:, 0], want[1:], atol=1e-12)
    np.testing.assert_allclose(rec.meas.force, np.tile([0, 0, 5.74 * 9.81], (39, 1)), atol=1e-9)
    np.testing.assert_allclose(rec.t, t_w[1:], atol=1e-12)


def test_bag_with_wrench_and_pose_runs(tmp_path):
    """The acceptance check's cell: `stbphd run` on a wrench + pose bag (no CoG topic)."""
    from test_cli import stbphd

    wrench, pose, _ = tilted_cell(n=100, tilt_deg=0.0)
    bag = cell_bag(tmp_path / "cell_bag", wrench, pose)
    args = ["recording.wrench_topic=/wrench", "recording.pose_topic=/pose"]
    r = stbphd(
        "run",
        "source=recording",
        f"recording.path={bag}",
        *args,
        "recording.max_skew_s=0.005",
        "mass=5.74",
        "progress=false",
        "hydra.run.dir=r",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    est = pd.read_parquet(tmp_path / "r" / "trials.parquet")[["est_x_m", "est_y_m", "est_z_m"]]
    assert len(est) == 99
    np.testing.assert_allclose(est.iloc[-1], [0.26, 0.18, 0.1 + 0.02 * 5.951], atol=0.01)


def bag_variant(tmp_path, change):
    wrench, pose, _ = tilted_cell()
    return cell_bag(tmp_path / "bag", *change(wrench, pose))


def drop(data, i):
    return data[0][np.arange(data[0].size) != i], data[1][np.arange(data[0].size) != i]


@pytest.mark.parametrize(
    "change, options, needle",
    [
        (
            lambda w, p: (w, drop(p, 10)),
            [],
            "no /pose message within recording.max_skew_s=0.005 s of the /wrench stamp "
            "1.500000 s (the nearest is 49 ms away)",
        ),
        (lambda w, p: (w, p), ["recording.max_skew_s=0.0005"], "the closest is 1 ms away"),
        (
            lambda w, p: ((np.r_[w[0][:3], w[0][2:]], np.r_[w[1][:3], w[1][2:]]), p),
            [],
            "two /wrench messages with the header stamp 1.100000 s",
        ),
        (
            lambda w, p: (w, (p[0], p[1] * [1, 1, 1, 1, 1, 1, 1.1])),
            [],
            "non-unit quaternion in /pose at stamp 1.001000 s",
        ),
        (lambda w, p: (w, p), ["recording.pose_topic=/cog"], "topic '/cog' (pose) is not in"),
        (lambda w, p: (w, None), ["recording.pose_topic=null"], "set recording.cog_topic"),
        (
            lambda w, p: ((w[0], w[1] * (1 + 999 * (np.arange(40) >= 20))[:, None]), p),
            [],
            "fx, fy, fz change scale in /wrench at stamp 2.000000 s",
        ),
    ],
)
def test_bag_problems_name_topics_and_stamps(capsys, tmp_path, change, options, needle):
    from test_bad_input import refused

    bag = bag_variant(tmp_path, change)
    argv = ["run", "source=recording", f"recording.path={bag}", "recording.wrench_topic=/wrench"]
    argv += ["recording.pose_topic=/pose", "recording.max_skew_s=0.005", "mass=5.74", *options]
    line = refused(capsys, tmp_path, [*argv, f"hydra.run.dir={tmp_path / 'run'}"])
    assert needle in line and "at row" not in line, line
    assert not (tmp_path / "run").exists()


def test_bag_topic_of_the_wrong_type_is_refused(tmp_path):
    from stbphd_cli.recordings.readers import RecordingError, RecordingParams, load

    wrench, pose, _ = tilted_cell()
    bag = cell_bag(tmp_path / "bag", wrench, pose, wrench_type="geometry_msgs/msg/Wrench")
    rc = RecordingParams(path=str(bag), wrench_topic="/wrench", pose_topic="/pose")
    with pytest.raises(RecordingError, match="topic '/wrench' is geometry_msgs/msg/Wrench; recor"):
        load(rc, 0.05, 5.74, 2.0)
