"""Finding a calibration target in one image, and refusing views that would spoil a calibration.

A chessboard is searched with OpenCV's sector-based detector
(``findChessboardCornersSB``, on a copy scaled to at most ``SB_MAX_SIDE`` px)
first and, when it fails, with the classic one (``findChessboardCorners``).
The sector-based detector's time grows with the pixel count, so in an image
larger than ``SB_MAX_SIDE`` it first searches the part where the board is
expected, at the same scale: where the caller saw it a moment before (the
other field of an interlaced frame), else where a search of a copy scaled to
at most ``COARSE_MAX_SIDE`` px puts it; the whole image only when the board
is not found there. Smaller images are searched whole, as before. Either way the corners are then refined
on the full image with
``cornerSubPix`` in a half window ``w`` chosen from the board's own size in
the image:

* the square size ``s`` is the shortest distance between neighbouring
  target points in the image (px);
* the neighbourhood allows ``w <= floor(s / 2) - 1``: a larger window reaches
  the next corner of the board and pulls the estimate towards it (OpenCV's
  ``left02.jpg``, 21 px squares, is spoiled by ``w = 11``);
* the automatic window is OpenCV's own choice for its calibration test,
  ``w = 5`` (an 11 x 11 px window), or 1.5 edge widths (see below) where the
  edges are wider, so the window spans the edge's transition and flat
  ground on both sides (OpenCV's photographs upscaled 2.5 times, edges 5.4
  px wide: ``w = 5`` leaves corners 1.8 px off, ``w = 9`` 0.5 px); then
  lowered to the neighbourhood bound on small squares. A window the user asks for that the squares do not allow is
  clamped to the bound and the view says so (``window_clamped``), which the
  quality gates report.

A view is refused, with its reason, when

* its edges are blurred: the 10-90 % width of the board's sharpest edges,
  ``1.02 * contrast / max gradient`` (the width of a Gaussian-blurred step;
  the same figure as OpenCV's ``estimateChessboardSharpness``), exceeds
  ``max_edge_px`` (default 4 px: OpenCV's sample photographs measure 2.5-3.3
  px, a 1.5 px Gaussian blur of them 4.7 px);
* it is combed (an interlaced frame whose two fields saw the target in two
  places): the mean second difference across rows inside the target,
  divided by the same across columns, exceeds ``max_comb_ratio`` (default 2;
  progressive pictures measure 1.1-1.4, a one-pixel shift between the fields
  2.5-3.2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import CalibrationError

__all__ = [
    "DEFAULT_SUBPIX_WINDOW",
    "MAX_EDGE_PX",
    "MAX_COMB_RATIO",
    "Detection",
    "board_points",
    "Box",
    "board_box",
    "find_board",
    "refusal",
    "square_px",
    "window_bound",
    "auto_window",
    "edge_width_px",
    "comb_ratio",
]

Array = NDArray[np.float64]
#: a part of an image, ``(x0, y0, x1, y1)`` px (``x1``, ``y1`` exclusive)
Box = tuple[int, int, int, int]

#: cornerSubPix half window when none is asked for (OpenCV's calibration test)
DEFAULT_SUBPIX_WINDOW = 5
#: the sector-based detector searches a copy scaled to at most this many px on its longer side (its time
#: grows with the pixel count: about 0.5 s for 640 x 480); the corners are then refined on the full image
SB_MAX_SIDE = 1024
#: without a hint where the board is, the sector-based detector first locates it on a copy scaled to at most
#: this many px (four times fewer pixels than ``SB_MAX_SIDE``), then searches around it at ``SB_MAX_SIDE``
COARSE_MAX_SIDE = 512
#: ... widened by this many squares (of the coarse points) on every side (as ``field_media.NEAR_SQUARES``)
COARSE_MARGIN_SQUARES = 2.0
#: a view whose sharpest edges are wider than this (px, 10-90 %) is refused as blurred
MAX_EDGE_PX = 4.0
#: a view whose row-wise over column-wise second difference exceeds this is refused as combed
MAX_COMB_RATIO = 2.0


@dataclass(frozen=True)
class Detection:
    """The target's points in one image before the view checks.

    Attributes
    ----------
    image_points, object_points : ndarray
        Shapes (n, 2) px and (n, 3) m.
    detector : str
        ``"sb"`` (sector based), ``"classic"``, ``"circles"`` or ``"charuco"``.
    square_px : float
        Shortest image distance between neighbouring target points.
    subpix_window : int
        ``cornerSubPix`` half window used (0: none, circle centres and ChArUco).
    window_clamped : bool
        The window asked for was larger than the squares allow and was lowered.
    """

    image_points: Array
    object_points: Array
    detector: str
    square_px: float
    subpix_window: int
    window_clamped: bool


def board_points(rows: int, cols: int, square_m: float) -> Array:
    """Target coordinates of a ``rows`` x ``cols`` grid, row by row, z = 0, m."""
    g = np.zeros((rows * cols, 3))
    g[:, :2] = np.indices((cols, rows)).T.reshape(-1, 2) * square_m
    return g


def square_px(points: Array) -> float:
    """Shortest distance between two target points in the image, px (the smallest square side)."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return float("nan")
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    d[np.diag_indices(len(p))] = np.inf
    return float(d.min())


def window_bound(square: float) -> int:
    """Largest ``cornerSubPix`` half window the squares allow: ``floor(s / 2) - 1`` (at least 1)."""
    return max(int(np.floor(square / 2.0)) - 1, 1)


def auto_window(edge_px: float) -> int:
    """The half window chosen when none is asked for: 5, or 1.5 edge widths where the edges are wider."""
    if not np.isfinite(edge_px):
        return DEFAULT_SUBPIX_WINDOW
    return max(DEFAULT_SUBPIX_WINDOW, int(np.ceil(1.5 * edge_px)))


def _roi(img: NDArray[Any], pts: Array) -> NDArray[np.float64]:
    x0, y0 = np.floor(pts.min(axis=0)).astype(int)
    x1, y1 = np.ceil(pts.max(axis=0)).astype(int)
    return np.asarray(img[max(y0, 0) : y1 + 1, max(x0, 0) : x1 + 1], dtype=np.float64)


def edge_width_px(img: NDArray[Any], pts: Array) -> float:
    """10-90 % width of the sharpest edges inside the target's bounding box, px (module docstring)."""
    import cv2

    roi = _roi(img, pts)
    if roi.shape[0] < 3 or roi.shape[1] < 3:
        return float("inf")
    g = np.hypot(cv2.Sobel(roi, cv2.CV_64F, 1, 0, ksize=3), cv2.Sobel(roi, cv2.CV_64F, 0, 1, ksize=3)) / 8.0
    lo, hi = np.percentile(roi, [5, 95])
    gmax = float(np.percentile(g, 99))
    return float(1.02 * (hi - lo) / gmax) if gmax > 0 else float("inf")


def comb_ratio(img: NDArray[Any], pts: Array) -> float:
    """Mean second difference across rows over that across columns inside the target (module docstring)."""
    r = _roi(img, pts)
    if r.shape[0] < 3 or r.shape[1] < 3:
        return 1.0
    across_rows = float(np.abs(r[1:-1, :] - 0.5 * (r[:-2, :] + r[2:, :])).mean())
    across_cols = float(np.abs(r[:, 1:-1] - 0.5 * (r[:, :-2] + r[:, 2:])).mean())
    return across_rows / across_cols if across_cols > 0 else 1.0


def board_box(points: Array, margin_px: float, size: tuple[int, int]) -> Box:
    """The bounding box of ``points`` widened by ``margin_px`` on every side, within an image of ``size``.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        Image points, px.
    margin_px : float
    size : (width, height)

    Returns
    -------
    tuple of int
        ``(x0, y0, x1, y1)``, px, ``x1`` and ``y1`` exclusive.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    x0, y0 = np.floor(p.min(axis=0) - margin_px).astype(int)
    x1, y1 = np.ceil(p.max(axis=0) + margin_px).astype(int) + 1
    return max(int(x0), 0), max(int(y0), 0), min(int(x1), size[0]), min(int(y1), size[1])


def _scaled(img: NDArray[np.uint8], side: int) -> tuple[NDArray[np.uint8], float]:
    """The image scaled to at most ``side`` px on its longer side (INTER_AREA), and the scale."""
    import cv2

    scale = min(1.0, side / max(img.shape))
    small = img if scale == 1.0 else cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return np.asarray(small, dtype=np.uint8), scale


def _sb(small: NDArray[np.uint8], scale: float, rows: int, cols: int, box: Box | None = None) -> Array | None:
    """The sector-based detector on the scaled image ``small``, or on the part of it that ``box`` (px of the
    full image) covers; the corners in the full image's pixels (pixel centres at integers).

    A part is cut from the whole copy normalised (``CALIB_CB_NORMALIZE_IMAGE`` is a histogram equalisation of
    the image given): normalised on its own, the part's corners come out up to 1 px (of the copy) away from
    the whole copy's, cut from it within 0.1 px, which the refinement on the full image takes in.
    """
    import cv2

    if box is None:
        ok, c = cv2.findChessboardCornersSB(small, (cols, rows), flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
        x0 = y0 = 0
    else:
        x0, y0 = int(np.floor(box[0] * scale)), int(np.floor(box[1] * scale))
        x1, y1 = int(np.ceil(box[2] * scale)), int(np.ceil(box[3] * scale))
        part = np.ascontiguousarray(cv2.equalizeHist(small)[y0:y1, x0:x1])
        if min(part.shape) < 16:
            return None
        ok, c = cv2.findChessboardCornersSB(part, (cols, rows), flags=0)
    if not ok:
        return None
    pts: Array = (np.asarray(c, dtype=np.float64).reshape(-1, 2) + np.array([x0 + 0.5, y0 + 0.5])) / scale - 0.5
    return pts


def _chessboard(img: NDArray[np.uint8], rows: int, cols: int, near: Box | None = None) -> tuple[Array, str] | None:
    import cv2

    # the search time grows with the pixel count: in a picture larger than SB_MAX_SIDE, first where the board
    # was seen a moment before (the other field), else where a coarse search of the whole picture puts it,
    # each at the usual scale; then everywhere. A smaller picture is searched whole, as it always was: there
    # the search is quick, and a part searched alone moves the corners within the refinement's stopping step
    if max(img.shape) <= SB_MAX_SIDE:
        near = None
    elif near is None:
        coarse = _sb(*_scaled(img, COARSE_MAX_SIDE), rows, cols)
        if coarse is not None:
            near = board_box(coarse, COARSE_MARGIN_SQUARES * square_px(coarse), (img.shape[1], img.shape[0]))
    small, scale = _scaled(img, SB_MAX_SIDE)
    pts = _sb(small, scale, rows, cols, near) if near is not None else None
    if pts is None:
        pts = _sb(small, scale, rows, cols)
    if pts is not None:
        return pts, "sb"
    ok, c = cv2.findChessboardCorners(img, (cols, rows))
    if ok:
        return np.asarray(c, dtype=np.float64).reshape(-1, 2), "classic"
    return None


def _refine(img: NDArray[np.uint8], pts: Array, asked: int | None) -> tuple[Array, int, bool, float]:
    import cv2

    s = square_px(pts)
    bound = window_bound(s)
    want = auto_window(edge_width_px(img, pts)) if asked is None else int(asked)
    w = min(want, bound)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)  # OpenCV's own calibration test
    c = cv2.cornerSubPix(img, pts.astype(np.float32).reshape(-1, 1, 2), (w, w), (-1, -1), crit)
    return np.asarray(c, dtype=np.float64).reshape(-1, 2), w, asked is not None and want > bound, s


def _charuco(img: NDArray[np.uint8], rows: int, cols: int, square_m: float) -> tuple[Array, Array] | None:
    import cv2

    if not hasattr(cv2, "aruco"):
        raise CalibrationError("ChArUco needs OpenCV's aruco module, which this OpenCV build lacks")
    aruco = cv2.aruco
    dictionary = aruco.getPredefinedDictionary(aruco.DICT_4X4_50)
    board = aruco.CharucoBoard((cols, rows), square_m, 0.7 * square_m, dictionary)
    corners, ids, _, _ = aruco.CharucoDetector(board).detectBoard(img)
    if corners is None or ids is None or len(ids) < 6:
        return None
    obj = np.asarray(board.getChessboardCorners(), dtype=np.float64)[np.asarray(ids, dtype=np.intp).ravel()]
    return np.asarray(corners, dtype=np.float64).reshape(-1, 2), obj


def find_board(img: NDArray[np.uint8], pattern: str, rows: int, cols: int, square_m: float,
               subpix_window: int | None, near: Box | None = None) -> Detection | None:
    """Locate the target's points (no view checks); None when it is not found.

    Parameters
    ----------
    img : ndarray, shape (height, width), uint8
    pattern : {"chessboard", "circles", "charuco"}
    rows, cols : int
    square_m : float
    subpix_window : int or None
        ``cornerSubPix`` half window; None chooses it from the squares (module docstring).
    near : (x0, y0, x1, y1), optional
        Where the board is expected (:func:`board_box`, px): in an image larger than ``SB_MAX_SIDE`` a
        chessboard is searched there first, then in the whole image when it is not found there (smaller
        images and other patterns: the whole image).
    """
    import cv2

    if pattern == "charuco":
        found = _charuco(img, rows, cols, square_m)
        if found is None:
            return None
        return Detection(found[0], found[1], "charuco", square_px(found[0]), 0, False)
    if pattern == "circles":
        ok, c = cv2.findCirclesGrid(img, (cols, rows), flags=cv2.CALIB_CB_SYMMETRIC_GRID)
        if not ok:
            return None
        pts = np.asarray(c, dtype=np.float64).reshape(-1, 2)
        return Detection(pts, board_points(rows, cols, square_m), "circles", square_px(pts), 0, False)
    board = _chessboard(img, rows, cols, near)
    if board is None:
        return None
    pts, w, clamped, s = _refine(img, board[0], subpix_window)
    return Detection(pts, board_points(rows, cols, square_m), board[1], s, w, clamped)


def refusal(img: NDArray[Any], pts: Array, *, max_edge_px: float = MAX_EDGE_PX,
            max_comb_ratio: float = MAX_COMB_RATIO) -> tuple[str, float, float]:
    """Why a view is refused (``""`` when it is usable), its edge width (px) and comb ratio."""
    width, comb = edge_width_px(img, pts), comb_ratio(img, pts)
    if comb > max_comb_ratio:
        return (f"combed (interlaced fields disagree: row/column second-difference ratio {comb:.2f} > "
                f"{max_comb_ratio:g})", width, comb)
    if width > max_edge_px:
        return f"blurred (edge width {width:.2f} px > {max_edge_px:g} px)", width, comb
    return "", width, comb
