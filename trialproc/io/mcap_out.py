"""``out/trial.mcap``: the trial for Foxglove and ROS users.

One channel per stream (JSON messages, a JSON Schema whose field descriptions
carry the units): ``/streams/<name>`` for the streams on the trial clock,
``/device_clock/<name>`` for those on a clock of their own (a device's before
synchronisation, the static capture's), whose schema names that clock. Camera
calibrations as ``foxglove.CameraCalibration`` and the cameras' poses as
``foxglove.FrameTransform`` in the ROS convention (``<cam>`` x forward, y
left, z up; ``<cam>_optical`` z forward, x right, y down, the frame of the
calibration and the images); moving frames (``world -> ship``, ``ship ->
person``) on ``/tf``; the GPS track as ``foxglove.LocationFix`` on ``/gps``;
3D LED/marker trajectories as ``foxglove.SceneUpdate``; decimated video as
``foxglove.CompressedImage`` (JPEG). The file is chunked, zstd-compressed and
indexed (the mcap library's defaults), so viewers seek by time.

Log times are nanoseconds since the Unix epoch: ``t0_unix_s`` plus the trial
time. ``t0_unix_s`` is absolute (UTC) when the logs hold UTC
(:func:`t0_unix_from_streams`), else midnight UTC of the manifest's date; the
file's ``time_base`` metadata says which.
"""

from __future__ import annotations

import base64
import datetime as dt
import heapq
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..types import Stream
from .atomic import atomic_path

__all__ = ["CameraEntry", "Trajectory", "ImageFrame", "TransformTrack", "GpsTrack", "write_trial_mcap",
           "FOXGLOVE_SCHEMAS", "read_mcap_cameras", "trajectories_from_streams", "t0_unix_from_date",
           "t0_unix_from_streams", "stream_clock", "read_video_frames", "R_BODY_FROM_OPTICAL", "TRIAL_CLOCK"]

#: the clock every trial-clock stream is on (``meta["clock"]`` of synchronised streams)
TRIAL_CLOCK = "trial"
#: ROS camera body frame (x forward, y left, z up) from the optical frame (z forward, x right, y down), REP 103
R_BODY_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}

#: JSON Schemas of the Foxglove message types written here (fields as Foxglove defines them)
FOXGLOVE_SCHEMAS: Mapping[str, dict[str, Any]] = {
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": _VEC3 | {"description": "m"},
            "rotation": _QUAT,
        },
    },
    "foxglove.CameraCalibration": {
        "title": "foxglove.CameraCalibration",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "width": {"type": "integer"},
            "height": {"type": "integer"},
            "distortion_model": {"type": "string"},
            "D": {"type": "array", "items": {"type": "number"}},
            "K": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9},
            "R": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9},
            "P": {"type": "array", "items": {"type": "number"}, "minItems": 12, "maxItems": 12},
        },
    },
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "timestamp": _TIME,
                        "frame_id": {"type": "string"},
                        "id": {"type": "string"},
                        "lifetime": _TIME,
                        "frame_locked": {"type": "boolean"},
                        "spheres": {
                            "type": "array",
                            "items": {"type": "object", "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR}},
                        },
                    },
                },
            },
        },
    },
    "foxglove.LocationFix": {
        "title": "foxglove.LocationFix",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "latitude": {"type": "number", "description": "deg"},
            "longitude": {"type": "number", "description": "deg"},
            "altitude": {"type": "number", "description": "m"},
            "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9},
            "position_covariance_type": {"type": "integer", "minimum": 0, "maximum": 3},
        },
    },
    "foxglove.CompressedImage": {
        "title": "foxglove.CompressedImage",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"},
            "format": {"type": "string"},
        },
    },
}


@dataclass(frozen=True)
class CameraEntry:
    """A camera for the MCAP: intrinsics (OpenCV order) and pose in the ship frame."""

    id: str
    width: int
    height: int
    K: NDArray[np.float64]  # (3, 3)
    dist: NDArray[np.float64]  # (5,) k1 k2 p1 p2 k3
    R_ship_from_camera: NDArray[np.float64]  # (3, 3)
    position_m: NDArray[np.float64]  # (3,) camera centre, ship frame


@dataclass(frozen=True)
class Trajectory:
    """A 3D point moving in the ship frame (LED, marker): time (s) and positions (n, 3) in m."""

    id: str
    t: NDArray[np.float64]
    xyz: NDArray[np.float64]
    color: tuple[float, float, float, float] = (1.0, 0.2, 0.1, 1.0)
    radius_m: float = 0.02


@dataclass(frozen=True)
class ImageFrame:
    """One JPEG-compressed picture of a camera at trial time ``t``."""

    camera: str
    t: float
    jpeg: bytes


@dataclass(frozen=True)
class TransformTrack:
    """A moving frame: ``child`` in ``parent`` at trial times ``t`` (n,), translation ``xyz`` (n, 3) m,
    rotation ``q`` (n, 4) as ``w, x, y, z`` (parent from child)."""

    parent: str
    child: str
    t: NDArray[np.float64]
    xyz: NDArray[np.float64]
    q: NDArray[np.float64]


@dataclass(frozen=True)
class GpsTrack:
    """GPS fixes at trial times ``t``: latitude, longitude (deg, WGS-84), altitude (m)."""

    frame_id: str
    t: NDArray[np.float64]
    lat: NDArray[np.float64]
    lon: NDArray[np.float64]
    alt: NDArray[np.float64]


@dataclass
class McapSummary:
    """What was written: channel topic -> message count, and the time range (ns)."""

    path: Path
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def stream_clock(name: str, s: Stream, names: set[str]) -> str:
    """The clock a stream's ``t`` is on: :data:`TRIAL_CLOCK`, or the name of its own clock.

    ``meta["clock"]`` when the stream says; else a device clock when the
    stream has a synchronised twin (``<name>_trial``, ``<device stream>__<id>``)
    or is named ``*_device``; else the trial clock (streams derived after the sync).
    """
    clock = s.meta.get("clock")
    if isinstance(clock, str) and clock:
        return clock
    base = name.split("__", 1)[0]
    if name.endswith("_device") or f"{base}_trial" in names:
        return f"device clock of {s.source}"
    return TRIAL_CLOCK


def _stream_schema(name: str, s: Stream, clock: str) -> dict[str, Any]:
    when = "trial time [s]" if clock == TRIAL_CLOCK else f"time on the {clock} [s], NOT the trial clock"
    props: dict[str, Any] = {"t": {"type": "number", "description": when}}
    for c in s.data.columns:
        props[str(c)] = {"type": ["number", "null"], "description": f"[{s.units[c]}] frame {s.frame}"}
    return {"title": f"trialproc.{name}", "type": "object", "properties": props,
            "description": f"{name} from {s.source}; frame {s.frame}; clock: {clock}"}


class _Null:
    """Formats as JSON's ``null`` under ``%r``: a non-finite sample in a stream message."""

    def __repr__(self) -> str:
        return "null"


_NULL = _Null()


def _stream_messages(topic: str, s: Stream, t0_ns: int) -> Iterator[tuple[int, str, bytes]]:
    """One JSON object per sample, ``{"t": ..., <column>: ...}``; a non-finite value is ``null``.

    The text is what ``json.dumps`` writes (Python's shortest round-trip
    float repr), formatted from one template per stream: the float text
    is most of the cost, and a dict plus ``json.dumps`` per sample took
    2.5 times as long on a 90 s trial.
    """
    template = '{"t":%r' + "".join(f",{json.dumps(str(c))}:%r" for c in s.data.columns) + "}"
    values = np.column_stack([np.asarray(s.t, dtype=np.float64), s.data.to_numpy(dtype=np.float64)])
    stamps = (t0_ns + np.round(values[:, 0] * 1e9).astype(np.int64)).tolist()
    bad = ~np.isfinite(values)
    if bad.any():
        cells = values.astype(object)
        cells[bad] = _NULL
        rows = cells.tolist()
    else:
        rows = values.tolist()
    for ns, row in zip(stamps, rows, strict=True):
        yield ns, topic, (template % tuple(row)).encode()


def _rot_to_quat(R: NDArray[np.float64]) -> dict[str, float]:
    # Shepperd's method on the largest diagonal term, for numerical safety
    m = np.asarray(R, dtype=float)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0]
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
        w = (m[k, j] - m[j, k]) / s
        x, y, z = q
    return {"x": x, "y": y, "z": z, "w": w}


def write_trial_mcap(
    path: str | Path,
    *,
    streams: Mapping[str, Stream],
    t0_unix_s: float,
    cameras: Sequence[CameraEntry] = (),
    trajectories: Sequence[Trajectory] = (),
    images: Sequence[ImageFrame] = (),
    transforms: Sequence[TransformTrack] = (),
    gps: GpsTrack | None = None,
    metadata: Mapping[str, str] | None = None,
) -> McapSummary:
    """Write the trial MCAP atomically; returns the message count per topic and the time range.

    Parameters
    ----------
    path : path-like
        The file to write.
    streams : mapping of name to Stream
        Each on its own channel (the topic names its clock, :func:`stream_clock`).
    t0_unix_s : float
        Unix time (s, UTC) of trial time 0.
    cameras, trajectories, images, transforms, gps
        Camera calibrations and poses, 3D points, JPEG frames, moving frames, GPS fixes (trial clock).
    metadata : mapping, optional
        The ``trial`` metadata record (``time_base`` says where ``t0_unix_s`` comes from).
    """
    from mcap.writer import Writer

    path = Path(path)
    t0_ns = int(round(t0_unix_s * 1e9))
    summary = McapSummary(path)
    with atomic_path(path, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="trialproc")
        if metadata:
            w.add_metadata("trial", dict(metadata))
        fox = {n: w.register_schema(n, "jsonschema", json.dumps(s).encode()) for n, s in FOXGLOVE_SCHEMAS.items()}
        channels: dict[str, int] = {}

        def channel(topic: str, schema_id: int) -> int:
            if topic not in channels:
                channels[topic] = w.register_channel(topic, "json", schema_id)
            return channels[topic]

        sources: list[Iterator[tuple[int, str, bytes]]] = []
        names = set(streams)
        for name, s in streams.items():
            clock = stream_clock(name, s, names)
            schema = json.dumps(_stream_schema(name, s, clock)).encode()
            sid = w.register_schema(f"trialproc.{name}", "jsonschema", schema)
            topic = f"/streams/{name}" if clock == TRIAL_CLOCK else f"/device_clock/{name}"
            channel(topic, sid)
            sources.append(_stream_messages(topic, s, t0_ns))
        static = list(_camera_messages(cameras, t0_ns)) + list(_trajectory_messages(trajectories, t0_ns))
        static += [(t0_ns + int(round(im.t * 1e9)), f"/camera/{im.camera}/image",
                    json.dumps({"timestamp": _stamp(t0_ns + int(round(im.t * 1e9))),
                                "frame_id": f"{im.camera}_optical", "format": "jpeg",
                                "data": base64.b64encode(im.jpeg).decode()}).encode())
                   for im in images]
        static.sort(key=lambda x: x[0])
        sources.append(iter(static))
        sources += [_transform_messages(tr, t0_ns) for tr in transforms]
        if gps is not None:
            sources.append(_gps_messages(gps, t0_ns))
        kinds = {"calibration": "foxglove.CameraCalibration", "tf": "foxglove.FrameTransform",
                 "scene": "foxglove.SceneUpdate", "image": "foxglove.CompressedImage", "gps": "foxglove.LocationFix"}
        first, last = None, None
        for ns, topic, data in heapq.merge(*sources, key=lambda x: x[0]):
            if topic not in channels:
                kind = topic.rsplit("/", 1)[-1]
                channel(topic, fox[kinds.get(kind, "foxglove.SceneUpdate")])
            seq = summary.counts.get(topic, 0)
            w.add_message(channels[topic], log_time=ns, data=data, publish_time=ns, sequence=seq)
            summary.counts[topic] = seq + 1
            first = ns if first is None else min(first, ns)
            last = ns if last is None else max(last, ns)
        w.finish()  # type: ignore[no-untyped-call]
    summary.start_ns, summary.end_ns = first or t0_ns, last or t0_ns
    return summary


def _camera_messages(cameras: Sequence[CameraEntry], t0_ns: int) -> Iterator[tuple[int, str, bytes]]:
    for c in cameras:
        K = np.asarray(c.K, dtype=float)
        P = np.hstack([K, np.zeros((3, 1))])
        optical = f"{c.id}_optical"
        cal = {"timestamp": _stamp(t0_ns), "frame_id": optical, "width": int(c.width), "height": int(c.height),
               "distortion_model": "plumb_bob", "D": [float(x) for x in c.dist], "K": K.ravel().tolist(),
               "R": np.eye(3).ravel().tolist(), "P": P.ravel().tolist()}
        yield t0_ns, f"/camera/{c.id}/calibration", json.dumps(cal).encode()
        p = np.asarray(c.position_m, dtype=float)
        # the pose is of the optical frame (OpenCV's camera axes); the ROS body frame sits between it and the ship
        R_ship_from_body = np.asarray(c.R_ship_from_camera, dtype=float) @ R_BODY_FROM_OPTICAL.T
        tf = {"timestamp": _stamp(t0_ns), "parent_frame_id": "ship", "child_frame_id": c.id,
              "translation": {"x": p[0], "y": p[1], "z": p[2]}, "rotation": _rot_to_quat(R_ship_from_body)}
        yield t0_ns, "/tf", json.dumps(tf).encode()
        tf = {"timestamp": _stamp(t0_ns), "parent_frame_id": c.id, "child_frame_id": optical,
              "translation": {"x": 0.0, "y": 0.0, "z": 0.0}, "rotation": _rot_to_quat(R_BODY_FROM_OPTICAL)}
        yield t0_ns, "/tf", json.dumps(tf).encode()


def _transform_messages(tr: TransformTrack, t0_ns: int) -> Iterator[tuple[int, str, bytes]]:
    for t, p, q in zip(tr.t, tr.xyz, tr.q, strict=True):
        ns = t0_ns + int(round(float(t) * 1e9))
        msg = {"timestamp": _stamp(ns), "parent_frame_id": tr.parent, "child_frame_id": tr.child,
               "translation": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
               "rotation": {"x": float(q[1]), "y": float(q[2]), "z": float(q[3]), "w": float(q[0])}}
        yield ns, "/tf", json.dumps(msg, separators=(",", ":")).encode()


def _gps_messages(g: GpsTrack, t0_ns: int) -> Iterator[tuple[int, str, bytes]]:
    for t, lat, lon, alt in zip(g.t, g.lat, g.lon, g.alt, strict=True):
        ns = t0_ns + int(round(float(t) * 1e9))
        msg = {"timestamp": _stamp(ns), "frame_id": g.frame_id, "latitude": float(lat), "longitude": float(lon),
               "altitude": float(alt), "position_covariance": [0.0] * 9, "position_covariance_type": 0}
        yield ns, "/gps", json.dumps(msg, separators=(",", ":")).encode()


def _trajectory_messages(trajs: Sequence[Trajectory], t0_ns: int) -> Iterator[tuple[int, str, bytes]]:
    for tr in trajs:
        r, g, b, a = tr.color
        d = 2 * tr.radius_m
        for t, p in zip(tr.t, tr.xyz, strict=True):
            if not np.all(np.isfinite(p)):
                continue
            ns = t0_ns + int(round(float(t) * 1e9))
            ent = {"timestamp": _stamp(ns), "frame_id": "ship", "id": tr.id, "lifetime": _stamp(0),
                   "frame_locked": False, "spheres": [{
                       "pose": {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                       "size": {"x": d, "y": d, "z": d}, "color": {"r": r, "g": g, "b": b, "a": a}}]}
            yield ns, f"/points/{tr.id}/scene", json.dumps({"deletions": [], "entities": [ent]}).encode()


def read_mcap_cameras(orientation_path: str | Path) -> list[CameraEntry]:
    """The cameras of ``out/orientation.json`` with their interior orientation, for the MCAP.

    Poses and camera models from :func:`trialproc.io.orientation_json.read_orientation`
    (OpenCV order: ``K`` from fx, fy, cx, cy; Brown distortion k1, k2, p1,
    p2, k3). Cameras without intrinsics are left out; a missing file gives no
    camera (an IMU-only trial).

    Raises
    ------
    FormatError
        The file is not a valid orientation document (what is wrong is named).
    """
    from .orientation_json import read_orientation

    p = Path(orientation_path)
    if not p.is_file():
        return []
    o = read_orientation(p)
    cams = []
    for cid, pose in o.poses.items():
        m = o.models.get(cid)
        if m is None:
            continue
        K = np.array([[m.fx, 0, m.cx], [0, m.fy, m.cy], [0, 0, 1.0]])
        dist = np.array([m.k1, m.k2, m.p1, m.p2, m.k3])
        cams.append(CameraEntry(cid, m.width, m.height, K, dist, pose.R_ship_from_camera, pose.position_m))
    return cams


def trajectories_from_streams(streams: Mapping[str, Stream]) -> list[Trajectory]:
    """A trajectory for every ``points3d_<id>`` stream with ``x, y, z`` columns (in name order)."""
    return [Trajectory(name.removeprefix("points3d_"), s.t, s.data[["x", "y", "z"]].to_numpy())
            for name, s in streams.items() if name.startswith("points3d_") and {"x", "y", "z"} <= set(s.data.columns)]


def t0_unix_from_date(date: dt.date) -> float:
    """Unix time (s) of midnight UTC of the trial's date: where the MCAP's trial clock starts without UTC."""
    return dt.datetime(date.year, date.month, date.day, tzinfo=dt.UTC).timestamp()


def t0_unix_from_streams(streams: Mapping[str, Stream], date: dt.date) -> tuple[float, str]:
    """Unix time (s) of trial time 0 and where it comes from.

    From the UTC the logs hold (a trial-clock stream with a ``utc_time``
    column, s since the Unix epoch, e.g. the MTi-G's GPS time): the median of
    ``utc_time - t`` over the valid samples; else midnight UTC of ``date``.
    """
    names = set(streams)
    for name, s in streams.items():
        if "utc_time" not in s.data.columns or stream_clock(name, s, names) != TRIAL_CLOCK:
            continue
        d = s.column("utc_time") - s.t
        d = d[np.isfinite(d)]
        if len(d):
            return float(np.median(d)), f"UTC from {name}.utc_time (GPS time of the log)"
    return t0_unix_from_date(date), "midnight UTC of the manifest's date (the logs hold no UTC)"


def read_video_frames(path: str | Path, *, camera: str, rate_hz: float, width_px: int,
                      to_trial: tuple[float, float] = (0.0, 1.0), quality: int = 70) -> list[ImageFrame]:
    """Frames of a camera's video at about ``rate_hz``, scaled to ``width_px`` wide, as JPEG on the trial clock.

    Parameters
    ----------
    path : path-like
        The video file.
    camera : str
        The camera's id (the images go to ``/camera/<id>/image``).
    rate_hz : float
        Pictures per second kept: the first frame at or after each 1/rate_hz step of the video's time.
    width_px : int
        Width of the pictures (height in proportion); no upscaling.
    to_trial : (offset_s, rate)
        The camera's clock map: trial time = offset + rate x video time.
    quality : int
        JPEG quality, 1-100.

    Each picture is converted and scaled in one pass
    (:func:`trialproc.video.pictures.frame_bgr`) and JPEG-encoded
    (:func:`~trialproc.video.pictures.encode_jpeg`), as the LED stage keeps them.
    """
    import av

    from ..video.pictures import encode_jpeg, frame_bgr

    offset, rate = to_trial
    out: list[ImageFrame] = []
    due = -math.inf  # the next picture is the first frame at or after this video time
    with av.open(str(path)) as container:
        vs = container.streams.video[0]
        fps = float(vs.average_rate or 25)
        for i, frame in enumerate(container.decode(vs)):
            t_video = float(frame.pts * vs.time_base) if frame.pts is not None and vs.time_base else i / fps
            if t_video < due - 1e-9:
                continue
            due = t_video if not math.isfinite(due) else due
            while due <= t_video + 1e-9:  # a fixed grid from the first frame: the rate does not drift
                due += 1.0 / rate_hz
            jpeg = encode_jpeg(frame_bgr(frame, width_px), quality)
            if jpeg is not None:
                out.append(ImageFrame(camera, offset + rate * t_video, jpeg))
    return out
