"""Binary Xsens logs: MTData2 (0x36), legacy MTData (0x32), Xbus Master, ``.mtb``.

A binary Xsens log is a stream of Xbus messages (:mod:`trialproc.io.xbus`):
the raw output of an MTi/MTi-G/Xbus Master, or an ``.mtb`` file as MT
Software records it (the configuration messages of the device first, then the
data messages). :func:`read_xsens_mtb` frames the messages, decodes the data
messages vectorised (messages are grouped by layout, and every data item of a
group is read with one ``np.frombuffer``-style view), and returns an
:class:`~trialproc.io.xsens_log.XsensLog` with canonical columns in SI units.

MTData2 (MTi 1/10/100/600 series, "MTi Family Reference Manual", section
"MTData2"): a sequence of data items ``(XDI uint16, size uint8, data)``, all
big-endian. ``XDI & 0xFFF0`` names the quantity, ``XDI & 0x0003`` its
precision (0 float32, 1 fixed point 12.20, 2 fixed point 16.32, 3 float64) and
``XDI & 0x000C`` the global frame of orientation/velocity (0 ENU, 4 NED,
8 NWU). Fixed point 12.20 is an int32 / 2**20; 16.32 is 48 bits sent as a
uint32 fraction followed by an int16 integer part.

Legacy MTData (MTi, MTi-G, MTx, Xbus Master; "MT Low-Level Communication
Protocol Documentation", sections "MTData" and "SetOutputMode/Settings"): the
layout is not in the message; it follows from the output mode and output
settings of each device, read from a Configuration (0x0D) message of the log,
from SetOutputMode/SetOutputSettings acknowledgements, or given by the caller.

Rate groups: items of the GNSS group (XDI 0x70xx, typically 4 Hz) go to a
separate stream ``"<device>/gnss"``; everything else goes to ``"<device>"``,
one row per message that carries any non-timestamp item, NaN where a message
lacks an item.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FormatError, MissingInputError, ParameterError
from ..types import Damage, DamageCounter, Stream
from . import xbus
from ._legacy_mtdata import (
    DeviceConfig,
    LegacyMode,
    MTConfiguration,
    _as_config,
    _DeviceData,
    _epoch_seconds,
    _legacy_devices,
    _utc_seconds,
    build_configuration,
    legacy_layout,
    parse_configuration,
)
from ._mtb_writer import encode_xsens_mtb
from ._mtdata2 import (
    _DEG,
    _EXTRA_UNITS,
    _TIME_COLUMNS,
    _TIME_ITEMS,
    FRAMES,
    ITEMS,
    PRECISIONS,
    ItemArray,
    ItemSpec,
    build_output_configuration,
    decode_mtdata2,
    item_name,
    parse_output_configuration,
)
from .xsens_log import CANONICAL_UNITS, XsensLog

__all__ = [
    "ItemSpec",
    "ITEMS",
    "ItemArray",
    "DeviceConfig",
    "MTConfiguration",
    "PRECISIONS",
    "FRAMES",
    "item_name",
    "parse_output_configuration",
    "build_output_configuration",
    "parse_configuration",
    "build_configuration",
    "decode_mtdata2",
    "legacy_layout",
    "LegacyMode",
    "parse_xsens_binary",
    "read_xsens_mtb",
    "encode_xsens_mtb",
    "write_xsens_mtb",
]

_log = logging.getLogger(__name__)

def _unwrap(counter: NDArray[np.float64], bits: int) -> NDArray[np.float64]:
    """Unwrap a wrapping counter (16-bit packet counter, 32-bit SampleTimeFine).

    Steps are taken as signed (half the range either way): GNSS messages carry
    the SampleTimeFine of their fix, a little older than the inertial message
    before them, and that must not read as a wrap.
    """
    if counter.size == 0:
        return counter.astype(np.float64)
    c = counter.astype(np.int64)
    half = 1 << (bits - 1)
    d = (np.diff(c) + half) % (1 << bits) - half
    return np.concatenate([[c[0]], c[0] + np.cumsum(d)]).astype(np.float64)


#: a step back of the device clock longer than this starts a new recording within the file (s)
RESTART_S = 1.0
#: a later recording is placed on the device clock this long after the end of the one before it (s)
SEGMENT_GAP_S = 1.0


def _split_segments(
    t: NDArray[np.float64], offsets: NDArray[np.int64]
) -> tuple[NDArray[np.float64], list[dict[str, Any]]]:
    """Find the recordings of one device's time line and place each after the one before.

    A device clock that steps back by more than :data:`RESTART_S` (a counter
    or SampleTimeFine that restarts: the recorder was stopped and started
    again into the same file) starts a new segment. Segment ``k`` keeps its
    own sample spacing and is shifted by ``offset_s`` so that it starts
    :data:`SEGMENT_GAP_S` after the end of segment ``k - 1``: the device time
    stays increasing and the boundary a gap no filter bridges. The true
    interval between the recordings is unknown to the log; each segment's
    offset is recorded so that the clock synchronisation can fit its own.

    Returns the shifted times and, when there is more than one segment, one
    record per segment (empty list otherwise).
    """
    rows = np.flatnonzero(np.isfinite(t))
    if rows.size < 2:
        return t, []
    tt = t[rows]
    starts = np.flatnonzero(np.diff(tt) < -RESTART_S) + 1
    if starts.size == 0:
        return t, []
    out = t.copy()
    bounds = [0, *starts.tolist(), rows.size]
    segments: list[dict[str, Any]] = []
    end = -np.inf
    for k in range(len(bounds) - 1):
        a, b = bounds[k], bounds[k + 1]
        offset = 0.0 if k == 0 else float(end + SEGMENT_GAP_S - tt[a])
        # messages without a time of their own (NaN) stay NaN; shift every timed message of the segment
        out[rows[a:b]] = tt[a:b] + offset
        end = float(np.nanmax(out[rows[a:b]]))
        segments.append({"segment": k, "first_byte": int(offsets[rows[a]]), "messages": int(b - a),
                         "device_t_start_s": float(tt[a]), "offset_s": offset,
                         "t_start_s": float(out[rows[a]]), "t_end_s": end})
    return out, segments


def _pvt_columns(v: NDArray[Any]) -> dict[str, NDArray[np.float64]]:
    """GNSS PVT record -> SI columns (velocities converted from NED to ENU)."""
    f = {k: v[k].astype(np.float64) for k in v.dtype.names or ()}
    return {
        "lat": f["lat"] * 1e-7 * _DEG,
        "lon": f["lon"] * 1e-7 * _DEG,
        "alt": f["height"] * 1e-3,
        "alt_msl": f["hmsl"] * 1e-3,
        "vel_x": f["vel_e"] * 1e-3,
        "vel_y": f["vel_n"] * 1e-3,
        "vel_z": -f["vel_d"] * 1e-3,
        "utc_time": _epoch_seconds(v["year"], v["month"], v["day"], v["hour"], v["min"], v["sec"], f["nano"] * 1e-9),
        "gnss_itow": f["itow"] * 1e-3,
        "gnss_fix_type": f["fix_type"],
        "gnss_num_sv": f["num_sv"],
        "gnss_h_acc": f["hacc"] * 1e-3,
        "gnss_v_acc": f["vacc"] * 1e-3,
        "gnss_s_acc": f["sacc"] * 1e-3,
        "gnss_head_mot": f["head_mot"] * 1e-5 * _DEG,
        "gnss_pdop": f["pdop"] * 0.01,
        "gnss_hdop": f["hdop"] * 0.01,
        "gnss_vdop": f["vdop"] * 0.01,
    }


def _item_columns(xdi: int, ia: ItemArray) -> dict[str, NDArray[np.float64]]:
    """One decoded item -> canonical SI columns."""
    spec = ITEMS[xdi & 0xFFF0]
    if spec.kind == "utc":
        return {"utc_time": _utc_seconds(ia.values)}
    if spec.kind == "pvt":
        return _pvt_columns(ia.values)
    if spec.kind == "satinfo":
        return {"gnss_num_svs": ia.values["num_svs"].astype(np.float64)}
    v = ia.values * spec.scale
    return {c: v[:, k] for k, c in enumerate(spec.columns)}


def _unit(col: str) -> str:
    return CANONICAL_UNITS.get(col) or _EXTRA_UNITS[col]


def _device_time(dd: _DeviceData, rate_hz: float | None, header: dict[str, Any]) -> NDArray[np.float64]:
    """Device time of each message (NaN where unknown).

    SampleTimeFine (10 kHz ticks, 32-bit wrap) where a message has it, else the
    16-bit packet counter unwrapped / rate, else the message index / rate.
    """
    tc = dd.cols.get("time", {})
    t = np.full(dd.n_msg, np.nan)
    rate = rate_hz if rate_hz else 1.0
    unknown = "" if rate_hz else " (rate unknown)"
    if "sample_time_fine" in tc:
        rows, v = tc["sample_time_fine"]
        t[rows] = _unwrap(v, 32) / 1e4
        header["time_source"] = "SampleTimeFine (10 kHz)"
    elif "packet_counter" in tc:
        rows, v = tc["packet_counter"]
        t[rows] = _unwrap(v, 16) / rate
        header["time_source"] = f"packet counter / {rate:g} Hz{unknown}"
    else:
        t = np.arange(dd.n_msg, dtype=np.float64) / rate
        header["time_source"] = f"message index / {rate:g} Hz{unknown}"
    return t


def _count_counter_gaps(
    dd: _DeviceData, damage: DamageCounter, path: Path, strict: bool, restart_bytes: set[int] | None = None
) -> None:
    pc = dd.cols.get("time", {}).get("packet_counter")
    if pc is None or pc[0].size < 2:
        return
    rows, c = pc
    d = np.mod(np.diff(c.astype(np.int64)), 65536)
    new_recording = np.isin(dd.offsets[rows[1:]], np.fromiter(restart_bytes or (), dtype=np.int64))
    gap = np.flatnonzero((d != 1) & ~new_recording)
    if gap.size == 0:
        return
    missing = np.where((d[gap] > 1) & (d[gap] < 32768), d[gap] - 1, 1)
    off = int(dd.offsets[rows[gap[0] + 1]])
    if strict:
        raise FormatError(path, off, f"packet counter jumps from {int(c[gap[0]])} to {int(c[gap[0] + 1])}",
                          "messages were lost; read without strict=True to keep the gap as a gap")
    damage.add("counter_gap", off, n=int(missing.sum()))
    _log.warning("%s: %d packet counter gaps (%d packets missing), first at byte %d", path, gap.size,
                 int(missing.sum()), off)


def _merge_equal_times(
    t: NDArray[np.float64], data: dict[str, NDArray[np.float64]], offsets: NDArray[np.int64],
    damage: DamageCounter, path: Path, strict: bool,
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Sort rows by time and merge rows of equal time (e.g. GNSS PVT and SatInfo of one fix).

    A merged column takes the first finite value; rows of one time that
    disagree on a value are counted as ``duplicate_time``.
    """
    if t.size < 2 or bool(np.all(np.diff(t) > 0)):
        return t, data
    order = np.argsort(t, kind="stable")
    ts = t[order]
    uniq, inv = np.unique(ts, return_inverse=True)
    merged: dict[str, NDArray[np.float64]] = {}
    conflict = np.zeros(ts.size, dtype=bool)
    for k, v in data.items():
        vs = v[order]
        out = np.full(uniq.size, np.nan)
        fin = np.flatnonzero(np.isfinite(vs))[::-1]
        out[inv[fin]] = vs[fin]
        if k not in _TIME_COLUMNS:
            conflict |= np.isfinite(vs) & (vs != out[inv])
        merged[k] = out
    if conflict.any():
        off = int(offsets[order][np.flatnonzero(conflict)[0]])
        if strict:
            raise FormatError(path, off, "two messages with the same device time disagree",
                              "duplicated or reordered messages")
        damage.add("duplicate_time", off, n=int(conflict.sum()))
    return uniq, merged


def _build_streams(
    dd: _DeviceData, dev: str, rate_hz: float | None, damage: DamageCounter, path: Path, strict: bool,
    header: dict[str, Any],
) -> dict[str, Stream]:
    """Turn one device's columns into its main and GNSS streams (a restarted recording: segments)."""
    t_msg, segments = _split_segments(_device_time(dd, rate_hz, header), dd.offsets)
    restarts = {int(g["first_byte"]) for g in segments[1:]}
    _count_counter_gaps(dd, damage, path, strict, restarts)
    if segments:
        first = segments[1]["first_byte"]
        if strict:
            raise FormatError(path, first, f"the device clock of {dev} restarts: {len(segments)} recordings "
                              "in one file", "read without strict=True to keep each as a segment")
        damage.add("segment_boundary", first, unit="message", n=len(segments) - 1)
        header.setdefault("segments", {})[dev] = segments
        _log.warning("%s: device %s holds %d recordings (its clock restarts at byte %d); each is kept as a "
                     "segment, %.1f s after the one before on the device clock", path, dev, len(segments),
                     first, SEGMENT_GAP_S)
    time_cols = dd.cols.get("time", {})
    out: dict[str, Stream] = {}
    for group, key in (("main", dev), ("gnss", f"{dev}/gnss")):
        cols = dd.cols.get(group)
        if not cols:
            continue
        has = np.zeros(dd.n_msg, dtype=bool)
        for r, _ in cols.values():
            has[r] = True
        rows = np.flatnonzero(has)
        rows = rows[np.isfinite(t_msg[rows])]
        data: dict[str, NDArray[np.float64]] = {}
        for name, (r, v) in {**time_cols, **cols}.items():
            if r.size == rows.size == dd.n_msg:
                data[name] = v  # present in every message: nothing to align
                continue
            full = np.full(dd.n_msg, np.nan)
            full[r] = v
            data[name] = full[rows]
        t, data = _merge_equal_times(t_msg[rows], data, dd.offsets[rows], damage, path, strict)
        frame = f"sensor:{dev}" if group == "main" else "xsens-global"
        meta: dict[str, Any] = {"device_id": dev, "global_frame": dd.frame, "group": group,
                                "rate_hz": rate_hz if group == "main" else header.get("gnss_rate_hz")}
        if segments:
            meta["segments"] = segments
        out[key] = Stream.from_arrays(t, data,
                                      {k: _unit(k) for k in data}, frame=frame, source=f"{path.name}:{key}",
                                      meta=meta)
    return out


def _mtdata2_device(
    items: dict[int, ItemArray], n_msg: int, offsets: NDArray[np.int64]
) -> tuple[_DeviceData, str | None]:
    """Columns of one device's MTData2 messages, and the device id the data name (if any)."""
    dd = _DeviceData(n_msg, offsets)
    dev_id = None
    frames = [FRAMES.get(x & 0xC, "ENU") for x in items if ITEMS[x & 0xFFF0].framed]
    dd.frame = frames[0] if frames else "ENU"
    for xdi, ia in sorted(items.items()):
        base = xdi & 0xFFF0
        if base == 0xE080:
            dev_id = f"{int(ia.values[0, 0]):08X}"
            continue
        group = "time" if base in _TIME_ITEMS else ITEMS[base].group
        for name, v in _item_columns(xdi, ia).items():
            dd.put(group, name, ia.rows, v)
    return dd, dev_id


def _scan_config(
    buf: NDArray[np.uint8], idx: xbus.MessageIndex, path: Path, damage: DamageCounter, strict: bool
) -> dict[str, Any]:
    """Configuration-type messages of a log: Configuration, output configuration, mode/settings, device id."""
    info: dict[str, Any] = {"configs": [], "outconf": None, "device_id": None, "mode": None, "settings": None}
    for k in np.flatnonzero(~np.isin(idx.mid, (0x32, 0x36))).tolist():
        mid = int(idx.mid[k])
        off = int(idx.offset[k])
        p = bytes(buf[int(idx.data_start[k]) : int(idx.data_start[k]) + int(idx.data_length[k])])
        if mid == 0x0D:
            try:
                info["configs"].append((off, parse_configuration(p, path=path, offset=off)))
            except FormatError:
                if strict:
                    raise
                damage.add("bad_length", off)
                _log.warning("%s at byte %d: Configuration message of impossible length skipped", path, off)
        elif mid in (0xC0, 0xC1) and p and len(p) % 4 == 0:
            info["outconf"] = parse_output_configuration(p)
        elif mid == 0x01 and len(p) == 4:
            info["device_id"] = info["device_id"] or p.hex().upper()
            info.setdefault("bus_ids", {})[int(idx.bus_id[k])] = p.hex().upper()
        elif mid in (0xD0, 0xD1) and len(p) == 2:
            info["mode"] = (off, int.from_bytes(p, "big"))
        elif mid in (0xD2, 0xD3) and len(p) == 4:
            info["settings"] = (off, int.from_bytes(p, "big"))
    if not info["configs"] and info["mode"] and info["settings"]:
        # SetOutputMode/SetOutputSettings acknowledgements stand in for a Configuration message
        dev = info["device_id"] or "00000000"
        cfg = MTConfiguration(dev, 1152, 0, (DeviceConfig(dev, 0, info["mode"][1], info["settings"][1]),))
        info["configs"].append((max(info["mode"][0], info["settings"][0]), cfg))
    return info


def _legacy_streams(
    buf: NDArray[np.uint8], idx: xbus.MessageIndex, info: dict[str, Any], override: MTConfiguration | None,
    rate_hz: float | None, damage: DamageCounter, path: Path, strict: bool, header: dict[str, Any],
    streams: dict[str, Stream],
) -> str:
    """Streams of the legacy MTData messages (into ``streams``); returns the format name."""
    devs, cfg = _legacy_devices(buf, idx, info["configs"], override, damage, path, strict)
    rate = rate_hz or cfg.rate_hz
    header.update(rate_hz=rate, master_id=cfg.master_id,
                  output_mode=[f"0x{d.output_mode:04X}" for d in cfg.devices],
                  output_settings=[f"0x{d.output_settings:08X}" for d in cfg.devices])
    for dev, dd in devs.items():
        streams.update(_build_streams(dd, dev, rate, damage, path, strict, header))
    multi = len(cfg.devices) > 1 or (cfg.devices and cfg.devices[0].device_id != cfg.master_id)
    return "xbus-master/mtdata" if multi else "xbus/mtdata"


def _mtdata2_streams(
    buf: NDArray[np.uint8], idx: xbus.MessageIndex, info: dict[str, Any], device: str | None,
    rate_hz: float | None, damage: DamageCounter, path: Path, strict: bool, header: dict[str, Any],
    streams: dict[str, Stream],
) -> None:
    """Streams of the MTData2 messages, one device per bus id (into ``streams``)."""
    for bid in np.unique(idx.bus_id).tolist():
        sub = idx.select(idx.bus_id == bid)
        items = decode_mtdata2(buf, sub, damage=damage, path=path, strict=strict)
        dd, named = _mtdata2_device(items, len(sub), sub.offset)
        by_bus = info.get("bus_ids", {}).get(int(bid))
        key: str = named or by_bus or (device.upper() if device else "unknown")
        if bid != xbus.BID_MASTER and key in streams:
            key = f"{key}/bus{bid}"
        rate = rate_hz or _main_rate(info["outconf"])
        header.update(rate_hz=rate, items=sorted({ia.name for ia in items.values()}), global_frame=dd.frame)
        if info["outconf"]:
            header["output_configuration"] = [[item_name(x), r] for x, r in info["outconf"]]
            gnss_rates = [r for x, r in info["outconf"] if r and (x & 0xFF00) == 0x7000]
            header["gnss_rate_hz"] = max(gnss_rates) if gnss_rates else None
        streams.update(_build_streams(dd, key, rate, damage, path, strict, header))


def parse_xsens_binary(
    data: bytes | bytearray | memoryview,
    /,
    *,
    path: str | Path = "<bytes>",
    strict: bool = False,
    device: str | None = None,
    output_mode: LegacyMode | None = None,
    rate_hz: float | None = None,
    max_length: int = xbus.MAX_DATA_LENGTH,
) -> tuple[XsensLog, Damage]:
    """Decode a binary Xsens log held in memory (see :func:`read_xsens_mtb`)."""
    path = Path(path)
    if rate_hz is not None:
        rate_hz = float(rate_hz)
        if not np.isfinite(rate_hz) or rate_hz <= 0:
            raise ParameterError("rate_hz", f"must be finite and > 0, got {rate_hz!r}")
    damage = DamageCounter(path.name)
    buf = np.frombuffer(memoryview(data).cast("B"), dtype=np.uint8)
    idx = xbus.frame_messages(buf, damage=damage, path=path, strict=strict, max_length=max_length)
    info = _scan_config(buf, idx, path, damage, strict)
    mids, counts = np.unique(idx.mid, return_counts=True)
    header: dict[str, Any] = {"messages": {f"0x{int(m):02X}": int(c) for m, c in zip(mids, counts, strict=True)}}
    streams: dict[str, Stream] = {}
    fmt = ""
    is1 = idx.mid == 0x32
    if is1.any():
        override = None if output_mode is None else _as_config(output_mode, device, rate_hz)
        fmt = _legacy_streams(buf, idx.select(is1), info, override, rate_hz, damage, path, strict, header, streams)
    is2 = idx.mid == 0x36
    if is2.any():
        _mtdata2_streams(buf, idx.select(is2), info, device, rate_hz, damage, path, strict, header, streams)
        fmt = fmt or "xbus/mtdata2"
    if not streams:
        raise FormatError(path, None, "no MTData or MTData2 message found",
                          f"{len(idx)} sound Xbus messages, none with data; is this an Xsens log?")
    if device is not None:
        streams = _select_device(streams, device, path)
    return XsensLog(path, fmt, streams, header), damage.freeze()


def _main_rate(outconf: list[tuple[int, float | None]] | None) -> float | None:
    rates = [r for x, r in outconf or [] if r and ITEMS.get(x & 0xFFF0, ItemSpec("", "")).group == "main"]
    return max(rates) if rates else None


def _select_device(streams: dict[str, Stream], device: str, path: Path) -> dict[str, Stream]:
    key = device.upper()
    if "unknown" in {k.split("/")[0] for k in streams}:
        return streams
    chosen = {k: s for k, s in streams.items() if k.split("/")[0] == key}
    if not chosen:
        devs = sorted({k.split("/")[0] for k in streams})
        raise FormatError(path, None, f"no device {device!r} in this log", f"it holds {', '.join(devs)}")
    return chosen


def read_xsens_mtb(
    path: str | Path,
    /,
    *,
    strict: bool = False,
    device: str | None = None,
    output_mode: LegacyMode | None = None,
    rate_hz: float | None = None,
    max_length: int = xbus.MAX_DATA_LENGTH,
) -> tuple[XsensLog, Damage]:
    """Read a binary Xsens log: a raw Xbus stream or an ``.mtb`` file.

    Parameters
    ----------
    path : path-like
        The file.
    strict : bool
        Raise :class:`FormatError` at the first damage instead of recovering.
    device : str, optional
        Device id (8 hex digits) to keep from a multi-device log; for a log
        that does not name its device, the id to give it.
    output_mode : MTConfiguration or (mode, settings[, rate_hz]), optional
        Layout of legacy MTData messages when the log has no Configuration
        message (or to override it).
    rate_hz : float, optional
        Message rate, for time from the packet counter when the log does not
        give it and there is no SampleTimeFine.
    max_length : int
        Largest Xbus data field accepted (bytes).

    Returns
    -------
    log : XsensLog
        Streams ``"<device>"`` (and ``"<device>/gnss"``) indexed by device time (s).
    damage : Damage
        Good messages and every kind of damage with its first byte offset.

    Raises
    ------
    MissingInputError
        If the file does not exist.
    FormatError
        If no data message is found, legacy MTData cannot be laid out, or (with
        ``strict``) at the first damage.
    """
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    return parse_xsens_binary(p.read_bytes(), path=p, strict=strict, device=device, output_mode=output_mode,
                              rate_hz=rate_hz, max_length=max_length)




def write_xsens_mtb(
    data: XsensLog | Stream | Mapping[str, Stream],
    path: str | Path,
    /,
    **options: Any,
) -> Path:
    """Write streams as a binary Xsens log, atomically (options of :func:`encode_xsens_mtb`)."""
    from .atomic import write_bytes_atomic

    return write_bytes_atomic(path, encode_xsens_mtb(data, **options))
