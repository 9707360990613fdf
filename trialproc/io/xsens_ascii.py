"""Xsens ASCII exports: read them into an :class:`XsensLog`, and write them.

Two families of export exist (both tab- or ``;``-separated text):

* MT Manager 2019.x / 2022.x: a long indented ``//`` header (software and XDA
  versions, ``DeviceId``, product code, firmware, filter profile, coordinate
  system), then ``PacketCounter``, ``SampleTimeFine``, ``Acc_X`` ...; missing
  values written ``NaN`` (tab) or left empty (``;``). One file per device,
  named ``..._<device id>.txt``.
* MT Software / MT Manager of the MTi-G and Xbus Master era (about 2009-2012):
  ``// Start Time:``, ``// Sample rate: 50.0Hz``, ``// Scenario:``,
  ``// Firmware Version:``, a ``Counter`` column, data rows ending in a tab.

Several devices in one file are read from device-id prefixed column groups
(``00300A02_Acc_X``) or from a device-id column. Columns are mapped onto the
canonical names of :mod:`trialproc.io.xsens_log` (see
:mod:`trialproc.io.xsens_ascii_columns`) and converted to SI.

The numeric body is parsed in bulk (pandas' C engine, or pyarrow's CSV reader
on pandas < 3); damage is found by a pre-scan of the bytes (whole-buffer
counts, then per-line field counts and stray characters in numpy when
something is off), so a clean file never goes through a per-line Python loop.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from .._check import check_option, check_positive
from ..errors import FormatError, MissingInputError, ParameterError
from ..types import Damage, Stream
from .atomic import atomic_path
from .xsens_ascii_columns import (
    BodyScan,
    ColumnSpec,
    FullScanNeededError,
    LineTally,
    export_name,
    map_column,
    parse_body,
    scan_body,
    split_device_prefix,
    to_export_units,
    unwrap_counter,
    utc_parts_from_seconds,
    utc_seconds_from_parts,
)
from .xsens_log import CANONICAL_UNITS, XsensLog, mask_not_measured

__all__ = ["read_xsens_ascii", "write_xsens_ascii", "FLAVOURS"]

log = logging.getLogger(__name__)

#: what :func:`write_xsens_ascii` can imitate
FLAVOURS: tuple[str, ...] = ("mtm2022", "mt-software-2009")

#: SampleTimeFine runs at 10 kHz and wraps at 2^32 (MT Low-Level Communication Protocol, "SampleTimeFine")
_STF_HZ = 10_000.0
_STF_WRAP = 2**32
#: the packet counter is 16 bits
_COUNTER_WRAP = 2**16
_FILE_ID_RE = re.compile(r"_([0-9A-Fa-f]{8})\.[A-Za-z0-9]+$")
_RATE_RE = re.compile(r"([-+]?\d+(?:[.,]\d*)?)\s*(?:hz)?", re.IGNORECASE)
_TIME_COLUMNS = ("packet_counter", "sample_time_fine")


# ----------------------------------------------------------------------------------------------- header


def _parse_header(comment_lines: list[str]) -> dict[str, Any]:
    """The ``// key: value`` lines of either header style as a dict."""
    hdr: dict[str, Any] = {"device_ids": []}
    for raw in comment_lines:
        line = raw.lstrip("/").strip()
        if ":" not in line:
            continue
        key, _, value = line.partition(":")
        k = key.strip().lower()
        v = value.strip()
        if not v:
            continue  # a section title such as "General information:"
        if k in ("sample rate", "update rate", "output rate", "sampling rate", "sample frequency"):
            hdr["rate_line"] = k
            m = _RATE_RE.search(v)
            if m:
                hdr["rate_hz"] = float(m.group(1).replace(",", "."))
            else:
                hdr["rate_text"] = v  # "Various": several output rates, no single one
        elif k in ("deviceid", "device id"):
            hdr["device_ids"].extend(d.strip().upper() for d in v.split(",") if d.strip())
        elif k == "coordinate system":
            hdr["global_frame"] = v.upper()
        elif k == "mt manager version":
            hdr["software"] = f"MT Manager {v}"
            hdr["mtm_version"] = v
        else:
            name = {"firmware version": "firmware", "filter profile": "filter_profile", "productcode": "product_code"}
            hdr[name.get(k, k.replace(" ", "_"))] = v
    return hdr


def _split_header(path: Path, data: bytes) -> tuple[list[str], str, int, int]:
    """Comment lines, the column header line, its 1-based line number, and the body offset."""
    pos, line_no = 0, 0
    comments: list[str] = []
    while pos < len(data):
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        line_no += 1
        text = data[pos:end].decode("utf-8", errors="replace").strip()
        pos = end + 1
        if not text or text.startswith("//"):
            comments.append(text)
            continue
        return comments, text, line_no, min(pos, len(data))
    raise FormatError(
        path, line_no or None, "no column header line found (only comments or nothing)",
        "an Xsens ASCII export has '//' header lines, then a row of column names such as PacketCounter, Acc_X",
        unit="line",
    )


def _pick_delimiter(path: Path, names_line: str, line_no: int) -> str:
    counts = {d: names_line.count(d) for d in ("\t", ";", ",")}
    best = max(counts, key=lambda d: counts[d])
    if counts[best] == 0:
        if " " in names_line.strip():  # MT Manager's 'Space' delimiter (no column name holds a space)
            return " "
        raise FormatError(
            path, line_no, f"the column header {names_line[:60]!r} has no tab, ';', ',' or space delimiter",
            "export again from MT Manager with 'Tab' or 'Semicolon' as delimiter", unit="line",
        )
    return best


# ----------------------------------------------------------------------------------------------- time


def _device_time(
    cols: Mapping[str, NDArray[np.float64]], n: int, rate_hz: float | None
) -> tuple[NDArray[np.float64], NDArray[np.int64] | None, str]:
    """Device time (s, or samples when no rate is known), the unwrapped counter, and its source."""
    counter = cols.get("packet_counter")
    c_unwrapped = None
    if counter is not None and np.isfinite(counter).all():
        c_unwrapped = unwrap_counter(counter, _COUNTER_WRAP)
    stf = cols.get("sample_time_fine")
    if stf is not None and np.isfinite(stf).all():
        return unwrap_counter(stf, _STF_WRAP) / _STF_HZ, c_unwrapped, "sample_time_fine"
    if c_unwrapped is not None:
        t = c_unwrapped.astype(np.float64)
        return (t / rate_hz if rate_hz else t), c_unwrapped, "packet_counter"
    t = np.arange(n, dtype=np.float64)
    return (t / rate_hz if rate_hz else t), None, "row_index"


# ----------------------------------------------------------------------------------------------- reader


def read_xsens_ascii(
    path: str | Path, /, *, strict: bool = False, rate_hz: float | None = None
) -> tuple[XsensLog, Damage]:
    """Read an Xsens ASCII export (MT Manager 2019/2022 or MT Software 2009-2012).

    Parameters
    ----------
    path : path-like
        The ``.txt``/``.csv`` export.
    strict : bool
        Raise :class:`FormatError` at the first damage instead of recovering.
    rate_hz : float, optional
        Update rate (Hz) to use when the file does not say it and has no
        SampleTimeFine; overrides the header's rate.

    Returns
    -------
    log : XsensLog
        One :class:`Stream` per device, indexed by device time ``t`` in s
        (SampleTimeFine / 10 kHz, else unwrapped packet counter / rate, else
        row index / rate; in samples, ``meta["time_unit"] == "sample"``, when no
        rate is known), canonical columns in SI, frame ``"sensor:<id>"``.
    damage : Damage
        Kinds ``"truncated_tail"``, ``"garbage_line"``, ``"repeated_header"``,
        ``"counter_gap"``, ``"time_backwards"``, ``"duplicate_time"``,
        ``"nan_run"``, ``"missing_time"``; offsets are 1-based line numbers.

    Raises
    ------
    MissingInputError
        The file does not exist.
    FormatError
        Not an Xsens export (no known column, no delimiter, wrong delimiter,
        ambiguous decimal commas), or any damage with ``strict=True``.

    Notes
    -----
    Gaps in the packet counter are kept as gaps (no interpolation). Rows whose
    time does not increase are dropped (counted). Columns that are empty in
    every row (e.g. UTC without a GNSS fix) are dropped and listed in
    ``header["empty_columns"]``. Units follow the export defaults (Euler
    angles and latitude/longitude in deg, rate of turn in rad/s); see
    :mod:`trialproc.io.xsens_ascii_columns`.

    Examples
    --------
    >>> log, damage = read_xsens_ascii("imu/ship_mtig.txt")  # doctest: +SKIP
    >>> ship = log.device()                                 # doctest: +SKIP
    >>> ship.column("roll"), ship.units["roll"]              # doctest: +SKIP
    (array([...]), 'rad')
    """
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    if rate_hz is not None:
        rate_hz = check_positive("rate_hz", rate_hz)
    data = p.read_bytes()
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    tally = LineTally(p, strict)
    comments, names_line, names_line_no, body_at = _split_header(p, data)
    hdr = _parse_header(comments)
    fmt = _format_name(hdr)
    if rate_hz is not None:
        hdr["rate_hz"] = rate_hz
    hdr["global_frame"] = hdr.get("global_frame", "ENU")
    delim = _pick_delimiter(p, names_line, names_line_no)
    names = names_line.split(delim)
    while names and not names[-1].strip():
        names.pop()
    specs = _map_columns(p, names, names_line_no, hdr["global_frame"])
    hex_ids = any(s is not None and s[1].canonical == "device" for s in specs)
    body = data[body_at:]

    def scan(full: bool) -> BodyScan:
        return scan_body(p, body, names_line, delim=delim, n_names=len(names), first_line=names_line_no + 1,
                         hex_ids=hex_ids, tally=tally, full=full)

    try:
        body_scan = scan(False)
        values, lines = parse_body(p, body_scan, specs, tally)
    except FullScanNeededError:
        body_scan = scan(True)
        values, lines = parse_body(p, body_scan, specs, tally)
    hdr.update({"delimiter": delim, "decimal": body_scan.decimal, "columns": names})
    hdr["ignored_columns"] = [names[i] for i, s in enumerate(specs) if s is None]
    devices = _build_devices(p, values, lines, specs, names, hdr, fmt, tally)
    tally.counter.good = int(len(lines))
    hdr["device_ids"] = sorted(devices)
    return XsensLog(p, fmt, devices, hdr), tally.counter.freeze()


def _format_name(hdr: Mapping[str, Any]) -> str:
    if "mtm_version" in hdr:
        major = str(hdr["mtm_version"]).split(".")[0]
        return f"xsens-ascii/mtm{major}" if major.isdigit() else "xsens-ascii/mtm"
    if "scenario" not in hdr and ("filter_profile" in hdr or "option_flags" in hdr
                                  or hdr.get("rate_line") == "update rate"):
        # MT Manager 4.x: "// Start Time / Update Rate / Filter Profile / Option Flags / Firmware Version",
        # no version line; the 2009-era software writes "Sample rate" and "Scenario"
        return "xsens-ascii/mtm4"
    if "start_time" in hdr or "scenario" in hdr or "rate_hz" in hdr:
        return "xsens-ascii/mt-software-2009"
    return "xsens-ascii/plain"


def _map_columns(path: Path, names: list[str], line_no: int, frame: str) -> list[tuple[str | None, ColumnSpec] | None]:
    """(device prefix, spec) per column, or None for an unknown column."""
    out: list[tuple[str | None, ColumnSpec] | None] = []
    for name in names:
        dev, base = split_device_prefix(name)
        spec = map_column(base, global_frame=frame)
        out.append(None if spec is None else (dev, spec))
    if all(s is None for s in out):
        shown = ", ".join(repr(n) for n in names[:6])
        raise FormatError(
            path, line_no, f"no known Xsens column in the column header ({shown})",
            "expected a time column (PacketCounter, Counter, SampleTimeFine) or data columns such as "
            "Acc_X, Gyr_X, Mag_X, Quat_q0, Roll, Latitude", unit="line",
        )
    return out


def _build_devices(
    path: Path,
    values: Mapping[int, NDArray[Any]],
    lines: NDArray[np.int64],
    specs: list[tuple[str | None, ColumnSpec] | None],
    names: list[str],
    hdr: dict[str, Any],
    fmt: str,
    tally: LineTally,
) -> dict[str, Stream]:
    """Split the parsed columns into devices and build one Stream each."""
    prefixes = [s[0] for s in specs if s is not None and s[0] is not None]
    dev_col = next((i for i, s in enumerate(specs) if s is not None and s[1].canonical == "device"), None)
    groups: dict[str, tuple[dict[str, NDArray[np.float64]], NDArray[np.int64]]] = {}
    empty: list[str] = []

    def columns_for(prefix: str | None, rows: NDArray[np.bool_] | None) -> dict[str, NDArray[np.float64]]:
        cols: dict[str, NDArray[np.float64]] = {}
        for i, s in enumerate(specs):
            if s is None or s[1].canonical == "device" or (s[0] is not None and s[0] != prefix):
                continue
            v = values[i] if rows is None else values[i][rows]
            if len(v) and np.isnan(v).all():
                empty.append(names[i])
                continue
            cols[s[1].canonical] = v * s[1].factor if s[1].factor != 1.0 else v
        return cols

    if prefixes:
        for dev in dict.fromkeys(prefixes):
            groups[dev] = (columns_for(dev, None), lines)
    elif dev_col is not None:
        ids = np.asarray(values[dev_col]).astype(str)
        for dev in dict.fromkeys(ids.tolist()):
            rows = ids == dev
            groups[dev.strip().upper()] = (columns_for(None, rows), lines[rows])
    else:
        m = _FILE_ID_RE.search(path.name)
        listed: list[str] = list(hdr.get("device_ids") or [])
        dev = listed[0] if len(listed) == 1 else (m.group(1).upper() if m else "unknown")
        if m and listed and m.group(1).upper() != dev:
            hdr["file_name_device_id"] = m.group(1).upper()
        groups[dev] = (columns_for(None, None), lines)
    hdr["empty_columns"] = list(dict.fromkeys(empty))
    return {dev: _build_stream(path, dev, cols, ln, hdr, fmt, tally) for dev, (cols, ln) in groups.items()}


def _build_stream(
    path: Path,
    dev: str,
    cols: dict[str, NDArray[np.float64]],
    lines: NDArray[np.int64],
    hdr: dict[str, Any],
    fmt: str,
    tally: LineTally,
) -> Stream:
    """Time, ordering, gaps and NaN runs of one device; then the Stream."""
    n = len(lines)
    parts = {k[4:]: v for k, v in cols.items() if k.startswith("utc:")}
    utc = utc_seconds_from_parts(parts, n)
    ordered: dict[str, NDArray[np.float64]] = {}
    for k, v in cols.items():
        if not k.startswith("utc:"):
            ordered[k] = v
        elif utc is not None and "utc_time" not in ordered:
            ordered["utc_time"] = utc
    cols = ordered
    rate = hdr.get("rate_hz")
    if rate is None and "sample_time_fine" in cols and n > 1 and np.isfinite(cols["sample_time_fine"]).all():
        dt = float(np.median(np.diff(unwrap_counter(cols["sample_time_fine"], _STF_WRAP))))
        if dt > 0:
            rate = hdr["rate_hz"] = round(_STF_HZ / dt, 6)
            hdr["rate_source"] = "sample_time_fine"
    cols, lines = _drop_rows_without_time(cols, lines, tally)
    n = len(lines)
    t, counter, source = _device_time(cols, n, rate)
    keep = np.ones(n, dtype=bool)
    if n > 1:
        prev = np.maximum.accumulate(t)[:-1]
        dup = np.concatenate(([False], t[1:] == prev))
        back = np.concatenate(([False], t[1:] < prev))
        hint = "rows are dropped; check for a concatenated or re-ordered export"
        if dup.any():
            tally.add("duplicate_time", int(lines[dup][0]), "duplicated time stamp", hint, n=int(dup.sum()))
        if back.any():
            tally.add("time_backwards", int(lines[back][0]), "time goes backwards", hint, n=int(back.sum()))
        keep = ~(dup | back)
    if not keep.all():
        t, lines = t[keep], lines[keep]
        cols = {k: v[keep] for k, v in cols.items()}
    missing = _count_gaps(t, None if counter is None else counter[keep], lines, rate, source, tally)
    _count_nan_runs(cols, lines, tally)
    units = {k: CANONICAL_UNITS[k] for k in cols}
    if not (rate or source == "sample_time_fine"):
        log.warning("%s: no update rate and no SampleTimeFine; device %s time is in samples "
                    "(give the rate: [[imu]].rate_hz, inspect --rate-hz)", path.name, dev)
    meta = {
        "device_id": dev,
        "rate_hz": rate,
        "time_source": source,
        "time_unit": "s" if (rate or source == "sample_time_fine") else "sample",
        "global_frame": hdr["global_frame"],
        "format": fmt,
        "missing_samples": missing,
    }
    # one (n_columns, n) block handed to pandas as its transpose: the frame owns it without another copy
    block = np.empty((len(cols), len(t)), dtype=np.float64)
    for i, v in enumerate(cols.values()):
        block[i] = v
    df = pd.DataFrame(block.T, index=pd.Index(t, name="t"), columns=list(cols), copy=False)
    # placeholders of "not measured" (no GNSS fix, no UTC, zeros) are missing, with the reason in meta
    return mask_not_measured(Stream(df, units, f"sensor:{dev}", f"{path.name}:{dev}", meta))


def _drop_rows_without_time(
    cols: dict[str, NDArray[np.float64]], lines: NDArray[np.int64], tally: LineTally
) -> tuple[dict[str, NDArray[np.float64]], NDArray[np.int64]]:
    """Drop rows whose time column (SampleTimeFine, else the counter) is empty, when others have one."""
    complete = {k: k in cols and bool(np.isfinite(cols[k]).all()) for k in _TIME_COLUMNS}
    for name in _TIME_COLUMNS:
        v = cols.get(name)
        if v is None or any(ok for k, ok in complete.items() if k != name):
            continue
        ok = np.isfinite(v)
        if ok.all() or not ok.any():
            continue
        tally.add("missing_time", int(lines[~ok][0]), f"{int((~ok).sum())} rows have no {name}",
                  "rows without a time stamp are dropped")
        return {k: c[ok] for k, c in cols.items()}, lines[ok]
    return cols, lines


def _count_gaps(
    t: NDArray[np.float64],
    counter: NDArray[np.int64] | None,
    lines: NDArray[np.int64],
    rate: float | None,
    source: str,
    tally: LineTally,
) -> int:
    """Count gaps in the packet counter (or in SampleTimeFine when there is no counter)."""
    if len(t) < 2:
        return 0
    if counter is not None:
        step = np.diff(counter)
        gap = step > 1
        missing = int((step[gap] - 1).sum())
    elif source == "sample_time_fine":
        dt = np.diff(t)
        expected = 1.0 / rate if rate else float(np.median(dt))
        gap = dt > 1.5 * expected
        missing = int(np.round(dt[gap] / expected - 1).sum())
    else:
        return 0
    if gap.any():
        first = int(lines[1:][gap][0])
        what = "packet counter" if counter is not None else "SampleTimeFine"
        tally.add("counter_gap", first, f"{what} jumps ({missing} samples missing in {int(gap.sum())} gaps)",
                  "gaps are kept as gaps; re-export or check the radio link", n=int(gap.sum()))
    return missing


def _count_nan_runs(cols: Mapping[str, NDArray[np.float64]], lines: NDArray[np.int64], tally: LineTally) -> None:
    runs, first = 0, None
    for v in cols.values():
        nan = np.isnan(v)
        if not nan.any():
            continue
        starts = nan & ~np.concatenate(([False], nan[:-1]))
        runs += int(starts.sum())
        line = int(lines[np.flatnonzero(starts)[0]])
        first = line if first is None else min(first, line)
    if runs:
        tally.add("nan_run", first, f"{runs} runs of missing values", "missing values are kept as NaN", n=runs)


# ----------------------------------------------------------------------------------------------- writer


def write_xsens_ascii(
    log_or_stream: XsensLog | Stream, path: str | Path, /, *, flavour: str = "mtm2022", delimiter: str = "\t"
) -> Path:
    """Write an Xsens ASCII export that :func:`read_xsens_ascii` reads back exactly.

    Parameters
    ----------
    log_or_stream : XsensLog or Stream
        Canonical columns in SI, indexed by device time (s). Several devices
        are written as device-id prefixed column groups (``00300A02_Acc_X``),
        which needs them to have the same number of samples.
    path : path-like
        Target file; written atomically.
    flavour : {"mtm2022", "mt-software-2009"}
        ``"mtm2022"``: MT Manager 2022 long header, ``PacketCounter`` and
        ``SampleTimeFine``. ``"mt-software-2009"``: ``// Sample rate:``
        header, ``Counter`` column, data rows ending with the delimiter.
    delimiter : {"\\t", ";"}
        Column delimiter; missing values are written ``NaN`` with tabs and
        left empty with ``;`` (as MT Manager does).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ParameterError
        Unknown flavour or delimiter, a non-canonical column, devices of
        different lengths, or a time axis the flavour cannot store exactly
        (``"mt-software-2009"`` keeps only ``Counter``, so ``t`` must equal
        the unwrapped counter / rate).

    Notes
    -----
    Floats are written as their shortest round-trip decimal (``repr``).
    Angles are written in degrees as the decimal whose conversion back to
    radians gives the same float, so the round trip is exact whenever such a
    decimal exists (always for values read from a file or made by
    ``np.deg2rad``); otherwise the value comes back within one ulp.

    Examples
    --------
    >>> write_xsens_ascii(log, "imu/ship_mtig.txt", flavour="mt-software-2009")  # doctest: +SKIP
    PosixPath('imu/ship_mtig.txt')
    """
    check_option("flavour", flavour, FLAVOURS)
    check_option("delimiter", delimiter, ("\t", ";"))
    if isinstance(log_or_stream, XsensLog):
        devices, header = dict(log_or_stream.devices), dict(log_or_stream.header)
    elif isinstance(log_or_stream, Stream):
        devices, header = {str(log_or_stream.meta.get("device_id", "unknown")).upper(): log_or_stream}, {}
    else:
        raise ParameterError("log_or_stream", f"must be an XsensLog or a Stream, got {type(log_or_stream).__name__}")
    if not devices:
        raise ParameterError("log_or_stream", "holds no device")
    lengths = {dev: len(s) for dev, s in devices.items()}
    if len(set(lengths.values())) > 1:
        raise ParameterError("log_or_stream", f"devices of one file need the same number of samples, got {lengths}")
    first = next(iter(devices.values()))
    rate = header.get("rate_hz") or first.meta.get("rate_hz")
    frame = str(header.get("global_frame") or first.meta.get("global_frame") or "ENU")
    table: dict[str, NDArray[Any]] = {}
    for dev, stream in devices.items():
        prefix = f"{dev}_" if len(devices) > 1 else ""
        for name, values in _export_columns(dev, stream, flavour=flavour, rate=rate, frame=frame):
            table[prefix + name] = values
    names = list(table)
    text = _export_header(devices, header, flavour=flavour, rate=rate, frame=frame)
    text += delimiter.join(names) + "\n"
    p = Path(path)
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        fh.write(text.encode("utf-8"))
        _write_rows(fh, table, delimiter=delimiter, trailing=flavour == "mt-software-2009")
    return p


def _write_rows(fh: Any, table: Mapping[str, NDArray[Any]], *, delimiter: str, trailing: bool) -> None:
    """The data rows, in bulk (pyarrow CSV writer: shortest round-trip decimals)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    arrays = [pa.array(v, from_pandas=True) for v in table.values()]  # NaN -> null -> "NaN" or empty
    names = [f"c{i}" for i in range(len(arrays))]
    if trailing:  # the old software ends every data row with the delimiter
        arrays.append(pa.array(np.full(len(arrays[0]) if arrays else 0, "", dtype=object), type=pa.string()))
        names.append("end")
    options = pacsv.WriteOptions(include_header=False, delimiter=delimiter, quoting_style="none",
                                 null_string="NaN" if delimiter == "\t" else "")
    pacsv.write_csv(pa.Table.from_arrays(arrays, names=names), fh, write_options=options)


def _export_header(
    devices: Mapping[str, Stream], header: Mapping[str, Any], *, flavour: str, rate: float | None, frame: str
) -> str:
    if flavour == "mt-software-2009":
        lines = [f"// Start Time: {header.get('start_time', 0)}"]
        if rate:
            lines.append(f"// Sample rate: {float(rate)!r}Hz")
        lines.append(f"// Scenario: {header.get('scenario', header.get('filter_profile', ''))}")
        lines.append(f"// Firmware Version: {header.get('firmware', '')}")
        # not written by the software of that era; kept so a single device's id survives the round trip
        lines += [f"// Device ID: {dev}" for dev in devices if dev != "unknown" and len(devices) == 1]
        return "\n".join(lines) + "\n"
    lines = [
        "// General information: ",
        f"//  MT Manager version: {header.get('mtm_version', '2022.2.0')} ",
        f"//  XDA version: {header.get('xda_version', '2022.2.0')}",
        "// Device information: ",
    ]
    lines += [f"//  DeviceId: {dev}" for dev in devices if dev != "unknown"]
    lines += [
        f"//  ProductCode: {header.get('product_code', '')}",
        f"//  Firmware Version: {header.get('firmware', '')}",
        "// Device settings: ",
        f"//  Filter Profile: {header.get('filter_profile', header.get('scenario', ''))}",
    ]
    if rate:
        lines.append(f"//  Update Rate: {float(rate)!r}Hz")
    lines.append(f"// Coordinate system: {frame}")
    return "\n".join(lines) + "\n"


def _as_int_if_whole(v: NDArray[np.float64]) -> NDArray[Any]:
    ok = np.isfinite(v).all() and np.array_equal(v, np.round(v))
    return v.astype(np.int64) if ok else v


def _export_columns(
    dev: str, stream: Stream, *, flavour: str, rate: float | None, frame: str
) -> list[tuple[str, NDArray[Any]]]:
    """(export name, values in export units) of one device, time columns first."""
    df = stream.data
    unknown = [c for c in df.columns if c not in CANONICAL_UNITS]
    if unknown:
        raise ParameterError("log_or_stream", f"device {dev}: non-canonical column(s) {unknown}")
    out = _time_export(dev, stream, flavour=flavour, rate=rate)
    for name in df.columns:
        if name in _TIME_COLUMNS:
            continue
        if name == "utc_time":
            for part, v in utc_parts_from_seconds(np.asarray(df["utc_time"], dtype=np.float64)).items():
                out.append((export_name(f"utc:{part}", flavour=flavour), _as_int_if_whole(v)))
            continue
        col = export_name(name, flavour=flavour, global_frame=frame)
        spec = map_column(col, global_frame=frame)
        v = np.asarray(df[name], dtype=np.float64)
        v = to_export_units(v, 1.0 if spec is None else spec.factor)
        out.append((col, _as_int_if_whole(v) if name == "status" else v))
    return out


def _time_export(dev: str, stream: Stream, *, flavour: str, rate: float | None) -> list[tuple[str, NDArray[Any]]]:
    """PacketCounter / SampleTimeFine columns that give back ``stream.t`` exactly."""
    t = stream.t
    df = stream.data
    per = None if stream.meta.get("time_unit") == "sample" else rate
    if "packet_counter" in df.columns:
        counter = np.asarray(df["packet_counter"], dtype=np.float64)
    else:
        counter = np.round(t * per if per else t) % _COUNTER_WRAP
    from_counter = None
    if np.isfinite(counter).all():
        c = unwrap_counter(counter, _COUNTER_WRAP).astype(np.float64)
        from_counter = c / per if per else c
    cname = export_name("packet_counter", flavour=flavour)
    if flavour == "mt-software-2009":
        if from_counter is None or not np.array_equal(from_counter, t):
            raise ParameterError(
                "log_or_stream",
                f"device {dev}: time t is not the unwrapped packet counter / {per} Hz, and the 'mt-software-2009' "
                "flavour stores time only as Counter; use flavour='mtm2022' (it writes SampleTimeFine)",
            )
        return [(cname, _as_int_if_whole(counter))]
    has_counter = "packet_counter" in df.columns
    if "sample_time_fine" in df.columns:
        stf = np.asarray(df["sample_time_fine"], dtype=np.float64)
    elif has_counter and from_counter is not None and np.array_equal(from_counter, t):
        return [(cname, _as_int_if_whole(counter))]
    else:
        stf = np.round(t * _STF_HZ) % _STF_WRAP
    back = unwrap_counter(stf, _STF_WRAP) / _STF_HZ if np.isfinite(stf).all() else None
    if back is None or not np.array_equal(back, t):
        raise ParameterError(
            "log_or_stream", f"device {dev}: time t is not a whole number of SampleTimeFine ticks (1/10 kHz)"
        )
    head = [(cname, _as_int_if_whole(counter))] if has_counter else []
    return head + [("SampleTimeFine", _as_int_if_whole(stf))]
