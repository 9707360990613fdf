"""Calibration on OpenCV's real chessboard images against OpenCV's published results."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from trialproc.errors import CalibrationError, ParameterError
from trialproc.photogrammetry.calibrate import (
    CalibrationTarget,
    TargetView,
    calibrate_camera,
    calibrate_from_frames,
    coverage_map,
    detect_target,
    render_coverage_map,
    select_views,
)

# opencv/opencv modules/python/test/test_calibration.py (square 1, cornerSubPix (5, 5), flags 0)
RMS_REF = 0.196334638
K_REF = np.array([[532.80992189, 0.0, 342.4952186], [0.0, 532.93346422, 233.8879292], [0.0, 0.0, 1.0]])
D_REF = np.array([-0.281325576, 0.0291130406, 0.0012123433, -0.000140825372, 0.154865844])


def _images(shared_data: Path) -> list[tuple[str, np.ndarray]]:
    files = sorted((shared_data / "opencv-chessboard").glob("left*.jpg"))
    assert len(files) == 13
    return [(f.name, cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)) for f in files]


@pytest.fixture(scope="module")
def chess_images(shared_data: Path) -> list[tuple[str, np.ndarray]]:
    return _images(shared_data)


@pytest.fixture(scope="module")
def chess_views(chess_images) -> list[TargetView]:  # noqa: ANN001
    views = [detect_target(img, rows=6, cols=9, square_m=1.0, label=n) for n, img in chess_images]
    assert all(v is not None for v in views)
    return [v for v in views if v is not None]


def test_matches_opencv_reference_calibration(chess_views) -> None:  # noqa: ANN001
    # the sector-based detector finds all 13 boards; the window chosen is OpenCV's 5 on every view
    assert {v.detector for v in chess_views} == {"sb"} and {v.subpix_window for v in chess_views} == {5}
    res = calibrate_camera(chess_views)
    assert res.lens is not None and res.lens.free == ("k1", "k2", "p1", "p2", "k3")  # k3 kept by AIC (1.9 sigma)
    assert res.rejected == []  # a clean set loses no view
    assert res.failed_gates == []  # and passes every quality gate
    figures = {g.name: g.value for g in res.gates}
    assert figures["views"] == 13 and 0.6 < figures["coverage"] < 0.8 and figures["tilt"] > 50
    assert 2.0 < figures["stability"] < 3.0  # leaving left08 out moves cx by 2.5 sigma (calib_gates docstring)
    assert abs(res.rms_px - RMS_REF) < 0.01
    assert np.sum(np.abs(res.model.K - K_REF)) < 10
    assert np.sum(np.abs(res.model.dist - D_REF)) < 0.05
    assert res.model.sigmas["fx"] > 0 and res.model.sigmas["k1"] > 0
    assert res.model.size == (640, 480)
    assert int(res.coverage.sum()) == 13 * 54


def test_too_large_subpix_window_is_lowered_and_named(chess_images) -> None:  # noqa: ANN001
    # OpenCV's samples/data/left_intrinsics.yml used an 11 px half window; left02's 21 px squares allow 9
    # (the calibration refused for it: test_calib_gates.py)
    images = dict(chess_images)
    v2 = detect_target(images["left02.jpg"], square_m=0.025, subpix_window=11, label="left02.jpg")
    v1 = detect_target(images["left01.jpg"], square_m=0.025, subpix_window=11, label="left01.jpg")
    assert v2 is not None and v2.window_clamped and v2.subpix_window == 9 and 21 < v2.square_px < 22
    assert v1 is not None and not v1.window_clamped and v1.subpix_window == 11


def test_no_target_found_and_too_few_views(chess_images) -> None:  # noqa: ANN001
    blank = np.full((480, 640), 128, np.uint8)
    assert detect_target(blank) is None
    assert detect_target(chess_images[0][1], rows=7, cols=9) is None  # wrong pattern size
    v = detect_target(chess_images[0][1], rows=6, cols=9, subpix_window=5)
    with pytest.raises(CalibrationError, match="only 1 view.*check the pattern size"):
        calibrate_camera([v])
    with pytest.raises(ParameterError, match="image: must be a grey image"):
        detect_target(np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ParameterError, match="pattern: must be one of"):
        detect_target(blank, pattern="hexagons")


def test_select_views_drops_blur_and_duplicates(chess_images, chess_views) -> None:  # noqa: ANN001
    views = [*chess_views, *(dataclasses.replace(v, label=v.label + "-copy") for v in chess_views)]
    blurred = cv2.GaussianBlur(chess_images[3][1], (0, 0), 3.0)
    assert detect_target(blurred, subpix_window=5) is None  # refused as blurred
    vb = detect_target(blurred, subpix_window=5, label="blurred", refuse=False)
    assert vb is not None and vb.sharpness < 0.3 * np.median([v.sharpness for v in views])
    chosen = select_views([*views, vb], max_views=10)
    labels = [v.label for v in chosen]
    assert len(chosen) == 10 and "blurred" not in labels
    assert len({lab.replace("-copy", "") for lab in labels}) == 10  # no image twice
    cov_all = coverage_map(views, (640, 480)) > 0
    cov_sel = coverage_map(chosen, (640, 480)) > 0
    assert cov_sel.sum() >= 0.9 * cov_all.sum()


def test_circle_grid_and_charuco_targets() -> None:
    img = np.full((600, 800), 255, np.uint8)
    for r in range(4):
        for c in range(5):
            cv2.circle(img, (150 + 100 * c, 150 + 100 * r), 20, 0, -1)
    v = detect_target(img, pattern="circles", rows=4, cols=5, square_m=0.02)
    assert v is not None and v.image_points.shape == (20, 2)
    np.testing.assert_allclose(np.sort(v.image_points[:, 0])[::4], [150, 250, 350, 450, 550], atol=0.5)
    board = cv2.aruco.CharucoBoard((7, 5), 0.04, 0.028, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    pic = board.generateImage((700, 500), marginSize=20)
    vc = detect_target(pic, pattern="charuco", rows=5, cols=7, square_m=0.04)
    assert vc is not None and vc.image_points.shape[0] == 24
    assert np.allclose(vc.object_points[:, 2], 0.0)


def test_coverage_png(chess_views) -> None:  # noqa: ANN001
    res = calibrate_camera(chess_views[:5])
    pic = render_coverage_map(res, scale=0.5)
    assert pic.shape == (240, 320, 3) and pic.dtype == np.uint8
    assert (pic[..., 1] > pic[..., 0]).any()  # green dots drawn


def test_calibrate_from_frames_is_detect_select_calibrate(chess_images, chess_views) -> None:  # noqa: ANN001
    target = CalibrationTarget("chessboard", 6, 9, 1.0)
    frames = iter([(n, img) for n, img in chess_images] + [("blank", np.full((480, 640), 90, np.uint8))])
    res = calibrate_from_frames(frames, target, max_views=25)
    assert res.n_images == 14 and len(res.views) == 13 and res.rejected == []
    assert abs(res.rms_px - RMS_REF) < 0.01 and np.sum(np.abs(res.model.K - K_REF)) < 10
    assert res.n_found == 13 and res.refused == {} and not res.failed_gates
    # the same as the three steps by hand
    by_hand = calibrate_camera(select_views(chess_views, max_views=25))
    np.testing.assert_array_equal(res.model.params, by_hand.model.params)
    # fewer views kept; with rejection off there is no second adjustment
    few = calibrate_camera(select_views(chess_views, max_views=8), reject=False)
    assert len(few.views) == 8 and few.rms_px == few.first_rms_px


def test_calibrate_from_frames_names_what_to_check() -> None:
    blank = [("a.png", np.full((480, 640), 200, np.uint8)), ("b.png", np.zeros((480, 640), np.uint8))]
    with pytest.raises(CalibrationError, match=r"^camera cam2: no circles of 7x5 found in any of 2 image\(s\); "
                                               r"check \[calibration_target\]$"):
        calibrate_from_frames(iter(blank), CalibrationTarget("circles", 5, 7, 0.03, 5), what="camera cam2: ",
                              hint="check [calibration_target]")
    with pytest.raises(ParameterError, match="max_views: must be at least 1, got 0"):
        calibrate_from_frames(iter(blank), CalibrationTarget("chessboard", 6, 9, 0.025, 5), max_views=0)
    with pytest.raises(ParameterError, match="pattern: must be one of 'chessboard', 'circles', 'charuco'"):
        CalibrationTarget("hexagons", 6, 9, 0.025, 5)
    with pytest.raises(ParameterError, match="rows/cols: need at least 2 each, got 1x9"):
        CalibrationTarget("chessboard", 1, 9, 0.025, 5)
    with pytest.raises(ParameterError, match="square_m: must be finite and > 0"):
        CalibrationTarget("chessboard", 6, 9, 0.0, 5)
    with pytest.raises(ParameterError, match="subpix_window: must be at least 1 px, got 0"):
        CalibrationTarget("chessboard", 6, 9, 0.025, 0)
