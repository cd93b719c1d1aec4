"""Range checks: every documented bound is enforced, and the defaults pass."""

import pytest

from stbphd_cli.config import validate


def test_defaults_and_presets_are_valid(make_cfg):
    for ov in ([], ["meat=pork_5_74"], ["filter=gm_phd"], ["dropout=burst"], ["dropout=none"],
               ["dynamics=fem"], ["dynamics=lattice", "dynamics.mode=reduced"], ["controller=posture"]):
        assert validate(make_cfg(*ov)) == []


def test_reduced_body_with_a_tilting_controller_is_refused(make_cfg):
    errors = validate(make_cfg("dynamics=fem", "dynamics.mode=reduced", "controller=posture"))
    assert errors and errors[0].startswith("dynamics.mode=reduced")


@pytest.mark.parametrize("override, key", [
    ("loss=nan", "loss"), ("loss=1.0", "loss"), ("mass=inf", "mass"), ("gamma=-0.1", "gamma"),
    ("meat.E=0", "meat.E"), ("meat.nu=0", "meat.nu"), ("meat.claws=0", "meat.claws"),
    ("tau=0", "tau"), ("T=-1", "T"), ("trials=0", "trials"), ("sensor.p_detect=0", "sensor.p_detect"),
    ("meat.claw_angles_deg=[0,90]", "meat.claw_angles_deg"), ("filter.window=1", "filter.window"),
    ("filter.reference=future", "filter.reference"), ("dropout.burst_len=0.5", "dropout.burst_len"),
])
def test_out_of_range_values_are_named(make_cfg, override, key):
    errors = validate(make_cfg(override))
    assert errors and errors[0].startswith(f"{key}=")


def test_unknown_reduced_basis_is_refused(make_cfg):
    errors = validate(make_cfg("dynamics=fem", "dynamics.basis=lanczos"))
    assert errors and errors[0].startswith("dynamics.basis='lanczos'") and "ritz or eigen" in errors[0]
