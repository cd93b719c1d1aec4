"""The key columns of summary.parquet are the values the run used, read from the resolved
group configs, never from a shorthand that a group-level override can bypass."""

import math

import numpy as np
import pytest

from stbphd_cli.pipeline import prepare, resolve
from stbphd_cli.plugins import load_plugins
from stbphd_cli.registry import DROPOUT, FILTERS
from stbphd_cli.run import job_keys, run_job

load_plugins()


def keys(cfg) -> dict:
    """The key columns of the job `cfg` composes."""
    return job_keys(cfg, prepare(resolve(cfg)))


@pytest.mark.parametrize("name", FILTERS.names())
def test_gamma_is_the_filters_own(make_cfg, name):
    """Catches a label copied from the `gamma` shorthand: a filter without a gamma is NaN,
    one with a gamma carries its own value, also when it is set on the group."""
    cfg = make_cfg(f"filter={name}", "gamma=0.4")
    got = keys(cfg)
    if "gamma" in cfg.filter:
        assert got["gamma"] == 0.4
        assert keys(make_cfg(f"filter={name}", "filter.gamma=0.3"))["gamma"] == 0.3
    else:
        assert math.isnan(got["gamma"])


@pytest.mark.parametrize("name", DROPOUT.names())
def test_loss_is_the_stationary_loss_of_the_scenario_that_ran(make_cfg, name):
    """Catches a label copied from the `loss` shorthand: `none` loses nothing whatever the
    shorthand says; a rate set on the group (dropout.rate) is what labels the rows."""
    got = keys(make_cfg(f"dropout={name}", "loss=0.1"))
    assert got["loss"] == pytest.approx(0.0 if name == "none" else 0.1, rel=1e-12)
    got = keys(make_cfg(f"dropout={name}", "dropout.rate=0.2"))
    assert got["loss"] == pytest.approx(0.0 if name == "none" else 0.2, rel=1e-12)


@pytest.mark.parametrize(
    "overrides, mass",
    [
        ((), 975.0 * 0.03),  # sim_cut: from its volume
        (("meat=pork_5_42",), 5.42),  # the preset's mass
        (("mass=5.74",), 5.74),  # the shorthand
        (("meat.volume=0.02",), 975.0 * 0.02),  # a group-level override of the volume
        (("meat=pork_5_25", "meat.mass=6.0"), 6.0),  # a group-level override of the mass
    ],
)
def test_mass_is_the_mass_the_run_used(make_cfg, overrides, mass):
    """Catches a label that is NaN or the shorthand when the mass came from elsewhere."""
    assert keys(make_cfg(*overrides))["mass"] == pytest.approx(mass, rel=1e-15)


@pytest.mark.parametrize("name, burst", [("bernoulli", "1"), ("burst", "6")])
def test_the_loss_label_is_what_was_lost(make_cfg, tmp_path, name, burst):
    """Over 4,000 steps the measured loss fraction of a run agrees with its `loss` label
    (binomial / Markov-chain spread); a label that disagrees with what ran fails."""
    cfg = make_cfg(
        "filter=kf",
        f"dropout={name}",
        "dropout.rate=0.12",
        f"dropout.burst_len={burst}",
        "loss=0.3",
        "T=200",
        "trials=1",
        "progress=false",
    )
    s = run_job(cfg, tmp_path)
    assert s["loss"].iloc[0] == pytest.approx(0.12, rel=1e-12)  # the realised stationary rate
    assert s["loss_fraction"].iloc[0] == pytest.approx(0.12, abs=0.04)
    none = run_job(
        make_cfg("filter=kf", "dropout=none", "loss=0.3", "trials=1", "progress=false"),
        tmp_path / "none",
    )
    assert none["loss"].iloc[0] == 0.0 and none["loss_fraction"].iloc[0] == 0.0
    assert np.isnan(none["gamma"].iloc[0])
