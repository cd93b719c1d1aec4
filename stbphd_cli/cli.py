"""The `stbphd` console script: `stbphd <command> [args]`.

Each command is a module of stbphd_cli.commands with SUMMARY and main(argv) -> exit code,
imported only when it runs (so `stbphd --help` does not wait for numpy or Hydra). A new
command is one module there plus one line in COMMANDS.
"""

from __future__ import annotations

import importlib
import os
import sys

from stbphd_cli import __version__, startup, threads
from stbphd_cli.commands import EXIT_USAGE, config_dir, fail  # noqa: F401 (re-exported)

# name -> module of stbphd_cli.commands, in the order --help lists them
COMMANDS = {
    "run": "run",
    "export": "export",
    "report": "report",
    "reproduce": "reproduce",
    "identify": "identify",
    "view": "view",
    "samples": "samples",
    "plot": "plot",
    "warmup": "warmup",
    "track": "track",
}
SUMMARIES = {
    "run": "run trials of a filter on simulated grasps or a recording (Hydra app)",
    "export": "write one trial of a run as a recording, an MCAP or a rerun file",
    "report": "tables (Markdown, CSV), figures and claims from runs",
    "reproduce": "run the experiments of Tables 3-7, then the report",
    "identify": "the held load (mass, CoG, F/T bias) from a recording's static poses",
    "view": "show one trial of a run in the rerun viewer (or write its .rrd)",
    "samples": "write the sample recordings, a bag and a load file into a folder",
    "plot": "figures of runs: error vs time, trajectories, a metric against a key",
    "warmup": "compile the kernels a config will use, ahead of a cluster job or a robot run",
    "track": "replay a recording or bag through the online Tracker (one estimate a step)",
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = [f"  {name:<{width}}  {SUMMARIES.get(name, '')}" for name in COMMANDS]
    return (
        "usage: stbphd <command> [args]   (`stbphd <command> --help` for its options)\n\n"
        "commands:\n" + "\n".join(lines) + "\n\noptions:\n"
        "  --version  print the version and exit\n  -h, --help this message\n"
    )


def command(name: str):
    return importlib.import_module(f"stbphd_cli.commands.{COMMANDS[name]}")


def complete(argv: list[str]) -> int:
    """Shell completion callback: Hydra's script calls `stbphd -sc query=...` with the whole
    line in COMP_LINE. Complete the subcommand, or strip it and let Hydra complete."""
    words = os.environ.get("COMP_LINE", "").split()
    if len(words) <= 1 or (len(words) == 2 and not os.environ.get("COMP_LINE", "").endswith(" ")):
        prefix = words[1] if len(words) == 2 else ""
        print(" ".join(c for c in (*COMMANDS, "--version") if c.startswith(prefix)))
        return 0
    if words[1] not in COMMANDS:
        return 0
    line = os.environ["COMP_LINE"]
    os.environ["COMP_LINE"] = line.replace(f" {words[1]}", "", 1)
    return command("run").main(argv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(), end="")
        return 0 if argv else EXIT_USAGE
    if argv[0] == "--version":
        print(f"stbphd {__version__}")
        return 0
    if argv[0] in ("-sc", "--shell-completion"):
        return complete(argv)
    if argv[0] in COMMANDS:
        threads.blas_starts_single()  # before numpy loads (threads.py)
        startup.pause()  # while the command's modules load (startup.py)
        try:
            try:
                module = command(argv[0])
            finally:
                startup.settled()
            return module.main(argv[1:])
        except OSError as e:  # a full disk, a quota, a read-only or foreign directory
            from stbphd_cli.io import write_failure

            line = write_failure(e)
            if line is None:
                raise
            print(f"stbphd: error: {line}", file=sys.stderr)
            return 1
    return fail(f"unknown command {argv[0]!r}; available: {', '.join(COMMANDS)}")


# threads that may be left at the exit: idle workers of the package's own pools (their
# futures all awaited) -- anything else alive makes entry() exit the usual way
OWN_THREADS = "stbphd-"


def entry() -> None:
    """The console script (and `python -m stbphd_cli`): main(), then out at once. When
    main returns, every file is written, closed and renamed into place; what the
    interpreter's teardown still does is free the loaded modules one object at a time
    (numba's, LLVM's, Hydra's: ~0.2 s, measured in docs/performance.md) -- so, once the
    streams and the log handlers are flushed and the atexit functions have run, os._exit
    skips it. Only when no thread but the package's idle pool workers is alive (another
    thread may still be writing); otherwise, and for an exception, the usual exit."""
    import threading

    code = main()
    main_thread = threading.main_thread()
    others = [t for t in threading.enumerate() if t is not main_thread]
    if any(t.daemon is False and not t.name.startswith(OWN_THREADS) for t in others):
        raise SystemExit(code)
    exit_now(code)


def exit_now(code: int) -> None:
    """Flush what the process has buffered (stdio, logging's handlers, atexit's functions),
    then os._exit(code)."""
    import atexit
    import logging

    logging.shutdown()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more to say
            pass
    os._exit(code)
