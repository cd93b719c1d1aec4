"""One writer per run directory: a lock file `.stbphd.lock` holding the writer's pid, host
and process start time, created with O_EXCL.

A second process that finds the lock held by a live process refuses (a single run: one
line, exit 2; a sweep job: skipped, so two identical sweeps never run a job twice). A lock
whose process is gone (killed with -9: no chance to remove it) is stale and taken over,
so kill -9 resumes keep working. The start time guards against a recycled pid; a lock
without one (an older version's) is stale when its pid's process started after the lock
was written. A lock written on another host is trusted as held (its pid cannot be checked
from here): the refusal names its host, pid and start, and how to release it by hand.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

NAME = ".stbphd.lock"


class Busy(RuntimeError):
    """The directory is being written by another live process (the message names it)."""


class Unusable(RuntimeError):
    """The path cannot be a run directory (a file, under a file, not writable)."""


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (/proc/PID/stat field 22), or
    None where /proc is not available."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _boot_time() -> float | None:
    try:
        for line in Path("/proc/stat").read_text().splitlines():
            if line.startswith("btime "):
                return float(line.split()[1])
    except OSError:
        pass
    return None


def _started_at(pid: int) -> float | None:
    """The process's start as a Unix time (boot time + its start ticks), or None."""
    ticks, boot = _start_time(pid), _boot_time()
    if ticks is None or boot is None:
        return None
    return boot + int(ticks) / os.sysconf("SC_CLK_TCK")


def _alive(info: dict, written: float | None = None) -> bool:
    """Whether the lock's process still runs: on this host, its pid alive with the start
    time the lock recorded (without one: started before the lock was `written`)."""
    if info.get("host") != socket.gethostname():
        return True
    pid = int(info.get("pid", -1))
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    start = _start_time(pid)
    if start is None:
        return True
    if info.get("start") is not None:
        return info["start"] == start
    began = _started_at(pid)  # no start time in the lock: compare with its file's time
    return written is None or began is None or began <= written + 1.0


def holder(directory: Path) -> dict | None:
    """The live holder of the directory's lock (its lock file's contents), or None."""
    path = Path(directory) / NAME
    try:
        info = json.loads(path.read_text())
        written = path.stat().st_mtime
    except (OSError, ValueError):
        return None
    if not isinstance(info, dict):
        return None
    return info if _alive(info, written) else None


def busy_message(directory: Path, path: Path, info: dict) -> str:
    """Whose lock it is (pid, host, since when) and how to release it."""
    host = info.get("host")
    here = host == socket.gethostname()
    check = f"`ps -p {info.get('pid')}`" if here else f"on {host}"
    return (
        f"{directory}: in use by pid {info.get('pid')} on {host} (since "
        f"{info.get('since', 'an unknown time')}); wait for it, or give another "
        f"hydra.run.dir; if that process is gone ({check}), remove {path}"
    )


class DirLock:
    """`with DirLock(d):` holds d's lock (creating d); raises Busy if a live process holds
    it. Re-entrant within one process (a lock this pid holds is kept, not released)."""

    def __init__(self, directory: Path | str) -> None:
        self.dir = Path(directory)
        self.path = self.dir / NAME
        self.owned = False

    def acquire(self) -> "DirLock":
        me = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "start": _start_time(os.getpid()),
            "since": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:  # a file there, or under a file, or no permission
            raise Unusable(
                f"hydra.run.dir={self.dir}: cannot be a run directory ({e.strerror})"
            ) from None
        if not os.access(self.dir, os.W_OK | os.X_OK):
            raise Unusable(f"hydra.run.dir={self.dir}: cannot be a run directory (not writable)")
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                info = holder(self.dir)
                if info is None:  # stale (or unreadable): take it over
                    self.path.unlink(missing_ok=True)
                    continue
                if info.get("pid") == me["pid"] and info.get("host") == me["host"]:
                    return self  # ours already
                raise Busy(busy_message(self.dir, self.path, info)) from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self.owned = True
            return self
        raise Busy(f"{self.dir}: could not take its lock {self.path}")

    def release(self) -> None:
        if self.owned:
            self.path.unlink(missing_ok=True)
            self.owned = False

    def __enter__(self) -> "DirLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
