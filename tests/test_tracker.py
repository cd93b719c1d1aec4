"""The online Tracker (stbphd_cli/online, docs/online.md): validated SI parameters, ValueError
on bad input, variable steps that are the Kalman equations for each step's tau, the late-frame
buffer equal to in-order processing, no drift on long streams, every registered filter behind
the interface as its own chunk kernel, and `stbphd track` equal to `stbphd run
source=recording`."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stbphd_cli import Tracker
from stbphd_cli.filters.compiled import ChunkInputs, run_streams
from stbphd_cli.online.kernels import UPDATES
from stbphd_cli.registry import FILTERS
from stbphd_cli.units import GRAVITY

M = 5.74
EXE = Path(sys.executable).with_name("stbphd")
SAMPLE = Path(__file__).resolve().parent.parent / "data" / "recordings" / "synthetic_grasp.csv"
X0 = np.array([0.25, 0.20, 0.10, 0.0, 0.0, 0.0])


def stream(rate: float, seconds: float, seed: int = 1, camera_hz: float = 30.0):
    """A held cut swaying sinusoidally (the acceptance check's stream): times (n,), truth
    (n, 3), the force on it (n, 3) with 0.2 N noise, camera frames (n, 3) with 1 cm noise,
    and which updates carry a frame (n,)."""
    rng = np.random.default_rng(seed)
    n = int(rate * seconds)
    t = np.arange(1, n + 1) / rate
    A, w = np.array([0.02, 0.01, 0.05]), 2 * np.pi * 0.2
    x = X0[:3] + A * np.sin(w * t)[:, None]
    a = -A * w * w * np.sin(w * t)[:, None]
    F = M * (a - GRAVITY) + rng.normal(0, 0.2, (n, 3))
    cam = np.arange(n) % max(1, round(rate / camera_hz)) == 0
    return t, x, F, x + rng.normal(0, 0.01, (n, 3)), cam


@pytest.fixture(scope="module")
def kf():
    return Tracker("kf", mass_kg=M, prior_state=X0, prior_t_s=0.0)


# --- parameters -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params, needle",
    [
        ({"gamma": 5.0}, "gamma=5.0: must be in [0, 1]"),
        ({"init_pos_std_m": -0.01}, "init_pos_std_m=-0.01: must be in (0, 1] (m)"),
        ({"birth_vel_std_m_s": 0.0}, "birth_vel_std_m_s=0.0: must be in (0, 10] (m/s)"),
        ({"reference_anchor": "grip"}, "reference_anchor='grip': must be grasp or posterior"),
        ({"obs_var_m2": [1e-4, 1e-4]}, "obs_var_m2=[0.0001, 0.0001]: must be 3 variances"),
        ({"force_sign": 2}, "force_sign=2: must be 1 or -1"),
        ({"reweight": 1}, "reweight=1: must be true or false"),
        ({"init_pos_std_cm": 0.5}, "init_pos_std_cm: not a parameter of the stb_phd Tracker"),
    ],
)
def test_a_bad_parameter_names_itself_and_its_range_in_si(params, needle):
    with pytest.raises(ValueError) as e:
        Tracker("stb_phd", mass_kg=M, **params)
    assert needle in str(e.value)


@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"filter": "nope", "mass_kg": M}, "filter='nope': unknown filter; available:"),
        ({"filter": "kf"}, "mass_kg: required"),
        ({"filter": "kf", "mass_kg": 0.0}, "mass_kg=0.0: must be in [0.01, 1000]"),
        ({"filter": "kf", "mass_kg": M, "buffer_s": -1}, "buffer_s=-1.0: must be in [0, 60]"),
        ({"filter": "kf", "mass_kg": M, "prior_state": X0}, "prior_state, prior_t_s: give both"),
    ],
)
def test_bad_construction_is_a_value_error(kw, needle):
    with pytest.raises(ValueError) as e:
        Tracker(**kw)
    assert needle in str(e.value)


def test_from_config_refuses_what_stbphd_run_refuses():
    with pytest.raises(ValueError, match=r"filter.gamma=2.0: must be in \[0, 1\]"):
        Tracker.from_config(["filter.gamma=2"])
    with pytest.raises(ValueError, match="world=paper: a recording is its own world"):
        Tracker.from_config(["world=paper"])
    with pytest.raises(ValueError, match="mass=auto"):
        Tracker.from_config(["mass=auto"])
    with pytest.raises(ValueError, match="recording.tare_s=1: shapes a recording file's"):
        Tracker.from_config(["recording.tare_s=1"])
    glue = Tracker.from_config(["recording.force_sign=-1", "recording.force_bias_n=[1,2,3]"])
    np.testing.assert_array_equal(glue.setup.glue[4:8], [-1, 1, 2, 3])


def test_si_keywords_are_the_cli_keys_in_their_units():
    """The constructor's SI keywords and from_config's CLI keys build the same filter: the
    same prior covariance, told noise, R and gamma; STB-PHD's anchor is posterior here."""
    si = Tracker("stb_phd", mass_kg=M, init_pos_std_m=0.01, obs_var_m2=[4e-4, 4e-4, 2e-4],
                 gamma=0.3, force_std_n=0.5)  # fmt: skip
    cli = Tracker.from_config(
        ["filter=stb_phd", "mass=5.74", "filter.init_pos_std_cm=1.0", "gamma=0.3",
         "sensor.obs_var_cm2=[4,4,2]", "sensor.force_std=0.5", "filter.reference_anchor=posterior"]
    )  # fmt: skip
    a, b = si.setup, cli.setup
    np.testing.assert_allclose(a.P0, b.P0, rtol=1e-15)
    np.testing.assert_allclose(a.P0[0, 0], 1e-4, rtol=1e-15)
    np.testing.assert_allclose(a.noise, b.noise, rtol=1e-15)
    np.testing.assert_allclose(a.filt.model.R, np.diag([4e-4, 4e-4, 2e-4]), rtol=1e-15)
    assert a.filt.gamma == b.filt.gamma == 0.3 and a.filt.reanchor and b.filt.reanchor
    assert not Tracker.from_config(["filter=stb_phd"]).setup.filt.reanchor  # the CLI's default


# --- bad updates --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"cog_m": (1.0, 2.0)}, "cog_m: expected 3 numbers"),
        ({"cog_m": np.zeros((2, 2))}, "cog_m: expected shape (3,) or (M, 3)"),
        ({"cog_m": (0.2, np.nan, 0.1)}, "cog_m=[0.2, nan, 0.1]: must be finite"),
        ({"force_n": np.zeros((3, 1))}, "force_n: expected 3 numbers"),
        ({"force_n": ("a", "b", "c")}, "force_n: expected 3 numbers"),
        ({"force_n": (0, 0, 1), "orientation_xyzw": (0, 0, 0, 2)}, "orientation_xyzw=[0.0, 0.0"),
        ({"force_n": (0, 0, 1), "orientation_xyzw": (0, 0, 1)}, "orientation_xyzw: expected 4"),
    ],
)
def test_a_bad_update_names_its_argument(kf, kw, needle):
    before = kf._buf.copy()
    with pytest.raises(ValueError) as e:
        kf.update(kf.time_s + 0.01, **kw)
    assert needle in str(e.value)
    np.testing.assert_array_equal(kf._buf, before)  # nothing half-done


def test_time_going_backwards_and_frames_older_than_the_buffer_are_refused():
    trk = Tracker("kf", mass_kg=M, prior_state=X0, prior_t_s=0.0, buffer_s=0.5)
    for k in range(1, 101):
        trk.update(k * 0.01, force_n=M * -GRAVITY)
    with pytest.raises(ValueError, match=r"t_s=0.99: not after the last update \(1.0 s\)"):
        trk.update(0.99, force_n=M * -GRAVITY)
    with pytest.raises(ValueError, match="t_s=1.0: not after the last update"):
        trk.update(1.0, force_n=M * -GRAVITY)
    with pytest.raises(ValueError, match="beyond buffer_s=0.5 s"):
        trk.update(0.4, cog_m=X0[:3])
    with pytest.raises(ValueError, match="t_s=nan: must be a finite time"):
        trk.update(float("nan"), force_n=M * -GRAVITY)
    with pytest.raises(ValueError, match="t_s='soon': must be a time in seconds"):
        trk.update("soon")
    assert trk.update(0.6, cog_m=X0[:3]).valid  # within the buffer: accepted


def test_a_nan_force_is_a_lost_sample():
    a = Tracker("gm_phd", mass_kg=M, prior_state=X0, prior_t_s=0.0)
    b = Tracker("gm_phd", mass_kg=M, prior_state=X0, prior_t_s=0.0)
    ea = a.update(0.02, force_n=(np.nan, 0.0, 50.0))
    eb = b.update(0.02)
    np.testing.assert_array_equal(ea.raw, eb.raw)
    assert ea.valid and not ea.force_used


def test_the_first_frame_initialises_and_nothing_before_it_is_an_estimate():
    trk = Tracker("kf", mass_kg=M)
    assert not trk.update(0.1, force_n=M * -GRAVITY).valid
    e = trk.update(0.2, force_n=M * -GRAVITY, cog_m=X0[:3])
    assert e.valid and trk.time_s == 0.2
    np.testing.assert_array_equal(e.position_m, X0[:3])
    np.testing.assert_array_equal(e.covariance, trk.setup.P0)
    np.testing.assert_array_equal(e.velocity_m_s, trk.setup.v0)


# --- the arithmetic -----------------------------------------------------------------------


def test_variable_steps_are_the_kalman_equations_of_each_steps_tau():
    """Two updates 13 ms and 31 ms apart against F, G, Q, the control and the Kalman update
    written out by hand for each tau (filters/model.py; Joseph form)."""
    trk = Tracker("kf", mass_kg=M, prior_state=X0, prior_t_s=0.0)
    q, q_miss = trk.setup.noise
    R, H = trk.setup.filt.model.R, np.hstack([np.eye(3), np.zeros((3, 3))])
    m, P = X0.copy(), trk.setup.P0.copy()
    F_meas = np.array([0.3, -0.2, M * 9.81 + 1.0])
    z = np.array([0.251, 0.199, 0.102])
    t = 0.0
    for tau, cog in ((0.013, z), (0.031, None)):
        I3 = np.eye(3)
        F = np.block([[I3, tau * I3], [np.zeros((3, 3)), I3]])
        G = np.vstack([0.5 * tau**2 * I3, tau * I3])
        u = F_meas / M + GRAVITY
        m, P = F @ m + G @ u, F @ P @ F.T + q * G @ G.T
        if cog is not None:
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
            A = np.eye(6) - K @ H
            m, P = m + K @ (cog - H @ m), A @ P @ A.T + K @ R @ K.T
        t += tau
        e = trk.update(t, force_n=F_meas, cog_m=cog)
        np.testing.assert_allclose(e.position_m, m[:3], rtol=0, atol=1e-15)
        np.testing.assert_allclose(e.velocity_m_s, m[3:], rtol=0, atol=1e-15)
        np.testing.assert_allclose(e.covariance, P, rtol=1e-12, atol=0)


def test_the_wrench_glue_is_the_recordings_conventions():
    """Sign, sensor-frame bias and the pose's rotation as recordings/orientation.py applies
    them: the control the kernel received is (R_ws (s F - b)) / M + g."""
    from types import SimpleNamespace

    from scipy.spatial.transform import Rotation

    from stbphd_cli.recordings.orientation import wrench_in_world

    bias = [0.4, -0.3, 1.5]
    trk = Tracker("kf", mass_kg=M, prior_state=X0, prior_t_s=0.0, force_sign=-1, force_bias_n=bias)
    rng = np.random.default_rng(3)
    rc = SimpleNamespace(force_sign=-1.0, force_bias_n=bias, torque_bias_nm=[0, 0, 0],
                         wrench_frame="sensor")  # fmt: skip
    for k in range(1, 6):
        q = Rotation.random(random_state=k).as_quat()
        F = rng.normal(0, 20, 3)
        trk.update(0.01 * k, force_n=F, orientation_xyzw=q)
        R_ws = Rotation.from_quat(q).as_matrix()[None]
        Fw, _ = wrench_in_world(F[None], np.zeros((1, 3)), R_ws, rc)
        np.testing.assert_allclose(trk._inp.u[0, 0], Fw[0] / M + GRAVITY, rtol=0, atol=1e-13)


@pytest.mark.parametrize("name", FILTERS.names())
def test_every_filter_through_the_interface_is_its_chunk_kernel(name):
    """The Tracker over a stream of exact 1/128 s steps gives what the filter's compiled chunk
    kernel gives over the whole stream (what `stbphd run` runs): the same estimates and
    position covariances bit for bit; the 6 x 6 covariance it reads off the state is
    symmetric positive semi-definite with that position block."""
    tau, n = 1.0 / 128, 120
    trk = Tracker(name, mass_kg=M, prior_state=X0, prior_t_s=0.0)
    trk.warmup()
    rng = np.random.default_rng(7)
    F = M * -GRAVITY + rng.normal(0, 0.5, (n, 3))
    Z = X0[:3] + rng.normal(0, 0.005, (n, 3))
    avail = np.ones(n, dtype=bool)
    avail[[17, 18, 60]] = False  # lost F/T samples
    seen = avail & (np.arange(n) % 4 == 0)  # camera frames; the other steps a missed detection
    ests = []
    for k in range(n):
        cog = (Z[k] if seen[k] else np.zeros((0, 3))) if avail[k] else None
        ests.append(trk.update((k + 1) * tau, force_n=F[k] if avail[k] else None, cog_m=cog))
    off = np.concatenate([[0], np.cumsum(seen)])[None].astype(np.int64)
    inp = ChunkInputs((F / M + GRAVITY)[None], avail[None], Z[seen], off,
                      trk.setup.noise[None], trk.setup.seeds)  # fmt: skip
    filt = trk.setup.filt

    def prior(rows):
        return filt.initial_state(X0[None], trk.setup.P0, trk.setup.seeds)

    out, _ = run_streams(filt.KERNEL, prior, tau, inp, filt.constants(), 1, 1)
    pos = np.array([e.position_m for e in ests])
    np.testing.assert_array_equal(pos, out.est[0, :, 0])
    np.testing.assert_array_equal([e.n_estimates for e in ests], out.n_est[0])
    for k, e in enumerate(ests):
        if e.valid:
            C = e.covariance
            np.testing.assert_array_equal(C[:3, :3], out.est_cov[0, k])
            np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-18)
            assert np.linalg.eigvalsh(C).min() > -1e-15 * np.abs(C).max()
            assert np.isfinite(e.velocity_m_s).all()
    assert sum(e.valid for e in ests) > 0.9 * n
    for k in range(n, n + 40):  # updates without a frame (p_D = 0 for the step), a few with
        e = trk.update((k + 1) * tau, force_n=F[k - n], cog_m=Z[k - n] if k % 8 == 0 else None)
        assert e.valid and np.isfinite(e.position_m).all() and np.isfinite(e.covariance).all()
    assert np.linalg.norm(e.position_m - X0[:3]) < 0.02


def test_every_kernel_driver_releases_the_gil():
    for driver in UPDATES.values():
        assert driver.targetoptions.get("nogil") is True


# --- late frames ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["stb_phd", "kf", "smc_phd"])
def test_a_late_frame_gives_what_the_frame_in_order_gives(name):
    """Frames handed in 25 updates late -- one between two updates, one at an update's time
    -- give, bit for bit, what the same frames give in order (the first as its own update,
    the second with its update), and so do the updates after them."""
    t, x, F, Z, cam = stream(1000, 0.2)
    kw = dict(mass_kg=M, prior_state=np.r_[x[0], 0, 0, 0], prior_t_s=0.0)
    in_order, late = Tracker(name, **kw), Tracker(name, **kw)
    between, at = (t[40] + t[41]) / 2, t[90]
    z_between, z_at = Z[40] + 0.003, Z[90] - 0.002
    for k in range(len(t)):
        frames = [Z[k]] if cam[k] else []
        if k == 90:
            frames.append(z_at)
        in_order.update(t[k], force_n=F[k], cog_m=np.array(frames) if frames else None)
        if k == 40:
            in_order.update(between, cog_m=z_between)
        late.update(t[k], force_n=F[k], cog_m=Z[k] if cam[k] else None)
        if k == 65:
            assert late.update(between, cog_m=z_between).t_s == t[65]
        if k == 115:
            late.update(at, cog_m=z_at)
        if k in (65, 115, len(t) - 1):
            np.testing.assert_array_equal(late._res, in_order._res)


# --- long streams -------------------------------------------------------------------------


def test_stb_phd_does_not_drift_over_ten_thousand_steps():
    """100 s at 100 Hz (10^4 updates, camera at 30 Hz): the Tracker's STB-PHD (reference
    re-anchored to the posterior every step) ends within GM-PHD's error (1.5 x + 2 mm, the
    acceptance check's bound; measured equal), where the reference anchored at the grasp
    drifts to tens of centimetres."""
    t, x, F, Z, cam = stream(100, 100)

    def late_error(name, **kw):
        trk = Tracker(name, mass_kg=M, **kw)
        err = []
        for k in range(len(t)):
            e = trk.update(t[k], force_n=F[k], cog_m=Z[k] if cam[k] else None)
            err.append(np.linalg.norm(e.position_m - x[k]) if e.valid else np.nan)
        return np.nanmean(err[-1000:])

    stb, gm = late_error("stb_phd"), late_error("gm_phd")
    assert stb <= 1.5 * gm + 0.002
    assert gm < 0.006  # the camera's 1 cm noise, filtered
    assert late_error("stb_phd", reference_anchor="grasp") > 10 * gm


def test_the_posterior_anchor_every_step_is_the_one_step_reference():
    """reference_anchor=posterior with reanchor_s=0 re-anchors the dead reckoning every step:
    Algorithm 1's reference from the previous estimate (reference=one_step), bit for bit,
    with the compensation firing at every step (kl_threshold=0)."""
    t, x, F, Z, cam = stream(100, 3)
    a = Tracker("stb_phd", mass_kg=M, kl_threshold=0.0, reference_anchor="posterior")
    b = Tracker("stb_phd", mass_kg=M, kl_threshold=0.0, reference_anchor="grasp",
                reference="one_step")  # fmt: skip
    for k in range(len(t)):
        ea = a.update(t[k], force_n=F[k], cog_m=Z[k] if cam[k] else None)
        eb = b.update(t[k], force_n=F[k], cog_m=Z[k] if cam[k] else None)
        np.testing.assert_array_equal(ea.raw, eb.raw)
    assert ea.compensated and ea.kl is not None


# --- stbphd track -------------------------------------------------------------------------


def stbphd(*args, cwd):
    return subprocess.run([str(EXE), *args], cwd=cwd, capture_output=True, text=True,
                          env=dict(os.environ), timeout=600)  # fmt: skip


@pytest.mark.slow
def test_track_equals_the_recording_run(tmp_path):
    """`stbphd track REC` and `stbphd run source=recording recording.path=REC` without
    overrides: the same estimates, KL values, compensation flags and references."""
    r = stbphd("track", str(SAMPLE), "--out", "est.parquet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = stbphd("run", "source=recording", f"recording.path={SAMPLE}", "progress=false",
               "hydra.run.dir=run", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    a = pd.read_parquet(tmp_path / "est.parquet")
    b = pd.read_parquet(tmp_path / "run" / "trials.parquet")
    cols = ["est_x_m", "est_y_m", "est_z_m", "ref_x_m", "ref_y_m", "ref_z_m", "kl"]
    np.testing.assert_allclose(a[cols].to_numpy(), b[cols].to_numpy(), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a["compensated"], b["compensated"])
    np.testing.assert_array_equal(a["time_s"], b["t"])
    assert {"est_vx_m_s", "cov_x_x_m2", "cov_vz_vz_m2_s2", "valid", "update_us"} <= set(a.columns)


@pytest.mark.parametrize(
    "args, needle",
    [
        (("missing.csv",), "missing.csv: no such file"),
        ((str(SAMPLE), "filter.gamma=3"), "filter.gamma=3.0: must be in [0, 1]"),
        ((str(SAMPLE), "source=simulator"), "source=simulator: the recording is the positional"),
        ((str(SAMPLE), "nokey"), "nokey"),
        ((), "REC: give the recording"),
    ],
)
def test_track_bad_input_is_one_line_and_exit_2(tmp_path, args, needle):
    out = ["--out", "est.parquet"] if args else []
    r = stbphd("track", *args, *out, cwd=tmp_path)
    assert r.returncode == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not list(tmp_path.iterdir())  # nothing written


def test_import_stbphd_cli_cli_does_not_load_the_tracker():
    code = "import sys, stbphd_cli.cli; print('numpy' in sys.modules, 'stbphd_cli.online' in sys.modules)"  # noqa: E501
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["False", "False"], r.stderr


def test_the_loop_in_docs_online_runs(capsys):
    """docs/online.md's 30-line loop, as printed there."""
    import re

    text = (SAMPLE.parents[2] / "docs" / "online.md").read_text()
    code = re.findall(r"```python\n(.*?)```", text, re.S)[0]
    assert len(code.splitlines()) <= 32
    exec(compile(code, "docs/online.md", "exec"), {})
    assert "CoG [0.25" in capsys.readouterr().out
