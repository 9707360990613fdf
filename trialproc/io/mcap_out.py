"""``out/trial.mcap``: every stream on the trial clock, for Foxglove.

One channel per stream (JSON messages, a JSON Schema whose field descriptions
carry the units), camera calibrations as ``foxglove.CameraCalibration``,
camera poses as ``foxglove.FrameTransform``, 3D LED/marker trajectories as
``foxglove.SceneUpdate``, optionally decimated video as
``foxglove.CompressedImage``. The file is chunked, zstd-compressed and indexed
(the mcap library's defaults), so viewers seek by time.

Log times are nanoseconds since the Unix epoch: ``t0_unix_s`` (the trial's
start, from the manifest date or GPS) plus the trial time.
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

__all__ = ["CameraEntry", "Trajectory", "ImageFrame", "write_trial_mcap", "FOXGLOVE_SCHEMAS", "read_mcap_cameras",
           "trajectories_from_streams", "t0_unix_from_date"]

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


@dataclass
class McapSummary:
    """What was written: channel topic -> message count, and the time range (ns)."""

    path: Path
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _stream_schema(name: str, s: Stream) -> dict[str, Any]:
    props: dict[str, Any] = {"t": {"type": "number", "description": "trial time [s]"}}
    for c in s.data.columns:
        props[str(c)] = {"type": ["number", "null"], "description": f"[{s.units[c]}] frame {s.frame}"}
    return {"title": f"trialproc.{name}", "type": "object", "properties": props,
            "description": f"{name} from {s.source}; frame {s.frame}"}


def _stream_messages(topic: str, s: Stream, t0_ns: int) -> Iterator[tuple[int, str, bytes]]:
    cols = [str(c) for c in s.data.columns]
    values = s.data.to_numpy(dtype=np.float64)
    for t, row in zip(s.t, values, strict=True):
        msg: dict[str, float | None] = {"t": float(t)}
        for c, v in zip(cols, row, strict=True):
            msg[c] = float(v) if math.isfinite(v) else None
        yield t0_ns + int(round(t * 1e9)), topic, json.dumps(msg, separators=(",", ":")).encode()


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
    metadata: Mapping[str, str] | None = None,
) -> McapSummary:
    """Write the trial MCAP atomically; returns the message count per topic and the time range."""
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
        for name, s in streams.items():
            sid = w.register_schema(f"trialproc.{name}", "jsonschema", json.dumps(_stream_schema(name, s)).encode())
            topic = f"/streams/{name}"
            channel(topic, sid)
            sources.append(_stream_messages(topic, s, t0_ns))
        static = list(_camera_messages(cameras, t0_ns)) + list(_trajectory_messages(trajectories, t0_ns))
        static += [(t0_ns + int(round(im.t * 1e9)), f"/camera/{im.camera}/image",
                    json.dumps({"timestamp": _stamp(t0_ns + int(round(im.t * 1e9))), "frame_id": im.camera,
                                "format": "jpeg", "data": base64.b64encode(im.jpeg).decode()}).encode())
                   for im in images]
        static.sort(key=lambda x: x[0])
        sources.append(iter(static))
        kinds = {"calibration": "foxglove.CameraCalibration", "tf": "foxglove.FrameTransform",
                 "scene": "foxglove.SceneUpdate", "image": "foxglove.CompressedImage"}
        first, last = None, None
        for ns, topic, data in heapq.merge(*sources, key=lambda x: x[0]):
            if topic not in channels:
                kind = "tf" if topic == "/tf" else topic.rsplit("/", 1)[-1]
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
        cal = {"timestamp": _stamp(t0_ns), "frame_id": c.id, "width": int(c.width), "height": int(c.height),
               "distortion_model": "plumb_bob", "D": [float(x) for x in c.dist], "K": K.ravel().tolist(),
               "R": np.eye(3).ravel().tolist(), "P": P.ravel().tolist()}
        yield t0_ns, f"/camera/{c.id}/calibration", json.dumps(cal).encode()
        p = np.asarray(c.position_m, dtype=float)
        tf = {"timestamp": _stamp(t0_ns), "parent_frame_id": "ship", "child_frame_id": c.id,
              "translation": {"x": p[0], "y": p[1], "z": p[2]}, "rotation": _rot_to_quat(c.R_ship_from_camera)}
        yield t0_ns, "/tf", json.dumps(tf).encode()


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
    """Unix time (s) of midnight UTC of the trial's date: where the MCAP's trial clock starts."""
    return dt.datetime(date.year, date.month, date.day, tzinfo=dt.UTC).timestamp()
