"""Interlaced calibration media: field geometry, still/moving boards told apart, and the frame camera recovered."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from trialproc.errors import CalibrationError, ParameterError
from trialproc.photogrammetry.calibrate import CalibrationTarget
from trialproc.photogrammetry.camera import INTRINSIC_NAMES, CameraModel, CameraPose, project
from trialproc.photogrammetry.field_media import (
    board_displacement,
    calibrate_interlaced,
    detect_media_views,
    field_model,
    frame_model,
)
from trialproc.synth.calibration_media import (
    CalibrationRenderer,
    chessboard_outline,
    chessboard_points,
    interlaced_frames,
    target_motions,
)

TRUTH = CameraModel(640, 360, 531.2, 529.0, 321.3, 179.0, k1=-0.105, k2=0.085, p1=4e-4, p2=-3e-4)
BOARD = CalibrationTarget("chessboard", 6, 9, 0.05, 5)
CORNERS = chessboard_points(10, 7, 0.05)
IN_VIEW = np.vstack([CORNERS, chessboard_outline(10, 7, 0.05)])


@pytest.fixture(scope="module")
def render() -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    r = CalibrationRenderer(TRUTH)
    return lambda R, t: r.chessboard(R, t, n_cols=10, n_rows=7, square_m=0.05)


@pytest.mark.parametrize("parity", [0, 1])
def test_a_field_camera_sees_the_frame_rows_of_its_parity(parity: int) -> None:
    rng = np.random.default_rng(3)
    X = rng.uniform([-0.6, -0.4, 1.0], [0.6, 0.4, 2.5], (50, 3))
    pose = CameraPose(np.eye(3), np.zeros(3))
    uv = project(X, TRUTH, pose)
    uv_field = project(X, field_model(TRUTH, parity), pose)
    np.testing.assert_allclose(uv_field[:, 0], uv[:, 0], atol=1e-9)
    np.testing.assert_allclose(2 * uv_field[:, 1] + parity, uv[:, 1], atol=1e-9)  # field row r is frame row 2r + p
    back = frame_model(field_model(TRUTH, parity), parity, TRUTH.height)
    np.testing.assert_allclose(back.params, TRUTH.params, atol=1e-12)
    assert back.size == TRUTH.size


def test_field_geometry_refuses_bad_parity_and_odd_heights() -> None:
    with pytest.raises(ParameterError, match="parity: must be 0 \\(top\\) or 1 \\(bottom\\), got 2"):
        field_model(TRUTH, 2)
    with pytest.raises(ParameterError, match="frame.height: must be even for two fields, got 361"):
        field_model(CameraModel(640, 361, 500.0, 500.0, 320.0, 180.0), 0)
    with pytest.raises(ParameterError, match="frame_height: must be twice the field's height 180, got 300"):
        frame_model(field_model(TRUTH, 0), 0, 300)


def test_a_still_board_is_one_frame_view_a_moving_one_two_field_views(render: Callable[..., np.ndarray]) -> None:
    motions = target_motions(TRUTH, IN_VIEW, 2, seed=5, moving=[False, True], motion_px=3.0)
    (l0, still), (l1, moving) = list(interlaced_frames(render, motions, seed=5))
    views, is_still = detect_media_views(l0, still, BOARD)
    assert is_still is True and [(v.kind, v.view.label) for v in views] == [("frame", l0)]
    R, t = motions[0].at(0.0)
    truth = project(CORNERS, TRUTH, CameraPose.from_camera_transform(R, t))
    err = views[0].view.image_points - truth
    err = err if np.abs(err).max() < 5 else views[0].view.image_points[::-1] - truth
    assert np.sqrt(np.mean(err**2)) < 0.1
    views, is_still = detect_media_views(l1, moving, BOARD)
    assert is_still is False and [(v.kind, v.parity) for v in views] == [("field", 0), ("field", 1)]
    top, bottom = views[0].view, views[1].view
    assert views[0].view.image_size == (640, 180)
    assert 2.5 < board_displacement(top, bottom) < 12.0  # 3 px at the centre, more or less elsewhere (rotation)
    for v, t_field in zip(views, (0.0, 0.02), strict=True):  # each field holds the board at its own instant
        R, t = motions[1].at(t_field)
        truth = project(CORNERS, TRUTH, CameraPose.from_camera_transform(R, t))
        pts = v.frame_view().image_points
        err = pts - truth if np.abs(pts - truth).max() < 5 else pts[::-1] - truth
        assert np.sqrt(np.mean(err**2)) < 0.25
    views, is_still = detect_media_views(l1, moving, BOARD, mode="frames")
    assert is_still is None and all(v.kind == "frame" for v in views)
    with pytest.raises(ParameterError, match="frame: must be a grey frame with an even number of rows"):
        detect_media_views(l1, moving[:-1], BOARD)
    with pytest.raises(ParameterError, match="mode: "):
        detect_media_views(l1, moving, BOARD, mode="weave")


def test_a_reversed_corner_order_still_pairs_the_fields() -> None:
    from trialproc.photogrammetry.calibrate import TargetView

    pts = np.random.default_rng(1).uniform(0, 170, (54, 2))
    top = TargetView("a", pts, CORNERS, 1.0, (640, 180))
    bottom = TargetView("b", (pts - [0, 0.5])[::-1], CORNERS, 1.0, (640, 180))  # same place, frame row 2r + 1
    assert board_displacement(top, bottom) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("seed", [1, pytest.param(2, marks=pytest.mark.slow), pytest.param(3, marks=pytest.mark.slow)])
def test_interlaced_video_with_a_moving_board_gives_the_truth_within_two_sigma(
        render: Callable[..., np.ndarray], seed: int) -> None:
    """Three of twelve frames still, nine moving 3 px between the fields (bench/calibration_accuracy.py: 10 seeds)."""
    motions = target_motions(TRUTH, IN_VIEW, 12, seed=seed, moving=[i % 4 != 0 for i in range(12)])
    # the lens model of the truth (k3 = 0): the test is of the field geometry, not of the choice of terms
    res = calibrate_interlaced(interlaced_frames(render, motions, seed=seed), BOARD, terms=("k1", "k2", "p1", "p2"))
    assert res.used in ("fields", "fields and frames")
    assert (res.n_still, res.n_moving) == (3, 9)
    assert res.n_field_views >= 16 and res.n_frame_views + res.n_field_views == len(res.result.views)
    model = res.result.model
    assert model.size == TRUTH.size
    names = [n for n in INTRINSIC_NAMES if n != "k3"]
    z = np.array([(getattr(model, n) - getattr(TRUTH, n)) / model.sigmas[n] for n in names])
    assert np.all(np.abs(z) < 2.0), dict(zip(names, z.round(2), strict=True))
    assert 0.2 < float(np.sqrt(np.mean(z**2))) < 1.5  # sigmas neither too small nor inflated
    assert abs(model.fy - TRUTH.fy) < 1.5 and abs(model.cy - TRUTH.cy) < 1.5  # frame geometry, not the field's


def test_a_board_shown_in_no_frame_is_refused_with_the_count() -> None:
    frames = [(f"blank#{i}", np.full((360, 640), 90, np.uint8)) for i in range(3)]
    with pytest.raises(CalibrationError, match="cam9: no chessboard of 9x6 found in any of 3 image\\(s\\) or their "
                                               "fields; check"):
        calibrate_interlaced(iter(frames), BOARD, what="cam9: ")


def test_a_poor_interlaced_calibration_is_refused_with_the_gate_named(render: Callable[..., np.ndarray]) -> None:
    from trialproc.photogrammetry.calibrate import CalibrationRefusedError

    motions = target_motions(TRUTH, IN_VIEW, 3, seed=4, moving=True)  # 6 field views: fewer than the gate's 8
    with pytest.raises(CalibrationRefusedError, match=r"(?s)cam9: calibration refused by .*quality gate.*views"):
        calibrate_interlaced(interlaced_frames(render, motions, seed=4), BOARD, what="cam9: ", refuse_poor=True)
