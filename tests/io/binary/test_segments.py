"""Recordings within recordings: a log whose device clock restarts keeps every segment (issue 17, item 3)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from trialproc.errors import FormatError
from trialproc.io import xbus
from trialproc.io.xsens_mtb import RESTART_S, SEGMENT_GAP_S, encode_xsens_mtb, parse_xsens_binary
from trialproc.types import DamageCounter, Stream

DEV = "00300A01"


def _first_data_offset(data: bytes) -> int:
    idx = xbus.frame_messages(np.frombuffer(data, np.uint8), damage=DamageCounter("x"))
    return int(idx.offset[np.isin(idx.mid, (0x32, 0x36))][0])


@pytest.mark.parametrize("message", ["mtdata2", "mtdata"])
def test_two_recordings_in_one_file_are_both_kept(make_imu_stream: Callable[..., Stream], message: str) -> None:
    # the second recording restarts the packet counter and SampleTimeFine from where the first began
    a = make_imu_stream(3000, seed=1, t0=0.0, columns=("acc", "gyr"))
    b = make_imu_stream(2254, seed=2, t0=0.0, columns=("acc", "gyr"))
    enc_a = encode_xsens_mtb({DEV: a}, message=message)
    enc_b = encode_xsens_mtb({DEV: b}, message=message)
    log, d = parse_xsens_binary(enc_a + enc_b)
    out = log.device(DEV)
    assert len(out) == 5254
    assert "duplicate_time" not in d.kinds and "counter_gap" not in d.kinds
    boundary = d.kinds["segment_boundary"]
    assert boundary.count == 1 and boundary.unit == "message"
    assert boundary.first_offset == len(enc_a) + _first_data_offset(enc_b)
    # every sample of both recordings, in file order
    tol = 1e-5 if message == "mtdata" else 1e-6
    assert np.allclose(out.column("acc_x")[:3000], a.column("acc_x"), atol=tol)
    assert np.allclose(out.column("acc_x")[3000:], b.column("acc_x"), atol=tol)
    # each segment keeps its spacing; the second starts SEGMENT_GAP_S after the end of the first
    steps = np.diff(out.t)
    assert np.allclose(np.delete(steps, 2999), 0.01)
    assert steps[2999] == pytest.approx(SEGMENT_GAP_S)
    seg = out.meta["segments"]
    assert [g["messages"] for g in seg] == [3000, 2254]
    assert seg[0]["offset_s"] == 0.0
    assert seg[1]["device_t_start_s"] == pytest.approx(0.0)
    assert seg[1]["offset_s"] == pytest.approx(29.99 + SEGMENT_GAP_S)
    assert seg[1]["t_start_s"] == pytest.approx(out.t[3000]) and seg[1]["t_end_s"] == pytest.approx(out.t[-1])
    assert seg[1]["first_byte"] == boundary.first_offset
    assert log.header["segments"][DEV] == seg


def test_three_recordings_and_a_master_with_two_trackers(make_imu_stream: Callable[..., Stream]) -> None:
    recs = [
        {f"0030000{k}": make_imu_stream(n, seed=10 * j + k, t0=5.0, columns=("acc",)) for k in (1, 2)}
        for j, n in enumerate((400, 250, 300))
    ]
    data = b"".join(encode_xsens_mtb(r, message="mtdata", master_id="00500123", rate_hz=100.0) for r in recs)
    log, d = parse_xsens_binary(data)
    for k in (1, 2):
        out = log.device(f"0030000{k}")
        assert len(out) == 950
        assert [g["messages"] for g in out.meta["segments"]] == [400, 250, 300]
        assert bool(np.all(np.diff(out.t) > 0))
        assert np.allclose(out.column("acc_y")[650:], recs[2][f"0030000{k}"].column("acc_y"), atol=1e-5)
    assert d.count("segment_boundary") == 4  # two restarts of each tracker's clock


def test_a_short_step_back_is_not_a_new_recording(make_imu_stream: Callable[..., Stream]) -> None:
    a = make_imu_stream(300, seed=1, t0=0.0, columns=("acc",))
    b = make_imu_stream(300, seed=2, t0=2.99 - 0.5 * RESTART_S, counter0=300, columns=("acc",))
    log, d = parse_xsens_binary(encode_xsens_mtb({DEV: a}) + encode_xsens_mtb({DEV: b}))
    assert "segment_boundary" not in d.kinds
    assert "segments" not in log.device(DEV).meta and "segments" not in log.header


def test_restart_is_an_error_when_strict(make_imu_stream: Callable[..., Stream]) -> None:
    a = make_imu_stream(300, seed=1, t0=0.0, columns=("acc",))
    data = encode_xsens_mtb({DEV: a}, message="mtdata") + encode_xsens_mtb({DEV: a}, message="mtdata")
    with pytest.raises(FormatError, match=r"the device clock of 00300A01 restarts: 2 recordings in one file"):
        parse_xsens_binary(data, strict=True)
