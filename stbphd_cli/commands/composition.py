"""Hydra's composition of `stbphd run`'s configs, made cheaper without changing its result.

A single run composes its config once (commands/run.py: run_once); composing it takes
~0.19 s of the ~2 s a run spends before its first trial (docs/performance.md), always with
the same result for the same inputs. So `composed` keeps each composition in the private
cache: the first run of a set of overrides composes it with Hydra and pickles it, a later
run with the same inputs loads it (~4 ms). The inputs, all in the key:

- the bytes of every file of the config directory and of the package's sources (the
  structured schemas the package registers live there), the package's version;
- the versions of hydra-core and omegaconf, and the plugins Hydra can find (the files of
  every `hydra_plugins` directory on the path, by name, size and modification time);
- the config directory, the working directory (hydra.runtime.cwd) and the overrides.

A composition is unresolved (`${now:...}`, `${oc.env:...}` are resolved by the run, as
before). The entries live in NUMBA_CACHE_DIR/compose: a directory checked to be private
like numba's own pickles there (stbphd_cli/__init__.py: unsafe_cache_dir); one that cannot
be read or written is skipped, an entry that does not load is composed again.
STBPHD_COMPOSE_CACHE=0 turns the cache off.

For a sweep, Hydra composes every job, each from the same YAML files; the three patches
below (installed for -m by commands/run.py) share that work across the jobs of a process.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import re
import tempfile
from pathlib import Path

CACHE_ENV = "STBPHD_COMPOSE_CACHE"
KEEP = 256  # entries kept; past that, the older half is removed


def composed(hydra, overrides: list[str]):
    """The run's config: Hydra.compose_config("config", overrides + hydra.mode=RUN) for a
    single run, with its logging configured, as run_once composed it -- from the cache when
    these inputs were composed before. A run directory given as the only Hydra override
    (`hydra.run.dir=PATH`, a plain path) is left out of the key and set into the cached
    composition as Hydra's override sets it (with_run_dir), so that runs differing only in
    their directory share one entry."""
    from hydra.core.utils import configure_log
    from hydra.types import RunMode

    rest, run_dir = split_run_dir(overrides)
    path = _entry(rest)
    cfg = _load(path) if path is not None else None
    if cfg is None or cfg.hydra.verbose or cfg.hydra.job.env_copy:  # (env_copy: reads env)
        cfg = hydra.compose_config(
            "config",
            [*rest, "hydra.mode=RUN"],  # as hydra.main adds it
            run_mode=RunMode.RUN,
            with_log_configuration=True,
        )
        if path is not None:
            _save(path, cfg)
    else:  # what with_log_configuration does
        configure_log(cfg.hydra.hydra_logging, cfg.hydra.verbose)
    return with_run_dir(cfg, run_dir) if run_dir is not None else cfg


# a run directory the cache can set itself: a path Hydra's override grammar reads as that very
# string (no quoting, interpolation, escapes, lists, spaces; a "/" so never a number or bool)
PLAIN_PATH = re.compile(r"[A-Za-z0-9_.+@%/-]*/[A-Za-z0-9_.+@%/-]*")
RUN_DIR = "hydra.run.dir="


def split_run_dir(overrides: list[str]) -> tuple[list[str], str | None]:
    """(the other overrides, the run directory) when `hydra.run.dir=PATH` (PLAIN_PATH) is
    the only Hydra override; else (overrides, None)."""
    hydra_ones = [o for o in overrides if o.lstrip("+~").startswith("hydra.")]
    if len(hydra_ones) != 1 or not hydra_ones[0].startswith(RUN_DIR):
        return list(overrides), None
    value = hydra_ones[0][len(RUN_DIR) :]
    if not PLAIN_PATH.fullmatch(value):
        return list(overrides), None
    return [o for o in overrides if o is not hydra_ones[0]], value


def with_run_dir(cfg, run_dir: str):
    """cfg as Hydra composes it with `hydra.run.dir=run_dir` first among its Hydra
    overrides (ConfigLoaderImpl._load_configuration_impl: the value set, the override's
    text listed in hydra.overrides.hydra); tested against Hydra's own composition."""
    from omegaconf import open_dict

    with open_dict(cfg.hydra):
        cfg.hydra.run.dir = run_dir
        cfg.hydra.overrides.hydra.insert(0, RUN_DIR + run_dir)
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


def _files(root: str):
    """(relative path, bytes) of the files under root (config and sources: .yaml, .py), in
    a fixed order."""
    out = []
    for base, dirs, names in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for n in sorted(names):
            if n.endswith((".yaml", ".yml", ".py")):
                p = os.path.join(base, n)
                with open(p, "rb") as f:
                    out.append((os.path.relpath(p, root), f.read()))
    return out


def _plugin_files() -> list[str]:
    """Name, size and modification time of what the hydra_plugins directories hold (what
    Hydra's plugin discovery would import)."""
    try:
        import hydra_plugins
    except ImportError:
        return []
    out = []
    for d in sorted(hydra_plugins.__path__):
        for base, dirs, names in os.walk(d):
            dirs[:] = sorted(x for x in dirs if x != "__pycache__")
            for n in sorted(names):
                p = os.path.join(base, n)
                st = os.stat(p)
                out.append(f"{os.path.relpath(p, d)}:{st.st_size}:{st.st_mtime_ns}")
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


def _save(path: Path, cfg) -> None:
    """Write-then-rename (a reader sees no entry or the whole of it); the older half of the
    entries removed past KEEP. A cache that cannot be written is left alone."""
    try:
        path.parent.mkdir(mode=0o700, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump(cfg, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        entries = sorted(path.parent.glob("*.pkl"), key=lambda p: p.stat().st_mtime_ns)
        for old in entries[: len(entries) - KEEP // 2] if len(entries) > KEEP else []:
            old.unlink(missing_ok=True)
    except (OSError, pickle.PicklingError, TypeError):  # not cached: composed next time
        pass


def compose_each_job_once() -> None:
    """Hydra's sweeper composes every job to check the batch (Sweeper.validate_batch_is_legal)
    and the basic launcher composes it again to run it, ~0.15 s each: keep the first
    composition of a (master config, overrides) pair and hand it to the second call, with
    the master's resolver cache as Hydra copies it. The same config either way (a
    composition is a function of its overrides); not a copy, since the check discards its
    result unread; the second use frees it."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from omegaconf import OmegaConf

    original = ConfigLoaderImpl.load_sweep_config
    if getattr(original, "shared", False):
        return
    kept: dict = {}

    def load_sweep_config(self, master_config, sweep_overrides):
        key = (id(master_config), tuple(sweep_overrides))
        cfg = kept.pop(key, None)
        if cfg is None:
            cfg = original(self, master_config, sweep_overrides)
            kept[key] = cfg
            return cfg
        OmegaConf.copy_cache(from_config=master_config, to_config=cfg)
        return cfg

    load_sweep_config.shared = True
    ConfigLoaderImpl.load_sweep_config = load_sweep_config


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
