"""The exported files read by OpenSim and aniposelib themselves, where they are installed (skipped otherwise).

Neither is a dependency: ``pip install opensim aniposelib`` in a throwaway
environment, then run this file with it (both read these files as of
opensim 4.6 and aniposelib 0.8).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from trialproc.export.anipose import calibration_toml
from trialproc.export.opensim import sto_orientations, trc_markers
from trialproc.io.mcap_out import CameraEntry
from trialproc.types import Stream


def test_opensim_reads_the_orientations_and_markers(tmp_path: Path) -> None:
    osim = pytest.importorskip("opensim")
    t = np.arange(20) / 100.0
    q = np.column_stack([np.cos(t), np.sin(t), 0 * t, 0 * t])
    imu = Stream.from_arrays(t, {c: q[:, k] for k, c in enumerate(("q_w", "q_x", "q_y", "q_z"))},
                             dict.fromkeys(("q_w", "q_x", "q_y", "q_z"), "1"), frame="sensor:a", source="a")
    (tmp_path / "o.sto").write_text(sto_orientations({"torso": imu}, earth_frame="ENU"))
    table = osim.TimeSeriesTableQuaternion(str(tmp_path / "o.sto"))
    assert table.getNumRows() == 20 and list(table.getColumnLabels()) == ["torso_imu"]
    e = table.getRowAtIndex(7).getElt(0, 0)
    assert [e.get(k) for k in range(4)] == pytest.approx(list(q[7]), abs=1e-8)
    m = Stream.from_arrays(t, {"c7_x": t, "c7_y": 2 * t, "c7_z": 1 + t}, dict.fromkeys(("c7_x", "c7_y", "c7_z"), "m"),
                           frame="ship", source="static")
    (tmp_path / "m.trc").write_text(trc_markers(m, file_name="m.trc"))
    markers = osim.TimeSeriesTableVec3(str(tmp_path / "m.trc"))
    assert markers.getNumRows() == 20 and list(markers.getColumnLabels()) == ["c7"]
    v = markers.getRowAtIndex(5).getElt(0, 0)
    assert [v.get(k) for k in range(3)] == pytest.approx([t[5], 1 + t[5], -2 * t[5]], abs=1e-6)


def test_aniposelib_projects_with_the_calibration(tmp_path: Path) -> None:
    cameras = pytest.importorskip("aniposelib.cameras")
    a = 0.4
    R = np.array([[math.sin(a), 0.0, math.cos(a)], [-math.cos(a), 0.0, math.sin(a)], [0.0, -1.0, 0.0]])
    cam = CameraEntry("cam1", 1920, 1080, np.array([[1500.0, 0, 960], [0, 1500, 540], [0, 0, 1]]),
                      np.array([-0.1, 0.02, 0, 0, 0]), R, np.array([0.0, -1.0, 1.8]))
    (tmp_path / "calibration.toml").write_text(calibration_toml([cam]))
    group = cameras.CameraGroup.load(str(tmp_path / "calibration.toml"))
    X = np.array([[3.0, 2.0, 1.0]])
    x_cam = (X - cam.position_m) @ R
    import cv2

    want, _ = cv2.projectPoints(x_cam, np.zeros(3), np.zeros(3), cam.K, cam.dist)
    assert group.project(X)[0] == pytest.approx(want.reshape(1, 2), abs=1e-6)
