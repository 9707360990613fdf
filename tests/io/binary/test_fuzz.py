"""Property tests: random and mutated bytes give typed errors or counted recoveries, nothing else."""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trialproc.errors import TrialprocError
from trialproc.io import xbus
from trialproc.io.mcap_bag import parse_ros2_mcap, write_ros2_imu_mcap
from trialproc.io.xsens_log import CANONICAL_UNITS
from trialproc.io.xsens_mtb import encode_xsens_mtb, parse_xsens_binary
from trialproc.types import Stream


def _seed_logs() -> list[bytes]:
    r = np.random.default_rng(7)
    n = 12
    t = np.arange(n) / 100.0
    cols = {f"{p}_{a}": r.normal(size=n) for p in ("acc", "gyr", "mag") for a in "xyz"}
    cols.update({f"q_{a}": r.normal(size=n) for a in "wxyz"})
    cols["status"] = np.arange(n, dtype=float)
    s = Stream.from_arrays(t, cols, {k: CANONICAL_UNITS[k] for k in cols}, frame="sensor:x", source="x")
    two = {"00300A01": s, "00300A02": s}
    return [
        encode_xsens_mtb({"00B42D4B": s}),
        encode_xsens_mtb({"00B42D4B": s}, precision="fp1632", global_frame="NED"),
        encode_xsens_mtb(two, message="mtdata", precision="fp1220"),
        encode_xsens_mtb({"00300A01": s.select(["acc_x", "acc_y", "acc_z"])}, message="mtdata"),
    ]


SEEDS = _seed_logs()


def _outcome(data: bytes, strict: bool) -> None:
    try:
        log, damage = parse_xsens_binary(data, path="fuzz.mtb", strict=strict)
    except TrialprocError:
        return
    assert damage.good >= 0 and all(e.count > 0 for e in damage.kinds.values())
    for s in log.devices.values():
        assert isinstance(s.data, pd.DataFrame) and np.all(np.diff(s.t) > 0)
    if strict:
        assert damage.total == 0


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    b = bytearray(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "set"]))
        if not b:
            break
        i = draw(st.integers(0, len(b) - 1))
        if op == "flip":
            b[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "set":
            b[i] = draw(st.sampled_from([0x00, 0xFA, 0xFF, 0x36, 0x32, 0x0D]))
        elif op == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=40))
        elif op == "delete":
            del b[i : i + draw(st.integers(1, 40))]
        else:
            del b[i:]
    return bytes(b)


#: TRIALPROC_FUZZ_EXAMPLES=5000 for a long fuzzing run
_N = int(os.environ.get("TRIALPROC_FUZZ_EXAMPLES", "150"))
_SETTINGS = settings(max_examples=_N, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_MIDS = st.sampled_from([0x36, 0x32, 0x0D, 0xC1, 0xD1, 0xD3, 0x01])


@_SETTINGS
@given(data=st.binary(max_size=3000), strict=st.booleans())
def test_random_bytes(data: bytes, strict: bool) -> None:
    _outcome(data, strict)


@_SETTINGS
@given(data=mutated(), strict=st.booleans())
def test_mutated_logs(data: bytes, strict: bool) -> None:
    _outcome(data, strict)


@_SETTINGS
@given(payloads=st.lists(st.binary(max_size=300), max_size=8), mids=st.lists(_MIDS, min_size=8, max_size=8))
def test_well_framed_messages_with_random_payloads(payloads: list[bytes], mids: list[int]) -> None:
    data = b"".join(xbus.build_message(m, p) for m, p in zip(mids, payloads, strict=False))
    _outcome(data, False)
    _outcome(data, True)


def _seed_bag() -> bytes:
    import tempfile
    from pathlib import Path

    r = np.random.default_rng(8)
    n = 60
    cols = {f"{p}_{a}": r.normal(size=n) for p in ("acc", "gyr") for a in "xyz"}
    s = Stream.from_arrays(np.arange(n) / 100.0, cols, {k: CANONICAL_UNITS[k] for k in cols}, frame="x", source="x")
    with tempfile.TemporaryDirectory() as tmp:
        return write_ros2_imu_mcap(Path(tmp) / "b.mcap", s, chunk_size=512).read_bytes()


BAG = _seed_bag()


@_SETTINGS
@given(data=st.data(), strict=st.booleans())
def test_mutated_bags(data: st.DataObject, strict: bool) -> None:
    b = bytearray(BAG)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(b) - 1))
        op = data.draw(st.sampled_from(["flip", "delete", "insert"]))
        if op == "flip":
            b[i] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "delete":
            del b[i : i + data.draw(st.integers(1, 30))]
        else:
            b[i:i] = data.draw(st.binary(min_size=1, max_size=20))
    try:
        log, damage = parse_ros2_mcap(bytes(b), strict=strict)
    except TrialprocError:
        return
    assert all(e.count > 0 for e in damage.kinds.values())
    assert all(np.all(np.diff(s.t) > 0) for s in log.devices.values())


def test_a_chunk_whose_frame_claims_exabytes_is_damage_not_a_memory_error() -> None:
    # found by test_mutated_bags: six bytes inserted after a chunk's zstd magic make its frame header state a
    # content size of about 1.4e19 bytes, which the decompressor tried to allocate
    i = BAG.find(b"\x28\xb5\x2f\xfd", 200) + 4
    bad = BAG[:i] + bytes.fromhex("f29562d6127d") + BAG[i:]
    log, damage = parse_ros2_mcap(bad, strict=False)
    assert damage.kinds["bad_record"].count == 1
    assert sum(len(s) for s in log.devices.values()) < sum(len(s) for s in parse_ros2_mcap(BAG)[0].devices.values())
    with pytest.raises(TrialprocError, match=r"MCAP damaged \(ValueError: a chunk claims \d+ bytes uncompressed "
                                             r"\(at most 268435456 are read\)\)"):
        parse_ros2_mcap(bad, strict=True)
