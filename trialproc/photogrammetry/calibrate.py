"""Camera calibration (interior orientation and distortion) from target views.

The thesis calibrates each camcorder from a test field recorded from many
viewpoints (5.3.2 b, 5.C.1). Here the test field is a planar target
(chessboard, symmetric circle grid, or ChArUco board) or a 3-D target field
(points given by their coordinates, with an initial camera), and the
adjustment is OpenCV's ``calibrateCamera`` (Zhang 2000, "A flexible new
technique for camera calibration", with the Brown-Conrady lens model).

Pipeline: :func:`detect_target` on every image (both OpenCV chessboard
detectors, the sub-pixel window chosen from the squares, blurred and combed
views refused: :mod:`.calib_detect`), :func:`select_views` to keep a diverse,
sharp subset of a video's frames, :func:`calibrate_camera` with the
distortion terms chosen by the data (:mod:`.calib_model`), per-view RMS and
rejection of views whose RMS is above ``median + k * MAD`` or twice the
median, parameter sigmas (the larger of ``stdDeviationsIntrinsics`` and the
jackknife over the views), a coverage map, and the absolute quality gates (:mod:`.calib_gates`).
:func:`calibrate_from_frames` is the whole chain on a stream of frames: the
one ``trialproc calibrate`` and the ``interior`` stage call; with
``refuse_poor`` it refuses a calibration that fails a gate.

Images arrive as arrays (``io`` and the command line read files).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_option, check_positive
from ..errors import CalibrationError, InputError, ParameterError
from .calib_detect import MAX_COMB_RATIO, MAX_EDGE_PX, Box, find_board, refusal
from .calib_gates import Gate, GateBounds, check_gates, coverage_share, failed_lines, loo_shift, tilt_spread_deg
from .calib_model import (
    ALL_TERMS,
    LensModel,
    check_terms,
    choose_terms,
    droppable_groups,
    held_candidates,
    jackknife_sigmas,
    model_terms,
    term_flags,
)
from .camera import ALL_INTRINSIC_NAMES, CameraModel

__all__ = [
    "CalibrationRefusedError",
    "TargetView",
    "CalibrationTarget",
    "CalibrationResult",
    "calibrate_from_frames",
    "detect_target",
    "inspect_image",
    "select_views",
    "calibrate_camera",
    "is_planar",
    "coverage_map",
    "render_coverage_map",
    "PATTERNS",
]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]
PATTERNS = ("chessboard", "circles", "charuco")


@dataclass(frozen=True)
class TargetView:
    """The target found in one image.

    Attributes
    ----------
    label : str
        Image name or ``"<video>#<frame>"``.
    image_points : ndarray, shape (n, 2)
        Sub-pixel corner/centre positions, px.
    object_points : ndarray, shape (n, 3)
        Their target coordinates, m (z = 0 for a planar board; any for a 3-D target field).
    sharpness : float
        Variance of the Laplacian inside the target's bounding box.
    image_size : tuple of int
        ``(width, height)``.
    detector : str
        ``"sb"``, ``"classic"``, ``"circles"``, ``"charuco"`` ("" when given by the caller).
    square_px : float
        Shortest image distance between neighbouring target points.
    subpix_window : int
        ``cornerSubPix`` half window used (0: none).
    window_clamped : bool
        The window asked for was larger than the squares allow and was lowered.
    edge_px, comb : float
        Edge width (px) and comb ratio (:mod:`.calib_detect`).
    """

    label: str
    image_points: Array
    object_points: Array
    sharpness: float
    image_size: tuple[int, int]
    detector: str = ""
    square_px: float = float("nan")
    subpix_window: int = 0
    window_clamped: bool = False
    edge_px: float = float("nan")
    comb: float = float("nan")


class CalibrationRefusedError(CalibrationError, InputError):
    """A calibration failed one or more quality gates (:mod:`.calib_gates`); one line per gate."""

    def __init__(self, what: str, lines: Sequence[str], result: Any = None) -> None:
        self.lines = list(lines)
        self.result = result
        n = len(self.lines)
        super().__init__(f"{what}calibration refused by {n} quality gate{'s' if n > 1 else ''} (--accept-poor "
                         "writes it anyway):\n" + "\n".join(f"  {x}" for x in self.lines))


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate_camera`.

    Attributes
    ----------
    model : CameraModel
        With ``sigmas``: the larger of OpenCV's ``stdDeviationsIntrinsics`` and the jackknife over the views.
    rms_px : float
        OpenCV's RMS reprojection error of the views kept.
    per_view_rms_px : dict
        RMS of every view of the first adjustment (label -> px).
    rejected : list of str
        Views flagged as bad (and dropped when ``reject=True``).
    views : list of TargetView
        Views used in the final adjustment.
    first_rms_px : float
        RMS with all views, before rejection.
    threshold_px : float
        The per-view rejection threshold.
    coverage : ndarray, shape (rows, cols)
        Corner counts per image cell.
    n_images : int
        Images searched for the target (:func:`calibrate_from_frames`; 0 when not counted).
    lens : LensModel or None
        The distortion terms adjusted and why.
    gates : list of Gate
        Every quality gate with its figure (empty when not checked).
    refused : dict
        Views found but refused (label -> reason: blurred, combed).
    n_found : int
        Images in which the target was found (:func:`calibrate_from_frames`).
    formal_sigmas : dict
        OpenCV's ``stdDeviationsIntrinsics`` by name; ``model.sigmas`` holds the larger of these and the
        jackknife over the views (:mod:`.calib_model`).
    """

    model: CameraModel
    rms_px: float
    per_view_rms_px: dict[str, float]
    rejected: list[str]
    views: list[TargetView]
    first_rms_px: float
    threshold_px: float
    coverage: NDArray[np.int64] = field(repr=False, default_factory=lambda: np.zeros((0, 0), np.int64))
    n_images: int = 0
    lens: LensModel | None = None
    gates: list[Gate] = field(default_factory=list)
    refused: dict[str, str] = field(default_factory=dict)
    n_found: int = 0
    formal_sigmas: dict[str, float] = field(default_factory=dict)

    @property
    def failed_gates(self) -> list[str]:
        """``"<gate>: <why>"`` for every failed gate."""
        return failed_lines(self.gates)


@dataclass(frozen=True)
class CalibrationTarget:
    """The planar test field.

    Attributes
    ----------
    pattern : {"chessboard", "circles", "charuco"}
    rows, cols : int
        Inner corners (chessboard), circle rows/columns, or squares (ChArUco); 2 or more each.
    square_m : float
        Square (or circle spacing) size, m.
    subpix_window : int or None
        ``cornerSubPix`` half window, px; None chooses it from the squares (:func:`detect_target`).
    max_edge_px, max_comb_ratio : float
        Views with wider edges (blurred) or a larger comb ratio (interlaced, moving) are refused.
    """

    pattern: str
    rows: int
    cols: int
    square_m: float
    subpix_window: int | None = None
    max_edge_px: float = MAX_EDGE_PX
    max_comb_ratio: float = MAX_COMB_RATIO

    def __post_init__(self) -> None:
        check_option("pattern", self.pattern, PATTERNS)
        check_positive("square_m", self.square_m)
        if int(self.rows) < 2 or int(self.cols) < 2:
            raise ParameterError("rows/cols", f"need at least 2 each, got {self.rows}x{self.cols}")
        check_positive("max_edge_px", self.max_edge_px)
        check_positive("max_comb_ratio", self.max_comb_ratio)
        if self.subpix_window is not None and int(self.subpix_window) < 1:
            raise ParameterError("subpix_window", f"must be at least 1 px, got {self.subpix_window}")

    def describe(self) -> str:
        """``"chessboard of 9x6"`` (columns x rows)."""
        return f"{self.pattern} of {self.cols}x{self.rows}"


def detect_target(
    image: NDArray[Any],
    *,
    pattern: str = "chessboard",
    rows: int = 6,
    cols: int = 9,
    square_m: float = 0.025,
    subpix_window: int | None = None,
    label: str = "",
    refuse: bool = True,
    max_edge_px: float = MAX_EDGE_PX,
    max_comb_ratio: float = MAX_COMB_RATIO,
    near: Box | None = None,
) -> TargetView | None:
    """Find the calibration target in one grey image.

    Parameters
    ----------
    image : ndarray, shape (height, width), uint8
        Grey (luma) image.
    pattern : {"chessboard", "circles", "charuco"}
    rows, cols : int
        Inner corners (chessboard), circle rows/columns, or squares (ChArUco).
    square_m : float
        Square (or circle spacing) size, m.
    subpix_window : int or None
        OpenCV ``cornerSubPix`` half window: the search window is
        ``(2 w + 1) x (2 w + 1)`` px. None: 5, lowered on small squares; a
        window larger than the squares allow is lowered to the bound and the
        view marked ``window_clamped`` (:mod:`.calib_detect`).
    label : str
    refuse : bool
        Return None for blurred or combed views (:func:`inspect_image` says why).
    max_edge_px, max_comb_ratio : float
        Bounds of the blur and comb checks.
    near : (x0, y0, x1, y1), optional
        Where a chessboard is searched first (:func:`~.calib_detect.find_board`), px.

    Returns
    -------
    TargetView or None
        None when the target is not found (or the view is refused).
    """
    target = CalibrationTarget(pattern, rows, cols, square_m, subpix_window, max_edge_px, max_comb_ratio)
    view, why = inspect_image(image, target, label=label, near=near)
    return view if (not why or not refuse) else None


def inspect_image(image: NDArray[Any], target: CalibrationTarget, *,
                  label: str = "", near: Box | None = None) -> tuple[TargetView | None, str]:
    """:func:`detect_target` with the verdict: ``(view, "")``, ``(view, reason refused)`` or ``(None, "not found")``.

    ``near`` (px) is where a chessboard is searched first (:func:`~.calib_detect.find_board`).
    """
    import cv2

    t = target
    img = np.asarray(image)
    if img.ndim != 2:
        raise ParameterError("image", f"must be a grey image (height, width), got shape {img.shape}")
    img = img.astype(np.uint8, copy=False)
    size = (int(img.shape[1]), int(img.shape[0]))
    found = find_board(img, t.pattern, int(t.rows), int(t.cols), t.square_m, t.subpix_window, near)
    if found is None:
        return None, "not found"
    pts = found.image_points
    why, width, comb = refusal(img, pts, max_edge_px=t.max_edge_px, max_comb_ratio=t.max_comb_ratio)
    x0, y0 = np.floor(pts.min(axis=0)).astype(int)
    x1, y1 = np.ceil(pts.max(axis=0)).astype(int)
    roi = img[max(y0, 0) : y1 + 1, max(x0, 0) : x1 + 1]
    sharp = float(cv2.Laplacian(roi, cv2.CV_64F).var()) if roi.size else 0.0
    view = TargetView(label, pts, found.object_points, sharp, size, found.detector, found.square_px,
                      found.subpix_window, found.window_clamped, width, comb)
    return view, why


def _cells(view: TargetView, grid: tuple[int, int]) -> set[tuple[int, int]]:
    w, h = view.image_size
    gx = np.clip((view.image_points[:, 0] / w * grid[1]).astype(int), 0, grid[1] - 1)
    gy = np.clip((view.image_points[:, 1] / h * grid[0]).astype(int), 0, grid[0] - 1)
    return set(zip(gy.tolist(), gx.tolist(), strict=True))


def _board_normal(view: TargetView) -> Array:
    """Approximate board normal in the camera frame (homography with a nominal focal length)."""
    import cv2

    w, h = view.image_size
    f = float(max(w, h))
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    method = cv2.SOLVEPNP_IPPE if is_planar(view) else cv2.SOLVEPNP_ITERATIVE
    if len(view.object_points) < (4 if method == cv2.SOLVEPNP_IPPE else 6):
        return np.array([0.0, 0.0, 1.0])
    ok, rvec, _ = cv2.solvePnP(view.object_points, view.image_points, K, None, flags=method)
    if not ok:
        return np.array([0.0, 0.0, 1.0])
    R, _ = cv2.Rodrigues(rvec)
    return np.asarray(R[:, 2], dtype=np.float64)


def select_views(
    views: Sequence[TargetView],
    *,
    max_views: int = 25,
    grid: tuple[int, int] = (6, 8),
    min_sharpness_ratio: float = 0.3,
) -> list[TargetView]:
    """Choose a diverse subset of detections (for a video's many frames).

    Greedy: drop blurred views (variance of the Laplacian below
    ``min_sharpness_ratio`` times the median), then repeatedly take the view
    that adds the most new image cells, ties broken by the largest angle
    between its board normal and those already chosen.

    Parameters
    ----------
    views : sequence of TargetView
    max_views : int
    grid : (rows, cols)
        Image cells for the coverage count.
    min_sharpness_ratio : float

    Returns
    -------
    list of TargetView
    """
    if not views:
        return []
    sharp = np.array([v.sharpness for v in views])
    keep = [v for v, s in zip(views, sharp, strict=True) if s >= min_sharpness_ratio * np.median(sharp)]
    if len(keep) <= max_views:
        return list(keep)
    cells = [_cells(v, grid) for v in keep]
    normals = np.array([_board_normal(v) for v in keep])
    chosen: list[int] = []
    covered: set[tuple[int, int]] = set()
    while len(chosen) < max_views:
        best, best_score = -1, (-1.0, -1.0)
        for i in range(len(keep)):
            if i in chosen:
                continue
            gain = float(len(cells[i] - covered))
            ang = 1.0 if not chosen else float(np.min(1.0 - np.abs(normals[chosen] @ normals[i])))
            score = (gain, ang)
            if score > best_score:
                best, best_score = i, score
        chosen.append(best)
        covered |= cells[best]
    return [keep[i] for i in sorted(chosen)]


def coverage_map(
    views: Sequence[TargetView], image_size: tuple[int, int], *, grid: tuple[int, int] = (6, 8)
) -> NDArray[np.int64]:
    """Number of target points per image cell, shape ``grid`` (rows, cols)."""
    w, h = image_size
    out = np.zeros(grid, dtype=np.int64)
    for v in views:
        gx = np.clip((v.image_points[:, 0] / w * grid[1]).astype(int), 0, grid[1] - 1)
        gy = np.clip((v.image_points[:, 1] / h * grid[0]).astype(int), 0, grid[0] - 1)
        np.add.at(out, (gy, gx), 1)
    return out


def render_coverage_map(result: CalibrationResult, *, scale: float = 0.5) -> NDArray[np.uint8]:
    """A BGR picture of the image area: every corner used (green), rejected views (red), cell counts.

    Returns
    -------
    ndarray, shape (round(height * scale), round(width * scale), 3), uint8
    """
    import cv2

    w, h = result.model.size
    W, H = max(int(round(w * scale)), 1), max(int(round(h * scale)), 1)
    img = np.full((H, W, 3), 255, np.uint8)
    cov = result.coverage
    if cov.size:
        rows, cols = cov.shape
        for r in range(rows):
            for c in range(cols):
                x0, y0 = int(c * W / cols), int(r * H / rows)
                x1, y1 = int((c + 1) * W / cols), int((r + 1) * H / rows)
                shade = 255 - int(min(cov[r, c], 50) * 3)
                cv2.rectangle(img, (x0, y0), (x1, y1), (shade, 255, shade), -1)
                cv2.rectangle(img, (x0, y0), (x1, y1), (200, 200, 200), 1)
                cv2.putText(img, str(int(cov[r, c])), (x0 + 4, y0 + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    for v in result.views:
        for x, y in v.image_points * scale:
            cv2.circle(img, (int(x), int(y)), 2, (0, 140, 0), -1)
    return img


def _flag_views(per_view: Array, k_mad: float, ratio: float) -> tuple[NDArray[np.bool_], float]:
    """A view is bad above ``max(median + k_mad * 1.4826 MAD, ratio * median)``.

    The ratio floor keeps a clean set (per-view RMS scatter of +-30 %, a tiny
    MAD) from losing its best views to a statistical threshold.
    """
    med = float(np.median(per_view))
    mad = 1.4826 * float(np.median(np.abs(per_view - med)))
    thr = max(med + k_mad * mad, ratio * med)
    return per_view > thr, thr


def is_planar(view: TargetView) -> bool:
    """True when the view's object points lie on the target plane z = 0 (what OpenCV can start from alone)."""
    obj = view.object_points
    extent = float(np.ptp(obj[:, :2], axis=0).max()) if len(obj) else 0.0
    return bool(np.all(np.abs(obj[:, 2]) <= 1e-9 * max(extent, 1.0)))


def _start(vs: Sequence[TargetView], size: tuple[int, int], flags: int,
           initial: CameraModel | None) -> tuple[int, Any, Any]:
    """Flags and starting K, dist: OpenCV's own start for boards, ``initial`` when given (needed off the plane)."""
    import cv2

    if initial is None:
        if not all(is_planar(v) for v in vs):
            raise CalibrationError(
                "the target points are not all on the plane z = 0 (a 3-D target field); an initial camera is "
                "needed (nominal focal length in px and the image centre) to start the adjustment from")
        return flags, None, None
    if initial.size != size:
        raise CalibrationError(f"the initial camera is {initial.size[0]}x{initial.size[1]} px but the views are "
                               f"{size[0]}x{size[1]} px")
    return flags | cv2.CALIB_USE_INTRINSIC_GUESS, initial.K.copy(), initial.dist.copy()


def _run(views: Sequence[TargetView], size: tuple[int, int], flags: int, K0: Any = None,
         d0: Any = None) -> tuple[float, Any, Any, Array, Array]:
    import cv2

    obj = [v.object_points.astype(np.float32) for v in views]
    img = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in views]
    K0 = None if K0 is None else np.array(K0, dtype=np.float64)
    d0 = None if d0 is None else np.array(d0, dtype=np.float64)
    out: Any = cv2.calibrateCameraExtended(obj, img, size, K0, d0, flags=flags)
    rms, K, dist, _, _, std_int, _, per_view = out
    return (float(rms), K, dist, np.asarray(std_int, dtype=np.float64).ravel(),
            np.asarray(per_view, dtype=np.float64).ravel())


def _params(K: Any, dist: Any, std: Array) -> tuple[dict[str, float], dict[str, float]]:
    """Values and sigmas by :data:`~.camera.ALL_INTRINSIC_NAMES` (sigma 0 for held terms; k4-k6 0 unless rational)."""
    d = np.zeros(8)
    dv = np.asarray(dist, dtype=np.float64).ravel()
    d[: min(8, dv.size)] = dv[:8]
    values = [K[0, 0], K[1, 1], K[0, 2], K[1, 2], *d]
    sig = np.zeros(len(ALL_INTRINSIC_NAMES))
    sig[: min(len(sig), std.size)] = std[: len(sig)]  # OpenCV orders fx, fy, cx, cy, k1, k2, p1, p2, k3, k4.. too
    return ({n: float(v) for n, v in zip(ALL_INTRINSIC_NAMES, values, strict=True)},
            {n: float(x) for n, x in zip(ALL_INTRINSIC_NAMES, sig, strict=True) if np.isfinite(x)})


def _params_matrix(values: dict[str, float], model: str = "standard") -> tuple[Array, Array]:
    """K and dist (OpenCV order, 8 entries for the rational model) from values by name."""
    K = np.array([[values["fx"], 0.0, values["cx"]], [0.0, values["fy"], values["cy"]], [0.0, 0.0, 1.0]])
    return K, np.array([values[n] for n in model_terms(model)])


@dataclass
class _Adjust:
    """One set of views, its start and the flags every adjustment of it shares."""

    size: tuple[int, int]
    flags: int
    K0: Any
    d0: Any
    model: str = "standard"

    def fit(self, views: Sequence[TargetView], free: Sequence[str],
            guess: tuple[Any, Any] | None = None) -> tuple[float, Any, Any, Array, Array]:
        """One adjustment; ``guess`` (K, dist) starts it from a nearby solution (same held values)."""
        import cv2

        tf = term_flags(free, self.model)
        if guess is None:
            d0 = self.d0
            if d0 is not None and self.model == "rational":
                d0 = np.concatenate([np.ravel(d0), np.zeros(8)])[:8]
            return _run(views, self.size, self.flags | tf, self.K0, d0)
        return _run(views, self.size, self.flags | tf | cv2.CALIB_USE_INTRINSIC_GUESS, guess[0], guess[1])

    def choose(self, views: Sequence[TargetView], terms: str | Sequence[str], fix: Sequence[str]) -> LensModel:
        known = model_terms(self.model)
        if not isinstance(terms, str) or terms != "auto":
            free = known if terms == "free" else tuple(terms)
            bad = [t for t in free if t not in known]
            if bad:
                more = " (k4 k5 k6 need model='rational')" if any(t in ALL_TERMS for t in bad) else ""
                raise ParameterError("terms", f"unknown term(s) {bad}; known: {' '.join(known)}{more}")
            free = tuple(t for t in known if t in free and t not in fix)
            user = f"; fixed by the user: {' '.join(fix)}" if fix else ""
            return LensModel(free, tuple(t for t in known if t not in free),
                             f"terms given: {' '.join(free) or 'no distortion'}{user}")

        def fit(free: tuple[str, ...]) -> tuple[float, int, dict[str, float], dict[str, float]]:
            rms, K, dist, std, _ = self.fit(views, free)
            values, sigmas = _params(K, dist, std)
            return rms, sum(len(v.image_points) for v in views), values, sigmas

        return choose_terms(fit, fix, self.model)


def _leave_one_out(adj: _Adjust, views: Sequence[TargetView], free: Sequence[str],
                   values: dict[str, float]) -> list[dict[str, float]]:
    """The parameters adjusted without each view in turn (none for fewer than 4 views)."""
    if len(views) < 4:
        return []
    full = _params_matrix(values, adj.model)
    out = []
    for i in range(len(views)):
        _, K, dist, std, _ = adj.fit([v for j, v in enumerate(views) if j != i], free, guess=full)
        out.append(_params(K, dist, std)[0])
    return out


#: terms held with a term one view decides (the hierarchy of :mod:`.calib_model`)
_WITH = {"k1": ("k1", "k2", "k3", "k4", "k5", "k6"), "k2": ("k2", "k3", "k4", "k5", "k6"), "k3": ("k3",),
         "p1": ("p1", "p2"), "p2": ("p1", "p2"), "k4": ("k4", "k5", "k6")}


@dataclass(frozen=True)
class _Settled:
    """The final adjustment: lens model, fit, the stability figure and the jackknife sigmas over the views."""

    lens: LensModel
    fit: tuple[float, Any, Any, Array]
    loo: tuple[float, str, str]
    jackknife: dict[str, float]


def _settle(adj: _Adjust, views: Sequence[TargetView], lens: LensModel, fit: tuple[float, Any, Any, Array],
            bound: float, chosen: bool) -> _Settled:
    """Leave-one-out refits: the stability figure, the jackknife sigmas, and a chosen term one view decides.

    When the terms were chosen by the data (``chosen``) and leaving one view out moves a parameter by more than
    ``bound`` (formal) sigmas, the chosen terms are tried from the top of the hierarchy (k3, p1 + p2, k2, k1):
    the first that, without that view, no longer lowers the AIC (:mod:`.calib_model`) is not asked for by the
    other views; it is held with the terms after it, the camera adjusted again and the check repeated.

    Terms the user asked for stay; the ``stability`` gate judges them.
    """
    rms, K, dist, std = fit
    while True:
        values, sig = _params(K, dist, std)
        loo_params = _leave_one_out(adj, views, lens.free, values)
        shift, name, at = loo_shift(values, sig, loo_params)
        lab = views[at].label if at >= 0 else ""
        jk = jackknife_sigmas(loo_params, [k for k, v in sig.items() if v > 0])
        settled = _Settled(lens, (rms, K, dist, std), (shift, name, lab), jk)
        if not chosen:
            return settled
        rest = [v for v in views if v.label != lab]
        found = _unsupported(adj, rest, lens.free, (K, dist)) if shift > bound else None
        if found is None:
            return settled
        drop, gain = found
        note = (f"; {'+'.join(drop)} then held: leaving view {lab} out moves {name} by {shift:.1f} sigma and "
                f"without it {'+'.join(drop)} lowers the AIC by {gain:.2f} only (one view decides it)")
        free = tuple(t for t in lens.free if t not in drop)
        lens = LensModel(free, tuple(t for t in model_terms(adj.model) if t not in free), lens.reason + note,
                         lens.steps)
        rms, K, dist, std, _ = adj.fit(views, free)


def _unsupported(adj: _Adjust, rest: Sequence[TargetView], free: Sequence[str],
                 full: tuple[Any, Any]) -> tuple[tuple[str, ...], float] | None:
    """The highest adjusted term (with those after it) that the views ``rest`` do not ask for, and its AIC gain.

    The adjustment with every term starts from OpenCV's own start and from ``full`` (K, dist of all the views);
    the better counts (a rational lens can stop far from its minimum from the first).
    """
    with_all = min(adj.fit(rest, free)[0], adj.fit(rest, free, guess=full)[0])
    n = 2 * sum(len(v.image_points) for v in rest)
    for head in ("k4", "k3", "p1", "k2", "k1"):
        if head not in free:
            continue
        drop = tuple(t for t in ALL_TERMS if t in _WITH[head] and t in free)
        without = adj.fit(rest, [t for t in free if t not in drop])[0]
        gain = float(n * np.log(max(without, 1e-12) ** 2 / max(with_all, 1e-12) ** 2))
        if gain <= 2.0 * len(drop):
            return drop, gain
    return None


#: a neighbouring lens model within this many units of quasi-AIC of the chosen one has "substantial support"
#: (Burnham and Anderson 2002, 2.6): its spread from the chosen one goes into the sigmas
SUPPORT_QAIC = 2.0


def _supported_sigmas(adj: _Adjust, views: Sequence[TargetView], lens: LensModel, rms: float,
                      values: Mapping[str, float], sig: dict[str, float], formal: Mapping[str, float],
                      fix: Sequence[str]) -> tuple[dict[str, float], LensModel]:
    """Sigmas of a data-chosen lens model that cover the choice itself (:mod:`.calib_model`, item 6).

    The neighbours of the chosen model are adjusted too: each group the hierarchy would try next freed
    (:func:`~.calib_model.held_candidates`; not one the AIC kept and a single view then decided), and each
    adjusted group it could hold again held (:func:`~.calib_model.droppable_groups`). A neighbour the views
    support about as well, within :data:`SUPPORT_QAIC` of the chosen model by the quasi-AIC
    ``N ln(SSR) / c + 2 q`` (``c``, the overdispersion of the corners, is the chosen model's median
    ``(sigma / formal sigma)^2``, at least 1: the corners of a view share their errors), could as well be the
    lens: every parameter's variance gains the shift to it, squared, and what it adds to the variance. A
    neighbour's sigmas are its formal ones widened as the chosen model's are.
    """
    n = 2 * sum(len(v.image_points) for v in views)
    K, dist = _params_matrix(dict(values), adj.model)
    kept_by_aic = {t for st in lens.steps if st.get("kept") for t in str(st["term"]).split("+")}
    widen = {k: sig[k] / formal[k] for k in sig if formal.get(k, 0.0) > 0}
    c = max(float(np.median([x**2 for x in widen.values()])) if widen else 1.0, 1.0)
    known = model_terms(adj.model)
    add = [g for g in held_candidates(lens, adj.model, fix) if not any(t in kept_by_aic for t in g)]
    var = {k: v**2 for k, v in sig.items()}
    said = []
    for group, more in [(g, True) for g in add] + [(g, False) for g in droppable_groups(lens, adj.model)]:
        free = (tuple(t for t in known if t in lens.free or t in group) if more
                else tuple(t for t in known if t in lens.free and t not in group))
        start = np.where([t in free for t in known], dist, 0.0)  # a held term is held at 0, not where it was
        r2, K2, d2, std2, _ = adj.fit(views, free, guess=(K, start))
        dq = n * np.log(max(r2, 1e-12) ** 2 / max(rms, 1e-12) ** 2) / c + 2 * (len(free) - len(lens.free))
        if dq > SUPPORT_QAIC:
            continue
        v2, s2 = _params(K2, d2, std2)
        for k in var:
            var[k] += max((s2.get(k, 0.0) * widen.get(k, 1.0)) ** 2 - sig[k] ** 2, 0.0) + (v2[k] - values[k]) ** 2
        said.append(f"{'+'.join(group)} {'freed' if more else 'held'} {dq:+.1f}")
    if not said:
        return sig, lens
    note = f"; sigmas widened to the lens models the views support as well (quasi-AIC, c {c:.1f}: {', '.join(said)})"
    return {k: float(np.sqrt(v)) for k, v in var.items()}, LensModel(lens.free, lens.fixed, lens.reason + note,
                                                                       lens.steps)


#: significant digits of a stated sigma: far more than a sigma is known to (about 20 % from a dozen views), few
#: enough that the last bits OpenCV's covariance inverse takes from the BLAS thread count do not reach the
#: orientation, which weights the intrinsics by these sigmas
SIGMA_DIGITS = 6


def _sig_digits(x: float) -> float:
    return float(f"{x:.{SIGMA_DIGITS}g}")


def _tilt(views: Sequence[TargetView]) -> float:
    return tilt_spread_deg(np.array([_board_normal(v) for v in views]))


def calibrate_camera(
    views: Iterable[TargetView],
    *,
    flags: int = 0,
    reject: bool = True,
    k_mad: float = 3.0,
    ratio: float = 2.0,
    min_views: int = 3,
    grid: tuple[int, int] = (6, 8),
    initial: CameraModel | None = None,
    terms: str | Sequence[str] = "auto",
    fix: Sequence[str] = (),
    model: str = "standard",
    bounds: GateBounds | None = None,
) -> CalibrationResult:
    """Calibrate one camera from target views (OpenCV ``calibrateCamera``).

    Parameters
    ----------
    views : iterable of TargetView
        All from images of one size. Object points off the plane z = 0 (a
        3-D target field) need ``initial``.
    flags : int
        Further OpenCV calibration flags, added to those holding the
        distortion terms not adjusted (e.g. ``CALIB_FIX_ASPECT_RATIO``).
    reject : bool
        Drop the flagged views and adjust again.
    k_mad, ratio : float
        A view is bad when its RMS exceeds both ``median + k_mad * 1.4826 MAD``
        of the per-view RMS and ``ratio`` times their median.
    min_views : int
        Fewest views to adjust at all (the ``views`` gate asks for more).
    grid : (rows, cols)
        Cells of the coverage map.
    initial : CameraModel, optional
        Starting intrinsics (OpenCV's ``CALIB_USE_INTRINSIC_GUESS``); required
        when the object points are not planar, optional for boards.
    terms : "auto", "free" or sequence of str
        Distortion terms adjusted: chosen by the data (:mod:`.calib_model`;
        a chosen term that one view decides is held again), all five
        (OpenCV's flags 0), or exactly those given.
    fix : sequence of str
        Terms held at 0 (or at ``initial``'s value) whatever ``terms`` says.
    model : {"standard", "rational"}
        The standard Brown-Conrady model, or OpenCV's rational model whose
        k4, k5, k6 are one more candidate of the choice (``terms="free"``:
        all eight terms adjusted).
    bounds : GateBounds, optional
        Bounds of the quality gates (default :class:`~.calib_gates.GateBounds`).

    Returns
    -------
    CalibrationResult
        With the lens model chosen and every gate's figure.

    Raises
    ------
    CalibrationError
        Too few views, views of different image sizes, a 3-D target without
        ``initial``, or ``initial`` of another image size.
    """
    held = check_terms(fix, model)
    vs = list(views)
    if len(vs) < min_views:
        raise CalibrationError(
            f"only {len(vs)} view(s) with the target detected; calibration needs at least {min_views} - record the "
            "target from more viewpoints, or check the pattern size (inner corners) and type"
        )
    sizes = {v.image_size for v in vs}
    if len(sizes) > 1:
        raise CalibrationError(f"views come from images of different sizes {sorted(sizes)}; calibrate each size apart")
    size = vs[0].image_size
    adj = _Adjust(size, *_start(vs, size, flags, initial), model=model)
    lens = adj.choose(vs, terms, held)
    rms0, K, dist, std, per_view = adj.fit(vs, lens.free)
    bad, thr = _flag_views(per_view, k_mad, ratio)
    per = {v.label: float(e) for v, e in zip(vs, per_view, strict=True)}
    rejected = [v.label for v, b in zip(vs, bad, strict=True) if b]
    for lab in rejected:
        log.warning("calibration view %s has RMS %.3f px > %.3f px: flagged", lab, per[lab], thr)
    used, rms = vs, rms0
    if reject and rejected and len(vs) - len(rejected) >= min_views:
        used = [v for v, b in zip(vs, bad, strict=True) if not b]
        lens = adj.choose(used, terms, held)
        rms, K, dist, std, _ = adj.fit(used, lens.free)
    b = bounds or GateBounds()
    chosen = isinstance(terms, str) and terms == "auto"
    st = _settle(adj, used, lens, (rms, K, dist, std), b.max_loo_shift, chosen)
    lens, (rms, K, dist, std), loo = st.lens, st.fit, st.loo
    formal = {k: _sig_digits(v) for k, v in _params(K, dist, std)[1].items() if v > 0}
    sig = {k: max(v, st.jackknife.get(k, 0.0)) for k, v in formal.items()}
    if chosen:
        sig, lens = _supported_sigmas(adj, used, lens, rms, _params(K, dist, std)[0], sig, formal, held)
    sig = {k: _sig_digits(v) for k, v in sig.items()}
    cam = CameraModel.from_opencv(K, dist, size, sigmas=sig)
    gates = check_gates(rms_px=rms, n_views=len(used), coverage=coverage_share(used, size, grid),
                        tilt_deg=_tilt(used), loo=loo, clamped=[v.label for v in used if v.window_clamped],
                        bounds=b)
    return CalibrationResult(cam, rms, per, rejected, list(used), rms0, thr, coverage_map(used, size, grid=grid),
                             lens=lens, gates=gates, formal_sigmas=formal)


def calibrate_from_frames(
    frames: Iterable[tuple[str, NDArray[Any]]],
    target: CalibrationTarget,
    *,
    max_views: int = 25,
    reject: bool = True,
    initial: CameraModel | None = None,
    what: str = "",
    hint: str = "check the pattern, its rows and columns (inner corners for a chessboard) and that the whole "
                "target is in view",
    terms: str | Sequence[str] = "auto",
    fix: Sequence[str] = (),
    model: str = "standard",
    bounds: GateBounds | None = None,
    refuse_poor: bool = False,
) -> CalibrationResult:
    """Calibrate a camera from its target images or video frames: detect, select, calibrate, check.

    Parameters
    ----------
    frames : iterable of (label, grey image)
        Consumed one at a time (e.g. :func:`trialproc.io.images.iter_media_frames`).
    target : CalibrationTarget
    max_views : int
        Views kept by :func:`select_views`.
    reject : bool
        Drop the views :func:`calibrate_camera` flags and adjust again.
    initial : CameraModel, optional
        Starting intrinsics (:func:`calibrate_camera`).
    what, hint : str
        Start and end of the message when no image shows the target (which camera, what to check).
    terms, fix, model, bounds
        As :func:`calibrate_camera`.
    refuse_poor : bool
        Raise :class:`CalibrationRefusedError` when a quality gate fails (``trialproc calibrate`` does, unless
        ``--accept-poor``); otherwise the failed gates are in the result.

    Returns
    -------
    CalibrationResult
        With :attr:`~CalibrationResult.n_images` the images searched,
        ``n_found`` those showing the target and ``refused`` the views refused.

    Raises
    ------
    CalibrationError
        The target is in no image, or in too few.
    CalibrationRefusedError
        A quality gate failed and ``refuse_poor`` is true (one line per gate).
    """
    if int(max_views) < 1:
        raise ParameterError("max_views", f"must be at least 1, got {max_views}")
    n, views, refused = 0, [], {}
    for label, img in frames:
        n += 1
        v, why = inspect_image(img, target, label=label)
        if v is not None and not why:
            views.append(v)
        elif v is not None:
            refused[label] = why
    if not views and not refused:
        raise CalibrationError(f"{what}no {target.describe()} found in any of {n} image(s); {hint}")
    if not views:
        first = next(iter(refused.items()))
        raise CalibrationError(f"{what}the {target.describe()} was found in {len(refused)} image(s) but every view "
                               f"was refused (e.g. {first[0]}: {first[1]})")
    res = calibrate_camera(select_views(views, max_views=max_views), reject=reject, initial=initial, terms=terms,
                           fix=fix, model=model, bounds=bounds)
    res = dataclasses.replace(res, n_images=n, refused=refused, n_found=len(views) + len(refused))
    if res.failed_gates and refuse_poor:
        raise CalibrationRefusedError(what, res.failed_gates, res)
    return res
