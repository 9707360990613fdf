"""calibrate_camera on 3-D target fields (points off one plane): synthetic views with known truth."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.errors import CalibrationError
from trialproc.photogrammetry.calibrate import TargetView, calibrate_camera, is_planar
from trialproc.photogrammetry.camera import CameraModel, CameraPose, project

TRUTH = CameraModel(1280, 720, 1000.0, 1000.0, 645.0, 355.0, k1=-0.15, k2=0.05, p1=3e-4, p2=-2e-4)


def _field(rng: np.random.Generator) -> np.ndarray:
    """80 targets in a 1.2 x 0.8 x 0.5 m box (a test field on a wall with posts)."""
    return rng.random((80, 3)) * np.array([1.2, 0.8, 0.5])


def _views(rng: np.random.Generator, noise_px: float = 0.1) -> list[TargetView]:
    pts = _field(rng)
    centre = np.array([0.6, 0.4, 0.25])
    out = []
    for i, (az, el) in enumerate([(a, e) for a in (-35, 0, 35) for e in (-25, 10, 30)]):
        a, e = np.radians(az), np.radians(el)
        eye = centre + 2.2 * np.array([np.sin(a) * np.cos(e), np.sin(e), -np.cos(a) * np.cos(e)])
        uv = project(pts, TRUTH, CameraPose.look_at(eye, centre))
        inside = (uv[:, 0] > 0) & (uv[:, 0] < 1279) & (uv[:, 1] > 0) & (uv[:, 1] < 719)
        uv = uv + rng.normal(scale=noise_px, size=uv.shape)
        out.append(TargetView(f"v{i}", uv[inside], pts[inside], 100.0, TRUTH.size))
    return out


def test_3d_field_needs_an_initial_camera_then_recovers_the_truth() -> None:
    views = _views(np.random.default_rng(4))
    assert not any(is_planar(v) for v in views)
    with pytest.raises(CalibrationError, match="not all on the plane z = 0.*an initial camera is needed"):
        calibrate_camera(views)
    start = CameraModel(1280, 720, 950.0, 950.0, 640.0, 360.0)
    res = calibrate_camera(views, initial=start, terms=("k1", "k2", "p1", "p2"))
    assert res.rms_px < 0.15
    for name in ("fx", "fy", "cx", "cy", "k1", "k2"):
        err = abs(getattr(res.model, name) - getattr(TRUTH, name))
        assert err < 4 * res.model.sigmas[name], name
    with pytest.raises(CalibrationError, match="initial camera is 640x480 px but the views are 1280x720 px"):
        calibrate_camera(views, initial=CameraModel(640, 480, 500.0, 500.0, 320.0, 240.0))
