"""A process-safe on-disk cache of named numpy arrays (for expensive set-ups such as
factorisations and reduced bases): entries are keyed by a hash of their inputs, written to a
temporary file and renamed into place under a file lock (filelock), and carry a checksum of
their content, so a truncated or corrupt entry is detected and rebuilt, never loaded. The
checksum detects corruption, not tampering: anyone who can write the cache directory can
write an entry with a matching checksum (keep `dynamics.cache_dir` private).

    arrays = cached(cache_dir, {"what": "modes", "n": 31, "E": 3e6}, build)
"""

from __future__ import annotations

import hashlib
import json
import logging
import zipfile
from pathlib import Path
from typing import Callable

import numpy as np
from filelock import FileLock

from stbphd_cli.io import atomic_write

log = logging.getLogger("stbphd")
CHECKSUM = "__sha256__"


def entry_path(cache_dir: Path, key: dict) -> Path:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:24]
    return Path(cache_dir) / f"{digest}.npz"


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def load_entry(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays of a valid entry, or None if it is missing, truncated or corrupt."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        return None
    stored = arrays.pop(CHECKSUM, None)
    if stored is None or str(stored) != _checksum(arrays):
        return None
    return arrays


def save_entry(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write-then-rename: readers see the old entry or the complete new one."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays, **{CHECKSUM: np.array(_checksum(arrays))})

    atomic_write(path, write)


def cached(
    cache_dir: Path, key: dict, build: Callable[[], dict[str, np.ndarray]]
) -> dict[str, np.ndarray]:
    """The entry for `key`, built (once, whoever asks concurrently) if missing or invalid."""
    path = entry_path(cache_dir, key)
    arrays = load_entry(path)
    if arrays is not None:
        return arrays
    path.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(path) + ".lock"):
        arrays = load_entry(path)  # another process may have built it while we waited
        if arrays is None:
            if path.exists():
                log.warning("cache entry %s is corrupt or truncated: rebuilding", path)
            arrays = build()
            save_entry(path, arrays)
    return arrays
