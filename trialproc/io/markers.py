"""Marker trajectories of the 21-marker body model: CSV and C3D files.

``read_markers(path)`` returns ``(frames, markers, damage)`` with
``frames`` shape (n_frames,) int, ``markers`` shape (n_frames, 21, 3) in
metres (marker ``k + 1`` of thesis Table 5.5 at index ``k``, NaN = missing)
and a :class:`~trialproc.types.Damage`.

CSV
---
A header row naming the columns ``frame, marker, x, y, z`` (any order, case
ignored; other columns are ignored), comma, semicolon or tab separated, one
row per (frame, marker), ``marker`` a number 1-21 or a name of
:data:`trialproc.biomech.segments.MARKERS`, coordinates in metres. An empty
coordinate or ``nan`` is a missing marker; ``#`` starts a comment line.

C3D (the subset supported)
--------------------------
The C3D format (c3d.org, "The C3D File Format User Guide"): 512-byte blocks;
block 1 is the header (byte 1 = 0x50, first parameter block, point count,
first/last frame, scale, data start block, frame rate); the parameter section
holds groups and parameters (``POINT:USED``, ``POINT:SCALE``, ``POINT:RATE``,
``POINT:DATA_START``, ``POINT:LABELS``, ``POINT:UNITS``, ``ANALOG:USED``);
the data section holds, per frame, X, Y, Z and a residual word per point
(negative residual = invalid point), then the analog samples. Read here:
Intel (84), DEC (85, VAX floats converted) and MIPS (86, big-endian) files,
float (negative scale) and scaled-integer data, units mm, cm or m, up to
65535 frames; analog data are skipped. Point labels must be marker numbers
or names; other labels are ignored and counted. Written here: Intel, DEC or MIPS,
float or scaled-integer points, no analog channels, labels = marker names.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..biomech.segments import MARKERS, N_MARKERS
from ..errors import FormatError, MissingInputError, ParameterError
from ..types import Damage, DamageCounter
from .atomic import write_bytes_atomic, write_text_atomic

__all__ = ["read_markers", "read_markers_csv", "read_c3d", "write_markers_csv", "write_c3d"]

log = logging.getLogger(__name__)

MarkerData = tuple[NDArray[np.int64], NDArray[np.float64], Damage]
_COLUMNS = ("frame", "marker", "x", "y", "z")
_UNITS_TO_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


def read_markers(path: str | Path, *, strict: bool = False) -> MarkerData:
    """Read a marker file (``.csv``/``.txt`` or ``.c3d``), see the module notes.

    Parameters
    ----------
    path : path-like
        The file.
    strict : bool
        Raise :class:`FormatError` on recoverable damage (a truncated C3D
        data section) instead of counting it.

    Returns
    -------
    frames : ndarray of int, shape (n_frames,)
    markers : ndarray, shape (n_frames, 21, 3), metres, NaN = missing
    damage : Damage

    Raises
    ------
    MissingInputError, FormatError
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".c3d":
        return read_c3d(p, strict=strict)
    if suffix in (".csv", ".txt"):
        return read_markers_csv(p)
    raise FormatError(
        p, None, f"unknown marker file type {suffix!r}", "use a .csv (frame, marker, x, y, z) or a .c3d file"
    )


def _marker_from_text(text: str) -> int | None:
    s = text.strip()
    if s.lstrip("+-").isdigit():
        n = int(s)
        return n if 1 <= n <= N_MARKERS else None
    low = s.lower()
    return MARKERS.index(low) + 1 if low in MARKERS else None


def _parse_float(text: str) -> float | None:
    s = text.strip()
    if s == "" or s.lower() == "nan":
        return math.nan
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def read_markers_csv(path: str | Path) -> MarkerData:
    """Read the CSV form (columns frame, marker, x, y, z in metres); see :func:`read_markers`.

    Parameters
    ----------
    path : path-like
        The CSV file.

    Raises
    ------
    MissingInputError, FormatError
        The error names the line and what is wrong.
    """
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    text = p.read_bytes().decode("utf-8-sig", errors="replace")
    lines = text.splitlines()
    head_i = next((i for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")), None)
    if head_i is None:
        raise FormatError(p, 1, "empty marker file", "a header row frame, marker, x, y, z is expected", unit="line")
    header_line = lines[head_i]
    delim = max((",", ";", "\t"), key=header_line.count)
    header = [h.strip().lower() for h in next(csv.reader([header_line], delimiter=delim))]
    missing = [c for c in _COLUMNS if c not in header]
    if missing:
        raise FormatError(
            p,
            head_i + 1,
            f"missing column(s) {', '.join(missing)}",
            "the header must name frame, marker, x, y, z",
            unit="line",
        )
    col = {c: header.index(c) for c in _COLUMNS}
    rows: dict[tuple[int, int], tuple[float, float, float]] = {}
    for i in range(head_i + 1, len(lines)):
        ln = lines[i]
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        lineno = i + 1
        fields = next(csv.reader([ln], delimiter=delim))
        if len(fields) < len(header):
            raise FormatError(p, lineno, f"{len(fields)} fields, the header has {len(header)}", unit="line")
        ftxt = fields[col["frame"]].strip()
        if not ftxt.lstrip("+-").isdigit():
            raise FormatError(p, lineno, f"frame {ftxt!r} is not a whole number", unit="line")
        m = _marker_from_text(fields[col["marker"]])
        if m is None:
            raise FormatError(
                p,
                lineno,
                f"marker {fields[col['marker']].strip()!r} is not one of the 21 markers",
                "use a number 1-21 of thesis Table 5.5 or a marker name",
                unit="line",
            )
        vals: list[float] = []
        for c in "xyz":
            v = _parse_float(fields[col[c]])
            if v is None:
                raise FormatError(p, lineno, f"{c} = {fields[col[c]].strip()!r} is not a number", unit="line")
            vals.append(v)
        key = (int(ftxt), m)
        if key in rows:
            raise FormatError(
                p,
                lineno,
                f"duplicate row for frame {key[0]}, marker {m}",
                "keep one row per (frame, marker)",
                unit="line",
            )
        if any(math.isnan(v) for v in vals):
            vals = [math.nan] * 3  # a marker with a missing coordinate is missing
        rows[key] = (vals[0], vals[1], vals[2])
    frames = np.array(sorted({k[0] for k in rows}), dtype=np.int64)
    markers = np.full((frames.shape[0], N_MARKERS, 3), np.nan)
    where = {int(f): i for i, f in enumerate(frames)}
    for (fr, mk), xyz in rows.items():
        markers[where[fr], mk - 1] = xyz
    dmg = DamageCounter(str(p))
    dmg.good = len(rows)
    _count_missing(dmg, frames, markers)
    return frames, markers, dmg.freeze()


def _count_missing(dmg: DamageCounter, frames: NDArray[np.int64], markers: NDArray[np.float64]) -> None:
    miss = np.asarray(np.isnan(markers).any(axis=2), dtype=bool)
    absent = [k for k in range(N_MARKERS) if frames.size == 0 or miss[:, k].all()]
    if absent:
        dmg.add("missing_marker", absent[0] + 1, unit="marker", n=len(absent))
        log.warning("%s: markers absent: %s", dmg.source, ", ".join(f"{k + 1} ({MARKERS[k]})" for k in absent))
    partial = miss.copy()
    partial[:, absent] = False
    if partial.any():
        r = int(np.flatnonzero(partial.any(axis=1))[0])
        dmg.add("missing_point", int(frames[r]), unit="frame", n=int(partial.sum()))
        names = [f"{k + 1} ({MARKERS[k]})" for k in range(N_MARKERS) if partial[:, k].any()]
        log.warning("%s: markers with gaps: %s", dmg.source, ", ".join(names))


def write_markers_csv(
    path: str | Path, frames: Sequence[int] | NDArray[np.int64], markers: NDArray[np.float64]
) -> Path:
    """Write the CSV form atomically (NaN markers are left out).

    Parameters
    ----------
    path : path-like
        Target file.
    frames : sequence of int, shape (n_frames,)
        Frame numbers.
    markers : ndarray, shape (n_frames, 21, 3)
        Positions (m); NaN = missing.
    """
    f, m = _check_write(frames, markers)
    buf = io.StringIO()
    buf.write("frame,marker,x,y,z\n")
    for i, fr in enumerate(f):
        for k in range(N_MARKERS):
            if np.isnan(m[i, k]).any():
                continue
            x, y, z = m[i, k]
            buf.write(f"{int(fr)},{k + 1},{float(x)!r},{float(y)!r},{float(z)!r}\n")
    return write_text_atomic(path, buf.getvalue())


def _check_write(frames: Any, markers: Any) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    m = np.asarray(markers, dtype=np.float64)
    if m.ndim != 3 or m.shape[1:] != (N_MARKERS, 3):
        raise ParameterError("markers", f"must have shape (n_frames, 21, 3), got {m.shape}")
    f = np.asarray(frames, dtype=np.int64)
    if f.shape != (m.shape[0],):
        raise ParameterError("frames", f"must have shape ({m.shape[0]},), got {f.shape}")
    return f, m


# ---------------------------------------------------------------- C3D

_PROC_INTEL, _PROC_DEC, _PROC_MIPS = 84, 85, 86


class _C3DBytes:
    """Typed access to the bytes of a C3D file for one processor type."""

    def __init__(self, path: Path, data: bytes, proc: int) -> None:
        self.path, self.data, self.proc = path, data, proc
        self.e = ">" if proc == _PROC_MIPS else "<"

    def need(self, offset: int, n: int, what: str) -> None:
        if offset < 0 or offset + n > len(self.data):
            raise FormatError(self.path, offset, f"file ends inside {what}", "the C3D file is truncated")

    def i8(self, o: int) -> int:
        self.need(o, 1, "the parameter section")
        return int(struct.unpack_from("b", self.data, o)[0])

    def u8(self, o: int) -> int:
        self.need(o, 1, "the parameter section")
        return self.data[o]

    def i16(self, o: int) -> int:
        self.need(o, 2, "a 16-bit word")
        return int(struct.unpack_from(self.e + "h", self.data, o)[0])

    def u16(self, o: int) -> int:
        self.need(o, 2, "a 16-bit word")
        return int(struct.unpack_from(self.e + "H", self.data, o)[0])

    def floats(self, o: int, n: int) -> NDArray[np.float64]:
        self.need(o, 4 * n, "float data")
        raw = np.frombuffer(self.data, dtype=np.uint8, count=4 * n, offset=o)
        if self.proc == _PROC_DEC:
            # VAX F-float: swap the 16-bit halves, read as IEEE, divide by 4
            return raw.reshape(-1, 2, 2)[:, ::-1, :].reshape(-1).view("<f4").astype(np.float64) / 4.0
        return raw.view(self.e + "f4").astype(np.float64)

    def ints(self, o: int, n: int) -> NDArray[np.float64]:
        self.need(o, 2 * n, "integer data")
        return np.frombuffer(self.data, dtype=self.e + "i2", count=n, offset=o).astype(np.float64)


def _read_parameters(b: _C3DBytes, start: int) -> dict[str, dict[str, Any]]:
    """Groups -> parameters -> value (int, float, str or list) of the parameter section."""
    n_blocks = b.u8(start + 2)
    end = start + 512 * max(n_blocks, 1)
    o = start + 4
    groups: dict[int, str] = {}
    raw: list[tuple[int, str, Any]] = []
    while o < min(end, len(b.data)) - 2:
        nlen = abs(b.i8(o))
        gid = b.i8(o + 1)
        if nlen == 0 or gid == 0:
            break
        b.need(o + 2, nlen + 2, "a parameter record")
        name = b.data[o + 2 : o + 2 + nlen].decode("ascii", errors="replace").strip().upper()
        p_next = o + 2 + nlen
        nxt = b.i16(p_next)
        if gid < 0:
            groups[-gid] = name
        else:
            raw.append((gid, name, _parameter_value(b, p_next + 2)))
        if nxt == 0:
            break
        if nxt < 0:
            raise FormatError(
                b.path, p_next, f"parameter {name!r} points backwards ({nxt})", "the parameter section is damaged"
            )
        o = p_next + nxt
    out: dict[str, dict[str, Any]] = {g: {} for g in groups.values()}
    for gid, name, value in raw:
        out.setdefault(groups.get(gid, f"GROUP{gid}"), {})[name] = value
    return out


def _parameter_value(b: _C3DBytes, o: int) -> Any:
    typ = b.i8(o)
    nd = b.u8(o + 1)
    dims = [b.u8(o + 2 + i) for i in range(nd)]
    o += 2 + nd
    count = int(np.prod(dims)) if dims else 1
    if typ == -1:
        b.need(o, count, "a character parameter")
        txt = b.data[o : o + count].decode("latin-1")
        if nd <= 1:
            return txt.strip()
        w = dims[0]
        return [txt[i : i + w].strip() for i in range(0, count, w)]
    if typ == 1:
        b.need(o, count, "a byte parameter")
        vals: list[Any] = list(b.data[o : o + count])
    elif typ == 2:
        vals = [b.i16(o + 2 * i) for i in range(count)]
    elif typ == 4:
        vals = [float(v) for v in b.floats(o, count)]
    else:
        raise FormatError(b.path, o - 2 - nd, f"unknown parameter data type {typ}", "expected -1, 1, 2 or 4")
    return vals[0] if nd == 0 else vals


def _number(path: Path, name: str, v: Any) -> float:
    """The first value of a numeric parameter (nested lists of a multi-dimensional one included)."""
    while isinstance(v, list) and v:
        v = v[0]
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
        raise FormatError(path, None, f"parameter {name} is not a number ({v!r:.40})",
                          "the parameter section is damaged")
    return float(v)


def read_c3d(path: str | Path, *, strict: bool = False) -> MarkerData:
    """Read the 21-marker trajectories of a C3D file; see :func:`read_markers` and the module notes.

    Parameters
    ----------
    path : path-like
        The C3D file.
    strict : bool
        Raise on a truncated data section instead of keeping the whole frames.

    Raises
    ------
    MissingInputError, FormatError
        The error names the byte offset where one is known.
    """
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    data = p.read_bytes()
    if len(data) < 512 or data[1] != 0x50:
        raise FormatError(p, 1, "not a C3D file (byte 1 is not 0x50)", "a C3D file starts with a 512-byte header")
    pstart = 512 * (data[0] - 1)
    if pstart < 512 or pstart + 4 > len(data):
        raise FormatError(p, 0, f"parameter section at block {data[0]} is outside the file")
    proc = data[pstart + 3]
    if proc not in (_PROC_INTEL, _PROC_DEC, _PROC_MIPS):
        raise FormatError(p, pstart + 3, f"unknown processor type {proc}", "expected 84 (Intel), 85 (DEC) or 86 (MIPS)")
    b = _C3DBytes(p, data, proc)
    params = _read_parameters(b, pstart)
    point = params.get("POINT", {})
    n_points = int(_number(p, "POINT:USED", point.get("USED", b.u16(2))))
    scale = _number(p, "POINT:SCALE", point.get("SCALE", b.floats(12, 1)[0]))
    rate = _number(p, "POINT:RATE", point.get("RATE", b.floats(20, 1)[0]))
    data_block = int(_number(p, "POINT:DATA_START", point.get("DATA_START", b.u16(16)))) & 0xFFFF
    first_frame, last_frame = b.u16(6), b.u16(8)
    n_frames = max(last_frame - first_frame + 1, 0)
    units = str(point.get("UNITS", "mm")).strip().lower() or "mm"
    if units not in _UNITS_TO_M:
        raise FormatError(p, None, f"POINT:UNITS {units!r} not supported", "expected mm, cm or m")
    labels = point.get("LABELS", [])
    labels = [labels] if isinstance(labels, str) else list(labels)
    analog_per_frame = b.u16(4)
    is_float = scale < 0
    wsize = 4 if is_float else 2
    frame_bytes = (4 * n_points + analog_per_frame) * wsize
    start = 512 * (data_block - 1)
    dmg = DamageCounter(str(p))
    available = (len(data) - start) // frame_bytes if frame_bytes else 0
    if available < n_frames:
        off = start + max(available, 0) * frame_bytes
        if strict:
            raise FormatError(
                p, off, f"data section holds {available} of {n_frames} frames", "the C3D file is truncated"
            )
        dmg.add("truncated_tail", off, unit="byte", n=n_frames - available)
        log.warning("%s: truncated, %d of %d frames read", p, available, n_frames)
        n_frames = max(available, 0)
    mapping = _label_mapping(p, labels[:n_points], dmg)
    words = 4 * n_points + analog_per_frame
    block = b.floats(start, n_frames * words) if is_float else b.ints(start, n_frames * words)
    pts = block.reshape(n_frames, words)[:, : 4 * n_points].reshape(n_frames, n_points, 4)
    xyz = pts[:, :, :3] * (1.0 if is_float else abs(scale)) * _UNITS_TO_M[units]
    invalid = pts[:, :, 3] < 0
    xyz[invalid] = np.nan
    markers = np.full((n_frames, N_MARKERS, 3), np.nan)
    for j, m in mapping.items():
        markers[:, m - 1] = xyz[:, j]
    frames = np.arange(first_frame, first_frame + n_frames, dtype=np.int64)
    dmg.good = int((~invalid).sum())
    _count_missing(dmg, frames, markers)
    log.debug("%s: %d frames at %.3f Hz", p, n_frames, rate)
    return frames, markers, dmg.freeze()


def _label_mapping(path: Path, labels: list[str], dmg: DamageCounter) -> dict[int, int]:
    mapping: dict[int, int] = {}
    seen: dict[int, str] = {}
    ignored: list[str] = []
    first_ignored: int | None = None
    for j, lab in enumerate(labels):
        m = _marker_from_text(lab)
        if m is None:
            ignored.append(lab)
            first_ignored = j + 1 if first_ignored is None else first_ignored
            continue
        if m in seen:
            raise FormatError(
                path, None, f"POINT:LABELS {seen[m]!r} and {lab!r} are both marker {m}", "label each marker once"
            )
        seen[m] = lab
        mapping[j] = m
    if not mapping:
        raise FormatError(
            path,
            None,
            f"no POINT:LABELS is one of the 21 markers (labels {labels[:6]}...)",
            "label points with numbers 1-21 or marker names of thesis Table 5.5",
        )
    if ignored:
        dmg.add("ignored_label", first_ignored, unit="point", n=len(ignored))
        log.warning("%s: ignored point labels %s", path, ignored)
    return mapping


_PROCESSORS = {"intel": _PROC_INTEL, "dec": _PROC_DEC, "mips": _PROC_MIPS}


def _float_bytes(values: NDArray[np.float64], proc: int) -> bytes:
    """float32 bytes for a processor type (DEC: IEEE x 4 with the 16-bit halves swapped)."""
    if proc == _PROC_MIPS:
        return np.asarray(values, dtype=">f4").tobytes()
    if proc == _PROC_DEC:
        raw = np.asarray(np.asarray(values, dtype=np.float64) * 4.0, dtype="<f4").view(np.uint8)
        return raw.reshape(-1, 2, 2)[:, ::-1, :].tobytes()
    return np.asarray(values, dtype="<f4").tobytes()


def _c3d_record(name: str, gid: int, body: bytes, e: str) -> bytes:
    nb = name.upper().encode("ascii")
    rest = body + b"\x00"  # no description
    return struct.pack("bb", len(nb), gid) + nb + struct.pack(e + "h", len(rest) + 2) + rest


def _c3d_param(name: str, gid: int, value: Any, typ: int, proc: int) -> bytes:
    e = ">" if proc == _PROC_MIPS else "<"
    if typ == -1:
        items = [value] if isinstance(value, str) else list(value)
        w = max(1, max(len(s) for s in items))
        txt = b"".join(s.ljust(w).encode("ascii") for s in items)
        dims = [w] if isinstance(value, str) else [w, len(items)]
        body = struct.pack("bB", -1, len(dims)) + bytes(dims) + txt
    elif typ == 2:
        # 16-bit counts above 32767 (POINT:FRAMES) are read back as unsigned
        body = struct.pack("bB", 2, 0) + struct.pack(e + "H", int(value) & 0xFFFF)
    else:
        body = struct.pack("bB", 4, 0) + _float_bytes(np.array([value]), proc)
    return _c3d_record(name, gid, body, e)


def write_c3d(
    path: str | Path,
    markers: NDArray[np.float64],
    /,
    *,
    rate_hz: float,
    first_frame: int = 1,
    integer_scale_mm: float | None = None,
    labels: Sequence[str] | None = None,
    processor: str = "intel",
) -> Path:
    """Write the 21 markers (metres, NaN = invalid) as a C3D file in mm, atomically.

    Parameters
    ----------
    path : path-like
        Target file.
    markers : ndarray, shape (n_frames, 21, 3)
        Positions (m).
    rate_hz : float
        Frame rate.
    first_frame : int
        Number of the first frame (1-65535).
    integer_scale_mm : float, optional
        Write scaled 16-bit integers (mm per count) instead of floats.
    labels : sequence of 21 str, optional
        Point labels; default the marker names.
    processor : {"intel", "dec", "mips"}
        Byte order / float format of the file (the readers of the
        1990s-2000s lab systems wrote all three).
    """
    _, m = _check_write(np.arange(np.asarray(markers).shape[0]), markers)
    n = m.shape[0]
    if not (first_frame >= 1 and first_frame + n - 1 <= 65535):
        raise ParameterError("first_frame", "first and last frame must lie in 1-65535")
    labs = list(labels) if labels is not None else [s.upper() for s in MARKERS]
    if len(labs) != N_MARKERS:
        raise ParameterError("labels", f"must name 21 points, got {len(labs)}")
    if processor not in _PROCESSORS:
        raise ParameterError("processor", f"must be one of 'intel', 'dec', 'mips', got {processor!r}")
    proc = _PROCESSORS[processor]
    e = ">" if proc == _PROC_MIPS else "<"
    scale = -1.0 if integer_scale_mm is None else float(integer_scale_mm)

    def section(data_start: int) -> bytes:
        params = [
            _c3d_record("POINT", -1, b"", e),
            _c3d_param("USED", 1, N_MARKERS, 2, proc),
            _c3d_param("SCALE", 1, scale, 4, proc),
            _c3d_param("RATE", 1, rate_hz, 4, proc),
            _c3d_param("FRAMES", 1, n, 2, proc),
            _c3d_param("DATA_START", 1, data_start, 2, proc),
            _c3d_param("UNITS", 1, "mm", -1, proc),
            _c3d_param("LABELS", 1, labs, -1, proc),
            _c3d_record("ANALOG", -2, b"", e),
            _c3d_param("USED", 2, 0, 2, proc),
        ]
        return b"".join(params) + b"\x00\x00"

    n_pblocks = (4 + len(section(0)) + 511) // 512
    data_start = 2 + n_pblocks
    psec = (bytes([1, 0x50, n_pblocks, proc]) + section(data_start)).ljust(512 * n_pblocks, b"\x00")
    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    struct.pack_into(e + "HHHHH", header, 2, N_MARKERS, 0, first_frame, first_frame + n - 1, 10)
    header[12:16] = _float_bytes(np.array([scale]), proc)
    struct.pack_into(e + "HH", header, 16, data_start, 0)
    header[20:24] = _float_bytes(np.array([rate_hz]), proc)
    mm = m * 1000.0
    bad = np.asarray(np.isnan(mm).any(axis=2), dtype=bool)
    rec = np.zeros((n, N_MARKERS, 4))
    rec[:, :, :3] = np.where(bad[:, :, None], 0.0, mm)
    rec[:, :, 3] = np.where(bad, -1.0, 0.0)
    if integer_scale_mm is None:
        payload = _float_bytes(rec.ravel(), proc)
    else:
        rec[:, :, :3] /= scale
        if np.abs(rec).max(initial=0.0) > 32767:
            raise ParameterError("integer_scale_mm", f"{scale} mm per count overflows 16 bits for these positions")
        payload = np.round(rec).astype(e + "i2").tobytes()
    payload = payload.ljust(-(-len(payload) // 512) * 512, b"\x00")
    return write_bytes_atomic(path, bytes(header) + psec + payload)
