"""Files written atomically (a temporary sibling, then a rename: a crash never leaves a
half-written file under the final name), and Parquet with the resolved config in its
key-value metadata."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from stbphd_cli import __version__
from stbphd_cli.machine import arithmetic_identity

UMASK = os.umask(0o022)
os.umask(UMASK)  # read once: the process's file-creation mask

if TYPE_CHECKING:  # pandas and pyarrow load lazily: `stbphd --help` should not wait for them
    import numpy as np
    import pandas as pd


def named(e: OSError, path: Path) -> OSError:
    """The error with the file it was writing named (pyarrow's OSErrors carry no name)."""
    if e.filename is not None or e.errno is None:
        return e
    return OSError(e.errno, os.strerror(e.errno), str(path))


def atomic_write(path: Path, write: Callable[[str], None]) -> Path:
    """Call write(tmp) on a temporary file beside `path`, then rename it to `path`; the
    temporary file is removed if write fails. Returns path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~UMASK)  # mkstemp makes it 0600; the file gets the usual mode
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise named(e, path) from e
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def temp_sink(tmp: str):
    """An Arrow output stream onto the (empty) temporary file `tmp`, appending rather than
    truncating: ext4 (auto_da_alloc) writes out a file that was truncated when it is closed,
    and waits for it -- 0.13 s at the end of `stbphd run trials=10000` for its 144 MB,
    which the kernel otherwise writes out in the background (docs/performance.md)."""
    import pyarrow as pa

    return pa.OSFile(tmp, "ab")


def write_table(table, tmp: str) -> None:
    """pq.write_table of `table` into the temporary file `tmp` (temp_sink)."""
    import pyarrow.parquet as pq

    with temp_sink(tmp) as sink:
        pq.write_table(table, sink)


def _with_config(table, config_yaml: str, config_hash: str):
    meta = dict(table.schema.metadata or {})
    meta.update(
        {
            b"stbphd.config": config_yaml.encode(),
            b"stbphd.config_hash": config_hash.encode(),
            b"stbphd.version": __version__.encode(),
            # what decides the last bits (machine.py): equal identities, equal numbers
            b"stbphd.arithmetic": json.dumps(arithmetic_identity()).encode(),
        }
    )
    return table.replace_schema_metadata(meta)


def to_arrow(df: pd.DataFrame | dict[str, np.ndarray], schema=None):
    """An Arrow table of a DataFrame (its index left out) or of columns as 1-D arrays of one
    length (arrow_array: taken without the copy a DataFrame makes, and without pandas)."""
    import pyarrow as pa

    if isinstance(df, dict):
        types = {f.name: f.type for f in schema} if schema is not None else {}
        arrays = {k: arrow_array(v, types.get(k)) for k, v in df.items()}
        return pa.Table.from_pydict(arrays, schema=schema)
    return pa.Table.from_pandas(df, schema=schema, preserve_index=False)


def arrow_array(v, type_=None):
    """A 1-D numpy array as an Arrow array of its own type (a NaN stays a value), built from
    its buffers: pa.array of a numpy array loads pandas (~0.2-0.4 s) to ask whether it is a
    categorical. Numbers and flags from their bytes, text from its UTF-8; anything else
    (None in an object column, a type to convert to) by pa.array."""
    import numpy as np
    import pyarrow as pa

    v = np.asarray(v)
    n = v.shape[0]
    if v.dtype.kind in "iuf" and type_ in (None, pa.from_numpy_dtype(v.dtype)):
        return pa.Array.from_buffers(
            pa.from_numpy_dtype(v.dtype), n, [None, pa.py_buffer(np.ascontiguousarray(v))]
        )
    if v.dtype.kind == "b" and type_ in (None, pa.bool_()):
        bits = np.packbits(v, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(bits)])
    if v.dtype == object and type_ in (None, pa.string()) and n:
        if type(v[0]) is str and (v == v[0]).all():  # one text throughout (a key column)
            one = v[0].encode()
            data, lengths = one * n, np.full(n, len(one))
        elif all(type(x) is str for x in v):
            parts = [x.encode() for x in v]
            data, lengths = b"".join(parts), np.array([len(b) for b in parts])
        else:
            return pa.array(v, type=type_)
        if len(data) < 2**31:  # a string array's offsets are 32-bit
            offsets = np.zeros(n + 1, dtype=np.int32)
            np.cumsum(lengths, out=offsets[1:])
            return pa.StringArray.from_buffers(n, pa.py_buffer(offsets), pa.py_buffer(data))
    return pa.array(v, type=type_)


def write_parquet(
    df: pd.DataFrame | dict[str, np.ndarray], path: Path, config_yaml: str, config_hash: str
) -> None:
    """`df` (a DataFrame or columns: to_arrow) to `path` atomically, with the config, its
    hash and the package version in the Parquet metadata (stbphd.config,
    stbphd.config_hash, stbphd.version)."""
    table = _with_config(to_arrow(df), config_yaml, config_hash)
    atomic_write(path, lambda tmp: write_table(table, tmp))


def _required(schema, columns: dict):
    """schema with its numpy numeric columns marked required (not nullable): they hold no
    nulls (a NaN is a value), and a required column's values are written without Parquet's
    definition levels (a fifth of the writing time of trials.parquet)."""
    import numpy as np
    import pyarrow as pa

    def numeric(name):
        v = columns[name]
        return isinstance(v, np.ndarray) and v.dtype.kind in "biuf"

    return pa.schema(
        [f.with_nullable(False) if numeric(f.name) else f for f in schema],
        metadata=schema.metadata,
    )


# a float column whose first SAMPLE values hold at most FEW distinct ones (a time axis, a
# channel that stays zero) is dictionary-encoded; the others are measurements, all distinct
SAMPLE, FEW = 4096, 256


def encodings(table, columns: dict | None = None) -> dict:
    """ParquetWriter's settings for a step table, chosen from its first chunk: counters,
    flags and few-valued float columns (SAMPLE, FEW) dictionary-encoded, Snappy-compressed
    and with statistics; the other float columns (the measurements and estimates, distinct
    values) plain, uncompressed and without statistics -- Snappy shrinks them by < 1 % and
    the three cost ~40 % of the writing time (docs/performance.md). A reader's row
    selection (trial, step, t) keeps its statistics. columns: the table's columns as numpy
    arrays, if the caller has them (Arrow's to_numpy loads pandas)."""
    import numpy as np
    import pyarrow as pa

    def head(name):
        if columns is not None:
            return np.asarray(columns[name][:SAMPLE])
        return table.column(name).slice(0, SAMPLE).to_numpy()

    plain = [
        f.name
        for f in table.schema
        if pa.types.is_floating(f.type) and np.unique(head(f.name)).size > FEW
    ]
    rest = [n for n in table.schema.names if n not in plain]
    return {
        "use_dictionary": rest,
        "compression": {n: ("NONE" if n in plain else "SNAPPY") for n in table.schema.names},
        "write_statistics": rest,
    }


class ParquetChunks:
    """A Parquet file written chunk by chunk (one row group each) into a temporary sibling,
    renamed to `path` by close(); abort() (or an exception inside `with`) removes it, so a
    failed run leaves no half-written file. The metadata as write_parquet's."""

    def __init__(self, path: Path, config_yaml: str, config_hash: str):
        self.path = Path(path)
        self.meta = (config_yaml, config_hash)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(
            prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent
        )
        os.close(fd)
        self.writer = None
        self.schema = None
        self.pending = None  # the chunk being written on the writer thread

    def write(self, df: pd.DataFrame | dict[str, np.ndarray]) -> None:
        """Write `df` (a DataFrame, or its columns as 1-D arrays of one length: Arrow takes
        those without the copy a DataFrame makes) as the next row group on a writer thread
        (Parquet encoding releases the GIL), so it overlaps the computation of the next
        chunk; one chunk in flight at most (memory stays bounded), its error raised here or
        by close(). The arrays must not change until the next write or close."""
        from concurrent.futures import ThreadPoolExecutor

        self.wait()
        if not hasattr(self, "pool"):
            self.pool = ThreadPoolExecutor(1, thread_name_prefix="stbphd-parquet")
        self.pending = self.pool.submit(self._write, df)

    def wait(self) -> None:
        """Until the chunk in flight is written (its error, if any, raised; pyarrow's
        OSErrors with this file's name)."""
        if self.pending is not None:
            pending, self.pending = self.pending, None
            try:
                pending.result()
            except OSError as e:
                raise named(e, self.path) from e

    def _write(self, df: pd.DataFrame | dict[str, np.ndarray]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if self.writer is None:
            table = _with_config(to_arrow(df), *self.meta)
            if isinstance(df, dict):  # (Table.cast would load pyarrow.compute: ~0.07 s)
                table = pa.Table.from_arrays(table.columns, schema=_required(table.schema, df))
            self.schema = table.schema
            columns = df if isinstance(df, dict) else None
            self.sink = temp_sink(self.tmp)
            self.writer = pq.ParquetWriter(self.sink, self.schema, **encodings(table, columns))
        else:
            table = to_arrow(df, self.schema)
        self.writer.write_table(table)

    def _stop(self) -> None:
        if hasattr(self, "pool"):
            self.pool.shutdown()

    def close(self) -> Path:
        self.wait()
        self._stop()
        if self.writer is None:
            raise ValueError(f"{self.path}: no rows written")
        try:
            self.writer.close()
            self.sink.close()
            os.chmod(self.tmp, 0o666 & ~UMASK)
            os.replace(self.tmp, self.path)
        except OSError as e:
            raise named(e, self.path) from e
        return self.path

    def abort(self) -> None:
        try:
            self.wait()
        except Exception:  # noqa: BLE001 -- aborting already: the file goes either way
            pass
        self._stop()
        try:
            if self.writer is not None:
                self.writer.close()  # may fail again (a full disk): the file goes anyway
        except OSError:
            pass
        finally:
            if self.writer is not None:
                with contextlib.suppress(OSError):
                    self.sink.close()
            Path(self.tmp).unlink(missing_ok=True)

    def __enter__(self) -> "ParquetChunks":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def read_metadata(path: Path) -> dict[str, str]:
    """The stbphd.* key-value metadata of a Parquet file written by write_parquet."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    return {k.decode(): v.decode() for k, v in meta.items() if k.startswith(b"stbphd.")}


# errors of the file system, not of the run: said in one line, no traceback
WRITE_ERRNOS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large (a file-size limit: ulimit -f)",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
}


def write_failure(exc: BaseException) -> str | None:
    """A failed write for lack of space or permission (the exception or its causes), as
    one line naming the path and the reason; None for any other exception."""
    e: BaseException | None = exc
    while e is not None:
        if isinstance(e, OSError):
            code = e.errno
            text = str(e)
            if code is None:  # pyarrow's OSError carries the errno only in its text
                code = next((c for c in WRITE_ERRNOS if os.strerror(c) in text), None)
            if code in WRITE_ERRNOS:
                where = e.filename or _path_in(text) or "a file it writes"
                return f"{where}: cannot write: {WRITE_ERRNOS[code]}"
        e = e.__cause__ or e.__context__
    return None


def _path_in(text: str) -> str | None:
    for word in text.replace("'", " ").replace('"', " ").split():
        if word.startswith("/") and len(word) > 1:
            return word.rstrip(".,:;")
    return None
