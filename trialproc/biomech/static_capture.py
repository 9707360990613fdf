"""The static capture: 21 skin markers found in three views, matched, triangulated and labelled.

Thesis 5.4.3 and Table 5.5: the subject stands still wearing 21 black-on-white
circular markers; synchronised frames of the three cameras are measured, the
markers matched across views, triangulated and labelled, and Winter's
14-segment model (:mod:`trialproc.biomech.com`) gives the CoM. The thesis did
the measuring by hand in Photomodeler; this module does it automatically:

1. :func:`detect_markers` finds dark discs on bright patches in one image
   (black top-hat by morphological closing, connected components, shape
   checks, sub-pixel centre as the darkness-weighted centroid);
2. :func:`match_markers` matches the detections across cameras with the
   epipolar geometry of the known camera poses (points undistorted first;
   symmetric epipolar distance; three-view candidates ranked by their
   reprojection error and chosen greedily without sharing a detection, then
   two-view pairs among the rest, over all camera pairs at once, best
   epipolar distance first);
3. :func:`trialproc.photogrammetry.triangulate.triangulate` intersects the rays;
4. :func:`label_markers` (:mod:`trialproc.biomech.static_labels`) fits the
   21-marker template of a standing subject (:func:`standing_template`) by a
   similarity transform, searched over the subject's heading about ``up``
   and refined ICP-like; user label fixes (:func:`parse_label_fixes`)
   override the assignment;
5. later frames keep the labels of the previous one (Hungarian assignment,
   :func:`scipy.optimize.linear_sum_assignment`, within a few centimetres).

Pure computation: images, poses and text in, arrays out; nothing here opens a
file. The multi-frame driver is :func:`reconstruct_static_capture`.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from .._check import check_positive, check_shape
from ..errors import ParameterError, ProcessingError
from ..photogrammetry.camera import CameraModel, CameraPose, undistort_points
from ..photogrammetry.triangulate import triangulate
from .segments import MARKERS, N_MARKERS
from .static_labels import (
    LABEL_GATE_M,
    STANDING_TEMPLATE_FRACTIONS,
    LabelFixes,
    LabelOptions,
    LabelResult,
    label_markers,
    parse_label_fixes,
    standing_template,
)

__all__ = [
    "STANDING_TEMPLATE_FRACTIONS",
    "MarkerMatches",
    "DetectOptions",
    "MatchOptions",
    "LabelOptions",
    "LabelFixes",
    "LabelResult",
    "StaticCaptureResult",
    "standing_template",
    "detect_markers",
    "epipolar_distances",
    "match_markers",
    "parse_label_fixes",
    "label_markers",
    "reconstruct_static_capture",
]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]


@dataclass(frozen=True)
class DetectOptions:
    """Options of :func:`detect_markers` (the pipeline's defaults are the ``static_com`` stage's parameters)."""

    min_diameter_px: float
    max_diameter_px: float
    min_contrast: float
    max_elongation: float
    min_count: int


@dataclass(frozen=True)
class MatchOptions:
    """Options of :func:`match_markers` (the pipeline's defaults are the ``static_com`` stage's parameters)."""

    max_epipolar_px: float
    max_reprojection_px: float
    min_matched_fraction: float

# ---------------------------------------------------------------- detection


def detect_markers(
    image: Any,
    /,
    *,
    min_diameter_px: float = 2.0,
    max_diameter_px: float = 24.0,
    min_contrast: float = 40.0,
    max_elongation: float = 2.5,
    min_count: int = 1,
) -> Array:
    """Sub-pixel centres of dark circular markers on bright patches.

    Parameters
    ----------
    image : ndarray, shape (height, width) or (height, width, 3)
        Luma (code values 0-255) or a colour image (averaged to grey).
    min_diameter_px, max_diameter_px : float
        Size range of the dark disc in the image; the bright patch around it
        must be wider than ``max_diameter_px`` is tall for the contrast to show.
    min_contrast : float
        Darkness below the surrounding patch (code values) a disc must reach.
    max_elongation : float
        Largest ratio of the disc's principal axes (a disc seen at 65 degrees
        from its normal is 2.4 times longer than wide).
    min_count : int
        Fewest markers the image must show.

    Returns
    -------
    ndarray, shape (k, 2)
        ``(x, y)`` pixel centres (OpenCV convention, pixel centres at integers).

    Raises
    ------
    ParameterError
        Not an image, or inconsistent options.
    ProcessingError
        Fewer than ``min_count`` markers found.

    Notes
    -----
    The black top-hat (closing minus image) with a square kernel a little
    larger than ``max_diameter_px`` removes everything but dark spots smaller
    than the kernel; the centre is the centroid of that darkness over the
    component dilated by one pixel, which is unbiased for a symmetric blob
    and uses the anti-aliased edge pixels.
    """

    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = img[..., :3].mean(axis=2)
    if img.ndim != 2 or min(img.shape) < 8:
        raise ParameterError("image", f"must be a grey image of at least 8x8 pixels, got shape {np.shape(image)}")
    if not 0 < min_diameter_px < max_diameter_px:
        raise ParameterError("min_diameter_px", f"must be positive and below max_diameter_px, got "
                             f"{min_diameter_px} and {max_diameter_px}")
    check_positive("min_contrast", min_contrast)
    opts = (0.5 * 0.25 * np.pi * min_diameter_px**2,  # half the disc area: a lone dark pixel is noise
            0.25 * np.pi * max_diameter_px**2, float(min_contrast), float(max_elongation))
    # luma stays uint8: a closing only takes minima and maxima, so it gives the same values as on floats, and
    # OpenCV's uint8 kernels are about four times faster; any other input is searched as float32
    g = img if img.dtype == np.uint8 else img.astype(np.float32)
    centres = _discs_in(g, int(np.ceil(max_diameter_px)) + 3, int(np.ceil(min_diameter_px)) + 3, opts)
    pts = np.array(centres, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] < min_count:
        raise ProcessingError(
            f"found {pts.shape[0]} marker(s) in the image, need at least {min_count}: no dark disc of "
            f"{min_diameter_px:g}-{max_diameter_px:g} px darker than its patch by {min_contrast:g} code values "
            "(check the exposure, the marker size in pixels, or min_contrast)")
    return pts


def _discs_in(g: NDArray[np.uint8] | NDArray[np.float32], k: int, k_min: int,
              opts: tuple[float, float, float, float]) -> list[tuple[float, float]]:
    """Disc centres in ``g`` with a closing kernel of ``k`` px; a component that fails the shape checks
    (two discs joined across the gap between their patches) is searched again with half the kernel.

    Only the bounding box of the pixels dark enough to count (with a margin wider than every window used
    below) is labelled: a standing subject fills a tenth of a frame, and labelling is linear in the area.
    Coordinates stay those of ``g`` throughout, so the centres do not depend on the box.
    """
    import cv2

    a_min, a_max, contrast, max_elong = opts
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k | 1, k | 1))
    # a closing never darkens a pixel, so the difference is >= 0 and a uint8 one cannot wrap
    hat = cv2.morphologyEx(g, cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_REPLICATE) - g
    fg = hat >= 0.5 * contrast
    rows, cols = np.flatnonzero(fg.any(axis=1)), np.flatnonzero(fg.any(axis=0))
    out: list[tuple[float, float]] = []
    if rows.size == 0:
        return out
    m = k + 3  # the recursion's margin (k) and the ring's (3)
    R0, C0 = max(int(rows[0]) - m, 0), max(int(cols[0]) - m, 0)
    R1, C1 = min(int(rows[-1]) + 1 + m, g.shape[0]), min(int(cols[-1]) + 1 + m, g.shape[1])
    n, lab, stats, _ = cv2.connectedComponentsWithStats(fg[R0:R1, C0:C1].astype(np.uint8), connectivity=8)
    if n <= 1:
        return out
    hat_box = hat[R0:R1, C0:C1]
    strong = np.bincount(lab[hat_box >= contrast], minlength=n) > 0  # components reaching the full contrast
    cand = np.flatnonzero((stats[:, 4] >= a_min) & strong)
    round_ = _round_enough(lab, hat_box, n, max_elong, (R0, C0))  # every component at once: the loop skips the rest
    for i in cand[cand > 0]:
        x0, y0, w, h, area = (int(v) for v in stats[i])
        x0, y0 = x0 + C0, y0 + R0
        r0, r1, c0, c1 = max(y0 - 3, 0), min(y0 + h + 3, g.shape[0]), max(x0 - 3, 0), min(x0 + w + 3, g.shape[1])
        ok = bool(area <= a_max and round_[i])
        if ok:
            sub8 = (lab[r0 - R0 : r1 - R0, c0 - C0 : c1 - C0] == i).astype(np.uint8)
            sub = sub8 > 0
            grow = cv2.dilate(sub8, np.ones((3, 3), np.uint8)) > 0
            ring = (cv2.dilate(sub8, np.ones((7, 7), np.uint8)) > 0) & ~grow
            # a disc has a bright patch all round it; a gap between two patches has the body at its ends
            rv = np.sort(g[r0:r1, c0:c1][ring])
            ok = rv.size == 0 or float(rv[rv.size // 10]) - float(g[r0:r1, c0:c1][sub].min()) >= contrast
        if ok:
            wgt = np.clip(np.where(grow, hat[r0:r1, c0:c1], 0.0), 0.0, None).astype(np.float64)
            yy, xx = np.mgrid[r0:r1, c0:c1]
            s = wgt.sum()
            out.append((float((wgt * xx).sum() / s), float((wgt * yy).sum() / s)))
        elif k // 2 >= k_min:
            pad = k
            Rs, Re, Cs, Ce = max(y0 - pad, 0), min(y0 + h + pad, g.shape[0]), max(x0 - pad, 0), min(x0 + w + pad,
                                                                                                      g.shape[1])
            inner = _discs_in(g[Rs:Re, Cs:Ce], k // 2, k_min, opts)
            # keep only the discs on this component's own pixels (its neighbours were found already)
            out += [(x + Cs, y + Rs) for x, y in inner
                    if lab[int(round(y)) + Rs - R0, int(round(x)) + Cs - C0] == i]
    return out


def _round_enough(lab: Any, hat: Any, n: int, max_elong: float, origin: tuple[int, int] = (0, 0)
                  ) -> NDArray[np.bool_]:
    """Per component label: is the ratio of its principal axes (darkness-weighted second moments) within
    ``max_elongation``? All components at once, from sums over the label image (whose first pixel is at
    ``origin``, row and column, of the image the moments are taken in)."""
    lab_a = np.asarray(lab)
    ys, xs = np.nonzero(lab_a)  # the components' pixels only: the background is most of the image
    lb = lab_a[ys, xs]
    w = np.clip(np.asarray(hat)[ys, xs].astype(np.float64), 0.0, None)
    x, y = xs.astype(np.float64) + origin[1], ys.astype(np.float64) + origin[0]

    def total(v: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = np.asarray(np.bincount(lb, weights=w * v, minlength=n), dtype=np.float64)
        return out

    sw = np.maximum(total(np.ones_like(w)), 1e-300)
    mx, my = total(x) / sw, total(y) / sw
    cxx = np.maximum(total(x * x) / sw - mx**2, 0.0)
    cyy = np.maximum(total(y * y) / sw - my**2, 0.0)
    cxy = total(x * y) / sw - mx * my
    half_tr, det_root = (cxx + cyy) / 2.0, np.sqrt(((cxx - cyy) / 2.0) ** 2 + cxy**2)
    big, small = half_tr + det_root, half_tr - det_root
    ok: NDArray[np.bool_] = big <= max_elong**2 * np.maximum(small, 1e-12)
    return ok


# ---------------------------------------------------------------- matching


@dataclass(frozen=True)
class MarkerMatches:
    """Detections matched across cameras.

    Attributes
    ----------
    index : ndarray of int, shape (n_points, n_cams)
        Row of each camera's detections for every matched point, -1 where the
        camera does not see it.
    points_2d : ndarray, shape (n_cams, n_points, 2)
        The matched pixel coordinates (distorted, as detected), NaN where unseen.
    cost_px : ndarray, shape (n_points,)
        Epipolar distance (two views) or reprojection RMS (three or more), px.
    unmatched : tuple of ndarray of int
        Per camera, the detections left without a partner.
    """

    index: NDArray[np.intp]
    points_2d: Array
    cost_px: Array
    unmatched: tuple[NDArray[np.intp], ...]

    @property
    def n_views(self) -> NDArray[np.intp]:
        """Cameras seeing each point, shape (n_points,)."""
        return np.asarray((self.index >= 0).sum(axis=1), dtype=np.intp)


def _fundamental(ma: CameraModel, pa: CameraPose, mb: CameraModel, pb: CameraPose) -> Array:
    """F with ``x_b^T F x_a = 0`` for undistorted pixels (Hartley & Zisserman 2003, eq. 9.2 / 9.12)."""
    R_ba = pb.R_camera_from_ship @ pa.R_ship_from_camera
    t_ba = pb.t_camera - R_ba @ pa.t_camera
    tx = np.array([[0.0, -t_ba[2], t_ba[1]], [t_ba[2], 0.0, -t_ba[0]], [-t_ba[1], t_ba[0], 0.0]])
    F: Array = np.linalg.inv(mb.K).T @ (tx @ R_ba) @ np.linalg.inv(ma.K)
    return F


def epipolar_distances(ideal_a: Any, ideal_b: Any, F_ba: Any) -> Array:
    """Symmetric epipolar distance between every pair of points, shape (n_a, n_b), px.

    Parameters
    ----------
    ideal_a, ideal_b : array_like, shapes (n_a, 2) and (n_b, 2)
        Undistorted pixel coordinates in cameras a and b.
    F_ba : array_like, shape (3, 3)
        Fundamental matrix with ``x_b^T F x_a = 0``.

    Notes
    -----
    The RMS of the distances of each point to the other's epipolar line,
    ``sqrt(e^2 (1/|l_b|^2 + 1/|l_a|^2) / 2)`` with ``e = x_b^T F x_a``,
    ``l_b = F x_a`` and ``l_a = F^T x_b`` restricted to their first two
    entries (Hartley & Zisserman 2003, eq. 11.10, halved under the root).
    """
    a = np.column_stack([check_shape("ideal_a", ideal_a, (None, 2)), np.ones(len(ideal_a))])
    b = np.column_stack([check_shape("ideal_b", ideal_b, (None, 2)), np.ones(len(ideal_b))])
    F = check_shape("F_ba", F_ba, (3, 3))
    lb = a @ F.T  # (n_a, 3): epipolar lines in b
    la = b @ F  # (n_b, 3): epipolar lines in a
    e = lb @ b.T  # (n_a, n_b)
    na = np.sum(lb[:, :2] ** 2, axis=1)[:, None]
    nb = np.sum(la[:, :2] ** 2, axis=1)[None, :]
    out: Array = np.sqrt(0.5 * e**2 * (1.0 / np.maximum(na, 1e-300) + 1.0 / np.maximum(nb, 1e-300)))
    return out


def match_markers(
    points_2d: Sequence[Any],
    models: Sequence[CameraModel],
    poses: Sequence[CameraPose],
    *,
    max_epipolar_px: float = 3.0,
    max_reprojection_px: float = 3.0,
    min_matched_fraction: float = 0.5,
) -> MarkerMatches:
    """Match marker detections across cameras by the epipolar geometry of the known poses.

    Parameters
    ----------
    points_2d : sequence of array_like, each shape (k_c, 2)
        Detections of each camera, distorted pixels.
    models, poses : sequences, one per camera
        Interior and exterior orientation (ship frame).
    max_epipolar_px : float
        Largest symmetric epipolar distance of a pair.
    max_reprojection_px : float
        Largest reprojection RMS of a three-view match.
    min_matched_fraction : float
        Every camera with detections must have at least this fraction of them
        matched, else the orientation does not fit the images.

    Returns
    -------
    MarkerMatches

    Raises
    ------
    ParameterError
        Fewer than two cameras, or mismatched lengths.
    ProcessingError
        The epipolar geometry does not fit the detections.
    """
    nc = len(points_2d)
    if nc < 2 or len(models) != nc or len(poses) != nc:
        raise ParameterError("points_2d", f"matching needs at least 2 cameras with one model and pose each, got "
                             f"{nc} detection sets, {len(models)} models, {len(poses)} poses")
    check_positive("max_epipolar_px", max_epipolar_px)
    pts = [check_shape(f"points_2d[{c}]", p, (None, 2)).reshape(-1, 2) for c, p in enumerate(points_2d)]
    ideal = [undistort_points(p, m) if len(p) else p for p, m in zip(pts, models, strict=True)]
    D = {(a, b): epipolar_distances(ideal[a], ideal[b], _fundamental(models[a], poses[a], models[b], poses[b]))
         for a in range(nc) for b in range(a + 1, nc)}
    used = [np.zeros(len(p), dtype=bool) for p in pts]
    rows: list[tuple[NDArray[np.intp], float]] = []
    if nc >= 3:
        rows += _three_view(pts, D, models, poses, used, max_epipolar_px, max_reprojection_px)
    # two-view pairs among the rest, across every camera pair at once, best first: a detection whose
    # partner is in camera c is not taken by a worse chance match in camera b first
    cand = [(float(d[i, j]), a, int(i), b, int(j)) for (a, b), d in D.items()
            for i, j in zip(*np.nonzero(d <= max_epipolar_px), strict=True) if not used[a][i] and not used[b][j]]
    for cost, a, i, b, j in sorted(cand):
        if used[a][i] or used[b][j]:
            continue
        idx = np.full(nc, -1, dtype=np.intp)
        idx[a], idx[b] = i, j
        used[a][i] = used[b][j] = True
        rows.append((idx, cost))
    _check_matched(pts, used, np.array([r[1] for r in rows]), min_matched_fraction, max_epipolar_px)
    index = np.array([r[0] for r in rows], dtype=np.intp).reshape(-1, nc)
    uv = np.full((nc, index.shape[0], 2), np.nan)
    for c in range(nc):
        seen = index[:, c] >= 0
        uv[c, seen] = pts[c][index[seen, c]]
    return MarkerMatches(index, uv, np.array([r[1] for r in rows]), tuple(np.flatnonzero(~u) for u in used))


def _three_view(pts: list[Array], D: Mapping[tuple[int, int], Array], models: Sequence[CameraModel],
                poses: Sequence[CameraPose], used: list[NDArray[np.bool_]], thr: float,
                thr_rep: float) -> list[tuple[NDArray[np.intp], float]]:
    """Candidate triplets of cameras (0, 1, c) consistent pairwise, chosen greedily by reprojection RMS."""
    nc = len(pts)
    cand = []
    for i, j in zip(*np.nonzero(D[(0, 1)] <= thr), strict=True):
        for c in range(2, nc):
            ks = np.flatnonzero((D[(0, c)][i] <= thr) & (D[(1, c)][j] <= thr))
            for k in ks:
                idx = np.full(nc, -1, dtype=np.intp)
                idx[0], idx[1], idx[c] = i, j, k
                cand.append(idx)
    if not cand:
        return []
    C = np.array(cand)
    uv = np.full((nc, len(C), 2), np.nan)
    for c in range(nc):
        seen = C[:, c] >= 0
        uv[c, seen] = pts[c][C[seen, c]]
    res = triangulate(uv, models, poses, n_iter=5)
    rms = np.sqrt(np.nanmean(np.sum(res.residuals_px**2, axis=2), axis=0))
    out = []
    for r in np.argsort(rms):
        if not rms[r] <= thr_rep:
            break
        idx = C[r]
        if any(used[c][idx[c]] for c in range(nc) if idx[c] >= 0):
            continue
        for c in range(nc):
            if idx[c] >= 0:
                used[c][idx[c]] = True
        out.append((idx, float(rms[r])))
    return out


def _check_matched(pts: list[Array], used: list[NDArray[np.bool_]], cost: Array, min_fraction: float,
                   thr: float) -> None:
    """Right poses match most detections with small epipolar distances; wrong ones match at random.

    Chance matches of a wrong geometry are spread evenly over ``[0, thr]``, so
    about a third of them fall below ``thr / 3``; right ones sit at the
    measuring precision, far below it.
    """
    total, matched = sum(len(p) for p in pts), int(sum(u.sum() for u in used))
    close = float(np.mean(cost <= thr / 3)) if cost.size else 0.0
    if (total >= 6 and matched < min_fraction * total) or (cost.size >= 4 and close < 0.6):
        raise ProcessingError(
            f"the cameras' epipolar geometry does not match the detections: {matched} of {total} detections "
            f"matched within {thr:g} px, {100 * close:.0f} % of the matches within {thr / 3:g} px (median "
            f"{float(np.median(cost)) if cost.size else float('nan'):.2f} px); check the camera order, "
            "orientation.json and the intrinsics")


# ---------------------------------------------------------------- the whole capture


@dataclass(frozen=True)
class StaticCaptureResult:
    """Markers of a static capture, frame by frame.

    Attributes
    ----------
    markers : ndarray, shape (n_frames, 21, 3)
        Ship frame, m; NaN where a marker was not triangulated or labelled.
    n_views : ndarray of int, shape (n_frames, 21)
        Cameras that saw each labelled marker (0 when missing).
    reprojection_px : ndarray, shape (n_frames, 21)
        RMS reprojection residual of each marker, px.
    first : LabelResult
        The labelling of the first frame (template fit, label fixes).
    points_first : ndarray, shape (n_points, 3)
        Triangulated points of the first frame (the indices label fixes use).
    n_detections : ndarray of int, shape (n_frames, n_cams)
    single_view : Mapping[str, int]
        Markers missing in the first frame that one camera (this index) does
        see: an unmatched detection near the fitted template's marker.
    """

    markers: Array
    n_views: NDArray[np.intp]
    reprojection_px: Array
    first: LabelResult
    points_first: Array
    n_detections: NDArray[np.intp]
    single_view: Mapping[str, int] = field(default_factory=dict)

    def missing(self) -> dict[str, int]:
        """Marker name -> frames where it is missing (only markers with gaps)."""
        miss = np.isnan(self.markers[:, :, 0]).sum(axis=0)
        return {MARKERS[k]: int(miss[k]) for k in range(N_MARKERS) if miss[k]}

    def describe_missing(self) -> str:
        """One line naming every marker missing in some frame, or ``""``."""
        n = self.markers.shape[0]
        parts = [f"{MARKERS.index(k) + 1} ({k}) in {v} of {n} frame(s)"
                 + (f", seen by camera {self.single_view[k]} only" if k in self.single_view else "")
                 for k, v in self.missing().items()]
        return ("missing markers: " + ", ".join(parts)) if parts else ""


def _frame_points(images: Sequence[Any], models: Sequence[CameraModel], poses: Sequence[CameraPose],
                  detect: DetectOptions | None, match: MatchOptions | None) -> tuple[Array, Array, Array, list[Array],
                                                                                     list[int]]:
    """Triangulated points, their views and reprojection RMS, unmatched detections and counts per camera."""
    dets = []
    for c, img in enumerate(images):
        try:
            dets.append(detect_markers(img, **(asdict(detect) if detect else {})))
        except ProcessingError as err:
            raise ProcessingError(f"camera {c}: {err}") from err
    mm = match_markers(dets, models, poses, **(asdict(match) if match else {}))
    tri = triangulate(mm.points_2d, models, poses)
    rms = np.sqrt(np.nanmean(np.sum(tri.residuals_px**2, axis=2), axis=0)) if mm.index.size else np.zeros(0)
    unmatched = [d[u] for d, u in zip(dets, mm.unmatched, strict=True)]
    return tri.points, mm.n_views.astype(np.float64), rms, unmatched, [len(d) for d in dets]


def reconstruct_static_capture(
    frames: Iterable[Sequence[Any]],
    models: Sequence[CameraModel],
    poses: Sequence[CameraPose],
    *,
    height_m: float,
    up: Any = (0.0, 0.0, 1.0),
    facing: Any = "port",
    fixes: LabelFixes | None = None,
    detect: DetectOptions | None = None,
    match: MatchOptions | None = None,
    label: LabelOptions | None = None,
    track_gate_m: float = 0.02,
) -> StaticCaptureResult:
    """Detect, match, triangulate and label the 21 markers in every synchronised frame.

    Parameters
    ----------
    frames : iterable of sequences of images
        One tuple of grey images per instant, one image per camera (same
        order as ``models`` and ``poses``); consumed one at a time.
    models, poses : sequences, one per camera
        Interior and exterior orientation (ship frame).
    height_m : float
        Subject height (scales :func:`standing_template`).
    up, facing : see :func:`label_markers`.
    fixes : LabelFixes, optional
        Applied to the first frame.
    detect, match, label : DetectOptions, MatchOptions, LabelOptions, optional
        Options of :func:`detect_markers`, :func:`match_markers`, :func:`label_markers`
        (None: their own defaults).
    track_gate_m : float
        Later frames: largest motion of a marker from its previous position.

    Returns
    -------
    StaticCaptureResult

    Raises
    ------
    ProcessingError
        No frame, no markers, epipolar mismatch, template misfit.
    """
    T = standing_template(height_m)
    gate_m = label.gate_m if label is not None else LABEL_GATE_M
    out_m, out_v, out_r, out_n = [], [], [], []
    first: LabelResult | None = None
    single: dict[str, int] = {}
    pts0 = np.zeros((0, 3))
    ref = np.full((N_MARKERS, 3), np.nan)
    for images in frames:
        if len(images) != len(models):
            raise ParameterError("frames", f"each instant needs one image per camera ({len(models)}), got "
                                 f"{len(images)}")
        pts, nv, rms, unmatched, ndet = _frame_points(images, models, poses, detect, match)
        if first is None:
            first = label_markers(pts, T, up=up, facing=facing, fixes=fixes, **(asdict(label) if label else {}))
            pts0 = pts
            labels = first.labels
            model = first.scale * T @ first.R_frame_from_body.T + first.t_m
            single = _single_views(model, first.markers, unmatched, models, poses, gate_m)
            ref = np.where(np.isnan(first.markers), model, first.markers)
            gate = np.where(np.isnan(first.markers[:, 0]), gate_m, track_gate_m)
        else:
            labels = _track(pts, ref, gate)
        m = np.full((N_MARKERS, 3), np.nan)
        v, r = np.zeros(N_MARKERS, dtype=np.intp), np.full(N_MARKERS, np.nan)
        for p, lab in enumerate(labels):
            if lab > 0:
                m[lab - 1], v[lab - 1], r[lab - 1] = pts[p], int(nv[p]), rms[p]
        ref = np.where(np.isnan(m), ref, m)
        out_m.append(m)
        out_v.append(v)
        out_r.append(r)
        out_n.append(ndet)
    if first is None:
        raise ProcessingError("the static capture has no frame")
    res = StaticCaptureResult(np.array(out_m), np.array(out_v, dtype=np.intp), np.array(out_r), first, pts0,
                              np.array(out_n, dtype=np.intp), single)
    if res.missing():
        log.warning("static capture: %s", res.describe_missing())
    return res


def _single_views(model: Array, markers: Array, unmatched: Sequence[Array], models: Sequence[CameraModel],
                  poses: Sequence[CameraPose], gate_m: float) -> dict[str, int]:
    """Missing markers with an unmatched detection near their template position in exactly one camera."""
    from ..photogrammetry.camera import project

    out: dict[str, int] = {}
    miss = np.flatnonzero(np.isnan(markers[:, 0]))
    if miss.size == 0:
        return out
    for k in miss:
        near = []
        for c, (um, mod, pose) in enumerate(zip(unmatched, models, poses, strict=True)):
            depth = float(pose.to_camera(model[k:k + 1])[0, 2])
            if len(um) == 0 or depth <= 0:
                continue
            uv = project(model[k:k + 1], mod, pose)[0]
            if np.min(np.linalg.norm(um - uv, axis=1)) <= max(4.0, mod.fx * gate_m / depth):
                near.append(c)
        if len(near) == 1:
            out[MARKERS[k]] = near[0]
    return out


def _track(pts: Array, ref: Array, gate: Array) -> NDArray[np.intp]:
    """Labels of a later frame: each point to the nearest previous marker (Hungarian, per-marker gate)."""
    labels = np.zeros(pts.shape[0], dtype=np.intp)
    good = np.flatnonzero(np.isfinite(pts).all(axis=1))
    if good.size == 0:
        return labels
    d = np.linalg.norm(ref[:, None, :] - pts[good][None, :, :], axis=2)
    cost = np.where(d <= gate[:, None], d, 1e6)
    r, c = linear_sum_assignment(cost)
    for i, j in zip(r, c, strict=True):
        if cost[i, j] < 1e6:
            labels[good[j]] = i + 1
    return labels
