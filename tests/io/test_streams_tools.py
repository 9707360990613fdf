"""Parquet streams as data tools read them (issue 18): nulls, booleans, integers, UTC; the pipeline still sees NaN."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from trialproc.io.streams import UTC_COLUMN, read_stream, write_stream
from trialproc.types import Stream


def _led_like(n: int = 50) -> Stream:
    t = 0.02 * np.arange(n)
    x = np.linspace(10.0, 20.0, n)
    x[[3, 4, 17]] = np.nan
    on = (np.arange(n) // 10) % 2 == 0
    flags = np.arange(n) % 4
    half = np.full(n, 0.5)  # a count that is not whole stays float64
    return Stream.from_arrays(t, {"x": x, "on": on.astype(float), "flags": flags.astype(float), "mean_n": half},
                              {"x": "px", "on": "bool", "flags": "count", "mean_n": "count"}, frame="image:c1",
                              source="c1")


def test_missing_values_are_nulls_and_flags_typed(tmp_path: Path) -> None:
    p = write_stream(_led_like(), tmp_path / "led.parquet")
    table = pq.read_table(p)
    types = {f.name: f.type for f in table.schema}
    assert types == {"t": pa.float64(), "x": pa.float64(), "on": pa.bool_(), "flags": pa.int64(),
                     "mean_n": pa.float64()}
    x = table.column("x")
    assert x.null_count == 3
    assert pc.sum(pc.is_nan(x)).as_py() == 0  # nulls, not NaN: a SQL avg skips them
    assert pc.mean(x).as_py() == pytest.approx(np.nanmean(_led_like().column("x")))
    assert table.column("on").to_pylist()[:11] == [True] * 10 + [False]
    assert table.column("flags").to_pylist()[:5] == [0, 1, 2, 3, 0]


def test_pandas_reads_the_types(tmp_path: Path) -> None:
    df = pd.read_parquet(write_stream(_led_like(), tmp_path / "led.parquet"))
    assert df["on"].dtype == bool and df["flags"].dtype == np.int64
    assert int(df["x"].isna().sum()) == 3


def test_the_pipeline_reads_back_nan_and_float64_bit_for_bit(tmp_path: Path) -> None:
    s = _led_like()
    back = read_stream(write_stream(s, tmp_path / "led.parquet"))
    assert list(back.data.columns) == list(s.data.columns)
    assert all(back.data[c].dtype == np.float64 for c in back.data.columns)
    for c in s.data.columns:
        a, b = s.column(c), back.column(c)
        assert np.array_equal(np.isnan(a), np.isnan(b)) and np.array_equal(a[~np.isnan(a)], b[~np.isnan(b)])
    assert back.units == s.units


def test_a_missing_flag_and_a_missing_count_are_null(tmp_path: Path) -> None:
    s = Stream.from_arrays([0.0, 1.0, 2.0], {"on": [1.0, np.nan, 0.0], "n": [3.0, np.nan, 5.0]},
                           {"on": "bool", "n": "count"}, frame="ship", source="x")
    table = pq.read_table(write_stream(s, tmp_path / "s.parquet"))
    assert table.column("on").to_pylist() == [True, None, False]
    assert table.column("n").to_pylist() == [3, None, 5]
    back = read_stream(tmp_path / "s.parquet")
    assert np.isnan(back.column("on")[1]) and back.column("n")[2] == 5.0


def test_utc_column_from_the_logs_utc_time(tmp_path: Path) -> None:
    utc0 = 1276340400.25  # 2010-06-12 11:00:00.25 UTC
    utc = utc0 + 0.01 * np.arange(5)
    utc[2] = np.nan  # a sample without a valid UTC
    s = Stream.from_arrays(0.01 * np.arange(5), {"utc_time": utc, "acc_x": np.zeros(5)},
                           {"utc_time": "s", "acc_x": "m/s^2"}, frame="sensor:a", source="ship")
    table = pq.read_table(write_stream(s, tmp_path / "s.parquet"))
    assert table.schema.names[:2] == ["t", UTC_COLUMN]
    assert table.schema.field(UTC_COLUMN).type == pa.timestamp("ns", tz="UTC")
    col = table.column(UTC_COLUMN).to_pylist()
    assert col[2] is None
    assert col[0].isoformat() == "2010-06-12T11:00:00.250000+00:00"
    assert list(read_stream(tmp_path / "s.parquet").data.columns) == ["utc_time", "acc_x"]  # utc is derived


def test_utc_column_from_the_trial_clocks_utc_origin(tmp_path: Path) -> None:
    s = Stream.from_arrays([0.0, 0.5], {"roll": [0.0, 0.1]}, {"roll": "rad"}, frame="ship", source="ship",
                           meta={"t0_utc_unix_s": 1276340400.0})
    table = pq.read_table(write_stream(s, tmp_path / "s.parquet"))
    got = table.column(UTC_COLUMN).cast(pa.int64()).to_pylist()
    assert got == [1276340400_000_000_000, 1276340400_500_000_000]


def test_no_utc_column_when_absolute_time_is_unknown(tmp_path: Path) -> None:
    s = Stream.from_arrays([0.0, 0.5], {"roll": [0.0, 0.1]}, {"roll": "rad"}, frame="ship", source="ship")
    assert UTC_COLUMN not in pq.read_table(write_stream(s, tmp_path / "s.parquet")).schema.names
