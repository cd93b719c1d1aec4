"""`stbphd samples`: the sample recordings shipped in the package (stbphd_cli.data.recordings,
made by scripts/make_sample_recordings.py), written flat into a folder, so that every
README command runs from a wheel."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING

from stbphd_cli.recordings.errors import RecordingError
from stbphd_cli.recordings.output import put, staging

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

PACKAGE = "stbphd_cli.data.recordings"
SKIP = ("__init__.py", "__pycache__")


def sample_entries() -> list[Traversable]:
    """The shipped files and folders (a bag is a folder), by name."""
    return sorted((e for e in files(PACKAGE).iterdir() if e.name not in SKIP), key=lambda e: e.name)


def copy(src: Traversable, dst: Path) -> None:
    """A file or a folder of the package to `dst` (works from a zipped package too)."""
    if src.is_dir():
        dst.mkdir()
        for e in src.iterdir():
            copy(e, dst / e.name)
    else:
        dst.write_bytes(src.read_bytes())


def write_samples(out: Path, force: bool = False) -> list[str]:
    """Write the samples into `out` (made if missing); the names written. A non-empty `out`
    is refused unless `force`, and then only the samples' own names in it are replaced."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RecordingError(f"--out {out}: is a file; name a folder")
    filled = out.is_dir() and any(out.iterdir())
    if filled and not force:
        raise RecordingError(
            f"--out {out}: not empty; pass --force to write the samples into it "
            "(replacing files of the same names, nothing else)"
        )
    entries = sample_entries()
    with staging(out) as tmp:
        stage = tmp / "samples"
        stage.mkdir()
        for e in entries:
            copy(e, stage / e.name)
        if not filled:
            put(stage, out, tmp / ".replaced")
        else:
            for e in entries:
                put(stage / e.name, out / e.name, tmp / f".replaced.{e.name}")
    return [e.name for e in entries]
