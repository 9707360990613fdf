"""Chessboard detection on large pictures: the sector-based detector on a scaled copy, the window from the edges."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from trialproc.photogrammetry.calib_detect import SB_MAX_SIDE, auto_window, board_box, find_board
from trialproc.photogrammetry.calibrate import detect_target


def test_a_large_picture_is_searched_scaled_and_refined_in_full(shared_data: Path) -> None:
    img = cv2.imread(str(shared_data / "opencv-chessboard" / "left01.jpg"), cv2.IMREAD_GRAYSCALE)
    small = detect_target(img, label="left01")
    big = cv2.resize(img, None, fx=2.5, fy=2.5, interpolation=cv2.INTER_CUBIC)  # 1600 x 1200
    assert max(big.shape) > SB_MAX_SIDE
    v = detect_target(big, refuse=False)  # its edges are 5.4 px wide: refused as blurred otherwise
    assert small is not None and v is not None and v.detector == "sb"
    assert v.subpix_window == auto_window(v.edge_px) == 9 and 5.0 < v.edge_px < 6.0
    expected = (small.image_points + 0.5) * 2.5 - 0.5  # the same corners in the scaled picture's pixels
    err = np.linalg.norm(v.image_points - expected, axis=1)
    assert err.max() < 0.8 and err.mean() < 0.3  # the 640 x 480 corners are good to ~0.1 px, x 2.5
    assert auto_window(2.7) == 5 and auto_window(float("nan")) == 5


def test_a_board_is_searched_where_it_is_expected_then_everywhere(shared_data: Path) -> None:
    img = cv2.imread(str(shared_data / "opencv-chessboard" / "left01.jpg"), cv2.IMREAD_GRAYSCALE)
    big = cv2.resize(img, None, fx=2.5, fy=2.5, interpolation=cv2.INTER_CUBIC)  # 1600 x 1200
    size = (big.shape[1], big.shape[0])
    free = find_board(big, "chessboard", 6, 9, 0.025, 5)
    assert free is not None
    around = find_board(big, "chessboard", 6, 9, 0.025, 5, near=board_box(free.image_points, 2 * free.square_px,
                                                                          size))
    elsewhere = find_board(big, "chessboard", 6, 9, 0.025, 5, near=(0, 0, 200, 200))  # not there: everywhere
    assert around is not None and elsewhere is not None
    for found in (around, elsewhere):
        same = found.image_points if np.allclose(found.image_points[0], free.image_points[0], atol=3) \
            else found.image_points[::-1]
        # the refinement's own stopping step (0.1 px) bounds what the detector's start leaves in the corners
        assert np.abs(same - free.image_points).max() < 0.1
    assert board_box(np.array([[10.0, 20.0], [30.0, 25.0]]), 15.0, (40, 100)) == (0, 5, 40, 41)
