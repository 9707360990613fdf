"""The trial MCAP for Foxglove and ROS users (issue 18): clocks, absolute time, moving frames, GPS, images.

Every message is read back with the mcap library's reader and checked against
the Foxglove JSON Schema it is published under (a small checker of the schema
keywords those schemas use: type, properties, items, min/maxItems, minimum,
maximum), and against the truth it was made from.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from trialproc.export.foxglove import (
    camera_clock,
    enu_from_geodetic,
    gps_track,
    person_transforms,
    ship_transforms,
    trial_transforms,
)
from trialproc.io.mcap_out import (
    FOXGLOVE_SCHEMAS,
    R_BODY_FROM_OPTICAL,
    CameraEntry,
    read_video_frames,
    stream_clock,
    t0_unix_from_streams,
    write_trial_mcap,
)
from trialproc.types import Stream

_TYPES = {"object": dict, "array": list, "string": str, "boolean": bool, "integer": int, "number": (int, float)}


def _check(value: Any, schema: dict[str, Any], where: str = "") -> None:
    """Raise AssertionError where ``value`` breaks ``schema`` (the keywords the Foxglove schemas use)."""
    types = schema.get("type")
    if types is not None:
        allowed = types if isinstance(types, list) else [types]
        ok = any(value is None if t == "null" else isinstance(value, _TYPES[t]) and not (
            t in ("integer", "number") and isinstance(value, bool)) for t in allowed)
        assert ok, f"{where}: {value!r} is not {allowed}"
    if isinstance(value, dict):
        for k, sub in schema.get("properties", {}).items():
            if k in value:
                _check(value[k], sub, f"{where}.{k}")
    if isinstance(value, list):
        assert len(value) >= schema.get("minItems", 0) and len(value) <= schema.get("maxItems", 10**9), where
        for i, v in enumerate(value):
            _check(v, schema.get("items", {}), f"{where}[{i}]")
    if isinstance(value, int | float) and not isinstance(value, bool):
        assert value >= schema.get("minimum", -math.inf) and value <= schema.get("maximum", math.inf), where


def _messages(path: Path) -> Iterator[tuple[str, str, int, dict[str, Any]]]:
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for schema, channel, msg in reader.iter_messages():
            doc = json.loads(msg.data)
            if schema.name in FOXGLOVE_SCHEMAS:
                _check(doc, FOXGLOVE_SCHEMAS[schema.name], channel.topic)
                assert json.loads(schema.data) == FOXGLOVE_SCHEMAS[schema.name]
            yield channel.topic, schema.name, msg.log_time, doc


def _deck(t: np.ndarray) -> Stream:
    roll, pitch, yaw = 0.1 * np.sin(t), 0.05 * np.cos(t), 0.3 + 0.01 * t
    return Stream.from_arrays(t, {"roll": roll, "pitch": pitch, "yaw": yaw}, dict.fromkeys(("roll", "pitch", "yaw"),
                              "rad"), frame="ship", source="ship_at_subject_unfiltered")


def _gps_imu(t: np.ndarray, utc0: float | None = None) -> Stream:
    lat = 43.0 + 1e-5 * t
    lon = 10.0 + 2e-5 * t
    cols = {"lat": lat, "lon": lon, "alt": np.full(t.size, 3.0), "q_w": np.ones(t.size)}
    units = {"lat": "1", "lon": "1", "alt": "m", "q_w": "1"}
    cols["lat"][:3] = np.nan  # no fix yet
    if utc0 is not None:
        cols["utc_time"], units["utc_time"] = utc0 + t, "s"
    return Stream.from_arrays(t, cols, units, frame="sensor:mtig", source="ship", meta={"clock": "trial"})


def _quat_to_R(q: dict[str, float]) -> np.ndarray:
    w, x, y, z = q["w"], q["x"], q["y"], q["z"]
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_every_stream_is_on_the_trial_clock_or_named_by_its_own(tmp_path: Path) -> None:
    t = np.arange(0.0, 1.0, 0.1)
    one = {"x": "m"}
    trial = Stream.from_arrays(t, {"x": t}, one, frame="ship", source="ship", meta={"clock": "trial"})
    device = Stream.from_arrays(t, {"x": t}, one, frame="sensor:a", source="person")
    derived = Stream.from_arrays(t, {"x": t}, one, frame="ship", source="deck")
    static = Stream.from_arrays(t, {"x": t}, one, frame="ship", source="static",
                                meta={"clock": "static capture (its own clock, not the trial clock)"})
    streams = {"imu_person": device, "imu_person_trial": trial, "imu_person__00300A03": device,
               "led_cam1_device": device, "ship_at_subject": derived, "static_markers": static}
    names = set(streams)
    clocks = {n: stream_clock(n, s, names) for n, s in streams.items()}
    own = "device clock of person"
    assert clocks == {"imu_person": own, "imu_person_trial": "trial", "imu_person__00300A03": own,
                      "led_cam1_device": own, "ship_at_subject": "trial",
                      "static_markers": "static capture (its own clock, not the trial clock)"}
    s = write_trial_mcap(tmp_path / "t.mcap", streams=streams, t0_unix_s=0.0)
    assert set(s.counts) == {"/device_clock/imu_person", "/streams/imu_person_trial",
                             "/device_clock/imu_person__00300A03", "/device_clock/led_cam1_device",
                             "/streams/ship_at_subject", "/device_clock/static_markers"}
    with open(tmp_path / "t.mcap", "rb") as fh:
        summ = make_reader(fh).get_summary()
    for ch in summ.channels.values():
        schema = json.loads(summ.schemas[ch.schema_id].data)
        desc = schema["properties"]["t"]["description"]
        assert (desc == "trial time [s]") == ch.topic.startswith("/streams/"), (ch.topic, desc)
        assert ch.topic.startswith("/streams/") or "NOT the trial clock" in desc


def test_absolute_time_from_the_logs_utc_else_the_manifest_date() -> None:
    t = np.arange(0.0, 5.0, 0.01)
    utc0 = 1276340412.125  # 2010-06-12 11:00:12.125 UTC
    t0, base = t0_unix_from_streams({"imu_ship_trial": _gps_imu(t, utc0)}, dt.date(2010, 6, 12))
    assert t0 == pytest.approx(utc0, abs=1e-6) and "UTC from imu_ship_trial.utc_time" in base
    t0, base = t0_unix_from_streams({"imu_ship_trial": _gps_imu(t)}, dt.date(2010, 6, 12))
    assert t0 == 1276300800.0 and "midnight UTC of the manifest's date" in base


def test_ship_and_person_frames_move_and_read_back(tmp_path: Path) -> None:
    t = np.arange(0.0, 4.0, 0.01)
    deck = _deck(t)
    imu = _gps_imu(t)
    sensor = (1.1, 0.35, 0.9)
    gamma = 0.02 * np.sin(3 * t)
    tracks = [ship_transforms(deck, imu=imu, sensor_position_m=sensor, max_rate_hz=50.0),
              person_transforms(t, gamma, facing="port", ankle_m=(2.0, -0.1, 0.9))]
    gps = gps_track(imu, max_rate_hz=5.0)
    assert gps is not None and np.all(np.isfinite(gps.lat))
    path = tmp_path / "t.mcap"
    write_trial_mcap(path, streams={}, t0_unix_s=1276340400.0, transforms=tracks, gps=gps)
    tf: dict[str, list[tuple[int, dict[str, Any]]]] = {}
    fixes = []
    for topic, schema, ns, doc in _messages(path):
        if topic == "/tf":
            assert schema == "foxglove.FrameTransform"
            tf.setdefault(doc["child_frame_id"], []).append((ns, doc))
        elif topic == "/gps":
            assert schema == "foxglove.LocationFix"
            fixes.append((ns, doc))
    ship = tf["ship"]
    assert len(ship) == 200 and {d["parent_frame_id"] for _, d in ship} == {"world"}  # 100 Hz thinned to 50 Hz
    ns, d = ship[10]
    k = 20  # the 11th of every second sample
    assert ns == 1276340400_000_000_000 + int(round(t[k] * 1e9))
    assert d["timestamp"] == {"sec": ns // 10**9, "nsec": ns % 10**9}
    c = [math.cos(v) for v in (deck.column("roll")[k], deck.column("pitch")[k], deck.column("yaw")[k])]
    s = [math.sin(v) for v in (deck.column("roll")[k], deck.column("pitch")[k], deck.column("yaw")[k])]
    Rz = np.array([[c[2], -s[2], 0], [s[2], c[2], 0], [0, 0, 1]])
    Ry = np.array([[c[1], 0, s[1]], [0, 1, 0], [-s[1], 0, c[1]]])
    Rx = np.array([[1, 0, 0], [0, c[0], -s[0]], [0, s[0], c[0]]])
    R = _quat_to_R(d["rotation"])
    np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-9)
    # the antenna (the MTi-G in the ship) sits where the fix says: ENU from the first fix
    antenna = np.array([d["translation"][a] for a in "xyz"]) + R @ np.array(sensor)
    ok = np.isfinite(imu.column("lat"))
    first = (imu.column("lat")[ok][0], imu.column("lon")[ok][0], 3.0)
    want = enu_from_geodetic(np.array([imu.column("lat")[k]]), np.array([imu.column("lon")[k]]), np.array([3.0]),
                             first)[0]
    np.testing.assert_allclose(antenna, want, atol=1e-6)
    assert want[0] == pytest.approx(math.radians(2e-5 * (t[k] - t[3])) * 6378137.0 * math.cos(math.radians(first[0])))
    person = tf["person"]
    assert len(person) == 400 and {d["parent_frame_id"] for _, d in person} == {"ship"}
    _, d = person[123]
    R = _quat_to_R(d["rotation"])
    body = R @ np.array([0.0, 0.0, 1.0])  # the body axis leans by gamma about the sway axis (ship x, facing port)
    assert math.atan2(-body[1], body[2]) == pytest.approx(gamma[123], abs=1e-9) and body[0] == pytest.approx(0.0)
    assert [d["translation"][a] for a in "xyz"] == [2.0, -0.1, 0.9]
    assert len(fixes) == 20 and fixes[0][1]["latitude"] == pytest.approx(43.0 + 1e-5 * t[3])
    assert all(f["position_covariance_type"] == 0 for _, f in fixes)


def test_trial_transforms_from_the_pipelines_streams() -> None:
    t = np.arange(0.0, 2.0, 0.01)
    alpha = Stream.from_arrays(t, {"alpha": 0.03 + 0 * t}, {"alpha": "rad"}, frame="vertical", source="person")
    phi = Stream.from_arrays(t, {"phi": 0.01 + 0 * t}, {"phi": "rad"}, frame="sway:port", source="deck")
    sim = Stream.from_arrays(t, {"gamma": 0.5 + 0 * t}, {"gamma": "rad"}, frame="sway:port", source="model")
    tracks = trial_transforms({"ship_at_subject_unfiltered": _deck(t), "alpha_measured": alpha, "phi": phi,
                               "simulation": sim}, facing="port", ankle_m=(0, 0, 0), sensor_position_m=(0, 0, 0))
    assert [(tr.parent, tr.child) for tr in tracks] == [("world", "ship"), ("ship", "person"),
                                                        ("ship", "person_simulated")]
    # gamma = alpha - phi (thesis 5.5): a rotation of 0.02 rad about x, w = cos(0.01)
    np.testing.assert_allclose(tracks[1].q[0], [math.cos(0.01), math.sin(0.01), 0, 0], atol=1e-12)
    np.testing.assert_allclose(tracks[2].q[0], [math.cos(0.25), math.sin(0.25), 0, 0], atol=1e-12)
    assert trial_transforms({}, facing="port", ankle_m=(0, 0, 0), sensor_position_m=(0, 0, 0)) == []


def test_cameras_have_ros_optical_frames(tmp_path: Path) -> None:
    R_ship_from_optical = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # looking forward
    cam = CameraEntry("cam1", 640, 360, np.array([[500.0, 0, 320], [0, 500, 180], [0, 0, 1]]), np.zeros(5),
                      R_ship_from_optical, np.array([1.0, 2.0, 1.5]))
    write_trial_mcap(tmp_path / "t.mcap", streams={}, t0_unix_s=0.0, cameras=[cam])
    msgs = list(_messages(tmp_path / "t.mcap"))
    cal = [d for topic, _, _, d in msgs if topic == "/camera/cam1/calibration"]
    assert cal[0]["frame_id"] == "cam1_optical"
    tf = {d["child_frame_id"]: d for topic, _, _, d in msgs if topic == "/tf"}
    assert tf["cam1"]["parent_frame_id"] == "ship" and tf["cam1_optical"]["parent_frame_id"] == "cam1"
    # a camera looking forward: its ROS body frame is the ship's axes, the optical frame z forward, y down
    np.testing.assert_allclose(_quat_to_R(tf["cam1"]["rotation"]), np.eye(3), atol=1e-12)
    R_opt = _quat_to_R(tf["cam1"]["rotation"]) @ _quat_to_R(tf["cam1_optical"]["rotation"])
    np.testing.assert_allclose(R_opt, R_ship_from_optical, atol=1e-12)
    np.testing.assert_allclose(_quat_to_R(tf["cam1_optical"]["rotation"]), R_BODY_FROM_OPTICAL, atol=1e-12)


def _video(path: Path, n: int = 50, fps: float = 25.0) -> Path:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (320, 240))
    for i in range(n):
        img = np.zeros((240, 320, 3), np.uint8)
        img[:, : 6 * i + 6] = 255  # a white band that grows frame by frame
        w.write(img)
    w.release()
    return path


def test_decimated_video_as_compressed_images(tmp_path: Path) -> None:
    video = _video(tmp_path / "cam1.avi")
    led = Stream.from_arrays([0.0, 1.0, 2.0], {"t_device": [0.5, 1.5, 2.5]}, {"t_device": "s"}, frame="image:cam1",
                             source="cam1", meta={"clock": "trial"})
    clock = camera_clock(led)
    assert clock == pytest.approx((-0.5, 1.0))
    assert clock is not None
    frames = read_video_frames(video, camera="cam1", rate_hz=2.0, width_px=160, to_trial=clock)
    # the first frame at or after each half second of the 25 fps video: frames 0, 13, 25, 38
    assert [round(f.t, 6) for f in frames] == [-0.5, 0.02, 0.5, 1.02]
    write_trial_mcap(tmp_path / "t.mcap", streams={}, t0_unix_s=100.0, images=frames)
    imgs = [(ns, d) for topic, schema, ns, d in _messages(tmp_path / "t.mcap") if topic == "/camera/cam1/image"]
    assert len(imgs) == 4 and all(d["format"] == "jpeg" and d["frame_id"] == "cam1_optical" for _, d in imgs)
    import base64

    pic = cv2.imdecode(np.frombuffer(base64.b64decode(imgs[2][1]["data"]), np.uint8), cv2.IMREAD_GRAYSCALE)
    assert pic.shape == (120, 160)  # half the width, the height in proportion
    white = int((pic[60] > 128).sum())
    assert abs(white - (6 * 25 + 6) / 2) <= 2  # frame 25 of the file
    assert imgs[0][0] == int(round((100.0 - 0.5) * 1e9))
