"""Calibration media from interlaced camcorders: each field with its own geometry, whole frames only when still.

A 50i camcorder exposes the two fields of a frame 20 ms apart (thesis
5.3.2 b). A board moved by hand between them appears twice, displaced, in the
woven frame: its corners are combed, and a corner found there is neither
field's. Each field, on its own, is a sharp picture taken by a camera of its
own geometry:

* field ``p`` (0 top, 1 bottom) holds frame rows ``p, p + 2, ...``, so its row
  ``r`` is frame row ``v = 2 r + p``;
* with the frame camera's ``v = fy * y_d + cy`` the field's camera is the same
  camera with ``fy / 2`` and ``cy' = (cy - p) / 2`` (:func:`field_model`): half
  the height, its own row offset, the same distortion (it acts on the
  normalised coordinates, which both share).

Method
------
For every frame, the target is searched in the frame first. When the
detector finds it there and does not refuse it as combed, each field's
corners are refined from the frame's (``cornerSubPix`` on the field with its
rows doubled by linear interpolation, as the detectors expect square pixels;
the points mapped back to the field's rows), and when the board's motion
between the two (:func:`board_displacement`: the coherent part of the
corners' displacement, frame pixels) is at most ``still_px``, the board was
still: the whole frame is one view (a progressive video always passes this
test). Otherwise the target is searched in both fields on their own; when
both show it still after all, or only one field shows it and the frame
passed the comb check, the frame is the view, else every field that shows
the target is a view of its own. (A still board costs one search, not three:
the interior stage's detections took 2.5 times as long.) All views enter **one** adjustment
(:func:`trialproc.photogrammetry.calibrate.calibrate_camera`, the board
cases' own) in *half-frame coordinates* ``(u, v / 2)``: there a field point is
``(u, r + p / 2)``, both fields and the frames follow the single camera
``(fx, fy / 2, cx, cy / 2)`` with the frame's distortion, and a field's
measurement noise is isotropic. The result is converted back to the frame
geometry the trial uses (``fy``, ``cy`` and their sigmas doubled). When every
view is a frame the adjustment runs in frame pixels, exactly as
:func:`~trialproc.photogrammetry.calibrate.calibrate_from_frames` does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_option, check_positive
from ..errors import CalibrationError, ParameterError
from .calib_detect import Box, board_box
from .calibrate import (
    CalibrationRefusedError,
    CalibrationResult,
    CalibrationTarget,
    TargetView,
    calibrate_camera,
    detect_target,
    select_views,
)
from .camera import CameraModel

__all__ = [
    "FIELD_MODES",
    "MediaView",
    "MediaCalibration",
    "field_model",
    "frame_model",
    "board_displacement",
    "detect_media_views",
    "calibrate_media_views",
    "calibrate_interlaced",
]

Array = NDArray[np.float64]
#: how calibration frames are used: decided per frame, always split into fields, always whole
FIELD_MODES = ("auto", "fields", "frames")


@dataclass(frozen=True)
class MediaView:
    """A target view from a frame or from one of its fields.

    Attributes
    ----------
    view : TargetView
        In the pixels of the picture it was found in (a field's rows for a field).
    kind : {"frame", "field"}
    parity : int
        0 top field, 1 bottom field; 0 for a frame.
    """

    view: TargetView
    kind: str
    parity: int = 0

    def __post_init__(self) -> None:
        check_option("kind", self.kind, ("frame", "field"))
        if self.parity not in (0, 1) or (self.kind == "frame" and self.parity):
            raise ParameterError("parity", f"must be 0 or 1 (0 for a frame), got {self.parity}")

    def frame_view(self) -> TargetView:
        """The view in frame pixels (a field's rows ``r`` at frame rows ``2 r + parity``)."""
        if self.kind == "frame":
            return self.view
        w, h = self.view.image_size
        return dataclasses.replace(self.view, image_points=_to_frame(self.view.image_points, self.parity),
                                   image_size=(w, 2 * h))

    def half_frame(self) -> TargetView:
        """The view in half-frame coordinates ``(u, v / 2)``, image size ``(width, height // 2)``."""
        pts = self.view.image_points.copy()
        w, h = self.view.image_size
        if self.kind == "field":
            pts[:, 1] += 0.5 * self.parity
            return dataclasses.replace(self.view, image_points=pts)
        pts[:, 1] *= 0.5
        return dataclasses.replace(self.view, image_points=pts, image_size=(w, h // 2))


@dataclass(frozen=True)
class MediaCalibration:
    """Outcome of :func:`calibrate_media_views`.

    Attributes
    ----------
    result : CalibrationResult
        Frame-geometry model; its views in frame pixels. ``rms_px`` and the
        per-view RMS are in field pixels when fields were used (``used`` is
        not ``"frames"``), in frame pixels otherwise.
    used : {"frames", "fields", "fields and frames"}
        What entered the adjustment.
    n_frame_views, n_field_views : int
        Views of each kind in the final adjustment.
    n_still, n_moving : int
        Frames whose two fields showed the target still / moved (before selection).
    """

    result: CalibrationResult
    used: str
    n_frame_views: int
    n_field_views: int
    n_still: int = 0
    n_moving: int = 0

    def summary(self) -> dict[str, Any]:
        """What was used, for a stage summary or a calibration entry."""
        return {"media_used": self.used, "n_frame_views": self.n_frame_views, "n_field_views": self.n_field_views,
                "n_frames_still": self.n_still, "n_frames_moving": self.n_moving}


def field_model(frame: CameraModel, parity: int) -> CameraModel:
    """The camera of field ``parity`` (0 top, 1 bottom): ``fy / 2``, ``cy' = (cy - parity) / 2``, half the height.

    Parameters
    ----------
    frame : CameraModel
        The frame camera (even height).
    parity : int

    Returns
    -------
    CameraModel
        Its sigmas of ``fy`` and ``cy`` halved.
    """
    if parity not in (0, 1):
        raise ParameterError("parity", f"must be 0 (top) or 1 (bottom), got {parity}")
    if frame.height % 2:
        raise ParameterError("frame.height", f"must be even for two fields, got {frame.height}")
    sig = {k: v / 2 if k in ("fy", "cy") else v for k, v in frame.sigmas.items()}
    return dataclasses.replace(frame, height=frame.height // 2, fy=frame.fy / 2, cy=(frame.cy - parity) / 2,
                               sigmas=sig)


def frame_model(field: CameraModel, parity: int, frame_height: int) -> CameraModel:
    """The frame camera whose field ``parity`` is ``field`` (the inverse of :func:`field_model`)."""
    if parity not in (0, 1):
        raise ParameterError("parity", f"must be 0 (top) or 1 (bottom), got {parity}")
    if frame_height // 2 != field.height:
        raise ParameterError("frame_height", f"must be twice the field's height {field.height}, got {frame_height}")
    sig = {k: 2 * v if k in ("fy", "cy") else v for k, v in field.sigmas.items()}
    return dataclasses.replace(field, height=int(frame_height), fy=2 * field.fy, cy=2 * field.cy + parity, sigmas=sig)


def board_displacement(top: TargetView, bottom: TargetView) -> float:
    """How far the target moved between the top and the bottom field: RMS over its points, frame pixels.

    The displacement of each point (mapped to frame rows) is fitted by an
    affine map of the image position, and the RMS of the *fitted*
    displacement is returned: a board's motion between the fields (a shift,
    a turn, a change of distance) is coherent and stays in, while the
    incoherent scatter of the corners, which a sharp, aliased field gives
    even when nothing moves (up to half a field row), mostly falls out.
    Points are paired by their target coordinates, or by index, or in
    reverse (a chessboard whose corner order one detection reversed); the
    pairing that fits best is taken. ``inf`` when no pairing covers half the points.
    """
    a, b = _to_frame(top.image_points, 0), _to_frame(bottom.image_points, 1)
    pairings = [(np.arange(len(a)), np.arange(len(b))), (np.arange(len(a)), np.arange(len(b))[::-1])] \
        if len(a) == len(b) else []
    keys = {tuple(np.round(p, 9)): j for j, p in enumerate(bottom.object_points)}
    common = [(i, keys[k]) for i, k in enumerate(tuple(np.round(p, 9)) for p in top.object_points) if k in keys]
    if 2 * len(common) >= len(a) and len(common) >= 3:
        pairings.append((np.array([c[0] for c in common]), np.array([c[1] for c in common])))
    best, best_resid = np.inf, np.inf
    for ia, ib in pairings:
        A = np.column_stack([a[ia], np.ones(len(ia))])
        d = b[ib] - a[ia]
        coef = np.linalg.lstsq(A, d, rcond=None)[0]
        fitted = A @ coef
        resid = float(np.mean(np.sum((d - fitted) ** 2, axis=1)))
        if resid < best_resid:
            best, best_resid = float(np.sqrt(np.mean(np.sum(fitted**2, axis=1)))), resid
    return best


def _to_frame(points_field: Array, parity: int) -> Array:
    out = np.array(points_field, dtype=np.float64)
    out[:, 1] = 2 * out[:, 1] + parity
    return out


def _detect(img: NDArray[Any], target: CalibrationTarget, label: str, near: Box | None = None) -> TargetView | None:
    return detect_target(img, pattern=target.pattern, rows=target.rows, cols=target.cols, square_m=target.square_m,
                         subpix_window=target.subpix_window, label=label, near=near)


def _doubled_field(frame: NDArray[Any], parity: int) -> tuple[NDArray[Any], NDArray[Any]]:
    """Field ``parity`` of a frame and the field with its rows doubled (linear interpolation: field row ``r``
    at row ``2 r + 0.5``), the picture the detectors and the corner refinement work on."""
    import cv2

    field = np.ascontiguousarray(frame[parity::2])
    return field, cv2.resize(field, (field.shape[1], 2 * field.shape[0]), interpolation=cv2.INTER_LINEAR)


def _detect_field(frame: NDArray[Any], parity: int, target: CalibrationTarget, label: str,
                  near: Box | None = None) -> TargetView | None:
    """The target in field ``parity``, found with its rows doubled (linear interpolation), in field pixels.

    The detectors expect square pixels: on the field itself, whose squares
    are half as high as wide, they miss most boards. ``cv2.resize`` puts
    field row ``r`` at row ``2 r + 0.5`` of the doubled picture. ``near`` is
    where a chessboard is searched first, in frame pixels.
    """
    field, up = _doubled_field(frame, parity)
    v = _detect(up, target, label, near)
    if v is None:
        return None
    pts = v.image_points.copy()
    pts[:, 1] = (pts[:, 1] - 0.5) / 2
    return dataclasses.replace(v, image_points=pts, image_size=(field.shape[1], field.shape[0]))


#: where the board of one field is searched first in the other field and in the frame: around its points,
#: widened by this many squares on every side (its outer squares and some of the border around them)
NEAR_SQUARES = 2.0


def _near(views: Sequence[MediaView], size: tuple[int, int]) -> Box | None:
    """Where to search first for the board of ``views`` (frame pixels), or None without views."""
    if not views:
        return None
    frames = [v.frame_view() for v in views]
    pts = np.concatenate([f.image_points for f in frames])
    squares = [f.square_px for f in frames if np.isfinite(f.square_px)]
    return board_box(pts, NEAR_SQUARES * min(squares, default=0.0), size)


def detect_media_views(
    label: str, frame: NDArray[Any], target: CalibrationTarget, *, mode: str = "auto", still_px: float = 0.5,
    near: Box | None = None,
) -> tuple[list[MediaView], bool | None]:
    """The target views one calibration frame gives: the whole frame, or its fields.

    Parameters
    ----------
    label : str
    frame : ndarray, shape (height, width), uint8
        Grey frame, woven fields (even height for ``"auto"`` and ``"fields"``).
    target : CalibrationTarget
    mode : {"auto", "fields", "frames"}
        ``"auto"``: the frame when both fields show the target still (see the
        module notes), or when only one field shows it and the frame passes
        the detector's comb check; else each field that shows it;
        ``"fields"``: always the fields; ``"frames"``: always the frame
        (progressive media).
    still_px : float
        Largest RMS displacement of the target between the two fields still
        called still, frame pixels.
    near : (x0, y0, x1, y1), optional
        Where a chessboard is searched first in the first field (or the
        frame with ``mode="frames"``), frame pixels. The second field and
        the whole frame are searched first around the board the first field
        shows (its motion in 20 ms is small). Each search falls back to the
        whole picture (:func:`~trialproc.photogrammetry.calib_detect.find_board`).

    Returns
    -------
    views : list of MediaView
        Labels ``label`` (frame), ``label + ".top"`` / ``".bottom"`` (fields).
    still : bool or None
        Whether both fields showed the target still; None when not both showed it (or ``mode="frames"``).
    """
    check_option("mode", mode, FIELD_MODES)
    check_positive("still_px", still_px)
    img = np.asarray(frame)
    if mode == "frames":
        v = _detect(img, target, label, near)
        return ([MediaView(v, "frame")] if v is not None else []), None
    if img.ndim != 2 or img.shape[0] % 2:
        raise ParameterError("frame", f"must be a grey frame with an even number of rows, got shape {img.shape}")
    size = (int(img.shape[1]), int(img.shape[0]))
    first = None
    if mode == "auto":  # a still board (most frames of a calibration clip): the frame, its fields only checked
        first = _detect(img, target, label, near)
        if first is not None:
            fields = [_refined_field(img, p, first, f"{label}.{('top', 'bottom')[p]}") for p in (0, 1)]
            if board_displacement(*fields) <= still_px:
                return [MediaView(first, "frame")], True
    top = _detect_field(img, 0, target, f"{label}.top", near)
    # the second field is 20 ms later: its board is where the first field's was, give or take its motion
    bottom = _detect_field(img, 1, target, f"{label}.bottom",
                           _near([MediaView(top, "field", 0)], size) if top is not None else near)
    seen = [MediaView(f, "field", p) for p, f in enumerate((top, bottom)) if f is not None]
    still = None
    if top is not None and bottom is not None:
        still = board_displacement(top, bottom) <= still_px
    if mode == "auto" and still is not False and seen:
        # the detector's own comb check refuses a combed frame
        v = first if first is not None else _detect(img, target, label, _near(seen, size))
        if v is not None:
            return [MediaView(v, "frame")], still
    return seen, still


def _refined_field(frame: NDArray[Any], parity: int, view: TargetView, label: str) -> TargetView:
    """Field ``parity``'s corners refined from the frame's (``cornerSubPix`` on the field with its rows doubled,
    :func:`_detect_field`'s picture; frame row ``v`` is its row ``v - parity + 0.5``), in field pixels."""
    import cv2

    field, up = _doubled_field(frame, parity)
    start = view.image_points.astype(np.float32).copy()
    start[:, 1] += 0.5 - parity
    w = max(int(view.subpix_window), 2)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)  # as the detector refines
    pts = np.asarray(cv2.cornerSubPix(up, start.reshape(-1, 1, 2), (w, w), (-1, -1), crit), np.float64).reshape(-1, 2)
    pts[:, 1] = (pts[:, 1] - 0.5) / 2
    return dataclasses.replace(view, label=label, image_points=pts, image_size=(field.shape[1], field.shape[0]))


def _select(views: Sequence[MediaView], max_views: int) -> list[MediaView]:
    """:func:`select_views` on the views (in half-frame coordinates when fields are among them)."""
    if all(v.kind == "frame" for v in views):
        chosen = {id(t) for t in select_views([v.view for v in views], max_views=max_views)}
        return [v for v in views if id(v.view) in chosen]
    halves = [v.half_frame() for v in views]
    chosen = {id(t) for t in select_views(halves, max_views=max_views)}
    return [v for v, h in zip(views, halves, strict=True) if id(h) in chosen]


def calibrate_media_views(
    views: Sequence[MediaView], *, max_views: int = 25, reject: bool = True, n_images: int = 0,
    n_still: int = 0, n_moving: int = 0, **adjust: Any,
) -> MediaCalibration:
    """Select among frame and field views and calibrate the frame camera in one adjustment.

    Parameters
    ----------
    views : sequence of MediaView
        From frames of one size (:func:`detect_media_views`).
    max_views : int
        Views kept by :func:`~trialproc.photogrammetry.calibrate.select_views`.
    reject : bool
        Drop the views the adjustment flags and adjust again.
    n_images, n_still, n_moving : int
        Frames searched, and frames whose fields showed the target still / moving (for the record).
    **adjust
        Passed to :func:`~trialproc.photogrammetry.calibrate.calibrate_camera` (``terms``, ``fix``, ...).

    Returns
    -------
    MediaCalibration

    Raises
    ------
    CalibrationError
        Too few views (from :func:`~trialproc.photogrammetry.calibrate.calibrate_camera`).
    """
    chosen = _select(views, max_views)
    if all(v.kind == "frame" for v in chosen):
        res = calibrate_camera([v.view for v in chosen], reject=reject, **adjust)
        return MediaCalibration(dataclasses.replace(res, n_images=n_images), "frames", len(res.views), 0,
                                n_still, n_moving)
    by_label = {v.view.label: v for v in chosen}
    res = calibrate_camera([v.half_frame() for v in chosen], reject=reject, **adjust)
    used = [by_label[t.label] for t in res.views]
    model = frame_model(res.model, 0, used[0].frame_view().image_size[1])
    n_fields = sum(v.kind == "field" for v in used)
    kind = "fields" if n_fields == len(used) else "fields and frames"
    full = dataclasses.replace(res, model=model, views=[v.frame_view() for v in used], n_images=n_images)
    return MediaCalibration(full, kind, len(used) - n_fields, n_fields, n_still, n_moving)


def calibrate_interlaced(
    frames: Iterable[tuple[str, NDArray[Any]]],
    target: CalibrationTarget,
    *,
    mode: str = "auto",
    still_px: float = 0.5,
    max_views: int = 25,
    reject: bool = True,
    what: str = "",
    hint: str = "check the pattern, its rows and columns (inner corners for a chessboard) and that the whole "
                "target is in view",
    refuse_poor: bool = False,
    **adjust: Any,
) -> MediaCalibration:
    """Calibrate a camcorder from its calibration video, field by field or frame by frame (module notes).

    Parameters
    ----------
    frames : iterable of (label, grey frame)
        Consumed one at a time (e.g. :func:`trialproc.io.images.iter_media_frames`).
    target : CalibrationTarget
    mode : {"auto", "fields", "frames"}
        See :func:`detect_media_views`.
    still_px : float
        See :func:`detect_media_views`.
    max_views : int
    reject : bool
    what, hint : str
        Start and end of the message when no frame shows the target.
    refuse_poor : bool
        Raise :class:`~trialproc.photogrammetry.calibrate.CalibrationRefusedError` when a quality gate fails
        (as :func:`~trialproc.photogrammetry.calibrate.calibrate_from_frames`).
    **adjust
        Passed to :func:`~trialproc.photogrammetry.calibrate.calibrate_camera` (``terms``, ``fix``, ...).

    Returns
    -------
    MediaCalibration
        The frame-geometry camera model, and which views were used.

    Raises
    ------
    CalibrationError
        The target is in no frame or field, or in too few.
    CalibrationRefusedError
        A quality gate failed and ``refuse_poor`` is true.
    """
    if int(max_views) < 1:
        raise ParameterError("max_views", f"must be at least 1, got {max_views}")
    n = n_still = n_moving = 0
    views: list[MediaView] = []
    for label, img in frames:
        n += 1
        found, still = detect_media_views(label, img, target, mode=mode, still_px=still_px)
        views += found
        n_still += still is True
        n_moving += still is False
    if not views:
        raise CalibrationError(f"{what}no {target.describe()} found in any of {n} image(s) or their fields; {hint}")
    res = calibrate_media_views(views, max_views=max_views, reject=reject, n_images=n, n_still=n_still,
                                n_moving=n_moving, **adjust)
    if res.result.failed_gates and refuse_poor:
        raise CalibrationRefusedError(what, res.result.failed_gates, res.result)
    return res
