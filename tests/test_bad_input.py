"""The bad-input catalogue: every class of bad input, in every group, is refused the way the
README promises -- exit code 2, one line on stderr naming the value and what is allowed, no
traceback, nothing written. The CLI's entry point runs in-process (cli.main), so the
catalogue costs seconds."""

import os
from pathlib import Path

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
    ("seed=-1", "seed=-1: must be an integer in [0, 2^63 - 1]"),
    ("seed=1.5", "seed=1.5"),
    ("trials=0", "trials=0: must be"),
    ("trials=2.5", "trials=2.5"),
    ("T=0", "T=0.0: must be in (0, 3600]"),
    ("T=-1", "T=-1.0: must be in (0, 3600]"),
    ("T=1e-9", "T=1e-09"),
    ("tau=10", "tau=10.0: must be in [0.0001, 1]"),
    ("T=0.5 tau=0.8", "tau=0.8: must be < T=0.5"),
    ("tau=0", "tau=0.0: must be in [0.0001, 1]"),
    ("T=1e9", "T=1000000000.0"),
    ("engine=fast", "engine: no such option (stbphd run --cfg job lists them)"),
    ("los=0.1", "los: no such option; did you mean loss?"),
    ("sensor.forc_std=0.1", "sensor.forc_std: no such option; did you mean sensor.force_std"),
    ("chunk=0", "chunk=0: must be in [1, 65536]"),
    ("time_runs=0", "time_runs=0: must be in [1, 100]"),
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
    ("trials=100000000 sensor.clutter_rate=50 time_limit_h=10000", "GiB"),
    ("filter=smc_phd filter.particles=10000000 trials=1000", "from filter.particles=10000000;"),
    ("filter=tpmbm trials=100000000", "most of it from filter=tpmbm; over time_limit_h=24"),
    ("trials=2000 time_limit_h=0.001", "over time_limit_h=0.001"),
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
    # issue 29: integers past what their consumer takes, finite but absurd magnitudes
    ("seed=18446744073709551616", "seed=18446744073709551616: must be an integer in [0, 2^63"),
    ("seed=9223372036854775808", "seed=9223372036854775808: must be"),
    ("sensor.obs_var_cm2=[1e300,3,3]", "sensor.obs_var_cm2=[1e+300, 3.0, 3.0]: must be"),
    ("gripper.lift_accel_cm_s2=1e300", "gripper.lift_accel_cm_s2=1e+300: must be in [-1000, 1000]"),
    ("mass=auto sensor.force_bias_std=1e9", "sensor.force_bias_std=1000000000.0: must be"),
    ("dropout=burst dropout.burst_len=1e300", "dropout.burst_len=1e+300: must be"),
    ("controller=posture controller.gain_per_s=1e12", "controller.gain_per_s=1000000000000.0"),
    ("gripper.waypoints_cm=[[0.0,0.0],[1e6,0.0]]", "gripper.waypoints_cm=[[0.0, 0.0], [1000000.0"),
    ("filter=smc_phd filter.particles=100000000", "filter.particles=100000000: must be"),
    ("filter.max_components=1000000", "filter.max_components=1000000: must be"),
    # windows longer than the trial
    ("metrics.atcd_window=100000", "metrics.atcd_window=100000: must be at most the trial's 100"),
    ("metrics.atcd_window=101", "metrics.atcd_window=101: must be at most the trial's 100 steps"),
    ("T=1 metrics.atcd_window=21", "metrics.atcd_window=21: must be at most the trial's 20"),
    ("filter.window=101", "filter.window=101: must be at most the trial's 100 steps"),
    ("filter=tpmbm filter.window=40 T=1", "filter.window=40: must be at most the trial's 20"),
    # resources: the preflight's estimate against time_limit_h and the machine's memory
    ("T=50000", "T=50000.0: must be in (0, 3600]"),
    ("T=100.1 tau=0.0001", "T=100.1: gives 1,001,000 steps of tau=0.0001; at most 1,000,000"),
    ("T=100 tau=0.0001 trials=30", "trials=30: the run would hold about"),
    ("time_limit_h=0", "time_limit_h=0.0: must be"),
    ("time_limit_h=1e9", "time_limit_h=1000000000.0: must be"),
    # paths
    ("hydra.run.dir=''", "hydra.run.dir='': must name a directory"),
    # no code from an override
    ("+hydra.callbacks.x._target_=pathlib.Path.touch", "+hydra.callbacks.x._target_=pathlib"),
    ("hydra.callbacks.sweep_report._target_=os.system", "_target_=os.system: refused"),
    ("+hydra.callbacks.x.y=1", "+hydra.callbacks.x.y=1: refused: a callback is code"),
    ("hydra.launcher._target_=os.system", "hydra.launcher._target_=os.system: refused"),
    ("hydra.sweeper._target_=os.system", "hydra.sweeper._target_=os.system: refused"),
    ("hydra.job_logging.handlers.console.class=os.system", "console.class=os.system: refused"),
    ("+hydra.job_logging.formatters.x.()=os.system", "x.()=os.system: refused"),
    ("+meat._target_=os.system", "+meat._target_=os.system: refused"),
    ("hydra.job.env_set.PYTHONSTARTUP=/tmp/x.py", "PYTHONSTARTUP=/tmp/x.py: refused"),
    ("hydra.job.env_set.LD_PRELOAD=/tmp/x.so", "LD_PRELOAD=/tmp/x.so: refused"),
    ("hydra.job.env_set.NUMBA_CACHE_DIR=/tmp/x", "NUMBA_CACHE_DIR=/tmp/x: refused"),
]


SAMPLE = os.path.join(os.path.dirname(__file__), "..", "data", "recordings", "synthetic_grasp.csv")


def _outside(rng, integer: bool) -> list:
    """A value just above a field's upper bound and one just below its lower bound."""
    out = []
    if rng.le is not None:
        out.append(rng.le + 1 if integer or rng.le <= 0 else rng.le * 2 + 1)
    elif rng.lt is not None:
        out.append(rng.lt)
    if rng.ge is not None:
        out.append(rng.ge - 1 if integer or rng.ge <= 0 else rng.ge / 2)
    elif rng.gt is not None:
        out.append(rng.gt)
    return [int(v) if integer else float(v) for v in out]


def _literal(value, length) -> str:
    v = repr(value)
    return f"[{','.join([v] * length)}]" if length else v


def field_cases() -> list[tuple[str, str]]:
    """Every numeric field of every schema (the run's, each section's, each filter's,
    backend's and controller's Params) just outside its bounds, with the group that makes
    the field live: (overrides, the line's start). The bounds are what a real cell can
    produce (issue 29), so every one is a refusal a user can meet."""
    import dataclasses

    from stbphd_cli.config import PLUGIN_SECTIONS, RunSchema, register_configs
    from stbphd_cli.fields import RANGE

    register_configs()
    schemas = [("", "", RunSchema)]
    for f in dataclasses.fields(RunSchema):
        if f.name not in PLUGIN_SECTIONS and callable(f.default_factory):
            extra = f"source=recording recording.path={SAMPLE}" if f.name == "recording" else ""
            schemas.append((f.name, extra, f.default_factory))
    for key, registry in PLUGIN_SECTIONS.items():
        for name in registry.names():
            schemas.append((key, f"{key}={name}", registry.get(name).Params))
    cases, seen = [], set()
    for key, extra, schema in schemas:
        for f in dataclasses.fields(schema):
            rng = f.metadata.get(RANGE)
            full = f"{key}.{f.name}" if key else f.name
            if rng is None or rng.choices is not None or full in seen:
                continue
            seen.add(full)
            kind = str(f.type)
            if "List[List" in kind or not ("int" in kind or "float" in kind):
                continue
            length = rng.length or rng.min_length or 0
            if "List" in kind and not length:
                length = 1
            for v in _outside(rng, integer="int" in kind and "float" not in kind):
                case = f"{extra} {full}={_literal(v, length)}".strip()
                cases.append((case, f"{full}="))
    return cases


FIELDS = field_cases()


def clean_csv(path, change):
    change(pd.read_csv(SAMPLE)).to_csv(path, index=False)
    return path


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


def split(args: str) -> list[str]:
    """The overrides of a case as a shell would pass them (quotes kept inside a value)."""
    import shlex

    return [w.replace("\0", "'") for w in shlex.split(args.replace("'", "\0"))]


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
    run_dir = tmp_path / "run"  # first: an hydra.run.dir of the case wins
    line = refused(capsys, tmp_path, ["run", f"hydra.run.dir={run_dir}", *split(args)])
    assert needle in line, line
    assert line.startswith("stbphd: error: ")
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("args, needle", FIELDS, ids=[a for a, _ in FIELDS])
def test_every_bound_refuses(capsys, tmp_path, args, needle):
    """Every field just outside its range: one line naming the field and its range."""
    line = refused(capsys, tmp_path, ["run", f"hydra.run.dir={tmp_path / 'run'}", *args.split()])
    assert needle in line and ": must be" in line, line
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
        (["run", "--experimental-rerun", "x.pkl"], "--experimental-rerun: refused: it unpickles"),
        (["run", "-m", "loss=0.1,1.5"], "loss=1.5: must be in [0, 1) (job loss=1.5)"),
        (["run", "-m", "seed=0,18446744073709551616"], "seed=18446744073709551616: must be"),
        (["run", "-m", "loss=0.1,0.2", "hydra.sweep.dir=''"], "hydra.sweep.dir='': must name"),
        (["run", "-m", "+hydra.callbacks.x._target_=os.system"], "_target_=os.system: refused"),
        (["run", "-m", "trials=2000", "time_limit_h=0.001"], "over time_limit_h=0.001"),
        (["warmup", "loss=2"], "loss=2.0: must be in [0, 1)"),
        (["warmup", "--fast"], "--fast: unknown option"),
        (["warmup", "hydra.launcher._target_=os.system"], "_target_=os.system: refused"),
    ],
)
def test_other_commands_refuse(capsys, tmp_path, argv, needle):
    assert needle in refused(capsys, tmp_path, argv)
    assert not any(tmp_path.iterdir())


def test_experimental_rerun_never_unpickles(capsys, tmp_path):
    """Hydra's --experimental-rerun FILE would unpickle FILE: a pickle that touches a file
    when loaded is refused and never loaded."""
    import pickle

    class Touch:
        def __reduce__(self):
            return (Path.touch, (tmp_path / "pwned",))

    (tmp_path / "evil.pkl").write_bytes(pickle.dumps(Touch()))
    line = refused(capsys, tmp_path, ["run", "--experimental-rerun", str(tmp_path / "evil.pkl")])
    assert "refused" in line and not (tmp_path / "pwned").exists()


def test_a_config_file_naming_code_is_refused(capsys, tmp_path):
    """A --config-dir whose config adds a callback (code from a file): refused, not run."""
    conf = tmp_path / "conf"
    conf.mkdir()
    (conf / "config.yaml").write_text(
        "defaults:\n  - run_schema\n  - _self_\nhydra:\n  callbacks:\n    x:\n"
        "      _target_: pathlib.Path.touch\n      self: pwned\n"
    )
    (conf / "evil.yaml").write_text((conf / "config.yaml").read_text())
    line = refused(capsys, tmp_path, ["run", "--config-dir", str(conf), "--config-name", "evil"])
    assert "hydra.callbacks.x._target_=pathlib.Path.touch: refused" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["conf"]


def test_a_missing_launcher_extra_says_what_to_install(capsys, tmp_path, monkeypatch):
    from stbphd_cli import guard

    monkeypatch.setattr(guard, "installed", lambda module: False)
    for argv in (
        ["run", "-m", "hydra/launcher=joblib", "loss=0.1,0.2"],
        ["run", "hydra/launcher=joblib"],
    ):
        line = refused(capsys, tmp_path, argv)
        assert line.endswith("the launcher is not installed: pip install 'stbphd[joblib]'"), line
    assert not any(tmp_path.iterdir())


def test_a_finished_run_is_not_replaced_by_another_config(capsys, tmp_path):
    """seed=1 into the directory of a finished seed=0 run: refused (exit 2, one line), its
    files unchanged; the same config again is complete (exit 0, nothing re-run); force=true
    replaces it."""
    run = tmp_path / "R"
    base = ["run", "trials=2", "progress=false", f"hydra.run.dir={run}"]
    assert main(base) == 0
    capsys.readouterr()
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    line = refused(capsys, tmp_path, [*base, "seed=1"])
    assert f"hydra.run.dir={run}: holds a run of another config" in line
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    assert main(base) == 0
    assert "is complete for this config" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    assert main([*base, "seed=1", "force=true"]) == 0
    assert pd.read_parquet(run / "summary.parquet")["seed"].eq(1).all()


def test_a_sweep_directory_of_another_sweep_is_refused(capsys, tmp_path):
    sweep = tmp_path / "S"
    base = ["run", "-m", "trials=2", "progress=false", f"hydra.sweep.dir={sweep}"]
    assert main([*base, "loss=0.05,0.1"]) == 0
    capsys.readouterr()
    before = {p: p.read_bytes() for p in sweep.rglob("*.parquet")}
    line = refused(capsys, tmp_path, [*base, "loss=0.2,0.1"])
    assert f"hydra.sweep.dir={sweep}: holds another sweep (its job 0" in line, line
    assert {p: p.read_bytes() for p in sweep.rglob("*.parquet")} == before
    f = tmp_path / "afile"
    f.write_text("x")
    line = refused(capsys, tmp_path, ["run", "-m", "loss=0.1,0.2", f"hydra.sweep.dir={f}"])
    assert f"hydra.sweep.dir={f}: cannot be a run directory (a file is there)" in line
    assert f.read_text() == "x"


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
    """Issue 29: at least 250 bad inputs in all, each class of the issue among them."""
    assert len(RUN) + len(FIELDS) + len(RECORDINGS) + 17 >= 250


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
