"""stbphd: centre-of-gravity trajectory prediction for grasped soft meat cuts."""

import hashlib
import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

try:
    __version__ = version("stbphd")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"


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
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "stbphd" / "numba"
    return str(base / h.hexdigest()[:16])


# MKL (PARDISO, the `fem` extra) reproducible run to run: without it the threaded
# factorisation's results differ in the last bits between processes (measured 5e-15 m).
os.environ.setdefault("MKL_CBWR", "AUTO,STRICT")

# Set before numba is first imported (it reads the variable once); a user's own setting wins.
if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    try:  # private: numba's index files are pickles
        os.makedirs(os.environ["NUMBA_CACHE_DIR"], mode=0o700, exist_ok=True)
        os.chmod(os.environ["NUMBA_CACHE_DIR"], 0o700)
    except OSError:
        pass


def __getattr__(name: str):
    """`from stbphd_cli import Tracker, Estimate`: the online API (docs/online.md), imported
    on first use so that `import stbphd_cli.cli` (and `stbphd --help`) does not load numpy,
    numba or the filters."""
    if name in ("Tracker", "Estimate"):
        import importlib

        return getattr(importlib.import_module("stbphd_cli.online"), name)
    raise AttributeError(f"module 'stbphd_cli' has no attribute {name!r}")
