"""No code from files or overrides: what `stbphd run` refuses before Hydra acts on it.

Hydra can run code named by data: `--experimental-rerun FILE` unpickles FILE (a pickle
runs whatever it names); a `_target_` (callbacks, launcher, sweeper) is imported and called;
logging's dictConfig calls a handler's `class` and any `()` factory; `hydra.job.env_set`
can point an interpreter or numba at other files. So
- `overrides`: the command line may not set any of these (one line naming the override);
- `composed`: the composed config (the package's conf/ plus any --config-dir, searchpath
  or experiment file) may only name the launchers and sweepers installed as Hydra plugins,
  the package's own callback and launcher, and logging's own handler classes.
A missing launcher extra (`hydra/launcher=joblib` without hydra-joblib-launcher) is said
with the pip command that installs it (`launcher_extra`).
"""

from __future__ import annotations

import importlib.util
import os
from typing import Any

REFUSED_FLAGS = {
    "--experimental-rerun": "it unpickles the file, and a pickle runs whatever code it names",
}
CODE_KEYS = ("hydra.callbacks",)  # every entry names a callable (logging: class, `()`)
ENV_PREFIXES = ("PYTHON", "LD_", "DYLD_", "NUMBA_")  # where interpreters read code from
CALLBACKS = {"stbphd_cli.sweep.SweepReport"}
LAUNCHERS = {"hydra_plugins.stbphd.interleaved_launcher.InterleavedLauncher"}  # the package's own
PLUGIN_PREFIXES = ("hydra._internal.core_plugins.", "hydra_plugins.")
# hydra/launcher=NAME -> (the module its plugin installs, the extra that brings it)
LAUNCHER_EXTRAS = {
    "joblib": ("hydra_plugins.hydra_joblib_launcher", "joblib"),
    "submitit_local": ("hydra_plugins.hydra_submitit_launcher", "slurm"),
    "submitit_slurm": ("hydra_plugins.hydra_submitit_launcher", "slurm"),
    "ray": ("hydra_plugins.hydra_ray_launcher", "ray"),
}


def flags(argv: list[str]) -> str | None:
    """A refused command-line flag of Hydra's, as one line, or None."""
    for a in argv:
        name = a.split("=", 1)[0]
        if name in REFUSED_FLAGS:
            return f"{name}: refused: {REFUSED_FLAGS[name]} (run the overrides instead)"
    return None


def overrides(items: list[str]) -> str | None:
    """An override that would name code to run, as one line, or None."""
    for o in items:
        key = o.lstrip("+~").split("=", 1)[0].strip()
        dotted = key.replace("/", ".")
        parts = dotted.split(".")
        why = None
        if "_target_" in parts or "()" in parts or "class" in parts:
            why = "it names a callable that Hydra or logging would import and call"
        elif any(dotted == k or dotted.startswith(k + ".") for k in CODE_KEYS):
            why = "a callback is code Hydra imports and calls"
        elif dotted.startswith("hydra.job.env_set.") and parts[-1].upper().startswith(ENV_PREFIXES):
            why = "that variable points an interpreter or numba at code"
        if why:
            return (
                f"{o}: refused: {why}; the package's own settings are used (no code is run "
                "from an override)"
            )
    return None


def launcher_extra(items: list[str]) -> str | None:
    """`hydra/launcher=NAME` whose plugin is not installed: the pip command, or None."""
    for o in items:
        key, _, value = o.lstrip("+~").partition("=")
        if key.strip() == "hydra/launcher" and value in LAUNCHER_EXTRAS:
            module, extra = LAUNCHER_EXTRAS[value]
            if not installed(module):
                return (
                    f"hydra/launcher={value}: the launcher is not installed: "
                    f"pip install 'stbphd[{extra}]'"
                )
    return None


def installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def _plugin_class(target: Any, kind: str) -> bool:
    """Whether `target` names an installed Hydra Launcher / Sweeper class (importing the
    plugin's module, as Hydra's plugin discovery does anyway), or the package's own launcher."""
    if kind == "launcher" and target in LAUNCHERS:
        return True
    if not isinstance(target, str) or not target.startswith(PLUGIN_PREFIXES):
        return False
    from hydra.plugins.launcher import Launcher
    from hydra.plugins.sweeper import Sweeper
    from hydra.utils import get_class

    try:
        cls = get_class(target)
    except Exception:  # noqa: BLE001 -- not importable: not a plugin
        return False
    base = Launcher if kind == "launcher" else Sweeper
    return isinstance(cls, type) and issubclass(cls, base)


def _walk(node: Any, path: str):
    if isinstance(node, dict):
        for k, v in node.items():
            p = f"{path}.{k}" if path else str(k)
            yield p, k, v
            yield from _walk(v, p)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _walk(v, f"{path}.{i}")


def composed(cfg) -> str | None:
    """A composed config (with its hydra node) that names code other than the installed
    plugins, the package's callback and logging's handlers, as one line; or None."""
    from omegaconf import OmegaConf

    tree = OmegaConf.to_container(cfg, resolve=False)
    for path, key, value in _walk(tree, ""):
        bad = False
        if key == "_target_":
            if path in ("hydra.launcher._target_", "hydra.sweeper._target_"):
                bad = not _plugin_class(value, path.split(".")[1])
            elif path.startswith("hydra.callbacks."):
                bad = value not in CALLBACKS
            else:
                bad = True
        elif path.startswith(("hydra.job_logging.", "hydra.hydra_logging.")):
            bad = key == "()" or (
                key == "class" and not (isinstance(value, str) and value.startswith("logging."))
            )
        if bad:
            return (
                f"{path}={value}: refused: the config names code to run (only the installed "
                "launchers and sweepers, stbphd's callback and logging's handlers are allowed)"
            )
    return None


def app_config(args, config_path: str, task) -> str | None:
    """`composed` of the config hydra.main will compose for these arguments: its search
    path (the package's conf/ or --config-path, then --config-dir), --config-name, the
    overrides, the hydra node; for a launch with any of those options (a plain run or
    sweep composes the package's config itself). Logging is not configured here."""
    from hydra._internal.hydra import Hydra
    from hydra._internal.utils import (
        create_automatic_config_search_path,
        detect_calling_file_or_module_from_task_function,
    )
    from hydra.core.config_search_path import SearchPathQuery
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    calling_file, calling_module = detect_calling_file_or_module_from_task_function(task)
    search_path = create_automatic_config_search_path(
        calling_file, calling_module, args.config_path or config_path
    )
    if args.config_dir is not None:
        search_path.prepend(
            provider="command-line",
            path=f"file://{os.path.abspath(args.config_dir)}",
            anchor=SearchPathQuery(provider="schema"),
        )
    GlobalHydra.instance().clear()
    try:
        hydra = Hydra.create_main_hydra2(task_name="run", config_search_path=search_path)
        cfg = hydra.compose_config(
            args.config_name or "config",
            list(args.overrides),
            run_mode=RunMode.MULTIRUN if args.multirun else RunMode.RUN,
            with_log_configuration=False,
        )
    finally:
        GlobalHydra.instance().clear()
    return composed(cfg)
