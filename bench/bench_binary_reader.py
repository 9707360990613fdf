"""Binary Xsens reader speed: one hour of 100 Hz MTData2 against the byte rate of reading the file and a numpy floor.

Writes a typical MTi log (PacketCounter, SampleTimeFine, quaternion,
acceleration, rate of turn, magnetic field, StatusWord; float32) with
:func:`trialproc.io.xsens_mtb.write_xsens_mtb` and reads it back with
:func:`read_xsens_mtb`. There is no Python Xsens log parser on PyPI to compare
with: the vendor's device API is not published there, and the packages named
after Xsens devices read a live serial port (mti8-navigation) or MVN motion
capture files (mvnx-parser, processmvnx), not MTData2 logs. So the peers are
the two floors any reader of this file stands on:

* reading the file's bytes (``Path.read_bytes``, from the page cache: every case
  reads the same file, warm);
* the numpy floor: the bytes read, every message's checksum verified and every
  data item viewed through one structured dtype (``np.frombuffer``, the layout
  taken from the first message) and converted to float64 columns. It holds
  only because this log's messages all have the same length; a real reader
  must walk the messages (lengths, damage, several devices), which is what
  trialproc's does.

``--struct-loop`` adds a plain Python loop with one ``struct.unpack_from`` per
data item (how most drivers decode), as a reference. The values must agree.

Run: ``python3 dev.py bench bench_binary_reader`` (``--minutes 60 --rounds 3``).
"""

from __future__ import annotations

import struct
import tempfile
from pathlib import Path

import _harness as h
import numpy as np

from trialproc.io.xsens_log import CANONICAL_UNITS
from trialproc.io.xsens_mtb import read_xsens_mtb, write_xsens_mtb
from trialproc.types import Stream

DEVICE = "00B42D4B"


def make_stream(n: int) -> Stream:
    r = np.random.default_rng(1)
    t = np.arange(n) / 100.0
    cols = {"packet_counter": np.arange(n) % 65536.0, "sample_time_fine": np.round(t * 1e4) + 1e6}
    q = r.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    cols.update({f"q_{a}": q[:, i] for i, a in enumerate("wxyz")})
    for p, scale in (("acc", 9.81), ("gyr", 1.0), ("mag", 0.5)):
        cols.update({f"{p}_{a}": r.normal(scale=scale, size=n) for a in "xyz"})
    cols["status"] = np.full(n, 3.0)
    return Stream.from_arrays(t, cols, {k: CANONICAL_UNITS[k] for k in cols}, frame="sensor:bench", source="bench")


_FMT = {0x1020: ">H", 0x1060: ">I", 0x2010: ">4f", 0x4020: ">3f", 0x8020: ">3f", 0xC020: ">3f", 0xE020: ">I"}
_NUMPY = {"H": ">u2", "I": ">u4", "f": ">f4"}


def struct_decode(data: bytes) -> dict[int, list[tuple[float, ...]]]:
    """Reference: walk the messages one by one, check each checksum, unpack each item with struct."""
    out: dict[int, list[tuple[float, ...]]] = {k: [] for k in _FMT}
    pos, n = 0, len(data)
    while pos + 5 <= n:
        if data[pos] != 0xFA:
            pos += 1
            continue
        length = data[pos + 3]
        head = 4
        if length == 0xFF:
            length = (data[pos + 4] << 8) | data[pos + 5]
            head = 6
        end = pos + head + length + 1
        if end > n or sum(data[pos + 1 : end]) & 0xFF:
            pos += 1
            continue
        if data[pos + 2] == 0x36:
            i = pos + head
            stop = i + length
            while i + 3 <= stop:
                xdi, size = struct.unpack_from(">HB", data, i)
                fmt = _FMT.get(xdi & 0xFFF0)
                if fmt is not None:
                    out[xdi & 0xFFF0].append(struct.unpack_from(fmt, data, i + 3))
                i += 3 + size
        pos = end
    return out


def message_dtype(data: bytes) -> tuple[int, np.dtype]:
    """Offset of the first MTData2 message and a structured dtype of it (fixed-length messages only)."""
    start = data.index(bytes([0xFA, 0xFF, 0x36]))
    length = data[start + 3]
    fields: list[tuple[str, str] | tuple[str, str, tuple[int, ...]]] = [("head", "u1", (4,))]
    i, stop = start + 4, start + 4 + length
    while i < stop:
        xdi, size = struct.unpack_from(">HB", data, i)
        fmt = _FMT[xdi & 0xFFF0]
        count = int(fmt[1:-1] or 1)
        fields += [(f"id{xdi:04x}", "u1", (3,)), (f"x{xdi & 0xFFF0:04x}", _NUMPY[fmt[-1]], (count,))]
        i += 3 + size
    fields.append(("checksum", "u1"))
    return start, np.dtype(fields)


def numpy_floor(path: Path) -> dict[str, np.ndarray]:
    """Read, verify every checksum, view every item through one dtype and convert to float64 columns."""
    data = path.read_bytes()
    start, dt = message_dtype(data)
    raw = np.frombuffer(data, np.uint8, offset=start).reshape(-1, dt.itemsize)
    if (raw[:, 1:].sum(axis=1, dtype=np.uint32) & 0xFF).any():
        raise ValueError("checksum")
    rec = raw.view(dt)[:, 0]
    return {name: rec[name].astype(np.float64) for name in dt.names if name.startswith("x")}


def main() -> None:
    ap = h.options(__doc__)
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--struct-loop", action="store_true", help="also time the struct-per-item Python loop")
    a = ap.parse_args()
    n = int(a.minutes * 60 * 100)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hour.mtb"
        write_xsens_mtb({DEVICE: make_stream(n)}, path)
        size_mb = path.stat().st_size / 1e6
        log, damage = read_xsens_mtb(path)
        out = log.devices[DEVICE]
        floor = numpy_floor(path)
        assert damage.total == 0 and len(out) == n
        assert np.array_equal(floor["x4020"][:, 0], out.column("acc_x"))
        assert np.array_equal(floor["x2010"][:, 3], out.column("q_z"))
        cases = [h.call("trialproc read_xsens_mtb", lambda: read_xsens_mtb(path)),
                 h.call("read the file's bytes", path.read_bytes),
                 h.call("numpy floor: bytes, checksums, one dtype, float64", lambda: numpy_floor(path))]
        if a.struct_loop:
            ref = struct_decode(path.read_bytes())
            assert np.array_equal(np.array(ref[0x4020])[:, 0], out.column("acc_x"))
            cases.append(h.call("struct per item (Python loop)", lambda: struct_decode(path.read_bytes())))
        rep = h.Report("bench_binary_reader", f"binary MTData2 reader, {n} messages ({a.minutes:g} min at 100 Hz), "
                                              f"{size_mb:.1f} MB")
        rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup))
    ours = rep.stats("trialproc read_xsens_mtb")
    raw = rep.stats("read the file's bytes")
    fl = rep.stats("numpy floor: bytes, checksums, one dtype, float64")
    rep.extra.update({"size_mb": size_mb, "messages": n})
    rep.row(f"binary MTData2 reader, {a.minutes:g} min at 100 Hz ({size_mb:.0f} MB)",
            f"{size_mb / ours.min:.0f} / {size_mb / ours.median:.0f} MB/s (min / median time "
            f"{h.fmt_s(ours)})",
            f"no Python Xsens log parser on PyPI; reading the bytes {size_mb / raw.median:.0f} MB/s, numpy "
            f"fixed-layout floor {size_mb / fl.median:.0f} MB/s",
            h.fmt_ratio(rep.ratio("trialproc read_xsens_mtb", "numpy floor: bytes, checksums, one dtype, float64"),
                        unit="x the numpy floor's time"),
            "python3 dev.py bench bench_binary_reader")
    rep.finish()


if __name__ == "__main__":
    main()
