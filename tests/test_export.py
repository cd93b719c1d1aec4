"""`stbphd export` for viewers (MCAP, rerun), `stbphd view`, `stbphd samples`, and the data
safety of every export: read back with the viewers' own readers, nothing replaced that was
not asked for, nothing left behind by a failure."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_cli import stbphd

from stbphd_cli.commands.export import export_run
from stbphd_cli.recordings.errors import RecordingError
from stbphd_cli.recordings.export_rerun import CHI2_3_95, ellipsoids
from stbphd_cli.recordings.export_ros import TOPICS, tilt_quaternions
from stbphd_cli.run import run_job

DATA = Path(__file__).resolve().parent.parent / "data" / "recordings"
ROS_TYPES = {
    "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "geometry_msgs/msg/PointStamped",
    "tf2_msgs/msg/TFMessage",
    "visualization_msgs/msg/Marker",
    "std_msgs/msg/Float64",
    "std_msgs/msg/Bool",
}


@pytest.fixture(scope="module")
def run(tmp_path_factory, make_cfg):
    """A simulated run of 2 trials with 10 % loss; its trial 1's rows of trials.parquet."""
    run_dir = tmp_path_factory.mktemp("sim")
    run_job(make_cfg("trials=2", "progress=false", "loss=0.1"), run_dir)
    steps = pd.read_parquet(run_dir / "trials.parquet")
    return run_dir, steps[steps["trial"] == 1].sort_values("step").reset_index(drop=True)


def read_mcap(path: Path) -> dict[str, list]:
    """topic -> [(schema name, log time ns, decoded message)] through the mcap readers."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((schema.name, message.log_time, decoded))
    return out


def xyz(steps: pd.DataFrame, name: str) -> np.ndarray:
    return steps[[f"{name}_{a}_m" for a in "xyz"]].to_numpy(dtype=float)


def test_mcap_holds_the_trial_on_ros2_types(run, tmp_path):
    """Every message decodes with mcap-ros2-support and carries trial 1's numbers exactly:
    stamps = t, the estimate and its covariance block, the reference, truth, observation,
    the gripper's TF, the wrench on the received steps, KL and the compensation flag."""
    pytest.importorskip("mcap_ros2")
    run_dir, s = run
    msgs = read_mcap(export_run(run_dir, 1, "mcap", tmp_path / "r.mcap"))
    assert {name for v in msgs.values() for name, _, _ in v} == ROS_TYPES
    ns = np.round(s["t"].to_numpy() * 1e9).astype(np.int64)

    def stamps(topic):
        return np.array(
            [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for *_, m in msgs[topic]]
        )

    est, good = xyz(s, "est"), np.isfinite(xyz(s, "est")).all(axis=1)
    e = msgs[TOPICS["estimate"]]
    np.testing.assert_array_equal(stamps(TOPICS["estimate"]), ns[good])
    np.testing.assert_array_equal(np.array([t for _, t, _ in e]), ns[good])
    got = np.array(
        [[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z] for *_, m in e]
    )
    np.testing.assert_array_equal(got, est[good])
    cov = np.array([np.reshape(m.pose.covariance, (6, 6)) for *_, m in e])
    k = np.flatnonzero(good)
    pairs = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    for (i, j), c in zip(pairs, ["xx", "xy", "xz", "yy", "yz", "zz"], strict=True):
        want = s[f"est_cov_{c}_m2"].to_numpy()[k]
        np.testing.assert_array_equal(cov[:, i, j], want)
        np.testing.assert_array_equal(cov[:, j, i], want)
    assert (cov[:, 3:, :] == 0).all() and (cov[:, :, 3:] == 0).all()
    for topic, col in (
        (TOPICS["reference"], "ref"),
        (TOPICS["truth"], "true"),
        (TOPICS["cog"], "obs"),
    ):
        p = xyz(s, col)
        ok = np.isfinite(p).all(axis=1)
        got = np.array([[m.point.x, m.point.y, m.point.z] for *_, m in msgs[topic]])
        np.testing.assert_array_equal(got, p[ok])
        np.testing.assert_array_equal(stamps(topic), ns[ok])
    assert (~np.isfinite(xyz(s, "obs")).all(axis=1)).any()  # the loss left gaps to skip
    tf = [m.transforms[0] for *_, m in msgs[TOPICS["tf"]]]
    assert {(t.header.frame_id, t.child_frame_id) for t in tf} == {("world", "gripper")}
    got = np.array(
        [
            [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
            for t in tf
        ]
    )
    np.testing.assert_array_equal(got, xyz(s, "grip"))
    avail = s["available"].to_numpy()
    assert not avail.all()
    w = [m.wrench for *_, m in msgs[TOPICS["wrench"]]]
    np.testing.assert_array_equal(stamps(TOPICS["wrench"]), ns[avail])
    np.testing.assert_array_equal(
        np.array([[v.force.x, v.force.y, v.force.z] for v in w]),
        s.loc[avail, ["force_x_n", "force_y_n", "force_z_n"]].to_numpy(),
    )
    np.testing.assert_array_equal([m.data for *_, m in msgs[TOPICS["kl"]]], s["kl"].to_numpy())
    np.testing.assert_array_equal(
        [m.data for *_, m in msgs[TOPICS["compensated"]]], s["compensated"].to_numpy()
    )
    cut = msgs[TOPICS["cut"]][0][2]
    assert cut.type == 1 and cut.header.frame_id == "world"  # CUBE
    side = 0.03 ** (1 / 3)  # the default cut: 0.03 m^3, a cube
    assert [cut.scale.x, cut.scale.y, cut.scale.z] == pytest.approx([side] * 3, rel=1e-12)


def test_rosbag_carries_the_mcap_topics(run, tmp_path):
    """The bag (a folder) holds the same messages as the MCAP file, and still runs as a
    recording (tests/test_recording.py: the round trip)."""
    pytest.importorskip("mcap_ros2")
    run_dir, _ = run
    bag = export_run(run_dir, 1, "rosbag", tmp_path / "bag")
    one = read_mcap(export_run(run_dir, 1, "mcap", tmp_path / "r.mcap"))
    (inner,) = bag.glob("*.mcap")
    assert (bag / "metadata.yaml").is_file()
    two = read_mcap(inner)
    assert {k: len(v) for k, v in two.items()} == {k: len(v) for k, v in one.items()}
    assert set(one) == set(TOPICS.values())


def test_rerun_recording_verifies_and_holds_the_trial(run, tmp_path):
    """`rerun rrd verify` accepts the file; read back, the estimate's points are trial 1's
    estimates (float32), one ellipsoid per estimate, and the plots are there."""
    pytest.importorskip("rerun")
    run_dir, s = run
    out = export_run(run_dir, 1, "rerun", tmp_path / "r.rrd")
    exe = Path(sys.executable).with_name("rerun")
    r = subprocess.run(
        [str(exe), "rrd", "verify", str(out)], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    chunk = pytest.importorskip("rerun.chunk")
    rows: dict[str, list] = {}
    for c in chunk.RrdReader(out).stream().to_chunks():
        b = c.to_record_batch()
        for name in b.schema.names:
            if ":" in name:
                rows.setdefault(f"{c.entity_path} {name}", []).extend(b.column(name).to_pylist())
    est = xyz(s, "est")
    good = np.isfinite(est).all(axis=1)
    got = np.array([p[0] for p in rows["/world/estimate Points3D:positions"]])
    np.testing.assert_allclose(got, est[good], rtol=1e-6)
    assert len(rows["/world/estimate/covariance Ellipsoids3D:half_sizes"]) == good.sum()
    kl = [v[0] for v in rows["/plots/kl/D Scalars:scalars"]]
    np.testing.assert_allclose(kl, s["kl"].to_numpy())
    plots = ("error_cm", "compensation/compensated", "compensation/gamma", "kl/threshold")
    world = ("truth", "reference", "observations", "gripper", "cut")
    for key in [f"/plots/{k}" for k in plots] + [f"/world/{k}" for k in world]:
        assert any(k.startswith(f"{key} ") for k in rows), key


def test_ellipsoid_axes_rebuild_the_covariance():
    """R diag(h^2) R^T / chi2_3(0.95) = P for the half-axes h and rotation R returned, for
    random SPD P (eigh's reflections turned into rotations)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    A = rng.normal(size=(50, 3, 3))
    P = A @ A.transpose(0, 2, 1) + 1e-3 * np.eye(3)
    half, q = ellipsoids(P)
    R = Rotation.from_quat(q).as_matrix()
    rebuilt = R @ (half[:, :, None] ** 2 / CHI2_3_95 * np.eye(3)) @ R.transpose(0, 2, 1)
    np.testing.assert_allclose(rebuilt, P, rtol=1e-9, atol=1e-12)
    half, _ = ellipsoids(np.diag([4.0, 1.0, 9.0])[None])
    np.testing.assert_allclose(np.sort(half[0]), np.sqrt(CHI2_3_95 * np.array([1.0, 4.0, 9.0])))


def test_tilt_quaternions_are_the_dynamics_tilt():
    from scipy.spatial.transform import Rotation

    from stbphd_cli.dynamics import tilt_matrix

    tilt = np.array([[10.0, -25.0], [0.0, 0.0], [-3.0, 7.5]])
    R = Rotation.from_quat(tilt_quaternions(tilt)).as_matrix()
    for k in range(len(tilt)):
        np.testing.assert_allclose(R[k], tilt_matrix(np.radians(tilt[k])), atol=1e-15)


# -- data safety (issue 29): nothing replaced unasked, nothing left by a failure ---------


def listing(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("fmt", ["csv", "parquet", "rosbag", "mcap", "rerun"])
def test_export_never_replaces_a_folder_it_did_not_make(run, tmp_path, fmt):
    """`--out outputs` (a folder of runs) is refused in every format, --force or not: one
    line on stderr, exit 2, every file in it unchanged (it used to be rmtree'd)."""
    run_dir, _ = run
    outputs = tmp_path / "outputs"
    (outputs / "runs").mkdir(parents=True)
    (outputs / "runs" / "summary.parquet").write_bytes(b"a run")
    before = listing(outputs)
    for force in ([], ["--force"]):
        r = stbphd(
            "export", str(run_dir), "--format", fmt, "--out", str(outputs), *force, cwd=tmp_path
        )
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert str(outputs) in r.stderr
        assert listing(outputs) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["outputs"]


def test_export_replaces_a_file_or_a_bag_only_with_force(run, tmp_path):
    run_dir, _ = run
    f = tmp_path / "r.csv"
    f.write_text("mine")
    r = stbphd("export", str(run_dir), "--out", str(f), cwd=tmp_path)
    assert r.returncode == 2 and "--force" in r.stderr and f.read_text() == "mine"
    r = stbphd("export", str(run_dir), "--out", str(f), "--force", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert pd.read_csv(f).shape[0] > 50
    bag = export_run(run_dir, 0, "rosbag", tmp_path / "bag")
    with pytest.raises(RecordingError, match="exists; pass --force"):
        export_run(run_dir, 1, "rosbag", bag)
    with pytest.raises(RecordingError, match="is a file"):
        export_run(run_dir, 1, "rosbag", f, force=True)
    first = listing(bag)
    export_run(run_dir, 1, "rosbag", bag, force=True)
    assert listing(bag) != first and (bag / "metadata.yaml").is_file()
    empty = tmp_path / "empty"
    empty.mkdir()
    export_run(run_dir, 1, "rosbag", empty)  # an empty folder is taken
    assert (empty / "metadata.yaml").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "empty", "r.csv"]


@pytest.mark.parametrize(
    "fmt, writer",
    [("mcap", "export_ros.write_trial_mcap"), ("rerun", "export_rerun.write_trial_rrd")],
)
def test_a_failed_export_leaves_nothing_behind(run, tmp_path, monkeypatch, fmt, writer):
    """A writer that dies half-way (after writing part of its file): no output, no
    temporary file, not even the parent folders the export made."""
    import importlib

    run_dir, _ = run
    module, name = writer.split(".")
    mod = importlib.import_module(f"stbphd_cli.recordings.{module}")

    def dies(trial, path):
        Path(path).write_bytes(b"half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mod, name, dies)
    with pytest.raises(OSError):
        export_run(run_dir, 0, fmt, tmp_path / "a" / "b" / f"r.{fmt}")
    assert list(tmp_path.iterdir()) == []


def test_a_missing_extra_is_one_line(run, tmp_path, monkeypatch):
    run_dir, _ = run
    monkeypatch.setitem(sys.modules, "rerun", None)  # find_spec: not installed
    with pytest.raises(RecordingError, match=r"pip install 'stbphd\[rerun\]'"):
        export_run(run_dir, 0, "rerun", tmp_path / "r.rrd")
    assert list(tmp_path.iterdir()) == []


# -- stbphd view -------------------------------------------------------------------------


def test_view_headless_writes_the_recording_and_says_how_to_open_it(
    run, tmp_path, monkeypatch, capsys
):
    pytest.importorskip("rerun")
    from stbphd_cli.commands import view

    run_dir, _ = run
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(view, "open_viewer", lambda p: pytest.fail("no display: no viewer"))
    out = tmp_path / "v.rrd"
    assert view.main([str(run_dir), "--trial", "1", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert out.stat().st_size > 1000 and f"rerun {out}" in text and "no display" in text
    assert view.main([str(run_dir), "--trial", "1", "--out", str(out)]) == 2  # not replaced


def test_view_starts_the_viewer_detached_and_never_waits(run, tmp_path, monkeypatch, capsys):
    """With a display: a viewer that stays up is left running (the command returns within
    the start-up wait); one that exits at once is reported with the command to open it."""
    pytest.importorskip("rerun")
    import time

    from stbphd_cli.commands import view

    run_dir, _ = run
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(view, "STARTUP_S", 0.5)
    out = tmp_path / "v.rrd"
    monkeypatch.setattr(view, "viewer", lambda: [sys.executable, "-c", "import sys; sys.exit(3)"])
    assert view.main([str(run_dir), "--out", str(out)]) == 0
    assert "exited with code 3" in capsys.readouterr().out
    pid_file = tmp_path / "pid"
    stay = f"import os, time; open({str(pid_file)!r}, 'w').write(str(os.getpid())); time.sleep(60)"
    monkeypatch.setattr(view, "viewer", lambda: [sys.executable, "-c", stay])
    t0 = time.monotonic()
    assert view.main([str(run_dir), "--out", str(out), "--force"]) == 0
    assert time.monotonic() - t0 < 30
    assert "opened the rerun viewer" in capsys.readouterr().out
    for _ in range(100):
        if pid_file.exists() and pid_file.read_text():
            break
        time.sleep(0.05)
    os.kill(int(pid_file.read_text()), 9)


# -- stbphd samples ----------------------------------------------------------------------


def test_samples_are_the_package_data_and_the_load_fits_the_grasp(tmp_path):
    """`stbphd samples --out DIR` writes data/recordings flat (bag folder included), refuses
    a non-empty DIR, and with --force replaces only its own names; the README's
    `run source=recording ... load=load.yaml` runs on them (the shipped load used to be a
    2 kg load, refused by the grasp's 29 kg static force)."""
    d = tmp_path / "s"
    r = stbphd("samples", "--out", str(d), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    shipped = {k: v for k, v in listing(DATA).items() if "__" not in k}
    assert listing(d) == shipped
    assert {
        "synthetic_grasp.csv",
        "synthetic_poses.csv",
        "load.yaml",
        "synthetic_grasp_bag/metadata.yaml",
    } <= set(shipped)
    (d / "mine.txt").write_text("mine")
    (d / "load.yaml").write_text("changed")
    r = stbphd("samples", "--out", str(d), cwd=tmp_path)
    assert (
        r.returncode == 2 and "--force" in r.stderr and (d / "load.yaml").read_text() == "changed"
    )
    r = stbphd("samples", "--out", str(d), "--force", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert listing(d) == {**shipped, "mine.txt": b"mine"}
    r = stbphd(
        "run",
        "source=recording",
        f"recording.path={d / 'synthetic_grasp.csv'}",
        f"load={d / 'load.yaml'}",
        "progress=false",
        f"hydra.run.dir={tmp_path / 'run'}",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(tmp_path / "run" / "summary.parquet").iloc[0]
    assert s["filter_mass_kg"] == pytest.approx(29.25, rel=1e-3) and np.isfinite(s["ospa_pct"])
