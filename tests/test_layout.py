"""The package's shape stays true: no import cycles (function-level imports count), and no
module imports from a higher layer. Parsed from the sources (ast), not from what Python
happens to have imported.

Layers (docs/architecture in README "Where things live"), data flowing one way
config -> sim -> streams -> filters -> scoring -> Parquet -> report:
- base: units, fields, registry, streams, io, cache, the package root: import no other layer
  (streams may import units; io and cache may import the package root and io);
- filters/*: base (not io or cache) and filters/* only -- never the simulator;
- sim/* and dynamics/*: base and each other (dynamics uses sim.meat, sim.gripper), never
  filters, scoring, recordings or report;
- scoring/*, recordings/*: base and their own package;
- report/*: io, units and report/* only (it reads Parquet files and package data);
- plugins: registry and the plugin modules; everything else (config, trial, run, sweep, cli,
  crosscheck, the Hydra launcher of hydra_plugin/) sits on top.
"""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PKG = ROOT / "stbphd_cli"


def module_name(p: pathlib.Path) -> str:
    name = ".".join(p.relative_to(ROOT).with_suffix("").parts)
    return name[: -len(".__init__")] if name.endswith(".__init__") else name


MODULES = {module_name(p): p for p in PKG.rglob("*.py")}
PLUGINS = "stbphd_cli.hydra_plugin"  # installed as hydra_plugins.stbphd (pyproject.toml)


def imports(name: str) -> set[str]:
    p = MODULES[name]
    pkg = name if p.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(p.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    out = {
        PLUGINS + m[len("hydra_plugins.stbphd") :] if m.startswith("hydra_plugins.stbphd") else m
        for m in out
    }
    return {m for m in out if m in MODULES and m != name}


GRAPH = {n: imports(n) for n in MODULES}
BASE = {
    "stbphd_cli",
    "stbphd_cli.units",
    "stbphd_cli.fields",
    "stbphd_cli.registry",
    "stbphd_cli.streams",
    "stbphd_cli.io",
    "stbphd_cli.cache",
    "stbphd_cli.jit",
    "stbphd_cli.lock",
    "stbphd_cli.threads",
    "stbphd_cli.machine",
    "stbphd_cli.draws",
    "stbphd_cli.resources",
    "stbphd_cli.startup",
}
TOP = {
    "stbphd_cli.identify",
    "stbphd_cli.load_file",  # a load file applied to a composed config (load=PATH)
    "stbphd_cli.results",
    "stbphd_cli.config",
    "stbphd_cli.run",
    "stbphd_cli.sweep",
    "stbphd_cli.cli",
    "stbphd_cli.__main__",
    "stbphd_cli.crosscheck",
    "stbphd_cli.plugins",
    "stbphd_cli.reproduce",
    "stbphd_cli.preflight",  # a run's cost and limits, before it starts
    "stbphd_cli.guard",  # what the command line and the composed config may not do
    "stbphd_cli.rundir",  # what a run may do to its directory
}


def allowed(name: str) -> set[str] | None:
    """The modules `name` may import (None: anything, a top-level module)."""
    sub = lambda prefix: {m for m in MODULES if m.startswith(prefix)}  # noqa: E731
    if name in BASE:
        return {
            "stbphd_cli",
            "stbphd_cli.units",
            "stbphd_cli.io",
            "stbphd_cli.threads",
            "stbphd_cli.machine",
            "stbphd_cli.jit",
        }
    if name.startswith("stbphd_cli.filters"):
        return BASE - {"stbphd_cli.io", "stbphd_cli.cache"} | sub("stbphd_cli.filters")
    if name.startswith("stbphd_cli.sim"):  # the model's pieces: never the backends
        return BASE | sub("stbphd_cli.sim")
    if name.startswith("stbphd_cli.dynamics"):  # backends use sim.meat and sim.gripper
        return BASE | sub("stbphd_cli.sim") | sub("stbphd_cli.dynamics")
    for layer in ("scoring", "recordings"):
        if name.startswith(f"stbphd_cli.{layer}"):
            return BASE | sub(f"stbphd_cli.{layer}")
    if name.startswith("stbphd_cli.report"):
        return {"stbphd_cli.io", "stbphd_cli.units", "stbphd_cli"} | sub("stbphd_cli.report")
    if name.startswith(("stbphd_cli.commands", PLUGINS)):  # the CLI's commands, the launcher
        return None
    if name.startswith("stbphd_cli.online"):  # the Tracker: the pipeline's parts, per update
        below = BASE | {"stbphd_cli.config", "stbphd_cli.plugins", "stbphd_cli.load_file"}
        for layer in ("filters", "sim", "dynamics", "scoring", "recordings", "pipeline", "online"):
            below |= sub(f"stbphd_cli.{layer}")
        return below
    if name.startswith("stbphd_cli.pipeline"):  # the one driver: everything but the top
        below = BASE | {"stbphd_cli.results", "stbphd_cli.config", "stbphd_cli.plugins"}
        for layer in ("filters", "sim", "dynamics", "scoring", "recordings", "pipeline"):
            below |= sub(f"stbphd_cli.{layer}")
        return below
    assert name in TOP, f"{name}: a module outside the documented layers (add it to this test)"
    return None


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_import_from_a_higher_layer(name):
    """Catches e.g. a filter importing the simulator, or the report importing a run."""
    ok = allowed(name)
    if ok is not None:
        assert GRAPH[name] <= ok, f"{name} imports {sorted(GRAPH[name] - ok)}"


def test_the_registry_imports_no_plugin():
    assert GRAPH["stbphd_cli.registry"] == set()


def test_no_import_cycles():
    """Tarjan's strongly connected components of the import graph: none larger than one."""
    index, low, stack, on, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert cycles == []


def package_of(name: str) -> str:
    parts = name.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else name


def test_no_package_imports_a_package_that_imports_it():
    """Between packages (stbphd_cli.sim, .dynamics, .pipeline, ...): no two import each
    other, directly or around a cycle."""
    pkgs: dict[str, set[str]] = {}
    for n, deps in GRAPH.items():
        a = package_of(n)
        pkgs.setdefault(a, set()).update(package_of(d) for d in deps if package_of(d) != a)
    for a, deps in pkgs.items():
        seen, todo = set(), list(deps)
        while todo:
            b = todo.pop()
            assert b != a, f"{a} imports a package that imports it back"
            if b not in seen:
                seen.add(b)
                todo.extend(pkgs.get(b, ()))


def test_modules_stay_under_600_lines():
    big = {n: len(p.read_text().splitlines()) for n, p in MODULES.items()}
    assert {n: c for n, c in big.items() if c > 600} == {}


def test_every_package_ships_in_the_wheel():
    """pyproject.toml lists every package directory (a forgotten one is missing from the
    installed wheel, which the editable install does not show)."""
    text = (ROOT / "pyproject.toml").read_text()
    listed = set(
        re.findall(r'"(stbphd_cli(?:\.\w+)*)"', text.split("packages = [", 1)[1].split("]", 1)[0])
    )
    if '"hydra_plugins.stbphd" = "stbphd_cli/hydra_plugin"' in text:  # shipped by its own name
        listed.add(PLUGINS)
    have = {module_name(p.parent / "__init__.py") for p in PKG.rglob("__init__.py")}
    assert have <= listed, sorted(have - listed)


def test_run_filter_dispatches_on_the_protocol_not_on_hasattr():
    src = (PKG / "filters" / "__init__.py").read_text()
    assert "hasattr(" not in src
