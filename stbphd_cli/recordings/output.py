"""Writing outputs without losing anything: everything is made in a temporary folder beside
the output and renamed into place, so a failure (a bug, no space, Ctrl-C) leaves neither a
half-written output nor the folders made for it; what is replaced was asked for by the
caller (`--force`), and is removed only once its replacement is in place."""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


@contextmanager
def staging(out: Path) -> Iterator[Path]:
    """A temporary folder beside `out` (its missing parents made); removed on leaving, and
    on an exception the parents this made, too."""
    out = Path(out)
    made = [p for p in (out.parent, *out.parent.parents) if not p.exists()]  # deepest first
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for p in made:
            try:
                p.rmdir()
            except OSError:
                break
        raise
    shutil.rmtree(tmp, ignore_errors=True)


def put(src: Path, out: Path, aside: Path) -> None:
    """Rename `src` to `out`. A file, or an empty folder, at `out` is replaced atomically; a
    non-empty folder is moved to `aside` first (inside the staging folder, so it goes when
    that does) and moved back if the rename fails."""
    old = None
    if out.is_dir() and not out.is_symlink() and any(out.iterdir()):
        old = aside
        os.replace(out, old)
    try:
        os.replace(src, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
