"""Stream <-> Parquet, with units, frame and source kept in the file.

Each column's unit is stored in its Arrow field metadata (``b"unit"``); the
stream's frame, source and meta in the schema metadata (``b"trialproc"``, JSON).

The file is written as data tools expect it (DuckDB, polars, pandas): a value
not measured (NaN in the Stream) is a Parquet null; a column of unit
``bool`` is boolean, one of unit ``count`` whose values are all whole numbers
is int64; and where the stream knows absolute time (a ``utc_time`` column,
s since the Unix epoch, or ``meta["t0_utc_unix_s"]``: the UTC instant of
trial time 0) a column ``utc`` of UTC timestamps (ns) follows ``t``. The
reader gives the Stream back exactly as written: float64 columns, NaN where
the file holds null, ``utc`` dropped (it is derived).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from numpy.typing import NDArray

from ..errors import FormatError, MissingInputError
from ..types import Stream
from .atomic import atomic_path

__all__ = ["write_stream", "read_stream", "read_streams", "stream_to_table", "UTC_COLUMN"]

_KEY = b"trialproc"
#: the derived column of absolute time (UTC, ns), written when the stream knows it and dropped on reading
UTC_COLUMN = "utc"
_INT_MAX = 2.0**53  # float64 holds every integer up to here: the int64 column reads back bit-exact


def _typed_array(values: NDArray[np.float64], unit: str) -> pa.Array:
    """A column as Arrow types it: NaN -> null; ``bool`` boolean; ``count`` int64 when every value is whole."""
    missing = np.isnan(values)
    seen = values[~missing]
    if unit == "bool" and np.all((seen == 0.0) | (seen == 1.0)):
        return pa.array(values == 1.0, pa.bool_(), mask=missing)
    if unit == "count" and np.all(np.abs(seen) <= _INT_MAX) and np.all(seen == np.round(seen)):
        return pa.array(np.where(missing, 0, values).astype(np.int64), pa.int64(), mask=missing)
    return pa.array(values, pa.float64(), mask=missing)


def _utc_ns(stream: Stream) -> NDArray[np.int64] | None:
    """UTC of every sample (ns since the Unix epoch, NaT-free: a sample without one is missing), if known."""
    if "utc_time" in stream.data.columns:
        utc = stream.column("utc_time")
    elif "t0_utc_unix_s" in stream.meta:
        utc = float(stream.meta["t0_utc_unix_s"]) + stream.t
    else:
        return None
    ok = np.isfinite(utc)
    if not np.any(ok):
        return None
    # whole seconds and the fraction apart: float64 ns of a 2010 instant are only good to 256 ns
    sec = np.floor(np.where(ok, utc, 0.0))
    ns = sec.astype(np.int64) * 1_000_000_000 + np.round((np.where(ok, utc, 0.0) - sec) * 1e9).astype(np.int64)
    return np.where(ok, ns, np.iinfo(np.int64).min)


def stream_to_table(stream: Stream) -> pa.Table:
    """The Arrow table of a stream: column ``t`` first (then ``utc`` if known), units in field metadata."""
    fields = [pa.field("t", pa.float64(), nullable=False, metadata={b"unit": b"s"})]
    arrays = [pa.array(stream.t, pa.float64())]
    utc = _utc_ns(stream)
    if utc is not None:
        arr = pa.array(utc, pa.timestamp("ns", tz="UTC"), mask=utc == np.iinfo(np.int64).min)
        fields.append(pa.field(UTC_COLUMN, arr.type, metadata={b"unit": b"UTC", b"derived": b"true"}))
        arrays.append(arr)
    for name in stream.data.columns:
        unit = stream.units[name]
        arr = _typed_array(np.asarray(stream.data[name], dtype=np.float64), unit)
        fields.append(pa.field(str(name), arr.type, metadata={b"unit": unit.encode()}))
        arrays.append(arr)
    meta = {"frame": stream.frame, "source": stream.source, "meta": dict(stream.meta), "version": 2}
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
        if f.name == "t" or (f.metadata or {}).get(b"derived") == b"true":
            continue
        units[f.name] = (f.metadata or {}).get(b"unit", b"").decode()
        # nulls -> NaN, booleans and integers -> float64: the Stream the pipeline wrote, bit for bit
        cols[f.name] = pc.cast(table.column(f.name), pa.float64()).to_numpy(zero_copy_only=False)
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
