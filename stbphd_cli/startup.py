"""The console script's start-up: Python's cyclic garbage collector paused while a command's
modules load, then what they made frozen out of its reach.

Loading numba, Hydra, pandas and the kernels' modules makes ~120,000 container objects that
live as long as the process. With the collector on, its full passes walk all of them again
and again: during the imports, then during composition and the warm-up (measured on this
2-core machine: `stbphd run trials=1` 2.6 s with it, 2.1 s without; the imports alone 1.19 s
and 1.02 s). So cli.main pauses it before importing the command, and resumes it once the
command's module (which imports what the command needs) is loaded: settled() freezes what
exists (gc.freeze: kept, never walked again; the ~1,500 unreachable objects the imports leave
are kept too, a few hundred kB) and collection goes on as usual for what the work creates.
"""

from __future__ import annotations

import gc


def pause() -> None:
    """Pause the cyclic collector (reference counting still frees what is not a cycle)."""
    gc.disable()


def settled() -> None:
    """Start-up is over: freeze what exists and resume collecting (a no-op if not paused)."""
    if not gc.isenabled():
        gc.freeze()
        gc.enable()
