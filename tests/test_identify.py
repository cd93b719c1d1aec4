"""Load identification (recordings/identify.py, `stbphd identify`) on synthetic multi-pose
recordings with a known mass, CoG and sensor bias; recordings with a moving sensor."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy.spatial.transform import Rotation

from stbphd_cli.identify import identify_recording, recording_params
from stbphd_cli.load_file import read_load
from stbphd_cli.recordings.identify import (
    RecursiveLoad,
    StaticRule,
    gravity_in_sensor,
    identify_load,
    skew,
    static_stretches,
)
from stbphd_cli.recordings.orientation import sensor_orientation, wrench_in_world
from stbphd_cli.recordings.poses import about_axis, pose_recording, random_quats
from stbphd_cli.recordings.readers import RecordingError, RecordingParams

M, C = 2.0, np.array([0.01, -0.02, 0.08])
BF, BT = np.array([1.0, -2.0, 3.0]), np.array([0.1, 0.0, -0.05])


def arrays(df):
    R = Rotation.from_quat(df[["qx", "qy", "qz", "qw"]].to_numpy()).as_matrix()
    return df[["fx", "fy", "fz"]].to_numpy(), df[["tx", "ty", "tz"]].to_numpy(), R


def solve(df, static=None):
    F, T, R = arrays(df)
    keep = df.static.to_numpy() == 1 if static is None else static
    return identify_load(F[keep], T[keep], gravity_in_sensor(R[keep]), np.zeros(keep.sum()))


def test_regressor_is_the_rigid_body_statics_by_hand():
    """F = -m g_s + b_F and tau = c x (-m g_s) + b_tau for a hand-computed pose: the sensor
    turned +90 deg about x sees gravity along its own -y axis."""
    R = Rotation.from_euler("x", 90, degrees=True).as_matrix()[None]
    g_s = gravity_in_sensor(R)[0]
    np.testing.assert_allclose(g_s, [0.0, -9.81, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        skew(np.array([1.0, 2.0, 3.0])) @ [4.0, 5.0, 6.0], np.cross([1, 2, 3], [4, 5, 6])
    )
    df = pose_recording(
        M,
        C,
        BF,
        BT,
        Rotation.from_matrix(R).as_quat(),
        np.random.default_rng(0),
        hold=1,
        move=0,
        force_std=0,
        torque_std=0,
    )
    F, T, _ = arrays(df)
    np.testing.assert_allclose(F[0], -M * g_s + BF, atol=1e-12)
    np.testing.assert_allclose(T[0], np.cross(C, -M * g_s) + BT, atol=1e-12)


def test_noise_free_poses_are_recovered_exactly():
    df = pose_recording(
        M,
        C,
        BF,
        BT,
        random_quats(6, np.random.default_rng(1)),
        np.random.default_rng(2),
        force_std=0,
        torque_std=0,
    )
    e = solve(df)
    assert e.mass_kg == pytest.approx(M, rel=1e-10)
    np.testing.assert_allclose(e.cog_m, C, atol=1e-10)
    np.testing.assert_allclose(e.force_bias_n, BF, atol=1e-9)
    np.testing.assert_allclose(e.torque_bias_nm, BT, atol=1e-10)
    assert not e.warnings


def test_95_percent_intervals_cover_the_truth_in_90_percent_of_seeds():
    """A calibration test: 200 seeds of 8 random poses with noise; every parameter's
    estimate +- 1.96 SE holds the truth in >= 90 % of them (nominal 95 %)."""
    hits = []
    for s in range(200):
        rng = np.random.default_rng(100 + s)
        e = solve(pose_recording(M, C, BF, BT, random_quats(8, rng), rng, move=0))
        est = np.concatenate([[e.mass_kg], e.cog_m, e.force_bias_n, e.torque_bias_nm])
        se = np.concatenate([[e.mass_kg_se], e.cog_m_se, e.force_bias_n_se, e.torque_bias_nm_se])
        hits.append(np.abs(est - np.concatenate([[M], C, BF, BT])) < 1.96 * se)
    assert np.mean(hits, axis=0).min() >= 0.90


@pytest.mark.parametrize(
    "quats, degenerate",
    [
        (about_axis([0, 0, 1], np.linspace(0, 300, 8)), True),  # about the vertical only
        (about_axis([1, 0, 0], np.linspace(-5, 5, 8)), True),  # a few degrees of tilt
        (about_axis([1, 0, 0], np.linspace(-60, 60, 8)), False),  # a wide tilt about x
        (random_quats(8, np.random.default_rng(5)), False),
    ],
)
def test_the_warning_fires_on_degenerate_poses_only(quats, degenerate):
    e = solve(pose_recording(M, C, BF, BT, quats, np.random.default_rng(6)))
    assert bool(e.warnings) == degenerate, e.warnings


def test_static_rule_finds_the_held_samples_and_never_a_turn():
    df = pose_recording(
        M, C, BF, BT, random_quats(10, np.random.default_rng(7)), np.random.default_rng(8)
    )
    F, _, R = arrays(df)
    lab = static_stretches(df.time.to_numpy(), F, R, StaticRule())
    found = lab >= 0
    assert not (found & (df.static == 0)).any()
    assert found.sum() >= 0.85 * df.static.sum()
    assert len(np.unique(lab[found])) == 10


def test_online_estimate_converges_to_the_offline_one():
    rng = np.random.default_rng(9)
    df = pose_recording(M, C, BF, BT, random_quats(8, rng), rng, move=0)
    F, T, R = arrays(df)
    g_s = gravity_in_sensor(R)
    rls = RecursiveLoad()
    for k in range(len(F)):
        rls.update(F[k], g_s[k])
    e = identify_load(F, T, g_s, np.zeros(len(F)))
    np.testing.assert_allclose(rls.theta, [e.mass_kg, *e.force_bias_n], rtol=1e-6, atol=1e-6)
    assert rls.mass[1] == pytest.approx(e.mass_kg_se, rel=0.02)


def test_identify_cli_writes_a_load_run_can_take(tmp_path):
    df = pose_recording(
        M, C, BF, BT, random_quats(12, np.random.default_rng(4)), np.random.default_rng(3)
    )
    df.drop(columns="static").to_csv(tmp_path / "poses.csv", index=False)
    out = tmp_path / "load.yaml"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "stbphd_cli",
            "identify",
            str(tmp_path / "poses.csv"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    d = yaml.safe_load(out.read_text())
    assert abs(d["mass_kg"] - M) < 4 * d["mass_kg_se"] + 1e-3
    assert set(d) >= {
        f"{k}{s}"
        for k in ("mass_kg", "cog_m", "force_bias_n", "torque_bias_nm")
        for s in ("", "_se")
    }
    assert read_load(str(out))["mass_kg"] == d["mass_kg"]


def test_world_frame_wrench_gives_the_same_load(tmp_path):
    df = pose_recording(
        M, C, BF, BT, random_quats(8, np.random.default_rng(10)), np.random.default_rng(11)
    )
    F, T, R = arrays(df)
    world = df.copy()
    world[["fx", "fy", "fz"]] = np.einsum("nij,nj->ni", R, F)
    world[["tx", "ty", "tz"]] = np.einsum("nij,nj->ni", R, T)
    for name, table in (("s.csv", df), ("w.csv", world)):
        table.to_csv(tmp_path / name, index=False)
    a = identify_recording(recording_params(str(tmp_path / "s.csv"), []), static_column="static")
    b = identify_recording(
        recording_params(str(tmp_path / "w.csv"), ["recording.wrench_frame=world"]),
        static_column="static",
    )
    assert a.mass_kg == pytest.approx(b.mass_kg, rel=1e-9)
    np.testing.assert_allclose(a.cog_m, b.cog_m, atol=1e-9)


def test_bias_removal_and_rotation_into_the_world():
    rc = RecordingParams(force_bias_n=list(BF), torque_bias_nm=list(BT))
    R = Rotation.random(5, random_state=0).as_matrix()
    F_w = np.random.default_rng(0).normal(size=(5, 3))
    F_s = np.einsum("nji,nj->ni", R, F_w) + BF
    got, _ = wrench_in_world(F_s, np.zeros((5, 3)) + BT, R, rc)
    np.testing.assert_allclose(got, F_w, atol=1e-12)


@pytest.mark.parametrize(
    "change, needle",
    [
        (lambda d: d.assign(qw=d.qw * 1.1), "non-unit quaternion at row 1"),
        (
            lambda d: d.assign(qx=np.where(d.index == 4, np.nan, d.qx)),
            "missing orientation (qx, qy, qz, qw) at row 5",
        ),
        (lambda d: d.drop(columns="qw"), "incomplete orientation columns qx, qy, qz"),
        (lambda d: d.assign(roll=0.0, pitch=0.0, yaw=0.0), "not both"),
    ],
)
def test_bad_orientation_is_refused(change, needle):
    df = change(
        pose_recording(
            M, C, BF, BT, random_quats(2, np.random.default_rng(0)), np.random.default_rng(0)
        )
    )
    with pytest.raises(RecordingError) as e:
        sensor_orientation("rec.csv", df, RecordingParams())
    assert needle in str(e.value)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["nope.csv"], "nope.csv: no such file"),
        (["{rec}", "recording.wrench_frame=up"], "wrench_frame"),
        (["{rec}", "wrench_frame=world"], "expected recording.KEY=VALUE"),
        (["{rec}", "--force-rate", "-1"], "--force-rate=-1.0: must be > 0"),
        (["{rec}", "--static-column", "nope"], "no column 'nope'"),
    ],
)
def test_identify_bad_input_is_one_line_exit_2(tmp_path, args, needle):
    rec = tmp_path / "p.csv"
    pose_recording(
        M, C, BF, BT, random_quats(4, np.random.default_rng(0)), np.random.default_rng(0)
    ).to_csv(rec, index=False)
    out = tmp_path / "load.yaml"
    argv = [a.format(rec=rec) for a in args] + ["--out", str(out)]
    r = subprocess.run(
        [sys.executable, "-m", "stbphd_cli", "identify", *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert not out.exists()


def test_static_only_recording_is_refused(tmp_path):
    """A single pose cannot separate mass from bias: the warning says so."""
    df = pose_recording(
        M, C, BF, BT, random_quats(1, np.random.default_rng(0)), np.random.default_rng(0)
    )
    e = solve(df)
    assert any("single direction" in w for w in e.warnings)


def test_load_file_is_validated(tmp_path):
    p = tmp_path / "load.yaml"
    for text, needle in (
        ("mass: 2\n", "must be a mapping with mass_kg"),
        ("mass_kg: -2\n", "must be > 0"),
        ("mass_kg: 2\ncog_m: [1, 2]\n", "3 finite numbers"),
        ("mass_kg: .nan\n", "a finite number"),
        ("[: x", "not YAML"),
    ):
        p.write_text(text)
        with pytest.raises(ValueError, match=needle):
            read_load(str(p))
    pd.DataFrame()  # keep pandas imported for the fixtures above


def test_online_with_a_prior_is_the_regularised_batch_solution():
    """The recursive estimate with prior N(theta0, P0) and noise r equals, to rounding, the
    closed form (P0^-1 + Phi^T Phi / r)^-1 (P0^-1 theta0 + Phi^T F / r)."""
    rng = np.random.default_rng(12)
    df = pose_recording(M, C, BF, BT, random_quats(5, rng), rng, hold=6, move=0)
    F, _, R = arrays(df)
    g_s = gravity_in_sensor(R)
    theta0, P0, r = np.array([1.5, 0.0, 0.0, 0.0]), np.diag([0.5, 4.0, 4.0, 4.0]), 0.05**2
    rls = RecursiveLoad(theta0, P0, r)
    for k in range(len(F)):
        rls.update(F[k], g_s[k])
    from stbphd_cli.recordings.identify import regressors

    Phi = regressors(g_s)[0]
    A = np.linalg.inv(P0) + Phi.T @ Phi / r
    want = np.linalg.solve(A, np.linalg.inv(P0) @ theta0 + Phi.T @ F.reshape(-1) / r)
    np.testing.assert_allclose(rls.theta, want, rtol=1e-9)
    np.testing.assert_allclose(rls.P, np.linalg.inv(A), rtol=1e-6, atol=1e-12)


def simulated(make_cfg, *ov):
    from stbphd_cli.pipeline import prepare, resolve
    from stbphd_cli.pipeline.single import trial_inputs

    job = prepare(resolve(make_cfg(*ov)))
    for t in range(30):
        i = trial_inputs(job, t)
        yield job.spec, i.truth, i.meas


def test_mass_auto_interval_covers_the_simulated_mass(make_cfg):
    """mass=auto's estimate after the lift, from a sensor with a 2 N bias per axis: the
    true mass within +- 1.96 SE in >= 90 % of 30 trials, and within 2 %."""
    from stbphd_cli.recordings.identify import track_mass
    from stbphd_cli.units import GRAVITY

    hits = []
    for spec, truth, meas in simulated(make_cfg, "mass=auto", "sensor.force_bias_std=2"):
        g_app = GRAVITY - np.diff(truth.grip_vel, axis=0) / spec.tau
        m, se, _ = track_mass(meas.force, g_app, spec.sensor.force_std, 2.0)
        hits.append(abs(m[-1] - truth.mass) < 1.96 * se[-1])
        assert abs(m[-1] - truth.mass) < 0.02 * truth.mass
    assert np.mean(hits) >= 0.9


def test_mass_auto_run_removes_the_unknown_bias(make_cfg):
    """With a biased sensor and no mass given, the run's filters track (the estimated
    bias leaves the control input); told the mass but not the bias, they drift away."""
    from stbphd_cli.pipeline import resolve
    from stbphd_cli.pipeline.single import run_trial

    auto = resolve(make_cfg("mass=auto", "sensor.force_bias_std=2"))
    told = resolve(make_cfg("sensor.force_bias_std=2"))
    ospa = {
        k: [run_trial(s, t)[3]["ospa_pct"] for t in range(4)]
        for k, s in (("auto", auto), ("told", told))
    }
    assert np.mean(ospa["auto"]) < 0.5 * np.mean(ospa["told"])


def test_sample_pose_recording_gives_its_truth():
    """data/recordings/synthetic_poses.csv (made by scripts/make_sample_recordings.py, the
    file compared in test_recording.py): the static rule finds its 12 poses and every
    parameter's 95 % interval holds the truth written beside it."""
    from pathlib import Path

    data = Path(__file__).resolve().parent.parent / "data" / "recordings"
    truth = yaml.safe_load((data / "synthetic_poses.truth.yaml").read_text())
    e = identify_recording(recording_params(str(data / "synthetic_poses.csv"), []))
    assert e.pose_rms.shape[0] == 12 and not e.warnings
    for k in ("mass_kg", "cog_m", "force_bias_n", "torque_bias_nm"):
        est, se = np.atleast_1d(getattr(e, k)), np.atleast_1d(getattr(e, f"{k}_se"))
        assert (np.abs(est - np.atleast_1d(truth[k])) < 1.96 * se).all(), k


def test_bag_orientation_comes_from_a_pose_topic(tmp_path):
    """A ROS 2 bag: WrenchStamped plus a PoseStamped topic joined on the stamps gives the
    same load as the table it was written from."""
    pytest.importorskip("rosbags")
    from stbphd_cli.recordings.export import write_bag

    df = pose_recording(
        M, C, BF, BT, random_quats(6, np.random.default_rng(13)), np.random.default_rng(14)
    )
    df.to_csv(tmp_path / "p.csv", index=False)
    write_bag(df.drop(columns=["static"]), tmp_path / "bag")
    a = identify_recording(recording_params(str(tmp_path / "p.csv"), []))
    b = identify_recording(
        recording_params(str(tmp_path / "bag"), ["recording.pose_topic=/ft_sensor/pose"])
    )
    assert b.n_samples == a.n_samples
    assert b.mass_kg == pytest.approx(a.mass_kg, rel=1e-9)
    np.testing.assert_allclose(b.cog_m, a.cog_m, rtol=1e-7)


def test_raw_sign_recording_is_refused_with_the_sign_hint(tmp_path):
    """The raw reading (the load's force on the sensor, every wrench column negated)
    regresses to mass -M: refused naming recording.force_sign=-1; with that option the
    same file gives the load back."""
    df = pose_recording(
        M, C, BF, BT, random_quats(8, np.random.default_rng(21)), np.random.default_rng(22)
    )
    good = identify_recording(recording_params(_csv(tmp_path / "p.csv", df), []))
    raw = df.assign(**{c: -df[c] for c in ("fx", "fy", "fz", "tx", "ty", "tz")})
    path = _csv(tmp_path / "raw.csv", raw)
    with pytest.raises(
        RecordingError, match=r"mass -[12][.0-9]* kg is not positive.*force_sign=-1"
    ):
        identify_recording(recording_params(path, []))
    e = identify_recording(recording_params(path, ["recording.force_sign=-1"]))
    assert e.mass_kg == pytest.approx(good.mass_kg, rel=1e-12)
    np.testing.assert_allclose(e.cog_m, good.cog_m, rtol=1e-9)


def _csv(path, df):
    df.to_csv(path, index=False)
    return str(path)


def test_degenerate_design_exits_non_zero_unless_allowed(capsys, tmp_path):
    """Every pose a turn about the vertical: the table is printed, the one error line names
    the undetermined parameters and --allow-degenerate, nothing is written; with
    --allow-degenerate the load file is written and the warning printed."""
    from stbphd_cli.cli import main

    df = pose_recording(
        M, C, BF, BT, about_axis([0, 0, 1], np.linspace(0, 300, 8)), np.random.default_rng(6)
    )
    rec, out = _csv(tmp_path / "flat.csv", df), tmp_path / "load.yaml"
    assert main(["identify", rec, "--out", str(out)]) == 2
    std = capsys.readouterr()
    lines = std.err.strip().splitlines()
    assert len(lines) == 1 and "not identifiable: the poses do not excite" in lines[0], std.err
    assert "--allow-degenerate" in lines[0] and "mass (kg)" in std.out
    assert not out.exists()
    assert main(["identify", rec, "--out", str(out), "--allow-degenerate"]) == 0
    assert "warning: the poses do not excite" in capsys.readouterr().err
    assert yaml.safe_load(out.read_text())["warnings"]
