"""Every plugin module, imported once so that each registers itself (registry.py). Kept an
explicit list, no entry-point magic: a new plugin is one line here. Importing this module
is what fills the registries; every entry point (run, trial, config) imports it."""

from __future__ import annotations

from stbphd_cli.dynamics import fem, point_mass  # noqa: F401
from stbphd_cli.filters import (  # noqa: F401
    gm_phd,
    kalman,
    lmb,
    phd_ha,
    smc_phd,
    starting_point,
    stb_phd,
    tpmbm,
)
from stbphd_cli.registry import CONTROLLERS, DROPOUT, DYNAMICS, FILTERS
from stbphd_cli.sim import controller, dropout  # noqa: F401

ALL = {"filter": FILTERS, "dynamics": DYNAMICS, "dropout": DROPOUT, "controller": CONTROLLERS}


def load_plugins() -> dict:
    """The registries by config group, filled (the imports above did it)."""
    return ALL
