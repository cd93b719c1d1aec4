"""The console script's start-up: Python's cyclic garbage collector paused while a command's
modules load, then what they made frozen out of its reach.

Loading numba, Hydra, pandas and the kernels' modules makes ~120,000 container objects that
live as long as the process. With the collector on, its full passes walk all of them again
and again: during the imports, then during composition and the warm-up (measured on this
2-core machine, fresh processes in turns, medians of 8: `stbphd run trials=1` 2.86 s with
it, 2.46 s without; the imports alone 1.19 s and 1.02 s: docs/performance.md). So
cli.main pauses it before importing the command, and resumes it once the command's module
(which imports what the command needs) is loaded: settled() freezes what exists (gc.freeze:
kept, never walked again; the ~1,500 unreachable objects the imports leave are kept too, a
few hundred kB) and collection goes on as usual for what the work creates.
"""

from __future__ import annotations

import gc

# pause() turned the collector off (a caller's own gc.disable() is left alone)
_paused = False
# a start-up has been frozen in this process: once, since a later command in the same process
# (an in-process caller's, a test's) finds its modules loaded, and freezing again would keep
# for good whatever cyclic garbage was pending at that moment
_frozen = False


def pause() -> None:
    """Pause the cyclic collector (reference counting still frees what is not a cycle), the
    first time in a process only."""
    global _paused
    if not _frozen and gc.isenabled():
        gc.disable()
        _paused = True


def settled() -> None:
    """Start-up is over: freeze what exists and resume collecting (a no-op unless paused)."""
    global _paused, _frozen
    if _paused:
        gc.freeze()
        gc.enable()
        _paused, _frozen = False, True
