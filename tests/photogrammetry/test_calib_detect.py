"""Chessboard detection on large pictures: the sector-based detector on a scaled copy, the window from the edges."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from trialproc.photogrammetry.calib_detect import SB_MAX_SIDE, auto_window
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
