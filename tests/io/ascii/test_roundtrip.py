"""write_xsens_ascii then read_xsens_ascii gives back the same data, bit for bit."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trialproc.errors import ParameterError
from trialproc.io.xsens_ascii import read_xsens_ascii, write_xsens_ascii
from trialproc.io.xsens_log import XsensLog
from trialproc.testing import check_stream_contract


def _same(a: XsensLog, b: XsensLog) -> None:
    assert sorted(a.devices) == sorted(b.devices)
    for dev, s in a.devices.items():
        r = b.devices[dev]
        check_stream_contract(r)
        pd.testing.assert_frame_equal(s.data, r.data, check_exact=True)
        assert dict(s.units) == dict(r.units) and s.frame == r.frame


@pytest.mark.parametrize("flavour", ["mtm2022", "mt-software-2009"])
@pytest.mark.parametrize("delimiter", ["\t", ";"])
def test_round_trip_is_exact(make_log: Callable[..., XsensLog], tmp_path: Path, flavour: str, delimiter: str) -> None:
    log = make_log(n=300, rate=100.0)
    out = write_xsens_ascii(log, tmp_path / "x_00B42D4B.txt", flavour=flavour, delimiter=delimiter)
    back, damage = read_xsens_ascii(out)
    _same(log, back)
    assert back.header["rate_hz"] == 100.0
    assert damage.count("nan_run") == 1 and damage.total == 1  # the NaN run the log holds, nothing else
    assert back.format == ("xsens-ascii/mtm2022" if flavour == "mtm2022" else "xsens-ascii/mt-software-2009")


def test_round_trip_sample_time_fine_and_utc(make_log: Callable[..., XsensLog], tmp_path: Path) -> None:
    log = make_log(n=120, rate=400.0, stf0=123_456_789)
    s = log.device()
    assert "sample_time_fine" in s.data.columns
    back, _ = read_xsens_ascii(write_xsens_ascii(log, tmp_path / "a.txt"))
    _same(log, back)
    assert back.device().meta["time_source"] == "sample_time_fine"
    text = (tmp_path / "a.txt").read_text().splitlines()
    names = text[text.index("// Coordinate system: ENU") + 1].split("\t")
    assert names[:2] == ["PacketCounter", "SampleTimeFine"]
    assert {"UTC_Year", "UTC_Month", "UTC_Day", "UTC_Hour", "UTC_Minute", "UTC_Second", "UTC_Nano"} <= set(names)
    row = dict(zip(names, text[text.index("// Coordinate system: ENU") + 2].split("\t"), strict=True))
    # 2010-06-12 09:00 UTC + 12345.6789 s of device time
    assert (row["UTC_Year"], row["UTC_Month"], row["UTC_Day"], row["UTC_Hour"]) == ("2010", "6", "12", "12")
    assert (row["UTC_Minute"], row["UTC_Second"]) == ("25", "45")
    # 0.6789 s, to the float spacing of a 2010 epoch time (2.4e-7 s)
    assert abs(int(row["UTC_Nano"]) - 678_900_000) <= 240


def test_several_devices_in_prefixed_column_groups(make_log: Callable[..., XsensLog], tmp_path: Path) -> None:
    log = make_log(n=50, rate=50.0, devices=("00300A02", "00300A03", "00300A04"))
    for flavour in ("mtm2022", "mt-software-2009"):
        out = write_xsens_ascii(log, tmp_path / f"xbus-{flavour}.txt", flavour=flavour)
        names = [ln for ln in out.read_text().splitlines() if not ln.startswith("//")][0].split("\t")
        assert names[0] == ("00300A02_PacketCounter" if flavour == "mtm2022" else "00300A02_Counter")
        back, _ = read_xsens_ascii(out)
        _same(log, back)


def test_degree_columns_exact_or_one_ulp_for_arbitrary_radians(
    make_log: Callable[..., XsensLog], tmp_path: Path, rng: np.random.Generator
) -> None:
    s = make_log(n=2000).device()
    yaw = rng.uniform(-np.pi, np.pi, len(s))  # not made from degrees
    s2 = s.with_columns({"yaw": yaw}, {"yaw": "rad"})
    back, _ = read_xsens_ascii(write_xsens_ascii(s2, tmp_path / "y.txt"))
    got = back.device().column("yaw")
    ulps = np.abs(got - yaw) / np.spacing(np.abs(yaw))
    assert ulps.max() <= 1.0
    assert (got == yaw).mean() > 0.8


def test_writer_refuses_what_it_cannot_store(make_log: Callable[..., XsensLog], tmp_path: Path) -> None:
    s = make_log(n=20, stf0=0).device()
    jittered = s.replace(data=s.data.set_axis(pd.Index(s.t + 1e-7, name="t")))
    with pytest.raises(ParameterError, match="time t is not the unwrapped packet counter / 100.0 Hz"):
        write_xsens_ascii(jittered, tmp_path / "j.txt", flavour="mt-software-2009")
    with pytest.raises(ParameterError, match="whole number of SampleTimeFine ticks"):
        write_xsens_ascii(jittered.replace(data=jittered.data.drop(columns="sample_time_fine"),
                                           units={k: v for k, v in s.units.items() if k != "sample_time_fine"}),
                          tmp_path / "j.txt")
    with pytest.raises(ParameterError, match="flavour: must be one of 'mtm2022', 'mt-software-2009'"):
        write_xsens_ascii(s, tmp_path / "j.txt", flavour="mtm2005")
    with pytest.raises(ParameterError, match="delimiter: must be one of"):
        write_xsens_ascii(s, tmp_path / "j.txt", delimiter=",")
    with pytest.raises(ParameterError, match=r"non-canonical column\(s\) \['gamma'\]"):
        write_xsens_ascii(s.with_columns({"gamma": np.zeros(len(s))}, {"gamma": "rad"}), tmp_path / "j.txt")
    with pytest.raises(ParameterError, match="must be an XsensLog or a Stream, got dict"):
        write_xsens_ascii({}, tmp_path / "j.txt")  # type: ignore[arg-type]
    two = XsensLog(Path("x"), "x", {"00000001": s, "00000002": s.replace(data=s.data.iloc[:5])})
    with pytest.raises(ParameterError, match="same number of samples"):
        write_xsens_ascii(two, tmp_path / "j.txt")
    assert not (tmp_path / "j.txt").exists()


def test_old_flavour_looks_like_the_2009_software(make_log: Callable[..., XsensLog], tmp_path: Path) -> None:
    out = write_xsens_ascii(make_log(n=3, rate=50.0, counter0=2552), tmp_path / "old.txt", flavour="mt-software-2009")
    lines = out.read_text().splitlines()
    assert lines[:4] == ["// Start Time: 0", "// Sample rate: 50.0Hz", "// Scenario: General",
                         "// Firmware Version: 1.8.2"]
    header = [ln for ln in lines if not ln.startswith("//")][0]
    assert header.startswith("Counter\tAcc_X") and not header.endswith("\t")
    assert lines[-1].startswith("2554\t") and lines[-1].endswith("\t")


@settings(max_examples=25, deadline=None)
@given(values=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=2, max_size=40))
def test_any_float_survives_the_round_trip(values: list[float]) -> None:
    import tempfile

    from trialproc.io.xsens_log import CANONICAL_UNITS
    from trialproc.types import Stream

    n = len(values)
    # a pressure of exactly 0 Pa is the exports' "not measured" (read as missing, tests/io/test_not_measured.py)
    pressure = np.array([v if v != 0.0 else 101325.0 for v in values[::-1]])
    cols = {"packet_counter": np.arange(n, dtype=float), "acc_x": np.array(values), "pressure": pressure}
    s = Stream.from_arrays(np.arange(n) / 100.0, cols, {k: CANONICAL_UNITS[k] for k in cols}, frame="sensor:x",
                           source="h", meta={"device_id": "00000001", "rate_hz": 100.0})
    with tempfile.TemporaryDirectory() as tmp:
        back, _ = read_xsens_ascii(write_xsens_ascii(s, Path(tmp) / "h.txt", flavour="mt-software-2009"))
    got = back.device()
    np.testing.assert_array_equal(got.column("acc_x"), cols["acc_x"])
    np.testing.assert_array_equal(got.column("pressure"), cols["pressure"])
    np.testing.assert_array_equal(got.t, s.t)
