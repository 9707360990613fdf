"""ROS 2 MCAP bags of an Xsens IMU: ``sensor_msgs/msg/Imu`` and ``sensor_msgs/msg/NavSatFix``.

The Xsens ROS 2 driver (``xsens_mti_ros2_driver``) publishes, among others,
``/imu/data`` (``sensor_msgs/msg/Imu``: orientation quaternion, rate of turn,
acceleration, each with a 3x3 covariance) and ``/gnss``
(``sensor_msgs/msg/NavSatFix``), and ``ros2 bag record`` stores them in an
MCAP file with CDR-encoded messages. Both layouts are fixed, so they are
decoded here directly (OMG XCDR1: a 4-byte encapsulation header, then each
field aligned to its own size relative to the end of that header, little or
big endian as the header says).

Orientation is the sensor frame relative to ENU (ROS REP-103/REP-145, which
the driver follows); an orientation covariance starting with -1 means "no
orientation" and gives NaN. Time is ``header.stamp`` in seconds.

Other topics are listed in ``XsensLog.header["skipped_topics"]``, not read.
"""

from __future__ import annotations

import io
import logging
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FormatError, MissingInputError, ParameterError
from ..types import Damage, DamageCounter, Stream
from .atomic import atomic_path
from .xsens_log import CANONICAL_UNITS, XsensLog

__all__ = [
    "IMU_SCHEMA",
    "NAVSATFIX_SCHEMA",
    "encode_imu_cdr",
    "decode_imu_cdr",
    "encode_navsatfix_cdr",
    "decode_navsatfix_cdr",
    "parse_ros2_mcap",
    "read_ros2_mcap",
    "write_ros2_imu_mcap",
]

_log = logging.getLogger(__name__)

IMU_SCHEMA = "sensor_msgs/msg/Imu"
NAVSATFIX_SCHEMA = "sensor_msgs/msg/NavSatFix"
_SEP = "\n" + "=" * 80 + "\n"
_HEADER_DEF = (
    "builtin_interfaces/Time stamp\nstring frame_id" + _SEP + "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
)
_IMU_DEF = (
    "std_msgs/Header header\n"
    "geometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
    "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
    "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance"
    + _SEP + "MSG: std_msgs/Header\n" + _HEADER_DEF
    + _SEP + "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"
    + _SEP + "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"
)
_NAV_DEF = (
    "std_msgs/Header header\nsensor_msgs/NavSatStatus status\n"
    "float64 latitude\nfloat64 longitude\nfloat64 altitude\n"
    "float64[9] position_covariance\nuint8 position_covariance_type"
    + _SEP + "MSG: std_msgs/Header\n" + _HEADER_DEF
    + _SEP + "MSG: sensor_msgs/NavSatStatus\nint8 status\nuint16 service"
)
_UNITS = {"gnss_status": "count", "gnss_service": "count", "gnss_h_acc": "m", "gnss_v_acc": "m"}

#: CDR encapsulation identifiers: plain CDR big endian / little endian
_CDR_BE, _CDR_LE = b"\x00\x00\x00\x00", b"\x00\x01\x00\x00"


def _encode_header(stamp_s: float, frame_id: str, e: str) -> bytearray:
    sec = int(np.floor(stamp_s))
    nsec = int(round((stamp_s - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    fid = frame_id.encode("utf-8") + b"\x00"
    return bytearray(struct.pack(f"{e}iiI", sec, nsec, len(fid)) + fid)


def _pad(buf: bytearray, align: int) -> None:
    buf.extend(b"\x00" * (-len(buf) % align))


def _decode_header(body: bytes, e: str) -> tuple[float, str, int]:
    """(stamp in s, frame_id, position after the header) of a CDR body."""
    sec, nsec, n = struct.unpack_from(f"{e}iII", body, 0)
    if 12 + n > len(body) or n == 0:
        raise ValueError("frame_id runs past the message")
    fid = body[12 : 12 + n - 1].decode("utf-8", "replace")
    return sec + nsec * 1e-9, fid, 12 + n


def _endian(data: bytes) -> tuple[str, bytes]:
    if len(data) < 4 or data[:2] not in (_CDR_LE[:2], _CDR_BE[:2]):
        raise ValueError("no CDR encapsulation header")
    return ("<" if data[1] == 1 else ">"), data[4:]


def encode_imu_cdr(
    stamp_s: float, frame_id: str, q_wxyz: Sequence[float], gyr: Sequence[float], acc: Sequence[float], /
) -> bytes:
    """One ``sensor_msgs/msg/Imu`` as little-endian CDR (covariances unknown: zeros,
    or -1 first when the quaternion holds NaN)."""
    b = _encode_header(stamp_s, frame_id, "<")
    _pad(b, 8)
    w, x, y, z = (float(v) for v in q_wxyz)
    no_q = not np.all(np.isfinite([w, x, y, z]))
    b += struct.pack("<4d", *((0.0, 0.0, 0.0, 1.0) if no_q else (x, y, z, w)))
    b += struct.pack("<9d", *([-1.0] + [0.0] * 8 if no_q else [0.0] * 9))
    b += struct.pack("<3d", *gyr) + struct.pack("<9d", *[0.0] * 9)
    b += struct.pack("<3d", *acc) + struct.pack("<9d", *[0.0] * 9)
    return _CDR_LE + bytes(b)


_IMU_BODY = struct.Struct("<4d9d3d9d3d9d")
_IMU_BODY_BE = struct.Struct(">4d9d3d9d3d9d")


def decode_imu_cdr(data: bytes, /) -> tuple[float, str, NDArray[np.float64]]:
    """Decode one CDR ``sensor_msgs/msg/Imu``.

    Returns
    -------
    stamp_s : float
        ``header.stamp`` in seconds.
    frame_id : str
    values : ndarray, shape (10,)
        ``q_w, q_x, q_y, q_z`` (NaN when the covariance says "no orientation"),
        ``gyr_x..z`` (rad/s), ``acc_x..z`` (m/s^2).

    Raises
    ------
    ValueError
        If the message is shorter than the layout.
    """
    e, body = _endian(data)
    stamp, fid, pos = _decode_header(body, e)
    pos += -pos % 8
    st = _IMU_BODY if e == "<" else _IMU_BODY_BE
    if pos + st.size > len(body):
        raise ValueError(f"Imu message of {len(data)} bytes is too short")
    v = st.unpack_from(body, pos)
    q = (np.nan,) * 4 if v[4] == -1.0 else (v[3], v[0], v[1], v[2])
    return stamp, fid, np.array([*q, *v[13:16], *v[25:28]], dtype=np.float64)


def encode_navsatfix_cdr(
    stamp_s: float, frame_id: str, lat_rad: float, lon_rad: float, alt_m: float, /, *, status: int = 0,
    h_acc_m: float = float("nan"), v_acc_m: float = float("nan"),
) -> bytes:
    """One ``sensor_msgs/msg/NavSatFix`` as little-endian CDR (latitude/longitude in degrees on the wire)."""
    b = _encode_header(stamp_s, frame_id, "<")
    b += struct.pack("<b", status)
    _pad(b, 2)
    b += struct.pack("<H", 1)  # service: GPS
    _pad(b, 8)
    known = np.isfinite(h_acc_m) and np.isfinite(v_acc_m)
    cov = [h_acc_m**2, 0, 0, 0, h_acc_m**2, 0, 0, 0, v_acc_m**2] if known else [0.0] * 9
    b += struct.pack("<3d", np.degrees(lat_rad), np.degrees(lon_rad), alt_m) + struct.pack("<9d", *cov)
    b += struct.pack("<B", 2 if known else 0)  # COVARIANCE_TYPE_DIAGONAL_KNOWN / UNKNOWN
    return _CDR_LE + bytes(b)


def decode_navsatfix_cdr(data: bytes, /) -> tuple[float, str, NDArray[np.float64]]:
    """Decode one CDR ``sensor_msgs/msg/NavSatFix``.

    Returns
    -------
    stamp_s, frame_id
    values : ndarray, shape (7,)
        ``lat, lon`` (rad), ``alt`` (m, above the WGS84 ellipsoid), status,
        service, horizontal and vertical accuracy (m, NaN if unknown).
    """
    e, body = _endian(data)
    stamp, fid, pos = _decode_header(body, e)
    if pos + 1 > len(body):
        raise ValueError("NavSatFix message too short")
    status = struct.unpack_from(f"{e}b", body, pos)[0]
    pos += 1
    pos += -pos % 2
    if pos + 2 > len(body):
        raise ValueError("NavSatFix message too short")
    service = struct.unpack_from(f"{e}H", body, pos)[0]
    pos += 2
    pos += -pos % 8
    if pos + 12 * 8 + 1 > len(body):
        raise ValueError(f"NavSatFix message of {len(data)} bytes is too short")
    v = struct.unpack_from(f"{e}12d", body, pos)
    cov_type = body[pos + 96]
    h = np.sqrt(v[3]) if cov_type > 0 and v[3] >= 0 else np.nan
    vv = np.sqrt(v[11]) if cov_type > 0 and v[11] >= 0 else np.nan
    return stamp, fid, np.array([np.radians(v[0]), np.radians(v[1]), v[2], status, service, h, vv])


_IMU_COLS = ("q_w", "q_x", "q_y", "q_z", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z")
_NAV_COLS = ("lat", "lon", "alt", "gnss_status", "gnss_service", "gnss_h_acc", "gnss_v_acc")
_DECODERS = {IMU_SCHEMA: (decode_imu_cdr, _IMU_COLS), NAVSATFIX_SCHEMA: (decode_navsatfix_cdr, _NAV_COLS)}


def _decompress_errors() -> tuple[type[BaseException], ...]:
    """Errors the chunk decompressors raise on corrupted chunks (zstd, lz4 if installed)."""
    errs: list[type[BaseException]] = []
    try:
        import zstandard

        errs.append(zstandard.ZstdError)
    except ImportError:
        pass
    try:
        import lz4.frame

        errs.append(lz4.frame.LZ4FrameError)
    except (ImportError, AttributeError):
        pass
    return tuple(errs)


#: the largest record or decompressed chunk read, bytes
_RECORD_LIMIT = 1 << 28


def _zstd_content_size(chunk: Any) -> int:
    """The decompressed size a zstd chunk's frame header states (what the decompressor allocates), or -1."""
    if chunk.compression != "zstd":
        return -1
    import zstandard

    return int(zstandard.frame_content_size(chunk.data))


def _iter_records(data: bytes, path: Path, damage: DamageCounter, strict: bool) -> list[Any]:
    """Every record of an MCAP file in order, stopping (and counting) at the first damage."""
    from mcap.exceptions import McapError
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    fh = io.BytesIO(data)
    records: list[Any] = []
    broken: tuple[type[BaseException], ...] = (McapError, struct.error, ValueError, EOFError, RuntimeError,
                                               KeyError, IndexError, OverflowError, *_decompress_errors())
    try:
        for rec in StreamReader(fh, emit_chunks=True, validate_crcs=True, record_size_limit=_RECORD_LIMIT).records:
            if not isinstance(rec, Chunk):
                records.append(rec)
                continue
            # a damaged size field would have the decompressor allocate it: 2^64 bytes, a MemoryError
            size = max(rec.uncompressed_size, _zstd_content_size(rec))
            if not 0 <= size <= _RECORD_LIMIT:
                raise ValueError(f"a chunk claims {size} bytes uncompressed (at most {_RECORD_LIMIT} are read)")
            records.extend(breakup_chunk(rec, validate_crc=True))
    except broken as err:
        where = fh.tell()
        what = f"MCAP damaged ({type(err).__name__}: {err})"
        if strict:
            hint = "the bag was cut off or corrupted; without strict the records before it are read"
            raise FormatError(path, where, what, hint) from err
        from mcap.exceptions import EndOfFile

        if isinstance(err, EndOfFile):
            kind = "truncated_tail"
        else:
            kind = "bad_checksum" if "crc" in str(err).lower() else "bad_record"
        damage.add(kind, where)
        _log.warning("%s at byte %d: %s", path, where, what)
    return records


def parse_ros2_mcap(
    data: bytes, /, *, path: str | Path = "<bytes>", strict: bool = False, device: str | None = None
) -> tuple[XsensLog, Damage]:
    """Decode a ROS 2 MCAP bag held in memory (see :func:`read_ros2_mcap`)."""
    from mcap.records import Channel, Message, Schema

    path = Path(path)
    damage = DamageCounter(path.name)
    if not data.startswith(b"\x89MCAP"):
        raise FormatError(path, 0, "not an MCAP file (no MCAP magic)",
                          "ROS 2 .db3 bags: convert with `ros2 bag convert`")
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    rows: dict[str, list[tuple[float, NDArray[np.float64]]]] = {}
    frame_ids: dict[str, str] = {}
    skipped: set[str] = set()
    n_msg = 0
    for rec in _iter_records(data, path, damage, strict):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            n_msg += 1
            ch = channels.get(rec.channel_id)
            sc = schemas.get(ch.schema_id) if ch is not None else None
            name = sc.name if sc is not None else ""
            if ch is None or name not in _DECODERS or ch.message_encoding != "cdr":
                skipped.add(ch.topic if ch is not None else f"channel {rec.channel_id}")
                continue
            decode, _ = _DECODERS[name]
            try:
                stamp, fid, vals = decode(rec.data)
            except (ValueError, struct.error) as err:
                if strict:
                    raise FormatError(path, n_msg, f"{ch.topic}: {err}", "a corrupted message", unit="message") from err
                damage.add("bad_length", n_msg, unit="message")
                continue
            damage.good += 1
            rows.setdefault(ch.topic, []).append((stamp, vals))
            frame_ids.setdefault(ch.topic, fid)
    topics_by_schema = {t: schemas[channels[c].schema_id].name for c in channels for t in [channels[c].topic]
                        if channels[c].schema_id in schemas}
    streams = _streams(rows, topics_by_schema, frame_ids, device, path, damage, strict)
    if not streams:
        frozen = damage.freeze()
        if frozen.kinds:
            raise FormatError(path, None, "no Imu or NavSatFix message could be recovered from this damaged bag",
                              frozen.summary())
        raise FormatError(path, None, "no sensor_msgs/msg/Imu or NavSatFix messages in this bag",
                          f"topics: {sorted(skipped) or 'none'}")
    header = {"skipped_topics": sorted(skipped), "topics": sorted(rows), "messages": n_msg,
              "frame_ids": frame_ids, "global_frame": "ENU", "time_source": "header.stamp"}
    return XsensLog(path, "ros2-mcap", streams, header), damage.freeze()


def _streams(
    rows: dict[str, list[tuple[float, NDArray[np.float64]]]], schema_of: dict[str, str], frame_ids: dict[str, str],
    device: str | None, path: Path, damage: DamageCounter, strict: bool,
) -> dict[str, Stream]:
    dev = (device or "unknown").upper() if device else "unknown"
    imu_topics = sorted(t for t in rows if schema_of.get(t) == IMU_SCHEMA)
    nav_topics = sorted(t for t in rows if schema_of.get(t) == NAVSATFIX_SCHEMA)
    out: dict[str, Stream] = {}
    for topics, cols, suffix in ((imu_topics, _IMU_COLS, ""), (nav_topics, _NAV_COLS, "/gnss")):
        for k, topic in enumerate(topics):
            key = dev + suffix if k == 0 else f"{dev}{suffix}:{topic}"
            t = np.array([r[0] for r in rows[topic]])
            v = np.stack([r[1] for r in rows[topic]])
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
            keep = np.concatenate([[True], np.diff(t) > 0])
            if not keep.all():
                if strict:
                    raise FormatError(path, None, f"{topic}: repeated header stamps", "duplicated messages")
                damage.add("duplicate_time", int(np.flatnonzero(~keep)[0]), unit="message", n=int((~keep).sum()))
            data = {c: v[keep, i] for i, c in enumerate(cols)}
            units = {c: CANONICAL_UNITS.get(c) or _UNITS[c] for c in cols}
            frame = f"sensor:{dev}" if not suffix else "xsens-global"
            meta = {"device_id": dev, "topic": topic, "frame_id": frame_ids.get(topic, ""), "global_frame": "ENU"}
            out[key] = Stream.from_arrays(t[keep], data, units, frame=frame, source=f"{path.name}:{topic}", meta=meta)
    return out


def read_ros2_mcap(
    path: str | Path, /, *, strict: bool = False, device: str | None = None
) -> tuple[XsensLog, Damage]:
    """Read the IMU and GNSS topics of a ROS 2 MCAP bag.

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file.
    strict : bool
        Raise :class:`FormatError` at the first damage instead of recovering.
    device : str, optional
        Device id to key the streams by (a bag does not name the MTi); default
        ``"unknown"``.

    Returns
    -------
    log : XsensLog
        ``"<device>"`` from the first ``sensor_msgs/msg/Imu`` topic (columns
        ``q_*``, ``gyr_*``, ``acc_*``), ``"<device>/gnss"`` from the first
        ``NavSatFix`` topic (``lat``, ``lon`` in rad, ``alt``, status and
        accuracies); further topics of the same type get ``":<topic>"`` keys.
    damage : Damage
        Good messages; ``bad_length`` (per message), ``duplicate_time``,
        ``truncated_tail`` / ``bad_checksum`` / ``bad_record`` (a chunk that does
        not decompress or parse): byte offset where reading stopped.

    Raises
    ------
    MissingInputError, FormatError
    """
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    return parse_ros2_mcap(p.read_bytes(), path=p, strict=strict, device=device)


def write_ros2_imu_mcap(
    path: str | Path,
    imu: Stream,
    /,
    *,
    gnss: Stream | None = None,
    imu_topic: str = "/imu/data",
    gnss_topic: str = "/gnss",
    frame_id: str = "imu_link",
    t_offset_s: float = 0.0,
    chunk_size: int = 1 << 20,
) -> Path:
    """Write a stream as a ROS 2 MCAP bag the way the Xsens ROS 2 driver records it.

    Parameters
    ----------
    path : path-like
        Output ``.mcap`` (written atomically).
    imu : Stream
        Needs ``gyr_*`` and ``acc_*``; ``q_w..q_z`` if present (else "no orientation").
    gnss : Stream, optional
        ``lat``, ``lon`` (rad) and ``alt`` (m); ``gnss_h_acc``/``gnss_v_acc`` optional.
    imu_topic, gnss_topic, frame_id : str
        Topic names and ``header.frame_id``.
    t_offset_s : float
        Added to ``t`` to make ``header.stamp`` (e.g. a Unix epoch start).
    chunk_size : int
        MCAP chunk size in bytes (small chunks lose less of a damaged bag).

    Returns
    -------
    Path
    """
    from mcap.writer import Writer

    need = [f"{p}_{a}" for p in ("gyr", "acc") for a in "xyz"]
    missing = [c for c in need if c not in imu.data.columns]
    if missing:
        raise ParameterError("imu", f"needs columns {missing}")
    if gnss is not None and not {"lat", "lon", "alt"} <= set(gnss.data.columns):
        raise ParameterError("gnss", "needs columns lat, lon, alt")
    path = Path(path)
    with atomic_path(path, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size)
        w.start(profile="ros2", library="trialproc")
        sid = w.register_schema(IMU_SCHEMA, "ros2msg", _IMU_DEF.encode())
        cid = w.register_channel(imu_topic, "cdr", sid)
        q = imu.data[[f"q_{a}" for a in "wxyz"]].to_numpy() if "q_w" in imu.data else np.full((len(imu), 4), np.nan)
        g = imu.data[need[:3]].to_numpy()
        a = imu.data[need[3:]].to_numpy()
        msgs = [(t + t_offset_s, cid, encode_imu_cdr(t + t_offset_s, frame_id, q[i], g[i], a[i]))
                for i, t in enumerate(imu.t)]
        if gnss is not None:
            sid2 = w.register_schema(NAVSATFIX_SCHEMA, "ros2msg", _NAV_DEF.encode())
            cid2 = w.register_channel(gnss_topic, "cdr", sid2)
            d = gnss.data
            ha = d["gnss_h_acc"].to_numpy() if "gnss_h_acc" in d else np.full(len(gnss), np.nan)
            va = d["gnss_v_acc"].to_numpy() if "gnss_v_acc" in d else np.full(len(gnss), np.nan)
            lla = d[["lat", "lon", "alt"]].to_numpy()
            msgs += [(t + t_offset_s, cid2, encode_navsatfix_cdr(t + t_offset_s, frame_id, *lla[i], h_acc_m=ha[i],
                                                                  v_acc_m=va[i])) for i, t in enumerate(gnss.t)]
        msgs.sort(key=lambda m: m[0])
        for seq, (stamp, ch, blob) in enumerate(msgs):
            ns = int(round(stamp * 1e9))
            w.add_message(ch, log_time=ns, data=blob, publish_time=ns, sequence=seq)
        w.finish()  # type: ignore[no-untyped-call]
    return path
