"""The column layer of Xsens ASCII exports: rows to columns, names, units, time.

* :func:`scan_body` / :func:`parse_body`: a vectorised pre-scan of the data
  rows (field counts, stray characters, decimal commas) that finds damaged
  lines without a per-line Python loop, then one bulk parse (pyarrow CSV).
* :func:`map_column` / :func:`export_name`: export column names <-> canonical
  names and unit factors.
* :func:`unwrap_counter`, :func:`utc_seconds_from_parts`: the time columns.

MT Manager (2019.x, 2022.x) and the older MT Software (about 2009-2012, used
with the MTi-G and the Xbus Master + MTx) name their export columns in a few
spellings: ``Counter`` / ``PacketCounter``, ``Quat_w`` / ``Quat_q0``,
``Mat[1][1]``, ``Latitude``, ``FreeAcc_E`` ... This module maps each spelling
onto the canonical names of :mod:`trialproc.io.xsens_log` and says how to
convert the value to SI, and back (for the writer).

Units as exported (MT Manager User Manual, "Exporting ASCII files"; the MT
Software of the MTi-G era used the same calibrated units): acceleration m/s^2,
rate of turn rad/s, magnetic field a.u. (normalised to the field at
calibration), Euler angles deg, latitude/longitude deg, altitude m, velocity
m/s, temperature degC, pressure Pa. A unit written after a name, e.g.
``Roll (deg)`` or ``Pressure [hPa]``, overrides the default.
"""

from __future__ import annotations

import io
import logging
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from ..errors import FormatError
from ..types import DamageCounter

__all__ = [
    "ColumnSpec",
    "UNIT_FACTORS",
    "DEVICE_PREFIX_RE",
    "map_column",
    "split_device_prefix",
    "export_name",
    "UTC_PARTS",
    "unwrap_counter",
    "utc_seconds_from_parts",
    "utc_parts_from_seconds",
    "to_export_units",
    "LineTally",
    "BodyScan",
    "scan_body",
    "parse_body",
    "FullScanNeededError",
    "BULK_PARSER",
]

log = logging.getLogger("trialproc.io.xsens_ascii")


#: multiply a value in this unit by the factor to get SI
UNIT_FACTORS: dict[str, float] = {
    "deg": np.pi / 180.0,
    "rad": 1.0,
    "deg/s": np.pi / 180.0,
    "rad/s": 1.0,
    "m/s^2": 1.0,
    "m/s2": 1.0,
    "g": 9.80665,
    "m": 1.0,
    "m/s": 1.0,
    "pa": 1.0,
    "hpa": 100.0,
    "mbar": 100.0,
    "kpa": 1000.0,
    "bar": 1.0e5,
    "degc": 1.0,
    "c": 1.0,
    "a.u.": 1.0,
    "au": 1.0,
}

#: parts of a UTC timestamp, in the order they are written
UTC_PARTS: tuple[str, ...] = ("nano", "year", "month", "day", "hour", "minute", "second", "valid")

#: ``00300A02_Acc_X``, ``00300A02 Acc_X``, ``[00300A02]Acc_X``, ``00300A02:Acc_X``
DEVICE_PREFIX_RE = re.compile(r"^\[?([0-9A-Fa-f]{8})\]?[_:\s\-]+(.+)$")
_UNIT_RE = re.compile(r"^(.*?)\s*[\(\[]\s*([^\)\]]+?)\s*[\)\]]\s*$")
_VECTOR_RE = re.compile(r"^([a-z_]+?)_?(q?[0-3]|[a-z])$")
_MAT_RE = re.compile(r"^(?:mat|rotmat|rm)\s*[\[_]?\s*([123])\s*[\]_,]?\s*\[?\s*([123])\s*\]?$")


@dataclass(frozen=True)
class ColumnSpec:
    """How one export column maps onto trialproc.

    Attributes
    ----------
    canonical : str
        Canonical name (``"acc_x"``), or ``"utc:<part>"`` for a part of a UTC
        timestamp (combined later into ``utc_time``), or ``"device"`` for a
        device-id column.
    factor : float
        Multiply the exported value by this to get SI.
    """

    canonical: str
    factor: float = 1.0


def _axis_map(suffix: str, global_frame: str) -> str | None:
    """Map an axis suffix (x/y/z or E/N/U/D/W...) onto x/y/z."""
    s = suffix.lower()
    if s in ("x", "y", "z"):
        return s
    frame = global_frame.upper() if global_frame else "ENU"
    letters = frame.lower()
    if s in letters:
        return "xyz"[letters.index(s)]
    if s in "enu":  # default ENU when the frame does not hold the letter
        return "xyz"["enu".index(s)]
    return None


def _quat_part(s: str) -> str | None:
    s = s[1:] if len(s) == 2 and s[0] == "q" else s
    table = {"0": "w", "1": "x", "2": "y", "3": "z", "w": "w", "x": "x", "y": "y", "z": "z"}
    return table.get(s.lower())


def _base_spec(key: str, global_frame: str) -> tuple[str, str] | None:
    """Canonical name and default unit of a lower-case, unit-stripped name."""
    k = key.strip().lower().replace(" ", "_")
    fixed: dict[str, tuple[str, str]] = {
        "counter": ("packet_counter", "count"),
        "packetcounter": ("packet_counter", "count"),
        "packet_counter": ("packet_counter", "count"),
        "samplecounter": ("packet_counter", "count"),
        "sampletimefine": ("sample_time_fine", "count"),
        "sample_time_fine": ("sample_time_fine", "count"),
        "roll": ("roll", "deg"),
        "pitch": ("pitch", "deg"),
        "yaw": ("yaw", "deg"),
        "euler_x": ("roll", "deg"),
        "euler_y": ("pitch", "deg"),
        "euler_z": ("yaw", "deg"),
        "latitude": ("lat", "deg"),
        "lat": ("lat", "deg"),
        "longitude": ("lon", "deg"),
        "lon": ("lon", "deg"),
        "altitude": ("alt", "m"),
        "alt": ("alt", "m"),
        "temperature": ("temp", "degc"),
        "temp": ("temp", "degc"),
        "pressure": ("pressure", "pa"),
        "baro_pressure": ("pressure", "pa"),
        "statusword": ("status", "count"),
        "status": ("status", "count"),
        "statusbyte": ("status", "count"),
        "deviceid": ("device", "count"),
        "device_id": ("device", "count"),
        "device": ("device", "count"),
    }
    if k in fixed:
        return fixed[k]
    if k.startswith("utc_"):
        k = k[4:]
    if k in UTC_PARTS:
        return (f"utc:{k}", "count")
    m = _MAT_RE.match(k)
    if m:
        return (f"rm_{m.group(1)}{m.group(2)}", "1")
    m = _VECTOR_RE.match(k)
    if not m:
        return None
    stem, sfx = m.group(1), m.group(2)
    vectors = {
        "acc": ("acc", "m/s^2"),
        "freeacc": ("free_acc", "m/s^2"),
        "free_acc": ("free_acc", "m/s^2"),
        "gyr": ("gyr", "rad/s"),
        "mag": ("mag", "a.u."),
        "velinc": ("dv", "m/s"),
        "dv": ("dv", "m/s"),
        "vel": ("vel", "m/s"),
    }
    if stem in vectors:
        axis = _axis_map(sfx, global_frame)
        return None if axis is None else (f"{vectors[stem][0]}_{axis}", vectors[stem][1])
    quats = {"quat": "q", "q": "q", "oriinc": "dq", "dq": "dq"}
    if stem in quats:
        part = _quat_part(sfx)
        return None if part is None else (f"{quats[stem]}_{part}", "1")
    return None


def map_column(name: str, *, global_frame: str = "ENU") -> ColumnSpec | None:
    """Map one export column name (without device prefix) onto trialproc.

    Parameters
    ----------
    name : str
        The name as written, e.g. ``"Acc_X"``, ``"Mat[2][1]"``, ``"Roll (deg)"``.
    global_frame : str
        The export's coordinate system (``"ENU"``, ``"NED"``, ``"NWU"``); decides
        which of ``FreeAcc_E/N/U`` or ``Vel_N/E/D`` is x, y and z.

    Returns
    -------
    ColumnSpec or None
        None for a column trialproc does not know (it is skipped and listed in
        the header as ``"ignored_columns"``).
    """
    raw = name.strip()
    unit: str | None = None
    spec = _base_spec(raw, global_frame)
    if spec is None:
        m = _UNIT_RE.match(raw)
        if m and m.group(2).strip().lower() in UNIT_FACTORS:
            unit = m.group(2).strip().lower()
            spec = _base_spec(m.group(1), global_frame)
    if spec is None:
        return None
    canonical, default_unit = spec
    factor = UNIT_FACTORS.get(unit if unit is not None else default_unit, 1.0)
    return ColumnSpec(canonical, factor)


def split_device_prefix(name: str) -> tuple[str | None, str]:
    """Split ``"00300A02_Acc_X"`` into ``("00300A02", "Acc_X")``.

    A name with no 8-hex-digit prefix returns ``(None, name)``.
    """
    m = DEVICE_PREFIX_RE.match(name.strip())
    if m is None or map_column(m.group(2)) is None:
        return None, name
    return m.group(1).upper(), m.group(2)


def export_name(canonical: str, *, flavour: str, global_frame: str = "ENU") -> str:
    """The column name the writer uses for a canonical column.

    Parameters
    ----------
    canonical : str
        Canonical name (``"q_w"``, ``"rm_21"``, ``"vel_x"``) or ``"utc:<part>"``.
    flavour : {"mtm2022", "mt-software-2009"}
        Which software's spelling to imitate.
    global_frame : str
        Axis letters of global-frame vectors in ``"mtm2022"`` (``Vel_E``...).
    """
    old = flavour == "mt-software-2009"
    simple = {
        "packet_counter": "Counter" if old else "PacketCounter",
        "sample_time_fine": "SampleTimeFine",
        "roll": "Roll",
        "pitch": "Pitch",
        "yaw": "Yaw",
        "lat": "Latitude",
        "lon": "Longitude",
        "alt": "Altitude",
        "temp": "Temp" if old else "Temperature",
        "pressure": "Pressure",
        "status": "Status" if old else "StatusWord",
    }
    if canonical in simple:
        return simple[canonical]
    if canonical.startswith("utc:"):
        return "UTC_" + canonical[4:].capitalize()
    if canonical.startswith("rm_"):
        return f"Mat[{canonical[3]}][{canonical[4]}]"
    stem, _, sfx = canonical.rpartition("_")
    if stem in ("q", "dq"):
        idx = "wxyz".index(sfx)
        if stem == "q":
            return f"Quat_{sfx}" if old else f"Quat_q{idx}"
        return f"OriInc_q{idx}"
    names = {"acc": "Acc", "gyr": "Gyr", "mag": "Mag", "dv": "VelInc", "free_acc": "FreeAcc", "vel": "Vel"}
    if stem in names:
        axis = sfx.upper()
        if stem in ("free_acc", "vel") and not old:
            frame = (global_frame or "ENU").upper()
            axis = frame["xyz".index(sfx)] if len(frame) == 3 else axis
        return f"{names[stem]}_{axis}"
    raise KeyError(canonical)


# ----------------------------------------------------------------------------------------------- time columns


def unwrap_counter(x: NDArray[np.float64], wrap: int) -> NDArray[np.int64]:
    """Unwrap a wrapping counter (16-bit packet counter, 32-bit SampleTimeFine).

    Parameters
    ----------
    x : ndarray, shape (n,)
        Raw counter values (whole numbers, finite).
    wrap : int
        Counter modulus (``2**16`` or ``2**32``).

    Returns
    -------
    ndarray of int64, shape (n,)
        ``x[0]`` plus the cumulated steps, each step taken modulo ``wrap`` into
        ``[-wrap/2, wrap/2)``: a step of more than half the range is read as
        going backwards (a re-ordered row), not as a huge gap.
    """
    v = x.astype(np.int64)
    if len(v) < 2:
        return v
    d = np.diff(v)
    d = (d + wrap // 2) % wrap - wrap // 2
    return np.concatenate(([v[0]], v[0] + np.cumsum(d)))


def _days_from_civil(y: NDArray[np.float64], m: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
    """Days since 1970-01-01 of a proleptic Gregorian date.

    Algorithm ``days_from_civil`` of H. Hinnant, "chrono-Compatible Low-Level
    Date Algorithms" (2013), in floating point.
    """
    y = y - (m <= 2)
    era = np.floor(y / 400.0)
    yoe = y - era * 400.0
    mp = (m + 9.0) % 12.0
    doy = np.floor((153.0 * mp + 2.0) / 5.0) + d - 1.0
    doe = yoe * 365.0 + np.floor(yoe / 4.0) - np.floor(yoe / 100.0) + doy
    return era * 146097.0 + doe - 719468.0


def _civil_from_days(z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Inverse of :func:`_days_from_civil` (Hinnant's ``civil_from_days``)."""
    z = z + 719468.0
    era = np.floor(z / 146097.0)
    doe = z - era * 146097.0
    yoe = np.floor((doe - np.floor(doe / 1460.0) + np.floor(doe / 36524.0) - np.floor(doe / 146096.0)) / 365.0)
    doy = doe - (365.0 * yoe + np.floor(yoe / 4.0) - np.floor(yoe / 100.0))
    mp = np.floor((5.0 * doy + 2.0) / 153.0)
    d = doy - np.floor((153.0 * mp + 2.0) / 5.0) + 1.0
    m = np.where(mp < 10.0, mp + 3.0, mp - 9.0)
    return yoe + era * 400.0 + (m <= 2), m, d


def utc_seconds_from_parts(parts: Mapping[str, NDArray[np.float64]], n: int) -> NDArray[np.float64] | None:
    """UTC time (s since the Unix epoch) from ``UTC_Year`` ... ``UTC_Nano`` columns.

    Parameters
    ----------
    parts : Mapping[str, ndarray]
        Keys of :data:`UTC_PARTS` (``"year"``, ``"month"``, ``"day"`` needed;
        ``"hour"``, ``"minute"``, ``"second"``, ``"nano"`` default to 0).
    n : int
        Number of rows.

    Returns
    -------
    ndarray, shape (n,), or None
        None when year, month or day is missing; NaN where a part is NaN.
    """
    if not all(k in parts for k in ("year", "month", "day")):
        return None
    zero = np.zeros(n)
    sec = parts.get("second", zero)
    whole = _days_from_civil(parts["year"], parts["month"], parts["day"]) * 86400.0
    whole = whole + parts.get("hour", zero) * 3600.0 + parts.get("minute", zero) * 60.0 + np.floor(sec)
    return whole + ((sec - np.floor(sec)) + parts.get("nano", zero) * 1e-9)


def utc_parts_from_seconds(utc: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Split UTC seconds since the epoch into the export's UTC columns.

    The whole seconds go into year ... second and the rest into ``nano``
    (ns, rounded), so :func:`utc_seconds_from_parts` gives back the same
    float for any time after 1970 (1 ns is far below the float spacing).
    """
    whole = np.floor(utc)
    nano = np.round((utc - whole) * 1e9)
    carry = nano >= 1e9
    whole = np.where(carry, whole + 1.0, whole)
    nano = np.where(carry, nano - 1e9, nano)
    days = np.floor(whole / 86400.0)
    sod = whole - days * 86400.0
    y, m, d = _civil_from_days(days)
    hour = np.floor(sod / 3600.0)
    minute = np.floor((sod - hour * 3600.0) / 60.0)
    second = sod - hour * 3600.0 - minute * 60.0
    return {"nano": nano, "year": y, "month": m, "day": d, "hour": hour, "minute": minute, "second": second}


def to_export_units(x: NDArray[np.float64], factor: float) -> NDArray[np.float64]:
    """SI values to export units, chosen so that ``result * factor == x`` where possible.

    Parameters
    ----------
    x : ndarray
        Values in SI.
    factor : float
        The reader's conversion (export unit -> SI), > 0.

    Returns
    -------
    ndarray
        ``x / factor``, nudged by up to four ulps so the reader's product gives
        back ``x`` bit for bit whenever such a float exists.
    """
    if factor == 1.0:
        return x
    d = x / factor
    for _ in range(4):
        back = d * factor
        off = np.isfinite(x) & (back != x)
        if not off.any():
            break
        d[off] = np.nextafter(d[off], np.where(back[off] < x[off], np.inf, -np.inf))
    return d


# ----------------------------------------------------------------------------------------------- damage


class LineTally:
    """A :class:`DamageCounter` that logs, and raises instead when strict."""

    def __init__(self, path: Path, strict: bool) -> None:
        self.path = path
        self.strict = strict
        self.counter = DamageCounter(path.name)

    def add(self, kind: str, line: int | None, what: str, hint: str, *, n: int = 1) -> None:
        if n <= 0:
            return
        if self.strict:
            raise FormatError(self.path, line, what, hint + " (strict=True refuses damaged input)", unit="line")
        log.warning("%s: %s x%d, first at line %s: %s", self.path.name, kind, n, line, what)
        self.counter.add(kind, line, unit="line", n=n)


# ----------------------------------------------------------------------------------------------- body


@dataclass(frozen=True)
class BodyScan:
    """The data rows that passed the pre-scan, ready for the bulk parser."""

    body: bytes
    lines: NDArray[np.int64]  # 1-based file line number of each kept row
    n_raw: int  # fields per row as written (one more than the names with a trailing delimiter)
    delim: str
    decimal: str
    quick: bool = False  # found clean by whole-buffer counts only


def _allowed_table(delim: str, hex_ids: bool) -> NDArray[np.bool_]:
    ok = np.zeros(256, dtype=bool)
    chars = b"0123456789.,-+eE \tNaniIf" + delim.encode()
    if hex_ids:
        chars += b"ABCDEFabcdef"
    ok[np.frombuffer(chars, dtype=np.uint8)] = True
    ok[10] = True
    return ok


def scan_body(
    path: Path,
    body: bytes,
    names_line: str,
    *,
    delim: str,
    n_names: int,
    first_line: int,
    hex_ids: bool,
    tally: LineTally,
    full: bool = False,
) -> BodyScan:
    """Find the sound data rows with vectorised byte arithmetic (no per-line loop on clean input).

    Without ``full``, a clean body is recognised by whole-buffer counts alone
    (no stray byte, no blank line, delimiters = rows x fields); if the bulk
    parser then still finds a row of the wrong width, :func:`parse_body`
    raises :class:`FullScanNeededError` and the caller scans again with ``full=True``.
    """
    if not full:
        quick = _quick_scan(body, delim=delim, n_names=n_names, first_line=first_line, hex_ids=hex_ids)
        if quick is not None:
            return quick
    buf = np.frombuffer(body, dtype=np.uint8)
    terminated = body.endswith(b"\n")
    nl = np.flatnonzero(buf == 10)
    ends = nl if terminated or not len(buf) else np.append(nl, len(buf))
    starts = np.concatenate(([0], nl + 1))[: len(ends)]
    nonempty = (ends - starts) > 0
    code = ord(delim)
    dpos = np.flatnonzero(buf == code)
    raw = np.searchsorted(dpos, ends) - np.searchsorted(dpos, starts) + 1
    trailing = nonempty & (buf[np.maximum(ends - 1, 0)] == code) if len(buf) else nonempty
    bad_chars = np.zeros(len(ends), dtype=bool)
    bad_chars[np.searchsorted(ends, np.flatnonzero(~_allowed_table(delim, hex_ids)[buf]), side="right")] = True
    # one field per name (the last ones may be empty: columns without a value in that row), or one more
    # after the trailing delimiter the old software ends every row with
    fit = nonempty & ~bad_chars & ((raw == n_names) | (trailing & (raw == n_names + 1)))
    if not fit.any():
        _raise_undecodable(path, body, starts, ends, nonempty, n_names, delim, first_line)
    n_raw = int(np.bincount(raw[fit]).argmax())
    good = fit & (raw == n_raw)
    bad = nonempty & ~good
    if bad.sum() > max(10, nonempty.sum() // 2):
        _raise_undecodable(path, body, starts[bad], ends[bad], nonempty[bad], n_names, delim,
                           first_line + int(np.flatnonzero(bad)[0]))
    if bad.any():
        _classify_bad_lines(body, starts, ends, np.flatnonzero(bad), names_line, terminated, first_line, tally)
    decimal = _detect_decimal(path, buf, ends, good, delim, first_line)
    idx = np.flatnonzero(good)
    if bad.any() or not nonempty.all():
        cut = np.flatnonzero(np.diff(idx) != 1)
        run_first = np.concatenate(([0], cut + 1))
        run_last = np.concatenate((cut, [len(idx) - 1]))
        # each run of good lines is one slice, newline included (the file's last line may have none)
        pieces = [body[starts[idx[a]]: ends[idx[b]] + 1] for a, b in zip(run_first, run_last, strict=True)]
        clean = b"".join(pieces)
        if not clean.endswith(b"\n"):
            clean += b"\n"
    else:
        clean = body
    return BodyScan(clean, (idx + first_line).astype(np.int64), n_raw, delim, decimal)


class FullScanNeededError(Exception):
    """Internal: the quick scan let through a row the bulk parser refused."""


def _quick_scan(body: bytes, *, delim: str, n_names: int, first_line: int, hex_ids: bool) -> BodyScan | None:
    """The scan result of a clean body from C-speed whole-buffer counts, or None to do the full scan."""
    if body.endswith(b"\n\n"):  # blank lines after the last row are no damage
        body = body.rstrip(b"\n") + b"\n"
    if not body or body.isspace() or body.startswith(b"\n") or b"\n\n" in body:
        return None
    table = _allowed_table(delim, hex_ids)
    if delim != ",":
        table[ord(",")] = False  # a decimal comma needs the full scan's row-by-row check
    if body.translate(None, np.flatnonzero(table).astype(np.uint8).tobytes()):
        return None
    code = delim.encode()
    first = body[: body.find(b"\n")] if b"\n" in body else body
    n_raw = first.count(code) + 1
    if n_raw != n_names and not (first.endswith(code) and n_raw == n_names + 1):
        return None
    n_lines = body.count(b"\n") + (0 if body.endswith(b"\n") else 1)
    if body.count(code) != n_lines * (n_raw - 1):
        return None
    lines = np.arange(first_line, first_line + n_lines, dtype=np.int64)
    return BodyScan(body, lines, n_raw, delim, ".", quick=True)


def _classify_bad_lines(
    body: bytes,
    starts: NDArray[np.int64],
    ends: NDArray[np.int64],
    bad: NDArray[np.int64],
    names_line: str,
    terminated: bool,
    first_line: int,
    tally: LineTally,
) -> None:
    found: dict[str, list[int]] = {}
    last = len(ends) - 1
    for i in bad.tolist():
        text = body[starts[i]: ends[i]].decode("utf-8", errors="replace").strip()
        if i == last and not terminated:
            kind = "truncated_tail"
        elif text.startswith("//") or text == names_line:
            kind = "repeated_header"
        else:
            kind = "garbage_line"
        found.setdefault(kind, []).append(i + first_line)
    texts = {
        "truncated_tail": ("the last line is cut short", "it is dropped; the recording probably stopped mid-write"),
        "repeated_header": ("header lines repeated inside the data", "they are skipped; were two exports joined?"),
        "garbage_line": ("lines that are not data rows", "they are skipped"),
    }
    for kind, where in found.items():
        tally.add(kind, where[0], texts[kind][0], texts[kind][1], n=len(where))


def _detect_decimal(
    path: Path, buf: NDArray[np.uint8], ends: NDArray[np.int64], good: NDArray[np.bool_], delim: str, first_line: int
) -> str:
    """``","`` when the rows use decimal commas (``1,234`` with a ``;`` or tab delimiter)."""
    if delim == "," or not (buf == ord(",")).any():
        return "."
    rows_with = {}
    for mark in (",", "."):
        pos = np.flatnonzero(buf == ord(mark))
        li = np.searchsorted(ends, pos, side="right")
        rows_with[mark] = li[good[li]] if len(li) else li
    if not len(rows_with[","]):
        return "."
    if len(rows_with["."]):
        line = first_line + int(max(rows_with[","][0], rows_with["."][0]))
        raise FormatError(path, line, "both decimal commas and decimal points in the data rows",
                          "export again with one number format (MT Manager: Preferences > Exporters)", unit="line")
    return ","


def _raise_undecodable(
    path: Path,
    body: bytes,
    starts: NDArray[np.int64],
    ends: NDArray[np.int64],
    nonempty: NDArray[np.bool_],
    n_names: int,
    delim: str,
    line: int,
) -> None:
    """Explain why (almost) no row matches the column header, and raise."""
    rows = np.flatnonzero(nonempty)
    if not len(rows):
        raise FormatError(path, line, "no data rows after the column header",
                          "the export is empty; export the recording again", unit="line")
    i = int(rows[0])
    text = body[starts[i]: ends[i]].decode("utf-8", errors="replace").rstrip("\r\n")
    counts = {d: text.count(d) for d in ("\t", ";", ",", " ")}
    row_delim = max(counts, key=lambda d: counts[d])
    shown = {"\t": "tabs", ";": "';'", ",": "','", " ": "spaces"}
    n_row = text.count(delim) + 1 - (text.endswith(delim) and text.count(delim) + 1 > n_names)
    what = f"data row has {n_row} field(s) but the column header names {n_names}"
    if counts[row_delim] and row_delim != delim and counts[delim] == 0:
        hint = f"the rows are separated by {shown[row_delim]} but the column header by {shown[delim]}; export again"
    elif delim == "," and n_row > n_names:
        hint = "decimal commas with a ',' delimiter are ambiguous; export with ';' or tab as delimiter"
    else:
        hint = "expected one numeric value per column name in each row; is this a complete Xsens export?"
    raise FormatError(path, line + i, what, hint, unit="line")


#: missing-value spellings of the exports (MT Manager writes ``NaN`` with tabs, nothing with ``;``)
_NULLS = ["", "NaN", "nan", "-nan", "-NaN", "NAN"]
#: pandas >= 3 parses floats with fast_float (correctly rounded) in its C engine and is the faster
#: bulk parser here; older pandas rounds some 17-digit decimals off by an ulp, so use pyarrow there
BULK_PARSER = "pandas" if int(pd.__version__.split(".")[0]) >= 3 else "pyarrow"


def parse_body(
    path: Path, scan: BodyScan, specs: list[tuple[str | None, ColumnSpec] | None], tally: LineTally
) -> tuple[dict[int, NDArray[Any]], NDArray[np.int64]]:
    """Parse the kept rows in bulk: column index -> values, and their line numbers.

    Raises :class:`FullScanNeededError` when a quick-scanned body holds a row
    the parser refuses; rows with malformed numbers in a fully scanned body
    are found column by column, counted as ``"garbage_line"`` and dropped.
    """
    names = [f"c{i}" for i in range(scan.n_raw)]
    wanted = [i for i, s in enumerate(specs) if s is not None]
    text_cols = {i for i in wanted if specs[i][1].canonical == "device"}  # type: ignore[index]
    if not scan.body:
        return {i: np.empty(0) for i in wanted}, scan.lines
    try:
        out = _read_bulk(scan, names, wanted, text_cols)
    except ValueError as err:  # pyarrow.ArrowInvalid and pandas' ParserError are ValueErrors
        if scan.quick:
            raise FullScanNeededError(str(err)) from err
        return _parse_body_slowly(scan, names, wanted, specs, _NULLS, tally)
    return out, scan.lines


def _read_bulk(scan: BodyScan, names: list[str], wanted: list[int], text_cols: set[int]) -> dict[int, NDArray[Any]]:
    if BULK_PARSER == "pandas":
        # after a quick scan every column is parsed: with usecols the C engine pads short rows silently,
        # without it a row of the wrong width raises, which sends the body to the full scan
        # (letting the engine infer the numeric types is faster than forcing float64; a column that comes
        # back as text holds a malformed number and is refused below)
        use = None if scan.quick else [names[i] for i in wanted]
        frame = pd.read_csv(io.BytesIO(scan.body), sep=scan.delim, header=None, names=names, usecols=use,
                            dtype={names[i]: str for i in text_cols} or None, na_values=_NULLS,
                            keep_default_na=False, decimal=scan.decimal, quoting=3, engine="c", index_col=False)
        parsed: dict[int, NDArray[Any]] = {}
        for i in wanted:
            col = frame[names[i]]
            if i in text_cols:
                parsed[i] = col.to_numpy()
            elif col.dtype.kind in "fiub":
                parsed[i] = col.to_numpy(dtype=np.float64)
            else:
                raise ValueError(f"column {i + 1} holds a value that is not a number")
        return parsed
    import pyarrow as pa
    import pyarrow.csv as pacsv

    types = {names[i]: (pa.string() if i in text_cols else pa.float64()) for i in wanted}
    read = pacsv.ReadOptions(column_names=names, block_size=1 << 20)
    parse = pacsv.ParseOptions(delimiter=scan.delim, quote_char=False)
    conv = pacsv.ConvertOptions(column_types=types, include_columns=[names[i] for i in wanted], null_values=_NULLS,
                                decimal_point=scan.decimal, strings_can_be_null=False)
    table = pacsv.read_csv(io.BytesIO(scan.body), read_options=read, parse_options=parse, convert_options=conv)
    out: dict[int, NDArray[Any]] = {}
    for i in wanted:
        col = table.column(names[i]).to_numpy(zero_copy_only=False)
        out[i] = col if i in text_cols else np.asarray(col, dtype=np.float64)
    return out


def _parse_body_slowly(
    scan: BodyScan,
    names: list[str],
    wanted: list[int],
    specs: list[tuple[str | None, ColumnSpec] | None],
    nulls: list[str],
    tally: LineTally,
) -> tuple[dict[int, NDArray[Any]], NDArray[np.int64]]:
    """Rows with a malformed number (``1.2.3``, a cut exponent): find them, count them, drop them."""
    frame = pd.read_csv(io.BytesIO(scan.body), sep=scan.delim, header=None, names=names, dtype=str,
                        keep_default_na=False, quoting=3, engine="c")
    bad = np.zeros(len(frame), dtype=bool)
    out: dict[int, NDArray[Any]] = {}
    for i in wanted:
        text = frame[names[i]].str.strip()
        if specs[i][1].canonical == "device":  # type: ignore[index]
            out[i] = text.to_numpy()
            continue
        if scan.decimal == ",":
            text = text.str.replace(",", ".", regex=False)
        num = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
        bad |= np.isnan(num) & ~text.isin(nulls).to_numpy()
        out[i] = num
    if bad.any():
        tally.add("garbage_line", int(scan.lines[bad][0]), "rows with malformed numbers",
                  "they are skipped", n=int(bad.sum()))
    return {i: v[~bad] for i, v in out.items()}, scan.lines[~bad]
