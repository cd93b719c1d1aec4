"""commands/composition.py: a composition kept in the cache -- a single run's, a sweep's
job's, the preflight's -- is Hydra's own composition (the whole config, the hydra node
included), its key changes with every input it lists, and a broken or missing cache only
means composing again."""

from __future__ import annotations

import shutil

import pytest
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.types import RunMode
from omegaconf import OmegaConf

from stbphd_cli.commands import composition
from stbphd_cli.commands.composition import composed, inputs_digest
from stbphd_cli.resources import config_dir


@pytest.fixture
def hydra(tmp_path, monkeypatch):
    """A Hydra instance as run_once has it, the cache in tmp_path."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv(composition.CACHE_ENV, raising=False)
    monkeypatch.setattr(composition, "_BASES", {})  # this process's compositions: none yet
    (tmp_path / "cache").mkdir(mode=0o700)
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3", job_name="run"):
        yield GlobalHydra.instance().hydra


def hydras_own(hydra, overrides):
    cfg = hydra.compose_config("config", [*overrides, "hydra.mode=RUN"], run_mode=RunMode.RUN)
    return OmegaConf.to_yaml(cfg)


def entries(tmp_path):
    return sorted((tmp_path / "cache" / "compose").glob("*.pkl"))


CASES = [
    ["trials=10", "hydra.run.dir='/tmp/quoted/x'"],
    ["trials=10", "hydra.run.dir=/tmp/abc/big", "progress=false"],
    ["filter=lmb", "gamma=0.5", "hydra.run.dir=runs/a-1.b+c@d%e"],
    ["filter=smc_phd", "hydra.job.chdir=true", "hydra.run.dir=/tmp/x/y", "sensor.p_detect=0.9"],
    ["world=paper", "meat=pork_5_25", "loss=0.2", "tag=t1"],
    ["+extra_key=3", "trials=5"],
    ["~chunk", "trials=5"],
    ["trials=5", "filter=kf", "hydra.job.name=other", "seed=7", "T=2"],
]


@pytest.mark.parametrize("overrides", CASES)
def test_a_cached_composition_is_hydras_own(hydra, tmp_path, overrides):
    """Composed (and cached), then loaded: both are Hydra's composition of the same
    overrides, values, run directory and the hydra node all, the second without
    composing."""
    want = hydras_own(hydra, overrides)
    assert OmegaConf.to_yaml(composed(hydra, overrides)) == want
    assert len(entries(tmp_path)) == 1

    def no(*a, **k):
        raise AssertionError("composed again")

    original, hydra.compose_config = hydra.compose_config, no
    try:
        again = composed(hydra, overrides)
    finally:
        hydra.compose_config = original
    assert OmegaConf.to_yaml(again) == want
    assert OmegaConf.is_struct(again) and not OmegaConf.is_readonly(again.hydra)


def test_runs_differing_in_their_values_share_an_entry(hydra, tmp_path):
    for d, n in (("/tmp/a/1", 10), ("/tmp/b/2", 20000), ("out/c", 3)):
        cfg = composed(hydra, [f"trials={n}", f"hydra.run.dir={d}"])
        assert cfg.hydra.run.dir == d and cfg.trials == n
        assert list(cfg.hydra.overrides.hydra) == [f"hydra.run.dir={d}", "hydra.mode=RUN"]
        assert cfg.hydra.job.override_dirname == f"trials={n}"
    assert len(entries(tmp_path)) == 1
    composed(hydra, ["filter=lmb", "trials=3"])  # another choice of a config group
    assert len(entries(tmp_path)) == 2


def test_each_run_resolves_its_own_run_directory(hydra, tmp_path):
    """The default run directory (`${now:...}-${stbphd.unique:}`) is resolved by each run,
    never taken from the run that made the cache entry: two runs a second apart get two
    directories, and the entry holds no resolution."""
    import pickle
    import time

    first = composed(hydra, ["trials=3"])
    a = first.hydra.run.dir  # resolved (and cached in this config object)
    time.sleep(1.1)
    b = composed(hydra, ["trials=3"]).hydra.run.dir
    assert a != b
    (entry,) = entries(tmp_path)
    assert not pickle.loads(entry.read_bytes())._metadata.resolver_cache


@pytest.mark.parametrize(
    "overrides",
    [["trials=abc"], ["no_such_key=1"], ["filter=no_such_filter"], ["trials=1,2"], ["+trials=3"]],
)
def test_a_refused_override_is_hydras_refusal(hydra, overrides):
    """What Hydra refuses, composed refuses with Hydra's own exception and message."""
    with pytest.raises(Exception) as want:
        hydras_own(hydra, overrides)
    composed(hydra, ["trials=4"])  # an entry for the config groups of the default
    with pytest.raises(type(want.value)) as got:
        composed(hydra, overrides)
    assert str(got.value) == str(want.value)


def test_the_key_follows_every_input(tmp_path, monkeypatch):
    """A changed override, working directory or config file is another key."""
    base = inputs_digest(["trials=10"])
    assert inputs_digest(["trials=10"]) == base
    assert inputs_digest(["trials=11"]) != base
    assert inputs_digest(["trials=10", "gamma=0.5"]) != base
    monkeypatch.chdir(tmp_path)
    assert inputs_digest(["trials=10"]) != base
    monkeypatch.undo()
    conf = tmp_path / "conf"
    shutil.copytree(config_dir(), conf)
    monkeypatch.setattr("stbphd_cli.resources.config_dir", lambda: str(conf))
    same_files = inputs_digest(["trials=10"])
    assert same_files != base  # another directory
    (conf / "filter" / "stb_phd.yaml").write_text(
        (conf / "filter" / "stb_phd.yaml").read_text() + "\n# edited\n"
    )
    assert inputs_digest(["trials=10"]) != same_files


def test_a_broken_entry_is_composed_again(hydra, tmp_path):
    overrides = ["trials=10", "hydra.run.dir=/tmp/q/r"]
    composed(hydra, overrides)
    (entry,) = entries(tmp_path)
    entry.write_bytes(b"not a pickle")
    composition._BASES.clear()  # a later process, which reads the entry
    assert OmegaConf.to_yaml(composed(hydra, overrides)) == hydras_own(hydra, overrides)
    assert entry.read_bytes() != b"not a pickle"  # written again


def test_no_cache_when_turned_off_or_unwritable(hydra, tmp_path, monkeypatch):
    monkeypatch.setenv(composition.CACHE_ENV, "0")
    composed(hydra, ["trials=10"])
    assert entries(tmp_path) == []
    monkeypatch.delenv(composition.CACHE_ENV)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "missing" / "deeper"))
    assert OmegaConf.to_yaml(composed(hydra, ["trials=10"])) == hydras_own(hydra, ["trials=10"])


def test_entries_are_bounded(hydra, tmp_path, monkeypatch):
    monkeypatch.setattr(composition, "KEEP", 4)
    for n in range(1, 8):
        composed(hydra, [f"trials={n}"])
    assert len(entries(tmp_path)) <= 4


def test_a_sweeps_jobs_composed_by_their_groups_are_hydras_own(hydra, tmp_path):
    """sweep_config (a sweep job's composition from its config groups' once-composed
    config, its values set after) gives Hydra's load_sweep_config of the same job, hydra
    node and all; jobs that differ only in values compose their groups once."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    loader = hydra.config_loader
    line = ["experiment=mismatch", "gamma=0,1", "trials=3", "hydra.sweep.dir=/tmp/sw/x"]
    master = hydra.compose_config(
        "config", [*line, "hydra.mode=MULTIRUN"], run_mode=RunMode.MULTIRUN
    )
    assert OverridesParser.create().parse_overrides(line)[1].is_sweep_override()

    def hydras(job):  # ConfigLoaderImpl.load_sweep_config (hydra-core 1.3), unpatched
        cfg = loader.load_configuration(
            config_name="config",
            overrides=[*master.hydra.overrides.hydra, *job],
            run_mode=RunMode.RUN,
        )
        OmegaConf.copy_cache(from_config=master, to_config=cfg)
        return cfg

    jobs = [
        ["experiment=mismatch", "trials=3", f"mismatch={m}", f"reading={r}", f"gamma={g}"]
        for m in ("none", "ft_bias_0.5", "pair_mass_error_0.01__ft_bias_0.5")
        for r in ("default", "paper")
        for g in (0, 0.7, 1)
    ] + [["experiment=table4", "filter=lmb", "world=paper", "trials=2", "hydra.job.name=x"]]
    want = [OmegaConf.to_yaml(hydras(j)) for j in jobs]
    calls = []
    compose = loader.load_configuration

    def counted(*a, **k):
        calls.append(k["overrides"])
        return compose(*a, **k)

    loader.load_configuration = counted
    try:
        for j, w in zip(jobs, want, strict=True):
            got = composition.sweep_config(loader, master, j)
            OmegaConf.copy_cache(from_config=master, to_config=got)
            assert OmegaConf.to_yaml(got) == w
            assert OmegaConf.is_struct(got) and not OmegaConf.is_readonly(got.hydra)
    finally:
        loader.load_configuration = compose
    assert len(calls) == 3 * 2 + 1  # once per choice of groups, not per gamma
    assert all(not any(o.startswith("gamma=") for o in c) for c in calls)
    assert len(entries(tmp_path)) == 7  # and kept for the next sweep


@pytest.mark.parametrize("hydra_node", [False, True])
def test_the_preflights_compositions_are_hydras_compose(hydra, hydra_node):
    """compose_job (the preflight's, by config groups) gives hydra.compose of the same job,
    with or without the hydra node; and its groups' composition is the one the sweep's
    jobs of those groups then reuse."""
    from hydra import compose

    jobs = [
        ["experiment=mismatch", "mismatch=ft_bias_0.5", "reading=paper", "gamma=1",
         "hydra.sweep.dir=/tmp/sw/y", "trials=3"],
        ["experiment=mismatch", "mismatch=ft_bias_0.5", "reading=paper", "gamma=0"],
        ["filter=lmb", "sensor.p_detect=0.9"],
        [],
    ]  # fmt: skip
    for job in jobs:
        want = compose("config", overrides=job, return_hydra_config=hydra_node)
        got = composition.compose_job(job, return_hydra_config=hydra_node)
        assert OmegaConf.to_yaml(got) == OmegaConf.to_yaml(want)
        assert ("hydra" in got) == hydra_node
    groups = {k[3] for k in composition._BASES}
    assert ("experiment=mismatch", "mismatch=ft_bias_0.5", "reading=paper") in groups
    assert len(composition._BASES) == 3


def test_a_sweep_of_another_config_directory_is_composed_by_hydra(hydra, monkeypatch):
    """With --config-dir (or --config-path, --config-name) a sweep's jobs are Hydra's own
    compositions: the cache's key holds the package's config files, not the user's."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    monkeypatch.setattr(ConfigLoaderImpl, "load_sweep_config", ConfigLoaderImpl.load_sweep_config)
    monkeypatch.setattr(composition, "_SWEEP_BY_GROUPS", [True])

    def no(*a, **k):
        raise AssertionError("composed by config groups")

    monkeypatch.setattr(composition, "sweep_config", no)
    composition.compose_each_job_once(by_config_groups=False)
    loader = hydra.config_loader
    master = hydra.compose_config(
        "config", ["hydra.sweep.dir=/tmp/sw/z", "hydra.mode=MULTIRUN"], RunMode.MULTIRUN
    )
    job = ["trials=2", "gamma=0.5"]
    first = loader.load_sweep_config(master, job)  # the sweeper's check
    assert loader.load_sweep_config(master, job) is first  # handed to the launcher
    assert first.trials == 2 and first.hydra.overrides.task == job
