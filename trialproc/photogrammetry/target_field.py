"""Calibration from a test field of circular targets at known coordinates (planar or 3-D).

The thesis calibrated its camcorders from a test field in PhotoModeler
(5.3.2 b). Here a field is a list of targets ``id, x, y, z`` (m) with,
optionally, each target's diameter (:class:`TargetField`,
:func:`trialproc.io.target_field.read_target_field`); its pictures give
:class:`~trialproc.photogrammetry.calibrate.TargetView` s that go into the
same adjustment as the boards (:func:`~trialproc.photogrammetry.calibrate.calibrate_camera`).

Detection (:func:`detect_circular_targets`)
    Bright discs on a dark ground (retro-reflective targets under a flash) or
    dark on bright: an adaptive threshold (a block of about 1/8 of the image),
    external contours kept when round (``4 pi A / P^2 >= 0.6``), convex and of
    a plausible area; the centre is the grey-value centroid of the disc above
    the local background (the median of a ring around it), which is
    sub-pixel and unbiased for a blurred, anti-aliased disc.

Eccentricity (:func:`eccentricity_px`)
    The centre of a tilted disc's image (an ellipse) is not the image of the
    disc's centre; the difference grows with (radius / distance)^2 (up to
    0.03 px for a 20 mm target at 1 m seen by a 530 px lens) and always
    points the same way in a view, so it biases the principal distance by
    several sigma when left in. :func:`calibrate_target_field` therefore
    adjusts twice: the first camera and each view's pose (``solvePnP``) give
    every disc's offset (the centre of the conic its rim projects to, through
    the lens's distortion), the offsets are removed from the measured centres
    and the camera is adjusted again. The discs are taken to face the field's
    z axis (the plane's normal for a planar field).

Matching by the layout (:func:`match_targets`)
    A field has *reference targets*: those at least 1.5 times the median
    diameter, at places that make the layout asymmetric (no symmetry of the
    field maps the references onto themselves). In a picture the references
    are the discs whose area is at least the diameter ratio times the median
    area of their nearest neighbours. Every assignment of the references seen
    to the field's references (``n!`` of them, n <= 7) gives a projective
    camera: a homography for a planar field (4 or more references), a
    direct linear transform (DLT) for a 3-D field (6 or more references, not
    coplanar). Each is scored by how many of *all* targets it predicts
    within a third of the target spacing of a disc; the best one is refined
    on all its matches, and each remaining target is predicted again with
    the offset (mostly lens distortion) of its matched neighbours.

Start (:func:`initial_camera`)
    OpenCV starts a planar target alone; a 3-D field starts from the median
    of the interior orientations decomposed (RQ) from each view's DLT.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_option, check_shape
from ..errors import CalibrationError, ParameterError
from .calibrate import CalibrationRefusedError, CalibrationResult, TargetView, calibrate_camera, select_views
from .camera import CameraModel

__all__ = [
    "TargetField",
    "Blobs",
    "REFERENCE_RATIO",
    "detect_circular_targets",
    "match_targets",
    "detect_target_field",
    "initial_camera",
    "eccentricity_px",
    "calibrate_target_field",
]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]
#: a target at least this many times the median diameter is a reference target
REFERENCE_RATIO = 1.5
#: most reference targets (their n! assignments are all tried)
MAX_REFERENCES = 7
POLARITIES = ("auto", "bright", "dark")


@dataclass(frozen=True)
class TargetField:
    """Targets at known coordinates.

    Attributes
    ----------
    ids : tuple of str
    points_m : ndarray, shape (n, 3)
        Target centres, field frame, m.
    diameters_m : ndarray, shape (n,)
        Target diameters, m (all equal when not given: then there are no references).
    source : str
        Where the field comes from (a file name), for messages.
    """

    ids: tuple[str, ...]
    points_m: Array
    diameters_m: Array
    source: str = ""
    references: tuple[int, ...] = field(init=False)
    planar: bool = field(init=False)

    def __post_init__(self) -> None:
        P = check_shape("points_m", self.points_m, (None, 3))
        d = check_shape("diameters_m", self.diameters_m, (P.shape[0],))
        if len(self.ids) != P.shape[0]:
            raise ParameterError("ids", f"needs one id per point ({P.shape[0]}), got {len(self.ids)}")
        if P.shape[0] < 6:
            raise ParameterError("points_m", f"a target field needs at least 6 targets, got {P.shape[0]}")
        if len(set(self.ids)) != len(self.ids):
            dup = next(i for i in self.ids if self.ids.count(i) > 1)
            raise ParameterError("ids", f"target id {dup!r} is given twice")
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(d)) and np.all(d > 0)):
            raise ParameterError("diameters_m", "coordinates must be finite and diameters positive")
        object.__setattr__(self, "points_m", P.copy())
        object.__setattr__(self, "diameters_m", d.copy())
        object.__setattr__(self, "references", tuple(np.flatnonzero(d >= REFERENCE_RATIO * np.median(d)).tolist()))
        centred = P - P.mean(axis=0)
        sv = np.linalg.svd(centred, compute_uv=False)
        object.__setattr__(self, "planar", bool(sv[2] <= 1e-6 * max(float(sv[0]), 1e-12)))

    @property
    def reference_ratio(self) -> float:
        """Median reference diameter / median diameter of the others (1 without references)."""
        if not self.references:
            return 1.0
        ref = np.zeros(len(self.ids), bool)
        ref[list(self.references)] = True
        return float(np.median(self.diameters_m[ref]) / np.median(self.diameters_m[~ref]))

    def plane_points(self) -> Array:
        """A planar field's points in its own plane, shape (n, 3) with z = 0 (what OpenCV starts from alone)."""
        c = self.points_m.mean(axis=0)
        _, _, Vt = np.linalg.svd(self.points_m - c)
        if np.linalg.det(Vt) < 0:
            Vt[2] *= -1
        out: Array = (self.points_m - c) @ Vt.T
        out[:, 2] = 0.0
        return out

    def check_matchable(self) -> None:
        """Raise :class:`~trialproc.errors.ParameterError` unless the references can identify the targets."""
        need = 4 if self.planar else 6
        n = len(self.references)
        if not need <= n <= MAX_REFERENCES:
            kind = "a planar field" if self.planar else "a 3-D field"
            where = "" if self.planar else ", not all in one plane"
            raise ParameterError(
                f"target field {self.source}".strip(),
                f"{kind} needs {need} to {MAX_REFERENCES} reference targets (a diameter at least "
                f"{REFERENCE_RATIO:g} times the median, in the 'diameter_m' column){where}; it has {n}")
        if not self.planar:
            R = self.points_m[list(self.references)]
            sv = np.linalg.svd(R - R.mean(axis=0), compute_uv=False)
            if sv[2] <= 1e-3 * sv[0]:
                raise ParameterError(f"target field {self.source}".strip(),
                                     "the reference targets of a 3-D field must not all lie in one plane")


@dataclass(frozen=True)
class Blobs:
    """Circular targets found in one picture.

    Attributes
    ----------
    centres : ndarray, shape (m, 2)
        Sub-pixel centres, px.
    areas : ndarray, shape (m,)
        Areas of the thresholded discs, px^2.
    """

    centres: Array
    areas: Array


def detect_circular_targets(image: NDArray[Any], *, polarity: str = "bright", min_area_px: float = 8.0,
                            max_area_share: float = 0.02, min_roundness: float = 0.6) -> Blobs:
    """Find round targets and their sub-pixel centres (module notes).

    Parameters
    ----------
    image : ndarray, shape (height, width), uint8
    polarity : {"bright", "dark"}
        Bright discs on a dark ground, or dark discs on a bright one.
    min_area_px : float
        Smallest disc area, px^2.
    max_area_share : float
        Largest disc area as a share of the image area.
    min_roundness : float
        Smallest ``4 pi area / perimeter^2`` (1 for a circle).

    Returns
    -------
    Blobs
    """
    import cv2

    check_option("polarity", polarity, ("bright", "dark"))
    img = np.asarray(image)
    if img.ndim != 2:
        raise ParameterError("image", f"must be a grey image (height, width), got shape {img.shape}")
    work = img.astype(np.uint8) if polarity == "bright" else (255 - img.astype(np.uint8))
    block = max(15, (min(work.shape) // 8) | 1)
    mask = cv2.adaptiveThreshold(work, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, block, -12)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    max_area = max_area_share * work.size
    centres, areas = [], []
    for c in contours:
        area = float(cv2.contourArea(c))
        per = float(cv2.arcLength(c, True))
        if not min_area_px <= area <= max_area or per <= 0 or 4 * np.pi * area / per**2 < min_roundness:
            continue
        hull = float(cv2.contourArea(cv2.convexHull(c)))
        if hull <= 0 or area / hull < 0.9:
            continue
        centre = _centroid(work, c)
        if centre is not None:
            centres.append(centre)
            areas.append(area)
    return Blobs(np.array(centres, dtype=np.float64).reshape(-1, 2), np.array(areas, dtype=np.float64))


def _centroid(work: NDArray[np.uint8], contour: Any) -> Array | None:
    """Grey-value centroid above the local background of the disc ``contour`` outlines."""
    import cv2

    x, y, w, h = cv2.boundingRect(contour)
    pad = max(3, int(0.5 * max(w, h)))
    r0, c0 = max(y - pad, 0), max(x - pad, 0)
    r1, c1 = min(y + h + pad, work.shape[0]), min(x + w + pad, work.shape[1])
    win = work[r0:r1, c0:c1].astype(np.float64)
    disc = np.zeros(win.shape, np.uint8)
    cv2.drawContours(disc, [contour - np.array([c0, r0])], -1, 255, -1)
    grown = cv2.dilate(disc, np.ones((5, 5), np.uint8), iterations=1) > 0
    ring = ~cv2.dilate(grown.astype(np.uint8), np.ones((5, 5), np.uint8), iterations=1).astype(bool)
    if not ring.any():
        return None
    wgt = np.where(grown, np.clip(win - float(np.median(win[ring])), 0.0, None), 0.0)
    s = float(wgt.sum())
    if s <= 0:
        return None
    rr, cc = np.mgrid[r0:r1, c0:c1]
    return np.array([float((wgt * cc).sum()) / s, float((wgt * rr).sum()) / s])


def _nearest(tree: Any, points: Array) -> tuple[Array, NDArray[np.int64]]:
    d, i = tree.query(points, k=1)
    return np.asarray(d, dtype=np.float64), np.asarray(i, dtype=np.int64)


def _image_references(blobs: Blobs, n_ref: int, ratio: float) -> NDArray[np.int64] | None:
    """The ``n_ref`` blobs that stand out by area from their neighbours, or None."""
    from scipy.spatial import cKDTree

    m = len(blobs.areas)
    if m < n_ref + 2:
        return None
    k = min(7, m)
    _, nb = cKDTree(blobs.centres).query(blobs.centres, k=k)
    local = blobs.areas / np.median(blobs.areas[nb[:, 1:]], axis=1)
    cand = np.flatnonzero(local >= ratio)
    if len(cand) < n_ref:
        return None
    return np.asarray(cand[np.argsort(-local[cand])[:n_ref]], dtype=np.int64)


def _conditioner(p: Array) -> Array:
    """Similarity that moves points to their centroid and scales their mean distance to sqrt(dim)."""
    c = p.mean(axis=0)
    scale = np.sqrt(p.shape[1]) / max(float(np.mean(np.linalg.norm(p - c, axis=1))), 1e-12)
    T = np.eye(p.shape[1] + 1)
    T[:-1, :-1] *= scale
    T[:-1, -1] = -scale * c
    return T


class _Projector:
    """A homography (planar field, plane coordinates) or a DLT camera (3-D field) fitted to correspondences."""

    def __init__(self, obj: Array, planar: bool) -> None:
        self.obj = obj
        self.planar = planar

    def fit(self, idx: NDArray[np.int64], uv: Array) -> Array | None:
        """Least-squares homography / DLT, shape (3, 3) or (3, 4); None with too few points."""
        M = self.fit_many(idx, uv[None])
        return None if M is None else M[0]

    def fit_many(self, idx: NDArray[np.int64], uv: Array) -> Array | None:
        """One fit per row of ``uv`` (shape (k, len(idx), 2)), all on the same points taken in other orders.

        Normalised coordinates (Hartley's conditioning); the image conditioner
        is that of the first row, which serves every order of the same points.
        """
        X = self.obj[idx][:, :2] if self.planar else self.obj[idx]
        if len(X) < (4 if self.planar else 6):
            return None
        Tx, Tu = _conditioner(X), _conditioner(uv[0])
        Xn = np.column_stack([X, np.ones(len(X))]) @ Tx.T
        un = np.concatenate([uv, np.ones(uv.shape[:2] + (1,))], axis=2) @ Tu.T
        Xb = np.broadcast_to(Xn, un.shape[:2] + Xn.shape[1:])
        zero = np.zeros_like(Xb)
        A = np.concatenate([np.concatenate([Xb, zero, -un[..., :1] * Xb], axis=2),
                            np.concatenate([zero, Xb, -un[..., 1:2] * Xb], axis=2)], axis=1)
        Mn = np.linalg.svd(A)[2][:, -1].reshape(len(uv), 3, Xn.shape[1])
        out: Array = np.asarray(np.linalg.solve(Tu, Mn @ Tx), dtype=np.float64)
        return out

    def project(self, M: Array) -> tuple[Array, Array]:
        """Predicted pixels of every target, shape (..., n, 2), and projective depth ``w`` (its sign: front/back).

        ``M`` has shape (3, k) or (m, 3, k) for m cameras at once.
        """
        Xh = np.column_stack([self.obj[:, :2] if self.planar else self.obj, np.ones(len(self.obj))])
        p = Xh @ np.swapaxes(M, -1, -2)
        w = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return p[..., :2] / w[..., None], w


def _assign(pred: Array, front: NDArray[np.bool_], tree: Any, tol: float) -> dict[int, int]:
    """Mutually nearest target -> blob pairs within ``tol`` px."""
    ok = front & np.all(np.isfinite(pred), axis=1)
    if not ok.any():
        return {}
    ti = np.flatnonzero(ok)
    d, bi = _nearest(tree, pred[ti])
    best: dict[int, tuple[float, int]] = {}
    for t, dist, b in zip(ti.tolist(), d.tolist(), bi.tolist(), strict=True):
        if dist <= tol and (b not in best or dist < best[b][0]):
            best[b] = (dist, t)
    return {t: b for b, (_, t) in best.items()}


def _refine(proj: _Projector, blobs: Blobs, tree: Any, M: Array, tol: float) -> dict[int, int]:
    """Refit on all matches, then predict the rest corrected by their matched neighbours' offsets."""
    pairs: dict[int, int] = {}
    for _ in range(3):
        pred, w = proj.project(M)
        front = w * np.sign(np.median(w)) > 0
        pairs = _assign(pred, front, tree, tol)
        if len(pairs) < 6:
            return pairs
        ti = np.array(sorted(pairs), dtype=np.int64)
        M2 = proj.fit(ti, blobs.centres[[pairs[t] for t in ti]])
        if M2 is None:
            return pairs
        M = M2
    pred, w = proj.project(M)
    ti = np.array(sorted(pairs), dtype=np.int64)
    off = blobs.centres[[pairs[t] for t in ti]] - pred[ti]
    from scipy.spatial import cKDTree

    _, nb = cKDTree(pred[ti]).query(np.nan_to_num(pred), k=min(4, len(ti)))
    corrected = pred + off[nb].reshape(len(pred), -1, 2).mean(axis=1)
    return _assign(corrected, w * np.sign(np.median(w)) > 0, tree, tol)


def match_targets(blobs: Blobs, target_field: TargetField) -> dict[int, int]:
    """Identify the discs of one picture with the field's targets by the layout (module notes).

    Parameters
    ----------
    blobs : Blobs
        From :func:`detect_circular_targets`.
    target_field : TargetField

    Returns
    -------
    dict
        Target index -> blob index; empty when the references are not all seen
        or no assignment predicts at least 6 targets.
    """
    from scipy.spatial import cKDTree

    target_field.check_matchable()
    refs = np.array(target_field.references, dtype=np.int64)
    img_refs = _image_references(blobs, len(refs), target_field.reference_ratio)
    if img_refs is None:
        return {}
    tree = cKDTree(blobs.centres)
    spacing = float(np.median(tree.query(blobs.centres, k=2)[0][:, 1]))
    tol = spacing / 3.0
    proj = _Projector(target_field.plane_points() if target_field.planar else target_field.points_m,
                      target_field.planar)
    perms = np.array(list(itertools.permutations(img_refs.tolist())), dtype=np.int64)
    seen = blobs.centres[perms]  # (n_perm, n_ref, 2): every assignment of the references seen
    Ms = proj.fit_many(refs, seen)
    best: tuple[int, Array | None] = (0, None)
    if Ms is None:
        return {}
    pred, w = proj.project(Ms)
    close = np.all(np.abs(pred[:, refs] - seen) < tol, axis=(1, 2))
    for k in np.flatnonzero(close):
        n = len(_assign(pred[k], w[k] * np.sign(np.median(w[k])) > 0, tree, tol))
        if n > best[0]:
            best = (n, Ms[k])
    if best[1] is None or best[0] < 6:
        return {}
    pairs = _refine(proj, blobs, tree, best[1], tol)
    return pairs if len(pairs) >= 6 else {}


def detect_target_field(image: NDArray[Any], target_field: TargetField, *, polarity: str = "auto",
                        label: str = "") -> TargetView | None:
    """The field's targets found and identified in one picture, as a view for the adjustment.

    Parameters
    ----------
    image : ndarray, shape (height, width), uint8
    target_field : TargetField
    polarity : {"auto", "bright", "dark"}
        ``"auto"`` tries both and keeps the one that identifies more targets.
    label : str

    Returns
    -------
    TargetView or None
        Object points in the field frame (in the field's plane, z = 0, for a
        planar field); None when fewer than 6 targets are identified.
    """
    import cv2

    check_option("polarity", polarity, POLARITIES)
    img = np.asarray(image)
    best: tuple[dict[int, int], Blobs | None] = ({}, None)
    for pol in (("bright", "dark") if polarity == "auto" else (polarity,)):
        blobs = detect_circular_targets(img, polarity=pol)
        pairs = match_targets(blobs, target_field) if len(blobs.areas) >= 6 else {}
        if len(pairs) > len(best[0]):
            best = (pairs, blobs)
    pairs, found = best
    if found is None:
        return None
    ti = np.array(sorted(pairs), dtype=np.int64)
    obj = target_field.plane_points() if target_field.planar else target_field.points_m
    pts = found.centres[[pairs[t] for t in ti]]
    x0, y0 = np.floor(pts.min(axis=0)).astype(int)
    x1, y1 = np.ceil(pts.max(axis=0)).astype(int)
    roi = img[max(y0, 0): y1 + 1, max(x0, 0): x1 + 1]
    sharp = float(cv2.Laplacian(roi, cv2.CV_64F).var()) if roi.size else 0.0
    return TargetView(label, pts, obj[ti].copy(), sharp, (int(img.shape[1]), int(img.shape[0])))


def _dlt_interior(view: TargetView) -> Array | None:
    """``(fx, fy, cx, cy)`` of the RQ-decomposed DLT of one 3-D view, or None."""
    proj = _Projector(view.object_points, False)
    P = proj.fit(np.arange(len(view.object_points), dtype=np.int64), view.image_points)
    if P is None:
        return None
    Q, R = np.linalg.qr(np.flipud(P[:, :3]).T)
    K = np.flipud(np.fliplr(R.T))
    K = K @ np.diag(np.sign(np.diag(K)))
    K = K / K[2, 2]
    vals = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
    return vals if np.all(np.isfinite(vals)) and vals[0] > 0 and vals[1] > 0 else None


def initial_camera(views: Sequence[TargetView], image_size: tuple[int, int]) -> CameraModel | None:
    """Starting intrinsics for a 3-D field: the median DLT interior orientation (None for planar views).

    Parameters
    ----------
    views : sequence of TargetView
    image_size : (width, height)

    Returns
    -------
    CameraModel or None
        No distortion; None when every view is planar (OpenCV starts those alone).

    Raises
    ------
    CalibrationError
        No view gives a usable DLT.
    """
    from .calibrate import is_planar

    if all(is_planar(v) for v in views):
        return None
    est = [k for k in (_dlt_interior(v) for v in views if len(v.object_points) >= 6) if k is not None]
    if not est:
        raise CalibrationError("no view of the 3-D target field gives a start for the adjustment (DLT); the views "
                               "need 6 or more identified targets off one plane")
    fx, fy, cx, cy = np.median(np.array(est), axis=0)
    return CameraModel(int(image_size[0]), int(image_size[1]), float(fx), float(fy), float(cx), float(cy))


def eccentricity_px(model: CameraModel, R: Array, t: Array, points: Array, diameters: Array) -> Array:
    """Offset of each disc's image centre from the image of its centre, px, shape (n, 2).

    Parameters
    ----------
    model : CameraModel
    R, t : ndarray
        ``R_camera_from_field`` (3, 3) and the field origin in the camera frame (3,), m.
    points : ndarray, shape (n, 3)
        Disc centres, field frame, m; each disc lies in the field's x-y directions.
    diameters : ndarray, shape (n,)
        m.

    Returns
    -------
    ndarray, shape (n, 2)
        To subtract from a measured centre to get the image of the disc's centre.
    """
    from .camera import project_with_jacobians

    ang = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    ring = np.outer(np.cos(ang), R[:, 0]) + np.outer(np.sin(ang), R[:, 1])
    out = np.zeros((len(points), 2))
    for k, (X, d) in enumerate(zip(points, diameters, strict=True)):
        C = R @ X + t
        rim = C + 0.5 * d * ring
        x, y = rim[:, 0] / rim[:, 2], rim[:, 1] / rim[:, 2]
        conic = np.linalg.svd(np.column_stack([x * x, x * y, y * y, x, y, np.ones_like(x)]))[2][-1]
        a, b, c, dx, dy, _ = conic
        centre = np.linalg.solve([[2 * a, b], [b, 2 * c]], [-dx, -dy])
        rays = np.array([[centre[0], centre[1], 1.0], [C[0] / C[2], C[1] / C[2], 1.0]])
        uv, _, _ = project_with_jacobians(rays, model.params)
        out[k] = uv[0] - uv[1]
    return out


def _without_eccentricity(views: Sequence[TargetView], model: CameraModel, field_: TargetField) -> list[TargetView]:
    """The views with each disc's eccentricity (from ``model`` and the view's pose) removed."""
    import cv2

    obj_all = field_.plane_points() if field_.planar else field_.points_m
    out = []
    for v in views:
        idx = [int(np.flatnonzero(np.all(obj_all == X, axis=1))[0]) for X in v.object_points]
        ok, rvec, tvec = cv2.solvePnP(v.object_points, v.image_points, model.K, model.dist, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            out.append(v)
            continue
        ok, rvec, tvec = cv2.solvePnP(v.object_points, v.image_points, model.K, model.dist, rvec, tvec, True,
                                      flags=cv2.SOLVEPNP_ITERATIVE)
        R = np.asarray(cv2.Rodrigues(rvec)[0], dtype=np.float64)
        off = eccentricity_px(model, R, np.asarray(tvec, dtype=np.float64).ravel(), v.object_points,
                              field_.diameters_m[idx])
        out.append(dataclasses.replace(v, image_points=v.image_points - off))
    return out


def _spread(views: list[TargetView], max_views: int, planar: bool) -> list[TargetView]:
    if planar:
        return select_views(views, max_views=max_views)
    if len(views) <= max_views:
        return views
    keep = np.unique(np.linspace(0, len(views) - 1, max_views).round().astype(int))
    return [views[i] for i in keep]


def calibrate_target_field(
    frames: Iterable[tuple[str, NDArray[Any]]],
    target_field: TargetField,
    *,
    polarity: str = "auto",
    max_views: int = 25,
    reject: bool = True,
    what: str = "",
    refuse_poor: bool = False,
    **adjust: Any,
) -> CalibrationResult:
    """Calibrate a camera from pictures of a target field: detect, identify, start, adjust.

    Parameters
    ----------
    frames : iterable of (label, grey image)
        Consumed one at a time (e.g. :func:`trialproc.io.images.iter_media_frames`).
    target_field : TargetField
    polarity : {"auto", "bright", "dark"}
    max_views : int
        Views kept: :func:`~trialproc.photogrammetry.calibrate.select_views` for a planar field, evenly
        spaced for a 3-D one.
    reject : bool
    what : str
        Start of the message when no picture shows the field (which camera).
    refuse_poor : bool
        Raise :class:`~trialproc.photogrammetry.calibrate.CalibrationRefusedError` when a quality gate fails
        (as :func:`~trialproc.photogrammetry.calibrate.calibrate_from_frames`).
    **adjust
        Passed to :func:`~trialproc.photogrammetry.calibrate.calibrate_camera` (``terms``, ``fix``, ...).

    Returns
    -------
    CalibrationResult
        Of the second adjustment, on the centres without their eccentricity (module notes); ``n_images`` the
        pictures searched.

    Raises
    ------
    CalibrationError
        The field is identified in no picture, or in too few.
    CalibrationRefusedError
        A quality gate failed and ``refuse_poor`` is true.
    """
    if int(max_views) < 1:
        raise ParameterError("max_views", f"must be at least 1, got {max_views}")
    target_field.check_matchable()
    n, views = 0, []
    for label, img in frames:
        n += 1
        v = detect_target_field(img, target_field, polarity=polarity, label=label)
        if v is not None:
            views.append(v)
    if not views:
        raise CalibrationError(
            f"{what}the target field {target_field.source} was identified in none of {n} image(s); its "
            f"{len(target_field.references)} reference targets must all be in view and stand out by size")
    chosen = _spread(views, int(max_views), target_field.planar)
    start = initial_camera(chosen, chosen[0].image_size)
    first = calibrate_camera(chosen, reject=reject, initial=start, **adjust)
    res = calibrate_camera(_without_eccentricity(chosen, first.model, target_field), reject=reject, initial=start,
                           **adjust)
    res = dataclasses.replace(res, n_images=n, n_found=len(views))
    if res.failed_gates and refuse_poor:
        raise CalibrationRefusedError(what, res.failed_gates, res)
    return res
