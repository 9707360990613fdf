"""OpenSim .sto/.trc and aniposelib calibration.toml, each read back by the format's own rules."""

from __future__ import annotations

import math
import tomllib

import cv2
import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.export.anipose import calibration_toml, rodrigues
from trialproc.export.opensim import R_OPENSIM_FROM_SHIP, sto_orientations, trc_markers
from trialproc.io.mcap_out import CameraEntry
from trialproc.types import Stream


def _read_sto(text: str) -> tuple[dict[str, str], list[str], list[list[str]]]:
    """OpenSim's storage layout: key=value lines up to 'endheader', a column-label line, tab-separated rows."""
    lines = text.splitlines()
    end = lines.index("endheader")
    header = dict(line.split("=", 1) for line in lines[:end])
    labels = lines[end + 1].split("\t")
    rows = [line.split("\t") for line in lines[end + 2:]]
    return header, labels, rows


def _imu(rng: np.random.Generator, n: int = 40) -> Stream:
    t = 0.01 * np.arange(n) - 0.2
    q = rng.normal(size=(n, 4))
    q[5] = np.nan  # a sample without an orientation
    return Stream.from_arrays(t, {c: q[:, k] for k, c in enumerate(("q_w", "q_x", "q_y", "q_z"))},
                              dict.fromkeys(("q_w", "q_x", "q_y", "q_z"), "1"), frame="sensor:a", source="person")


def test_sto_orientations_follow_opensense(rng: np.random.Generator) -> None:
    s = _imu(rng)
    header, labels, rows = _read_sto(sto_orientations({"torso": s}, earth_frame="NWU"))
    assert header["DataType"] == "Quaternion" and header["version"] == "3" and header["earth_frame"] == "NWU"
    assert float(header["DataRate"]) == pytest.approx(100.0)
    assert labels == ["time", "torso_imu"]
    assert len(rows) == 40 and all(len(r) == 2 for r in rows)
    t = np.array([float(r[0]) for r in rows])
    np.testing.assert_allclose(t, s.t, atol=1e-6)
    q = np.array([[float(v) for v in r[1].split(",")] for r in rows])
    assert q.shape == (40, 4) and np.isnan(q[5]).all()
    ok = np.isfinite(q[:, 0])
    np.testing.assert_allclose(np.linalg.norm(q[ok], axis=1), 1.0, atol=1e-8)
    ref = s.data[["q_w", "q_x", "q_y", "q_z"]].to_numpy()
    np.testing.assert_allclose(q[ok], (ref / np.linalg.norm(ref, axis=1, keepdims=True))[ok], atol=1e-8)


def test_sto_refuses_imus_it_cannot_write(rng: np.random.Generator) -> None:
    with pytest.raises(ParameterError, match="no IMU stream with orientations"):
        sto_orientations({})
    flat = Stream.from_arrays([0.0, 1.0], {"acc_x": [0.0, 1.0]}, {"acc_x": "m/s^2"}, frame="sensor:a", source="a")
    with pytest.raises(ParameterError, match="torso: has no orientation: needs the columns q_w"):
        sto_orientations({"torso": flat})
    a, b = _imu(rng), _imu(rng, 30)
    with pytest.raises(ParameterError, match="pelvis: is not on the time base of the first IMU"):
        sto_orientations({"torso": a, "pelvis": b})


def _read_trc(text: str) -> tuple[dict[str, str], list[str], np.ndarray, np.ndarray]:
    """The Motion Analysis .trc layout OpenSim's TRCFileAdapter reads (5 header lines, data after a blank line)."""
    lines = text.split("\n")
    assert lines[0].split("\t")[:3] == ["PathFileType", "4", "(X/Y/Z)"]
    meta = dict(zip(lines[1].split("\t"), lines[2].split("\t"), strict=True))
    head = lines[3].split("\t")
    assert head[:2] == ["Frame#", "Time"]
    names = [h for h in head[2:] if h]
    axes = lines[4].split("\t")[2:]
    assert axes == [f"{a}{k}" for k in range(1, len(names) + 1) for a in "XYZ"]
    rows = [r.split("\t") for r in lines[5:] if r.strip()]
    frames = np.array([int(r[0]) for r in rows])
    np.testing.assert_array_equal(frames, np.arange(1, len(rows) + 1))
    t = np.array([float(r[1]) for r in rows])
    xyz = np.array([[float(v) for v in r[2:]] for r in rows]).reshape(len(rows), len(names), 3)
    return meta, names, t, xyz


def test_trc_markers_in_opensim_axes(rng: np.random.Generator) -> None:
    n = 25
    t = np.arange(n) / 50.0
    p = rng.normal(size=(n, 2, 3))
    p[3, 1] = np.nan  # a marker not seen in one frame
    cols = {f"{m}_{a}": p[:, k, j] for k, m in enumerate(("r_ankle", "c7")) for j, a in enumerate("xyz")}
    s = Stream.from_arrays(t, cols, dict.fromkeys(cols, "m"), frame="ship", source="static")
    meta, names, tt, xyz = _read_trc(trc_markers(s, file_name="static.trc"))
    assert names == ["r_ankle", "c7"]
    assert meta["NumFrames"] == "25" and meta["NumMarkers"] == "2" and meta["Units"] == "m"
    assert float(meta["DataRate"]) == pytest.approx(50.0)
    np.testing.assert_allclose(tt, t, atol=1e-6)
    assert np.isnan(xyz[3, 1]).all() and np.isfinite(xyz[3, 0]).all()
    ok = np.isfinite(p)
    np.testing.assert_allclose(xyz[ok], (p @ R_OPENSIM_FROM_SHIP.T)[ok], atol=1e-6)
    # OpenSim's Y is up: the ship's z; its Z is starboard: minus the ship's y
    np.testing.assert_allclose(xyz[0, 0], [p[0, 0, 0], p[0, 0, 2], -p[0, 0, 1]], atol=1e-6)
    assert np.isclose(np.linalg.det(R_OPENSIM_FROM_SHIP), 1.0)


def test_trc_refuses_what_is_not_markers_in_the_ship_frame() -> None:
    s = Stream.from_arrays([0.0, 1.0], {"a_x": [0.0, 1.0], "a_y": [0.0, 1.0], "a_z": [0.0, 1.0]},
                           dict.fromkeys(("a_x", "a_y", "a_z"), "m"), frame="camera:c1", source="a")
    with pytest.raises(ParameterError, match="markers must be in the ship frame, got 'camera:c1'"):
        trc_markers(s, file_name="a.trc")
    with pytest.raises(ParameterError, match=r"no markers \['b'\] in the stream"):
        trc_markers(s.replace(frame="ship"), file_name="a.trc", names=["b"])


def _camera(k: int) -> CameraEntry:
    a = 0.3 + 0.7 * k
    c, s = math.cos(a), math.sin(a)
    # optical axis (camera z) looking horizontally, rotated about the ship's z by a
    R = np.array([[s, 0.0, c], [-c, 0.0, s], [0.0, -1.0, 0.0]])
    return CameraEntry(f"cam{k + 1}", 1920, 1080, np.array([[1500.0 + k, 0, 960], [0, 1498.0, 540], [0, 0, 1]]),
                       np.array([-0.1, 0.02, 0.001, -0.002, 0.003]), R, np.array([k, -1.0, 1.8]))


def test_calibration_toml_projects_like_our_cameras() -> None:
    cams = [_camera(0), _camera(1)]
    doc = tomllib.loads(calibration_toml(cams, error_px=0.42))
    assert [k for k in doc] == ["cam_0", "cam_1", "metadata"]
    assert doc["metadata"]["error"] == 0.42
    X = np.array([[3.0, 2.0, 1.0], [2.5, 1.0, 1.5]])
    for c, key in zip(cams, ("cam_0", "cam_1"), strict=True):
        d = doc[key]
        assert d["name"] == c.id and d["size"] == [1920, 1080]
        np.testing.assert_array_equal(d["matrix"], c.K)
        np.testing.assert_array_equal(d["distortions"], c.dist)
        got, _ = cv2.projectPoints(X, np.array(d["rotation"]), np.array(d["translation"]), np.array(d["matrix"]),
                                   np.array(d["distortions"]))
        x_cam = (X - c.position_m) @ c.R_ship_from_camera  # R^T (X - p): the camera's own axes
        want, _ = cv2.projectPoints(x_cam, np.zeros(3), np.zeros(3), c.K, c.dist)
        np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.4, 2.0, math.pi - 1e-9, math.pi])
def test_rodrigues_agrees_with_opencv(angle: float, rng: np.random.Generator) -> None:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R, _ = cv2.Rodrigues(angle * axis)
    back, _ = cv2.Rodrigues(rodrigues(R))
    np.testing.assert_allclose(back, R, atol=1e-7)


def test_calibration_toml_refuses_no_camera() -> None:
    with pytest.raises(ParameterError, match="no oriented camera"):
        calibration_toml([])
