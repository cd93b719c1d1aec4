"""Parquet output, written atomically, with the resolved config in the key-value metadata."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from stbphd_cli import __version__


def write_parquet(df: pd.DataFrame, path: Path, config_yaml: str, config_hash: str) -> None:
    """Write `df` to `path` via a temporary file in the same directory and an atomic rename,
    so a crash never leaves a half-written file under the final name."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta.update({
        b"stbphd.config": config_yaml.encode(),
        b"stbphd.config_hash": config_hash.encode(),
        b"stbphd.version": __version__.encode(),
    })
    table = table.replace_schema_metadata(meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_metadata(path: Path) -> dict[str, str]:
    """The stbphd.* key-value metadata of a Parquet file written by write_parquet."""
    meta = pq.read_schema(path).metadata or {}
    return {k.decode(): v.decode() for k, v in meta.items() if k.startswith(b"stbphd.")}
