"""Range checks: every documented bound is enforced, and the defaults pass."""

from pathlib import Path

import pytest

from stbphd_cli.cli import config_dir
from stbphd_cli.config import validate

CONF = Path(config_dir())
GROUPS = sorted(d.name for d in CONF.iterdir() if d.is_dir() and list(d.glob("*.yaml")))
OPTIONS = [
    (g, f.stem) for g in GROUPS if g != "experiment" for f in sorted((CONF / g).glob("*.yaml"))
]
EXPERIMENTS = sorted(f.stem for f in (CONF / "experiment").glob("*.yaml"))
# Options that need another key to be usable on their own.
NEEDS = {("source", "recording"): ["recording.path=data/recordings/synthetic_grasp.csv"]}
NEEDS.update({("reading", f.stem): ["filter=stb_phd"] for f in (CONF / "reading").glob("*.yaml")})


def test_the_generated_lists_cover_conf():
    """The parametrised lists below are read from conf/, not typed: every group is there."""
    assert {"filter", "meat", "dynamics", "dropout", "sensor", "source", "controller"} <= set(
        GROUPS
    )
    assert len(OPTIONS) == sum(
        len(list((CONF / g).glob("*.yaml"))) for g in GROUPS if g != "experiment"
    )


@pytest.mark.parametrize("group, option", OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_preset_of_every_group_is_valid(make_cfg, group, option):
    """Every YAML in conf/<group>/ composes and passes the range checks: catches a preset
    that is out of range or misspells a key (OmegaConf refuses unknown keys)."""
    cfg = make_cfg(f"{group}={option}", *NEEDS.get((group, option), []))
    if group in cfg and "name" in cfg[group]:  # a @package _global_ preset has no node of its own
        assert cfg[group].name == option
    assert validate(cfg) == []


# the big sweeps compose hundreds of jobs (~0.15 s each): in `make test-slow`
BIG = {"mismatch", "table4"}


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in BIG else n for n in EXPERIMENTS]
)
def test_every_job_of_every_experiment_is_valid(name):
    """Every job an experiment config sweeps (its hydra.sweeper.params expanded as the
    launcher would) composes and passes the range checks."""
    from hydra import compose, initialize_config_dir

    from stbphd_cli.commands.run import job_overrides

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        jobs = job_overrides([f"experiment={name}"], multirun=True)
        assert len(jobs) >= 2
        for job in jobs:
            cfg = compose("config", overrides=job)
            assert cfg.tag == name and validate(cfg) == [], job


def test_reduced_body_with_a_tilting_controller_is_refused(make_cfg):
    errors = validate(make_cfg("dynamics=fem", "dynamics.mode=reduced", "controller=posture"))
    assert errors and errors[0].startswith("dynamics.mode=reduced")


@pytest.mark.parametrize(
    "override, key",
    [
        ("loss=nan", "loss"),
        ("loss=1.0", "loss"),
        ("mass=inf", "mass"),
        ("gamma=-0.1", "gamma"),
        ("meat.E=0", "meat.E"),
        ("meat.nu=0", "meat.nu"),
        ("meat.claws=0", "meat.claws"),
        ("tau=0", "tau"),
        ("T=-1", "T"),
        ("trials=0", "trials"),
        ("sensor.p_detect=0", "sensor.p_detect"),
        ("meat.claw_angles_deg=[0,90]", "meat.claw_angles_deg"),
        ("filter.window=1", "filter.window"),
        ("filter.reference=future", "filter.reference"),
        ("dropout.burst_len=0.5", "dropout.burst_len"),
    ],
)
def test_out_of_range_values_are_named(make_cfg, override, key):
    errors = validate(make_cfg(override))
    assert errors and errors[0].startswith(f"{key}=")


def test_unknown_reduced_basis_is_refused(make_cfg):
    errors = validate(make_cfg("dynamics=fem", "dynamics.basis=lanczos"))
    assert (
        errors and errors[0].startswith("dynamics.basis='lanczos'") and "ritz or eigen" in errors[0]
    )
