"""Hydra's composition of `stbphd run`'s configs, made cheaper without changing its result.

A single run composes its config once (commands/run.py: run_once), a sweep each of its jobs;
composing one takes ~0.2 s, always with the same result for the same inputs. So
`by_groups` keeps compositions in the private cache and in the process: the first run (or
job) of a choice of config groups composes it with Hydra and pickles it, a later one with
the same inputs loads it (~2-4 ms) and sets its values into it as Hydra does (tested
against Hydra's composition). The inputs, all in the key:

- the bytes of every file of the config directory and of the package's sources (the
  structured schemas the package registers live there), the package's version;
- the versions of hydra-core and omegaconf, and the plugins Hydra can find (the files of
  every `hydra_plugins` directory on the path, by name, size and modification time);
- the config directory, the working directory (hydra.runtime.cwd) and the overrides that
  choose config groups (`filter=lmb`, `experiment=table4`; the values are set after).

A composition is unresolved (`${now:...}`, `${oc.env:...}` are resolved by the run, as
before). The entries live in NUMBA_CACHE_DIR/compose: a directory checked to be private
like numba's own pickles there (stbphd_cli/__init__.py: unsafe_cache_dir); one that cannot
be read or written is skipped, an entry that does not load is composed again.
STBPHD_COMPOSE_CACHE=0 turns the cache off (on disk and in the process).

For a sweep, Hydra composes every job, each from the same YAML files; the three patches
below (installed for -m by commands/run.py) share that work across the jobs of a process:
a job's composition by its config groups (compose_each_job_once), and, for what is still
composed, each YAML file parsed once and the config repository copied shallowly.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from pathlib import Path

CACHE_ENV = "STBPHD_COMPOSE_CACHE"
KEEP = 256  # entries kept; past that, the older half is removed


def composed(hydra, overrides: list[str]):
    """The run's config: Hydra.compose_config("config", overrides + hydra.mode=RUN) for a
    single run, with its logging configured, as run_once composed it -- from the cache when
    its config groups were composed before (by_groups). Anything unusual -- verbose
    logging, hydra.job.env_copy, a value Hydra would refuse -- is composed by Hydra itself,
    whose message a refusal then is."""
    from hydra.core.utils import configure_log
    from hydra.types import RunMode

    def compose(groups):
        return hydra.compose_config("config", groups, RunMode.RUN)

    line = [*overrides, "hydra.mode=RUN"]  # as hydra.main adds it
    cfg = by_groups(hydra.config_loader.repository, line, compose, "config")
    if cfg is None or cfg.hydra.verbose:
        return hydra.compose_config(
            "config", line, run_mode=RunMode.RUN, with_log_configuration=True
        )
    configure_log(cfg.hydra.hydra_logging, cfg.hydra.verbose)  # as with_log_configuration
    return cfg


# The compositions of this process by (config name, working directory, config directory, group
# overrides), pickled, so that each use gets its own copy (~2 ms to load against ~0.2 s to
# compose). The files they come from do not change while a run or a sweep goes on.
_BASES: dict = {}


def by_groups(repository, overrides: list[str], compose, name: str):
    """compose(overrides) (Hydra's composition of the config `name` in RUN mode,
    `repository` its config repository), composed once per process and kept in the cache
    for each choice of config groups: a single run, a sweep's jobs and the preflight's
    share them. The key holds the overrides that choose config groups (and any Hydra cannot
    take as a plain value), `name` and the inputs of inputs_digest; the values (`trials=10000`,
    `hydra.run.dir=...`, `gamma=0.7`) are applied to the composition of the groups as
    Hydra applies them (with_values), so that runs or jobs differing only in values share
    one entry. None when Hydra should compose it itself: an override it refuses, a value it
    would refuse, hydra.job.env_copy (read from the environment at each composition)."""
    from omegaconf import OmegaConf

    from stbphd_cli.resources import config_dir

    parsed = None if os.environ.get(CACHE_ENV, "1") == "0" else _parsed(overrides)
    if parsed is None:
        return None
    is_value = [_is_value(repository, o) for o in parsed]
    values = [o for o, v in zip(parsed, is_value, strict=True) if v]
    groups = [o.input_line for o, v in zip(parsed, is_value, strict=True) if not v]
    key = (name, os.getcwd(), config_dir(), tuple(groups))
    blob = _BASES.get(key)
    if blob is None:
        path = _entry([f"\0{name}", *groups])
        base = None if path is None else _load(path)
        fresh = base is None
        if fresh:
            base = compose(groups)
        # resolutions cached in a composition (`${now:...}`, `${stbphd.unique:}` of the run
        # directory) belong to the run that made it: neither kept nor reused
        OmegaConf.clear_cache(base)
        try:
            blob = _BASES[key] = pickle.dumps(base, protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, TypeError, AttributeError):  # not kept: Hydra composes
            return None
        if fresh and path is not None:
            _save(path, blob)
    cfg = with_values(pickle.loads(blob), values, parsed)
    if cfg is None or cfg.hydra.job.env_copy:
        return None
    return cfg


# value overrides of these would be overwritten or ignored by Hydra's composition: composed
HYDRA_OWN = (
    "hydra.runtime",
    "hydra.overrides",
    "hydra.job.override_dirname",
    "hydra.job.config_name",
)


def _parsed(overrides: list[str]):
    """The overrides parsed by Hydra's own parser (None if it refuses them: Hydra's
    composition then says why)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        return OverridesParser.create().parse_overrides(list(overrides))
    except Exception:  # noqa: BLE001 -- Hydra's composition gives the message
        return None


def _is_value(repository, o) -> bool:
    """Whether Hydra takes override `o` as a value set into the composed config (not a
    config group choice: defaults_list.Overrides' rule), and one this cache may set."""
    key = o.key_or_group
    if o.is_sweep_override() or o.package is not None or isinstance(o.value(), (dict, list)):
        return False
    if key.startswith(HYDRA_OWN) or "/" in key:
        return False
    return not repository.group_exists(key)


def with_values(cfg, values, parsed):
    """cfg (the composition of the config groups with hydra.mode=RUN, changed in place)
    with the value overrides `values` applied as ConfigLoaderImpl._load_configuration_impl
    applies them (its own _apply_overrides_to_config), the override lists and
    override_dirname as it writes them from all the overrides `parsed`; None if a value is
    refused (Hydra's composition then says why). Tested against Hydra's composition of the
    same overrides."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl, get_overrides_dirname
    from omegaconf import open_dict

    try:
        ConfigLoaderImpl._apply_overrides_to_config(values, cfg)
    except Exception:  # noqa: BLE001 -- refused: Hydra's composition gives the message
        return None
    app = [o for o in parsed if not o.is_hydra_override()]
    with open_dict(cfg.hydra):
        cfg.hydra.overrides.hydra = [o.input_line for o in parsed if o.is_hydra_override()]
        cfg.hydra.overrides.task = [o.input_line for o in app]
        dirname = cfg.hydra.job.config.override_dirname
        cfg.hydra.job.override_dirname = get_overrides_dirname(
            overrides=app,
            kv_sep=dirname.kv_sep,
            item_sep=dirname.item_sep,
            exclude_keys=dirname.exclude_keys,
        )
    return cfg


def inputs_digest(overrides: list[str]) -> str:
    """The digest of everything a single run's composition depends on (the module's
    docstring lists it)."""
    import hydra
    import omegaconf

    from stbphd_cli import __version__
    from stbphd_cli.resources import config_dir

    h = hashlib.sha256()
    conf = config_dir()
    for part in (
        __version__,
        hydra.__version__,
        omegaconf.__version__,
        conf,
        os.getcwd(),
        *_plugin_files(),
        "\0overrides",
        *overrides,
    ):
        h.update(str(part).encode() + b"\0")
    for root in (conf, str(Path(__file__).parents[1])):
        for name, data in _files(root):
            h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return h.hexdigest()[:32]


def _walk(root: str):
    """(path, path relative to root) of every file under root, __pycache__ aside, in a
    fixed order."""
    for base, dirs, names in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for n in sorted(names):
            p = os.path.join(base, n)
            yield p, os.path.relpath(p, root)


def _files(root: str):
    """(relative path, bytes) of the config and source files (.yaml, .py) under root."""
    for p, rel in _walk(root):
        if p.endswith((".yaml", ".yml", ".py")):
            with open(p, "rb") as f:
                yield rel, f.read()


def _plugin_files() -> list[str]:
    """Name, size and modification time of what the hydra_plugins directories hold (what
    Hydra's plugin discovery would import)."""
    try:
        import hydra_plugins
    except ImportError:
        return []
    out = []
    for d in sorted(hydra_plugins.__path__):
        for p, rel in _walk(d):
            st = os.stat(p)
            out.append(f"{rel}:{st.st_size}:{st.st_mtime_ns}")
    return out


def _entry(overrides: list[str]) -> Path | None:
    """The cache entry of these overrides, or None when there is no cache to use."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if os.environ.get(CACHE_ENV, "1") == "0" or not cache:
        return None
    try:
        return Path(cache) / "compose" / f"{inputs_digest(overrides)}.pkl"
    except OSError:  # a source that cannot be read: compose
        return None


def _load(path: Path):
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    except FileNotFoundError:
        return None
    except Exception:  # noqa: BLE001 -- a truncated or stale entry: compose it again
        return None


def _save(path: Path, blob: bytes) -> None:
    """Write a pickled composition, then rename (a reader sees no entry or the whole of it);
    the older half of the entries removed past KEEP. A cache that cannot be written is left
    alone."""
    try:
        path.parent.mkdir(mode=0o700, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(blob)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        entries = sorted(path.parent.glob("*.pkl"), key=lambda p: p.stat().st_mtime_ns)
        for old in entries[: len(entries) - KEEP // 2] if len(entries) > KEEP else []:
            old.unlink(missing_ok=True)
    except OSError:  # not cached: composed next time
        pass


# whether a sweep's jobs are composed by their config groups (compose_each_job_once)
_SWEEP_BY_GROUPS = [True]


def compose_each_job_once(by_config_groups: bool = True) -> None:
    """Hydra composes every job of a sweep from scratch, twice (~0.2 s each): the sweeper to
    check the batch (Sweeper.validate_batch_is_legal), the launcher to run it. Here a job's
    config groups are composed once per process (by_groups: `experiment=mismatch
    mismatch=ft_bias_0.5 reading=paper` once for its three gamma values) -- for the
    package's own configs only (by_config_groups: the cache's key holds the package's
    config files, not those of a --config-dir) -- and the first
    composition of a (master config, overrides) pair is handed to the second call, with
    the master's resolver cache as Hydra copies it: the same config either way (a
    composition is a function of its overrides; tested against Hydra's load_sweep_config);
    not a copy, since the check discards its result unread; the second use frees it."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from omegaconf import OmegaConf

    _SWEEP_BY_GROUPS[0] = by_config_groups
    original = ConfigLoaderImpl.load_sweep_config
    if getattr(original, "shared", False):
        return
    kept: dict = {}

    def load_sweep_config(self, master_config, sweep_overrides):
        key = (id(master_config), tuple(sweep_overrides))
        cfg = kept.pop(key, None)
        if cfg is None:
            cfg = (
                sweep_config(self, master_config, sweep_overrides) if _SWEEP_BY_GROUPS[0] else None
            )
            if cfg is None:  # Hydra's own composition (and message; it copies the cache)
                cfg = kept[key] = original(self, master_config, sweep_overrides)
                return cfg
            kept[key] = cfg
        OmegaConf.copy_cache(from_config=master_config, to_config=cfg)
        return cfg

    load_sweep_config.shared = True
    ConfigLoaderImpl.load_sweep_config = load_sweep_config


def compose_job(overrides: list[str], return_hydra_config: bool = False):
    """hydra.compose("config", overrides, return_hydra_config): a job's config as the
    preflight composes it, by config groups (by_groups): what the sweep's jobs reuse."""
    from hydra import compose
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode
    from omegaconf import open_dict

    hydra = GlobalHydra.instance().hydra

    def groups_composed(groups):
        return hydra.compose_config("config", groups, RunMode.RUN, from_shell=False)

    cfg = by_groups(hydra.config_loader.repository, overrides, groups_composed, "config")
    if cfg is None:
        return compose("config", overrides=overrides, return_hydra_config=return_hydra_config)
    if not return_hydra_config:
        with open_dict(cfg):
            del cfg["hydra"]
    return cfg


def sweep_config(loader, master_config, sweep_overrides: list[str]):
    """ConfigLoaderImpl.load_sweep_config's composition (the master's hydra overrides, then
    the job's, in RUN mode) by config groups (by_groups), before the master's resolver
    cache is copied into it; None where Hydra should compose it."""
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    name = master_config.hydra.job.config_name
    overrides = [*OmegaConf.to_container(master_config.hydra.overrides.hydra), *sweep_overrides]

    def compose(groups):
        return loader.load_configuration(config_name=name, overrides=groups, run_mode=RunMode.RUN)

    return by_groups(loader.repository, overrides, compose, name)


def copy_sources_shallowly() -> None:
    """Every composition wraps the config repository in a CachingConfigRepository, which
    deep-copies it (its sources, the config store's structured configs with them: ~7 % of a
    composition) only so that re-initialising its search path cannot touch the original;
    but ConfigRepository.initialize_sources rebinds its `sources` to a new list of new
    sources, so a shallow copy keeps the original as untouched (hydra-core 1.3)."""
    import copy

    from hydra._internal.config_repository import CachingConfigRepository

    if getattr(CachingConfigRepository.__init__, "shared", False):
        return

    def __init__(self, delegate) -> None:
        self.delegate = copy.copy(delegate)
        self.cache = {}

    __init__.shared = True
    CachingConfigRepository.__init__ = __init__


def parse_each_yaml_once() -> None:
    """Hydra composes every job of a sweep from the same YAML files and parses each of them
    again for every job (PyYAML in Python: ~35 % of a composition). Keep each file's parsed
    content, keyed by its text, and build the config from a copy of it as OmegaConf.load
    does after parsing (omegaconf 2.3): the same config, since parsing is a function of the
    text. A file that does not parse is handed to OmegaConf.load itself, whose error names
    the file."""
    import copy
    import io

    import yaml
    from omegaconf import OmegaConf
    from omegaconf._utils import get_yaml_loader

    original = OmegaConf.load
    if getattr(original, "shared", False):
        return
    parsed: dict = {}

    def load(file_):
        if isinstance(file_, (str, os.PathLike)):
            with io.open(os.path.abspath(file_), encoding="utf-8") as f:
                text = f.read()
        elif hasattr(file_, "read") and hasattr(file_, "seek"):
            text = file_.read()
            file_.seek(0)
        else:
            return original(file_)
        if text not in parsed:
            try:
                parsed[text] = yaml.load(text, Loader=get_yaml_loader())
            except yaml.YAMLError:
                return original(file_)
        obj = parsed[text]
        if obj is not None and not isinstance(obj, (list, dict, str)):
            return original(file_)
        return OmegaConf.create() if obj is None else OmegaConf.create(copy.deepcopy(obj))

    load.shared = True
    OmegaConf.load = load
