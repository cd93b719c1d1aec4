"""stbphd: centre-of-gravity trajectory prediction for grasped soft meat cuts."""

import hashlib
import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

try:
    __version__ = version("stbphd")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"


def cache_home() -> Path:
    """The user's cache of stbphd: $XDG_CACHE_HOME/stbphd (default ~/.cache/stbphd)."""
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "stbphd"


def _numba_cache_dir() -> str:
    """numba's on-disk cache, one directory per state of the package's compiled sources.
    numba re-checks only the file a cached function lives in, so a kernel whose callee in
    another file changed (gm_phd.py calling gaussian.py) would otherwise run stale code."""
    src = Path(__file__).parent
    h = hashlib.sha256()
    for f in sorted(src.rglob("*.py")):
        text = f.read_bytes()
        if b"njit" in text:
            h.update(f.relative_to(src).as_posix().encode() + b"\0" + text)
    base = cache_home() / "numba"
    return str(base / h.hexdigest()[:16])


# MKL (PARDISO, the `fem` extra) reproducible run to run: without it the threaded
# factorisation's results differ in the last bits between processes (measured 5e-15 m).
os.environ.setdefault("MKL_CBWR", "AUTO,STRICT")


def unsafe_cache_dir(path: str) -> str | None:
    """Why `path` may not hold numba's cache, or None. numba's index files are pickles it
    loads on every run: whoever can write the directory (or replace it, through a parent)
    runs code in every run. So the directory must belong to this user and be writable by
    no one else, and each directory above it belong to this user or root and be writable
    by no one else (or be sticky, as /tmp is: others cannot rename what is not theirs)."""
    import stat

    uid = os.getuid() if hasattr(os, "getuid") else None
    if uid is None:  # no POSIX ownership (Windows): nothing to check
        return None
    p = Path(os.path.realpath(path))
    try:
        st = p.stat()
    except OSError as e:
        return f"{p}: {e.strerror}"
    if st.st_uid != uid:
        return f"{p} belongs to uid {st.st_uid}, not to you (uid {uid})"
    if st.st_mode & 0o022:
        return f"{p} is writable by others (mode {stat.S_IMODE(st.st_mode):o})"
    for q in p.parents:
        try:
            st = q.stat()
        except OSError as e:
            return f"{q}: {e.strerror}"
        if st.st_uid not in (uid, 0):
            return f"{q} (above it) belongs to uid {st.st_uid}"
        if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
            return f"{q} (above it) is writable by others (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def _private_cache() -> None:
    """NUMBA_CACHE_DIR: the package's directory (_numba_cache_dir), or the user's own
    setting, created private (0700); if it is not safe (unsafe_cache_dir), a fresh private
    temporary directory for this process instead (compiled again next time), said once on
    stderr. Set before numba is first imported (it reads the variable once)."""
    import atexit
    import shutil
    import sys
    import tempfile

    path = os.environ.get("NUMBA_CACHE_DIR") or _numba_cache_dir()
    try:
        if not os.path.isdir(path):
            os.makedirs(path, mode=0o700, exist_ok=True)
            os.chmod(path, 0o700)
    except OSError:
        pass
    why = unsafe_cache_dir(path)
    if why is None:
        os.environ["NUMBA_CACHE_DIR"] = path
        return
    tmp = tempfile.mkdtemp(prefix="stbphd-numba-")  # 0700, this process's own
    atexit.register(shutil.rmtree, tmp, True)
    os.environ["NUMBA_CACHE_DIR"] = tmp
    print(
        f"stbphd: warning: numba's cache not used ({why}): compiling into a private "
        f"temporary directory (chmod go-w it, or set NUMBA_CACHE_DIR to a private one)",
        file=sys.stderr,
    )


_private_cache()


def __getattr__(name: str):
    """`from stbphd_cli import Tracker, Estimate`: the online API (docs/online.md), imported
    on first use so that `import stbphd_cli.cli` (and `stbphd --help`) does not load numpy,
    numba or the filters."""
    if name in ("Tracker", "Estimate"):
        import importlib

        return getattr(importlib.import_module("stbphd_cli.online"), name)
    raise AttributeError(f"module 'stbphd_cli' has no attribute {name!r}")
