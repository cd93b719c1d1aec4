"""The bad-input catalogue: every class of bad input, in every group, is refused the way the
README promises -- exit code 2, one line on stderr naming the value and what is allowed, no
traceback, nothing written. The CLI's entry point runs in-process (cli.main), so the
catalogue costs seconds."""

import os

import numpy as np
import pandas as pd
import pytest

from stbphd_cli.cli import main

RUN = [
    # the shorthands
    ("loss=1.5", "loss=1.5: must be in [0, 1)"),
    ("loss=-0.1", "loss=-0.1: must be"),
    ("loss=abc", "loss=abc"),
    ("loss=nan", "loss=nan: must be"),
    ("mass=-1", "mass=-1: must be"),
    ("mass=heavy", "mass='heavy': must be"),
    ("mass=1e-9", "mass=1e-09: must be"),
    ("mass=1e6", "mass=1000000.0: must be"),
    ("gamma=2", "gamma=2.0: must be in [0, 1]"),
    ("gamma=-1", "gamma=-1.0: must be"),
    ("seed=-1", "seed=-1: must be >= 0"),
    ("seed=1.5", "seed=1.5"),
    ("trials=0", "trials=0: must be"),
    ("trials=2.5", "trials=2.5"),
    ("T=0", "T=0.0: must be > 0"),
    ("T=-1", "T=-1.0: must be > 0"),
    ("T=1e-9", "T=1e-09"),
    ("tau=10", "tau=10.0: must be < T=5.0"),
    ("tau=0", "tau=0.0: must be > 0"),
    ("T=1e9", "T=1000000000.0"),
    ("engine=fast", "engine: no such option (stbphd run --cfg job lists them)"),
    ("los=0.1", "los: no such option; did you mean loss?"),
    ("sensor.forc_std=0.1", "sensor.forc_std: no such option; did you mean sensor.force_std"),
    ("chunk=0", "chunk=0: must be in [1, 65536]"),
    ("progress=maybe", "progress"),
    ("+foo=1", "+foo=1"),
    ("++bar=2", "++bar=2"),
    ("nokey=1", "nokey"),
    ("load=/nonexistent/load.yaml", "load=/nonexistent/load.yaml: no such file"),
    # unknown options of every group
    ("filter=nope", "filter=nope: unknown option; available: gm_phd"),
    ("meat=nope", "meat=nope: unknown option; available:"),
    ("dynamics=nope", "dynamics=nope: unknown option; available: fem, lattice, point_mass"),
    ("dropout=nope", "dropout=nope: unknown option; available:"),
    ("world=nope", "world=nope: unknown option; available:"),
    ("controller=nope", "controller=nope: unknown option; available: none, posture"),
    ("sensor=nope", "sensor=nope: unknown option; available:"),
    ("experiment=nope", "experiment=nope: unknown option; available:"),
    ("reading=nope", "reading=nope: unknown option; available:"),
    ("source=nope", "source"),
    # the cut: ranges, lists element by element, plausibility
    ("meat.aspect=[inf,1,1]", "meat.aspect=[inf, 1.0, 1.0]: must be"),
    ("meat.aspect=[1,1]", "meat.aspect=[1.0, 1.0]: must be"),
    ("meat.aspect=[1000,1,1]", "meat.aspect=[1000.0, 1.0, 1.0]: must be"),
    ("meat.nu=0.5", "meat.nu=0.5: must be in (0, 0.5)"),
    ("meat.nu=0", "meat.nu=0.0: must be"),
    ("meat.E=-1", "meat.E=-1.0: must be"),
    ("meat.E=1e15", "meat.E=1000000000000000.0: must be"),
    ("meat.rho0=0", "meat.rho0=0.0: must be"),
    ("meat.rho0=1e6", "meat.rho0=1000000.0: must be"),
    ("meat.volume=-1", "meat.volume=-1.0: must be"),
    ("meat.claws=0", "meat.claws=0: must be"),
    ("meat.claws=2.5", "meat.claws=2.5"),
    ("meat.density_amplitude=1", "meat.density_amplitude=1.0: must be"),
    ("meat.density_modes=100000", "meat.density_modes=100000: must be"),
    ("meat.shape=sphere", "meat.shape='sphere': must be box or blob"),
    ("meat.claw_height_frac=1", "meat.claw_height_frac=1.0: must be"),
    ("meat.initial_cog_cm=[1,2]", "meat.initial_cog_cm=[1.0, 2.0]: must be"),
    ("meat.initial_cog_cm=[1,nan,2]", "meat.initial_cog_cm=[1.0, nan, 2.0]: must be"),
    ("meat.claw_angles_deg=[0,90]", "meat.claw_angles_deg=[0.0, 90.0]: must have meat.claws=6"),
    # the sensors
    ("sensor.obs_var_cm2=[1,nan,1]", "sensor.obs_var_cm2=[1.0, nan, 1.0]: must be"),
    ("sensor.obs_var_cm2=[1,1]", "sensor.obs_var_cm2=[1.0, 1.0]: must be"),
    ("sensor.workspace_cm=[0,inf,0,50,0,50]", "sensor.workspace_cm=[0.0, inf"),
    ("sensor.p_detect=1.5", "sensor.p_detect=1.5: must be"),
    ("sensor.force_std=-1", "sensor.force_std=-1.0: must be"),
    ("sensor.clutter_rate=-1", "sensor.clutter_rate=-1.0: must be"),
    ("sensor.clutter_rate=1e7", "sensor.clutter_rate=10000000.0: must be"),
    ("trials=100000000 sensor.clutter_rate=50", "GiB"),
    # data loss
    ("dropout=burst dropout.burst_len=0", "dropout.burst_len=0.0: must be"),
    ("dropout=bernoulli loss=1", "loss=1.0: must be in [0, 1)"),
    # the filters
    ("filter.gamma=2", "filter.gamma=2.0: must be"),
    ("filter.kl_threshold=-1", "filter.kl_threshold=-1.0: must be"),
    ("filter.p_survival=1.5", "filter.p_survival=1.5: must be"),
    ("filter.max_components=0", "filter.max_components=0: must be"),
    ("filter.merge_threshold=nan", "filter.merge_threshold=nan: must be"),
    ("filter=lmb filter.noise_scales=[1,2] filter.noise_weights=[1]", "filter.noise_weights"),
    ("filter=smc_phd filter.particles=0", "filter.particles=0: must be"),
    ("filter=smc_phd filter.particles=1e12", "filter.particles"),
    ("filter.prediction=psychic", "filter.prediction='psychic': must be"),
    # dynamics, world, gripper, controller
    ("dynamics=fem dynamics.nodes=1", "dynamics.nodes=1: must be"),
    ("dynamics=fem dynamics.mode=weird", "dynamics.mode='weird': must be"),
    ("dynamics=fem dynamics.mode=reduced controller=posture", "dynamics.mode=reduced"),
    ("dynamics=fem dynamics.damping_ratio=-1", "dynamics.damping_ratio=-1.0: must be"),
    ("world=paper world.substeps=0", "world.substeps=0: must be"),
    ("world=paper world.camera_dof=0", "world.camera_dof=0.0: must be"),
    ("gripper.lift_accel_cm_s2=nan", "gripper.lift_accel_cm_s2=nan: must be"),
    ("controller=posture controller.gain_per_s=-1", "controller.gain_per_s=-1.0: must be"),
    ("controller=posture mass=auto", "mass=auto"),
    # the source
    ("source=recording", "recording.path=None: must name a recording file"),
    ("source=recording recording.path=/nope.csv", "/nope.csv: no such file"),
    ("recording.force_sign=2", "recording.force_sign=2.0: must be 1 or -1"),
    ("recording.wrench_frame=up", "recording.wrench_frame='up': must be sensor or world"),
    ("recording.force_bias_n=[1,nan,1]", "recording.force_bias_n=[1.0, nan, 1.0]: must be"),
    ("recording.path=/x.csv", "recording.path='/x.csv': needs source=recording"),
    ("recording.sync=interpolate", "recording.sync='interpolate': needs source=recording"),
    ("recording.force_sign=-1", "recording.force_sign=-1.0: needs source=recording"),
    ("recording.sync=cubic", "recording.sync='cubic': must be nearest or interpolate"),
    ("recording.max_skew_s=-1", "recording.max_skew_s=-1.0: must be"),
    ("recording.decimate=median", "recording.decimate='median': must be mean or last"),
]


def clean_csv(path, change):
    change(pd.read_csv(SAMPLE)).to_csv(path, index=False)
    return path


SAMPLE = os.path.join(os.path.dirname(__file__), "..", "data", "recordings", "synthetic_grasp.csv")


def _ms(d):
    return d.assign(time=d.time * 1000.0, prior_t=d.prior_t * 1000.0)


def _mN(d):
    d = d.copy()
    d.loc[40:, ["fx", "fy", "fz"]] *= 1000.0
    return d


def _gap(d):
    d = d.copy()
    d.loc[50:, "time"] += 1e6
    return d


def _no_cog(d):
    return d.drop(columns=["grip_x", "grip_y", "grip_z"]).assign(
        cog_x=np.nan, cog_y=np.nan, cog_z=np.nan
    )


def _huge(d):
    d = d.copy()
    d.loc[10, "tx"] = 1e300
    return d


def _nan_force(d):
    d = d.copy()
    d.loc[7, "fy"] = np.nan
    return d


def _backwards(d):
    d = d.copy()
    d.loc[5, "time"] = d.loc[3, "time"]
    return d


def _quat(d):
    return d.assign(qx=0.0, qy=0.0, qz=0.0, qw=0.9)


def _from_row_41(cols, k):
    def change(d):
        d = d.copy()
        d.loc[40:, cols] *= k
        return d

    return change


def _twice(d):
    return d.assign(extra=d.fz).rename(columns={"extra": "fz"})


COG = ["cog_x", "cog_y", "cog_z"]
RECORDINGS = [
    (_ms, "time looks like milliseconds"),
    (lambda d: d.assign(time=d.time * 1e6, prior_t=d.prior_t * 1e6), "looks like microseconds"),
    (
        lambda d: d.assign(time=d.time / 60, prior_t=d.prior_t / 60),
        "samples at 1200 Hz span 0.0825 s, 1 step(s) of tau = 0.05 s (at least 3)",
    ),
    (lambda d: d.assign(time=d.time / 3600, prior_t=0.0), "a sample rate of 7.2e+04 Hz"),
    (_mN, "fx, fy, fz change scale at row 41: the norm goes from"),
    (_from_row_41(["fx", "fy", "fz"], 1 / 4.4482216), "(looks like lbf: multiply by 4.448)"),
    (_from_row_41(COG, 100.0), "cog_x, cog_y, cog_z change scale at row 41"),
    (_from_row_41(COG, 1000.0), "(looks like mm: divide by 1000)"),
    (_from_row_41(["true_x", "true_y", "true_z"], 100.0), "true_x, true_y, true_z change scale"),
    (lambda d: d.assign(cog_x=d.cog_x * 100), "more than 10 m from the origin"),
    (lambda d: d.iloc[:1], "1 row: a recording needs at least 3 F/T samples"),
    (lambda d: d.iloc[:2], "2 rows: a recording needs at least 3"),
    (
        lambda d: d.assign(time=d.time - 1.0, prior_t=d.prior_t - 1.0),
        "time starts at -0.95 s at row 1",
    ),
    (
        lambda d: d.assign(fx=-d.fx, fy=-d.fy, fz=-d.fz, tx=-d.tx, ty=-d.ty, tz=-d.tz),
        "looks like the raw sensor reading (the cut's force on the sensor): set "
        "recording.force_sign=-1",
    ),
    (_twice, "column 'fz' appears twice in the header (columns 4 and 24)"),
    (_gap, "gap of"),
    (_no_cog, "cog_x/y/z are empty on every row"),
    (_huge, "row 11"),
    (_nan_force, "non-finite value nan in column 'fy' at row 8"),
    (_backwards, "time goes backwards at row 6"),
    (lambda d: d.drop(columns=["fz"]), "missing column(s) fz"),
    (lambda d: d.assign(fx="abc"), "column 'fx' is not numeric"),
    (_quat, "non-unit quaternion at row 1"),
    (lambda d: d.assign(qx=0.0, qy=0.0, qz=0.0), "incomplete orientation columns"),
    (lambda d: d.iloc[:0], "the file has no rows"),
]


def refused(capsys, tmp_path, argv):
    """Run the CLI in tmp_path; assert the refusal contract; return the line."""
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        rc = main(argv)
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert rc == 2, (argv, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("args, needle", RUN, ids=[a for a, _ in RUN])
def test_run_refuses(capsys, tmp_path, args, needle):
    run_dir = tmp_path / "run"
    line = refused(capsys, tmp_path, ["run", *args.split(), f"hydra.run.dir={run_dir}"])
    assert needle in line, line
    assert line.startswith("stbphd: error: ")
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("change, needle", RECORDINGS, ids=[n for _, n in RECORDINGS])
def test_recording_refused(capsys, tmp_path, change, needle):
    rec = clean_csv(tmp_path / "rec.csv", change)
    line = refused(
        capsys,
        tmp_path,
        ["run", "source=recording", f"recording.path={rec}", f"hydra.run.dir={tmp_path / 'run'}"],
    )
    assert needle in line and "rec.csv" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.csv"]


def test_run_dir_that_is_a_file_is_refused(capsys, tmp_path):
    f = tmp_path / "taken"
    f.write_text("x")
    for where in (f, f / "sub"):
        line = refused(capsys, tmp_path, ["run", "trials=1", f"hydra.run.dir={where}"])
        assert f"hydra.run.dir={where}: cannot be a run directory" in line
    assert f.read_text() == "x"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["identify", "nope.csv"], "nope.csv: no such file"),
        (["identify", SAMPLE, "recording.wrench_frame=up"], "wrench_frame"),
        (["identify", SAMPLE, "--force-rate", "0"], "--force-rate=0.0: must be > 0"),
        (["export", "nope", "--out", "x.csv"], "nope"),
        (["report", "nope"], "nope: no such directory"),
        (["frobnicate"], "unknown command 'frobnicate'"),
        (["reproduce", "--jobs", "0"], "--jobs=0: must be an integer >= 1"),
        (["reproduce", "--budget-min", "5"], "--budget-min: unknown option"),
    ],
)
def test_other_commands_refuse(capsys, tmp_path, argv, needle):
    assert needle in refused(capsys, tmp_path, argv)


def test_identify_refuses_a_raw_sign_recording(capsys, tmp_path):
    """The sample multi-pose recording with its wrench negated (the raw reading): a negative
    mass is refused with the sign hint, and no load file is written."""
    poses = os.path.join(os.path.dirname(SAMPLE), "synthetic_poses.csv")
    d = pd.read_csv(poses)
    d[["fx", "fy", "fz", "tx", "ty", "tz"]] *= -1
    d.to_csv(tmp_path / "raw.csv", index=False)
    line = refused(capsys, tmp_path, ["identify", str(tmp_path / "raw.csv"), "--out", "l.yaml"])
    assert "is not positive" in line and "set recording.force_sign=-1" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["raw.csv"]


def test_the_catalogue_is_large():
    assert len(RUN) + len(RECORDINGS) + 9 >= 80


def test_a_busy_run_directory_is_refused_and_left_alone(capsys, tmp_path):
    """A live process holds the directory: the second run refuses, one line naming the
    holder, and writes nothing there (not even .hydra/)."""
    import json
    import socket
    import subprocess
    import sys

    from stbphd_cli.lock import NAME, _start_time

    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        run = tmp_path / "run"
        run.mkdir()
        info = {"pid": holder.pid, "host": socket.gethostname(), "start": _start_time(holder.pid)}
        (run / NAME).write_text(json.dumps(info))
        line = refused(capsys, tmp_path, ["run", "trials=1", f"hydra.run.dir={run}"])
        assert f"in use by pid {holder.pid}" in line
        assert [p.name for p in run.iterdir()] == [NAME]
    finally:
        holder.kill()
        holder.wait()


def test_a_stale_lock_is_taken_over(tmp_path):
    """The lock of a process that is gone (kill -9 leaves it behind) does not block: the
    run takes it over, completes, and removes it."""
    import json
    import socket
    import subprocess
    import sys

    from stbphd_cli.lock import NAME, DirLock, holder

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    run = tmp_path / "run"
    run.mkdir()
    (run / NAME).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname()}))
    assert holder(run) is None
    with DirLock(run) as lock:
        assert lock.owned and holder(run)["pid"] == os.getpid()
        with DirLock(run) as again:  # re-entrant within a process
            assert not again.owned
        assert (run / NAME).exists()
    assert not (run / NAME).exists()
