"""Stream <-> Parquet, with units, frame and source kept in the file.

Each column's unit is stored in its Arrow field metadata (``b"unit"``); the
stream's frame, source and meta in the schema metadata (``b"trialproc"``, JSON).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import FormatError, MissingInputError
from ..types import Stream
from .atomic import atomic_path

__all__ = ["write_stream", "read_stream", "read_streams", "stream_to_table"]

_KEY = b"trialproc"


def stream_to_table(stream: Stream) -> pa.Table:
    """The Arrow table of a stream: column ``t`` first, units in field metadata."""
    fields = [pa.field("t", pa.float64(), nullable=False, metadata={b"unit": b"s"})]
    arrays = [pa.array(stream.t, pa.float64())]
    for name in stream.data.columns:
        col = stream.data[name]
        arr = pa.array(np.asarray(col, dtype=np.float64), pa.float64())
        fields.append(pa.field(str(name), pa.float64(), metadata={b"unit": stream.units[name].encode()}))
        arrays.append(arr)
    meta = {"frame": stream.frame, "source": stream.source, "meta": dict(stream.meta), "version": 1}
    schema = pa.schema(fields, metadata={_KEY: json.dumps(meta, sort_keys=True, default=_default).encode()})
    return pa.Table.from_arrays(arrays, schema=schema)


def write_stream(stream: Stream, path: str | Path) -> Path:
    """Write ``stream`` to a Parquet file atomically (zstd)."""
    path = Path(path)
    table = stream_to_table(stream)
    with atomic_path(path, suffix=".parquet") as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path


def read_stream(path: str | Path) -> Stream:
    """Read a Parquet file written by :func:`write_stream`."""
    path = Path(path)
    if not path.exists():
        raise MissingInputError(path)
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as err:
        raise FormatError(path, None, f"not a readable Parquet file: {err}") from err
    md = table.schema.metadata or {}
    if _KEY not in md:
        raise FormatError(path, None, "Parquet file has no trialproc metadata",
                          "write it with trialproc.io.write_stream")
    info = json.loads(md[_KEY])
    units: dict[str, str] = {}
    cols: dict[str, Any] = {}
    for f in table.schema:
        if f.name == "t":
            continue
        units[f.name] = (f.metadata or {}).get(b"unit", b"").decode()
        cols[f.name] = table.column(f.name).to_numpy(zero_copy_only=False).astype(np.float64)
    t = table.column("t").to_numpy().astype(np.float64)
    df = pd.DataFrame(cols, index=pd.Index(t, name="t"))
    return Stream(df, units, info["frame"], info["source"], info.get("meta", {}))


def read_streams(folder: str | Path) -> dict[str, Stream]:
    """Every ``*.parquet`` stream of a folder (``out/streams``) by file stem, in name order; empty if none."""
    return {p.stem: read_stream(p) for p in sorted(Path(folder).glob("*.parquet"))}


def _default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
