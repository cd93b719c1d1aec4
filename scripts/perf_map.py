"""Profile the compiled kernels with Linux perf: run a job in this process, then write
/tmp/perf-PID.map, the symbol map perf reads for code it finds in no file (numba's kernels are
loaded into anonymous memory, so `perf report` shows them as bare addresses otherwise).

    perf record -F 1999 -o perf.data .venv/bin/python scripts/perf_map.py [overrides]
    perf report -i perf.data --no-children --sort sym -g none

Each kernel is named from its entry point to the next symbol (its wrapper and the helpers
it calls count as it), and so is numba's reference counting (NRT_incref / NRT_decref: the
atomic operations that took two thirds of the STB-PHD kernel's time before jit.inlined and
jit.borrowed, docs/performance.md). Default overrides: trials=10000.
"""

from __future__ import annotations

import gc
import os
import sys
import tempfile
from pathlib import Path

from hydra import compose, initialize_config_dir

from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.run import run_summary

NRT = ("NRT_incref", "NRT_decref", "NRT_MemInfo_call_dtor", "nrt_atomic_add", "nrt_atomic_sub")


def symbols() -> list[tuple[int, str]]:
    """(address, name) of every loaded numba overload's entry point and of NRT's helpers."""
    from numba.core.registry import CPUDispatcher
    from numba.core.runtime import rtsys

    out = []
    for obj in gc.get_objects():
        if not isinstance(obj, CPUDispatcher):
            continue
        name = f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"
        for cres in obj.overloads.values():
            try:
                addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
            except Exception:  # noqa: BLE001 -- an overload without a loaded entry
                continue
            if addr:
                out.append((addr, name))
    for sym in NRT:
        addr = rtsys.library.get_pointer_to_function(sym)
        if addr:
            out.append((addr, f"numba.{sym}"))
    return sorted(set(out))


def write_map(syms: list[tuple[int, str]], path: Path) -> None:
    with open(path, "w") as f:
        for i, (addr, name) in enumerate(syms):
            size = syms[i + 1][0] - addr if i + 1 < len(syms) else 4096
            f.write(f"{addr:x} {min(size, 1 << 20):x} {name}\n")


def main(argv: list[str]) -> int:
    register_configs()
    overrides = ["progress=false", *(argv or ["trials=10000"])]
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    with tempfile.TemporaryDirectory() as out:
        run_summary(cfg, Path(out))
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    syms = symbols()
    write_map(syms, path)
    print(f"{path}: {len(syms)} symbols", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
