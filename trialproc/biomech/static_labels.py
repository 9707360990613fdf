"""Labelling a static capture: the 21-marker template of a standing subject fitted to triangulated points.

Part of the static-capture chain of :mod:`trialproc.biomech.static_capture`
(thesis 5.4.3, Table 5.5): the template (:func:`standing_template`) is
turned about ``up`` over the headings around the expected facing, each start
refined ICP-like (Hungarian assignment with a gate as the cost of "missing",
:func:`scipy.optimize.linear_sum_assignment`, then the closed-form similarity
of Umeyama 1991, IEEE TPAMI 13(4), restricted to a turn about ``up``: the
subject stands upright); the cheapest fit gives the labels. User fixes
(:func:`parse_label_fixes`) override the assignment and never bend the fit.
Pure computation: text and arrays in, arrays out.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from .._check import check_positive, check_shape
from ..errors import ParameterError, ProcessingError
from .segments import MARKERS, N_MARKERS, marker_name, marker_number

__all__ = ["STANDING_TEMPLATE_FRACTIONS", "LABEL_GATE_M", "LabelOptions", "LabelFixes", "LabelResult",
           "standing_template", "parse_label_fixes", "label_markers"]

Array = NDArray[np.float64]

#: marker positions of a standing subject as fractions of the body height H: x forward,
#: y to the subject's left, z up, origin on the floor midway between the ankles. Heights
#: after Drillis & Contini's segment proportions as drawn in Winter (2009) Fig. 4.1
#: (ankle 0.039 H, knee 0.285 H, hip 0.530 H, wrist 0.485 H, elbow 0.630 H, shoulder 0.818 H,
#: chin 0.870 H); widths from the same figure (hip width 0.191 H, shoulder width 0.259 H).
STANDING_TEMPLATE_FRACTIONS: Array = np.array([
    [0.000, -0.052, 0.039], [0.000, 0.052, 0.039],      # 1, 2 lateral malleoli
    [0.004, -0.058, 0.285], [0.004, 0.058, 0.285],      # 3, 4 lateral femoral condyles
    [0.000, -0.096, 0.530], [0.000, 0.096, 0.530],      # 5, 6 greater trochanters
    [0.012, -0.128, 0.485], [-0.012, -0.138, 0.630],    # 7, 8 right ulnar styloid, lateral epicondyle
    [0.000, -0.125, 0.818],                             # 9 right glenohumeral joint
    [0.012, 0.128, 0.485], [-0.012, 0.138, 0.630],      # 10, 11 left wrist, elbow
    [0.000, 0.125, 0.818],                              # 12 left shoulder
    [0.000, -0.043, 0.910], [0.000, 0.043, 0.910],      # 13, 14 ear canals
    [0.035, -0.082, 0.585], [0.035, 0.082, 0.585],      # 15, 16 iliac crests (front)
    [0.065, -0.060, 0.665], [0.065, 0.060, 0.665],      # 17, 18 lower rib margin
    [0.075, -0.050, 0.725], [0.075, 0.050, 0.725],      # 19, 20 xiphoid level
    [-0.050, 0.000, 0.825],                             # 21 C7
])

#: :func:`label_markers`' default gate: largest distance of a point from its template marker, m
LABEL_GATE_M = 0.06


@dataclass(frozen=True)
class LabelOptions:
    """Options of :func:`label_markers` (the pipeline's defaults are the ``static_com`` stage's parameters)."""

    gate_m: float
    heading_step_deg: float
    heading_range_deg: float
    n_iter: int
    max_rms_m: float


_FACING_RAD = {"forward": 0.0, "port": np.pi / 2, "aft": np.pi, "starboard": -np.pi / 2}


def standing_template(height_m: float) -> Array:
    """The 21 markers of a standing subject of this height, shape (21, 3), m, body frame.

    Body frame: x forward (where the subject faces), y to the subject's left,
    z up, origin on the floor midway between the ankles; row ``k`` is marker
    ``k + 1`` of thesis Table 5.5 (:data:`STANDING_TEMPLATE_FRACTIONS` x H).
    """
    h = check_positive("height_m", height_m)
    if not 0.5 <= h <= 2.5:
        raise ParameterError("height_m", f"must be a body height in metres (0.5-2.5), got {h}")
    out: Array = STANDING_TEMPLATE_FRACTIONS * h
    return out


@dataclass(frozen=True)
class LabelFixes:
    """Labels the user imposes on the first frame of a static capture.

    Attributes
    ----------
    by_point : Mapping[int, int | None]
        Marker number -> index of the triangulated point (first frame) that is
        that marker, or ``None`` for "this marker is not in the capture".
    by_position : tuple of (ndarray (3,), int)
        Ship-frame position (m) -> marker number: the point nearest to it
        (within ``tolerance_m``) is that marker.
    tolerance_m : float
        Search radius of the position fixes.
    """

    by_point: Mapping[int, int | None] = field(default_factory=dict)
    by_position: tuple[tuple[Array, int], ...] = ()
    tolerance_m: float = 0.05

    def resolve(self, points_3d: Array) -> dict[int, int | None]:
        """Marker number -> point index (or ``None``) for these points; position fixes looked up."""
        out = dict(self.by_point)
        n = points_3d.shape[0]
        for m, p in out.items():
            if p is not None and not 0 <= p < n:
                raise ParameterError("label fixes", f"marker {m} ({marker_name(m)}) is fixed to point {p}, but the "
                                     f"frame has points 0-{n - 1}")
        for xyz, m in self.by_position:
            d = np.linalg.norm(points_3d - xyz, axis=1) if n else np.array([np.inf])
            j = int(np.nanargmin(np.where(np.isfinite(d), d, np.inf)))
            if not d[j] <= self.tolerance_m:
                raise ProcessingError(f"label fix {list(np.round(xyz, 4))} -> {marker_name(m)}: no point within "
                                      f"{self.tolerance_m:g} m (nearest {float(d[j]):.3f} m)")
            out[m] = j
        taken = [p for p in out.values() if p is not None]
        if len(taken) != len(set(taken)):
            raise ParameterError("label fixes", "give one point two different markers")
        return out


def parse_label_fixes(text: str, *, source: str = "label fixes", tolerance_m: float = 0.05) -> LabelFixes:
    """Parse the text of a label-fix CSV.

    Two forms, one per row, after a header naming the columns:
    ``marker,point`` (marker number or name; the index of the triangulated
    point in the first frame, or ``-``/empty for "absent") and
    ``x,y,z,marker`` (ship-frame metres of a point that is that marker).
    ``#`` starts a comment line.

    Parameters
    ----------
    text : str
        The CSV text (the caller reads the file).
    source : str
        Name used in error messages (the file name).
    tolerance_m : float
        Radius within which a position fix finds its point.

    Raises
    ------
    ParameterError
        A bad header, marker or number; the message names the line.
    """
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ParameterError(source, "is empty; expected a header 'marker,point' or 'x,y,z,marker'")
    head = [h.strip().lower() for h in next(csv.reader([lines[0][1]]))]
    point_form, pos_form = {"marker", "point"} <= set(head), {"x", "y", "z", "marker"} <= set(head)
    if not (point_form or pos_form):
        raise ParameterError(source, f"line {lines[0][0]}: header must be 'marker,point' or 'x,y,z,marker', "
                             f"got {','.join(head)}")
    by_point: dict[int, int | None] = {}
    by_pos: list[tuple[Array, int]] = []
    for no, ln in lines[1:]:
        row = dict(zip(head, (v.strip() for v in next(csv.reader(io.StringIO(ln)))), strict=False))
        try:
            m = marker_number(row.get("marker", ""))
            if point_form:
                p = row.get("point", "")
                by_point[m] = None if p in ("", "-", "none") else int(p)
            else:
                by_pos.append((np.array([float(row[a]) for a in "xyz"]), m))
        except ParameterError as err:
            raise ParameterError(source, f"line {no}: {err.why}") from err
        except (ValueError, KeyError) as err:
            raise ParameterError(source, f"line {no}: cannot read {ln.strip()!r} ({err})") from err
    return LabelFixes(by_point, tuple(by_pos), tolerance_m)


@dataclass(frozen=True)
class LabelResult:
    """Output of :func:`label_markers`.

    Attributes
    ----------
    labels : ndarray of int, shape (n_points,)
        Marker number (1-21) of each input point, 0 when it is none of them.
    markers : ndarray, shape (21, 3)
        The labelled positions (input frame, m), NaN for a missing marker.
    residual_m : ndarray, shape (21,)
        Distance of each labelled marker to the fitted template, m.
    R_frame_from_body : ndarray, shape (3, 3)
        Rotation of the fitted template (body frame -> input frame).
    t_m : ndarray, shape (3,)
    scale : float
        ``markers ~ scale * R @ template + t``.
    heading_rad : float
        Angle of the body x axis about ``up`` from the first horizontal axis.
    rms_m : float
        RMS of ``residual_m`` over the labelled markers.
    """

    labels: NDArray[np.intp]
    markers: Array
    residual_m: Array
    R_frame_from_body: Array
    t_m: Array
    scale: float
    heading_rad: float
    rms_m: float

    @property
    def missing(self) -> tuple[str, ...]:
        """Names of the markers with no point."""
        return tuple(MARKERS[k] for k in range(N_MARKERS) if np.isnan(self.markers[k, 0]))


def _horizontal_basis(up: Array) -> tuple[Array, Array]:
    e1 = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = e1 - up * (e1 @ up)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(up, e1)


def _fit_upright(src: Array, dst: Array, up: Array) -> tuple[Array, Array, float]:
    """Similarity ``dst ~ s R src + t`` with ``R`` a turn about ``up`` (the subject stands upright).

    The least-squares turn angle and scale in closed form: Umeyama (1991,
    eqs. 40-42) restricted to rotations about one axis (a 2D Procrustes
    problem on the horizontal components).
    """
    e1, e2 = _horizontal_basis(up)
    B = np.column_stack([e1, e2, up])
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, (dst - md) @ B  # template in the body frame; points in (e1, e2, up)
    th = float(np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    c, sn = np.cos(th), np.sin(th)
    Rz = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    s = float(np.sum(b * (a @ Rz.T)) / max(float(np.sum(a**2)), 1e-300))
    R = B @ Rz
    return R, md - s * R @ ms, s


def _assign(model: Array, pts: Array, gate: float, fixed: Mapping[int, int | None]) -> dict[int, int]:
    """Template row -> point index: Hungarian on squared distances, a gate as the cost of 'missing'."""
    rows = [k for k in range(N_MARKERS) if k + 1 not in fixed]
    cols = [j for j in range(len(pts)) if j not in {p for p in fixed.values() if p is not None}]
    out = {m - 1: p for m, p in fixed.items() if p is not None}
    if rows and cols:
        d2 = np.sum((model[rows][:, None, :] - pts[cols][None, :, :]) ** 2, axis=2)
        cost = np.hstack([d2, np.full((len(rows), len(rows)), gate**2)])
        r, c = linear_sum_assignment(cost)
        out.update({rows[i]: cols[j] for i, j in zip(r, c, strict=True) if j < len(cols) and d2[i, j] < gate**2})
    return out


def _fit_from(heading: float, T: Array, pts: Array, up: Array, gate: float,
              fixed: Mapping[int, int | None], n_iter: int) -> tuple[float, dict[int, int], Array, Array, float]:
    e1, e2 = _horizontal_basis(up)
    f = np.cos(heading) * e1 + np.sin(heading) * e2
    R, s = np.column_stack([f, np.cross(up, f), up]), 1.0
    t = np.median(pts, axis=0) - np.median(T @ R.T, axis=0)
    pairs: dict[int, int] = {}
    for it in range(n_iter):
        g = max(gate, 0.3 * 0.6**it)
        pairs = _assign(s * T @ R.T + t, pts, g, fixed)
        if len(pairs) < 4:
            break
        k = np.array(sorted(i for i in pairs if i + 1 not in fixed))  # a fixed label never bends the fit
        if k.size < 4:
            break
        R, t, s = _fit_upright(T[k], pts[[pairs[i] for i in k]], up)
        if not 0.9 < s < 1.1:  # the template has the subject's height: allow 10 % of build
            s = float(np.clip(s, 0.9, 1.1))
            t = pts[[pairs[i] for i in k]].mean(axis=0) - s * R @ T[k].mean(axis=0)
    model = s * T @ R.T + t
    d2 = {k: float(np.sum((model[k] - pts[p]) ** 2)) for k, p in pairs.items() if k + 1 not in fixed}
    cost = sum(min(v, gate**2) for v in d2.values()) + (N_MARKERS - len(pairs)) * gate**2
    return cost, pairs, R, t, s


def label_markers(
    points_3d: Any,
    template: Any,
    /,
    *,
    up: Any = (0.0, 0.0, 1.0),
    facing: Any = "port",
    fixes: LabelFixes | None = None,
    gate_m: float = LABEL_GATE_M,
    heading_step_deg: float = 15.0,
    heading_range_deg: float = 100.0,
    n_iter: int = 12,
    max_rms_m: float = 0.05,
) -> LabelResult:
    """Label triangulated points with the 21 markers by fitting the standing template.

    Parameters
    ----------
    points_3d : array_like, shape (n_points, 3)
        Triangulated marker positions (ship frame, m); NaN rows are ignored.
    template : array_like, shape (21, 3)
        Marker positions in the body frame (x forward, y left, z up), m,
        e.g. :func:`standing_template` of the subject's height.
    up : sequence of 3 floats
        Upward direction (the deck normal) in the frame of ``points_3d``.
    facing : {"port", "starboard", "forward", "aft"} or sequence of 3 floats
        Expected facing; the heading search is centred here (ties go to the
        heading nearest to it).
    fixes : LabelFixes, optional
        Labels imposed by the user.
    gate_m : float
        Largest distance of a point from its template marker.
    heading_step_deg : float
        Step of the heading search.
    heading_range_deg : float
        The search covers ``facing`` +- this angle (180 for every heading). A
        subject seen from one side only (a line of lateral markers) fits its
        mirror image as well as itself; the expected facing decides.
    n_iter : int
        Assignment / similarity rounds per heading.
    max_rms_m : float
        Largest acceptable RMS distance to the fitted template.

    Returns
    -------
    LabelResult

    Raises
    ------
    ParameterError
        Bad shapes or options.
    ProcessingError
        Fewer than 4 points, or no heading fits the template.
    """
    pts_all = check_shape("points_3d", points_3d, (None, 3))
    T = check_shape("template", template, (N_MARKERS, 3))
    u = check_shape("up", up, (3,))
    if not np.isfinite(u).all() or np.linalg.norm(u) < 1e-12:
        raise ParameterError("up", "must be a finite non-zero vector")
    u = u / np.linalg.norm(u)
    heading0 = _heading_of(facing, u)
    good = np.flatnonzero(np.isfinite(pts_all).all(axis=1))
    if good.size < 4:
        raise ProcessingError(f"labelling needs at least 4 triangulated markers, got {good.size}")
    pts = pts_all[good]
    where = {int(g): i for i, g in enumerate(good)}
    fixed_all = (fixes or LabelFixes()).resolve(pts_all)
    fixed = {m: (None if p is None else where.get(p)) for m, p in fixed_all.items()}
    step = check_positive("heading_step_deg", heading_step_deg)
    span = min(check_positive("heading_range_deg", heading_range_deg), 180.0)
    steps = np.deg2rad(np.concatenate([[0.0], np.arange(step, span + 1e-9, step), -np.arange(step, span + 1e-9, step)]))
    steps = np.unique(np.round(np.angle(np.exp(1j * steps)), 12))
    fits = [_fit_from(heading0 + d, T, pts, u, gate_m, fixed, n_iter) for d in steps]
    best = min(range(len(fits)), key=lambda i: fits[i][0] + 1e-12 * abs(steps[i]))
    cost, pairs, R, t, s = fits[best]
    labels = np.zeros(pts_all.shape[0], dtype=np.intp)
    markers = np.full((N_MARKERS, 3), np.nan)
    resid = np.full(N_MARKERS, np.nan)
    model = s * T @ R.T + t
    for k, p in pairs.items():
        labels[good[p]] = k + 1
        markers[k] = pts[p]
        resid[k] = float(np.linalg.norm(pts[p] - model[k]))
    free = [k for k in pairs if k + 1 not in fixed]
    rms = float(np.sqrt(np.mean(resid[free] ** 2))) if free else float("inf")
    if len(pairs) < 4 or not rms <= max_rms_m:
        raise ProcessingError(f"the 21-marker template does not fit the {pts.shape[0]} points (best RMS "
                              f"{rms:.3f} m with {len(pairs)} markers, limit {max_rms_m:g} m); check the subject "
                              "height, the up direction, or give label fixes")
    e1, e2 = _horizontal_basis(u)
    heading = float(np.arctan2(R[:, 0] @ e2, R[:, 0] @ e1))
    return LabelResult(labels, markers, resid, R, t, s, heading, rms)


def _heading_of(facing: Any, up: Array) -> float:
    if isinstance(facing, str):
        if facing not in _FACING_RAD:
            raise ParameterError("facing", f"must be one of {sorted(_FACING_RAD)} or a 3-vector, got {facing!r}")
        v = np.array([np.cos(_FACING_RAD[facing]), np.sin(_FACING_RAD[facing]), 0.0])
    else:
        v = check_shape("facing", facing, (3,))
    e1, e2 = _horizontal_basis(up)
    if np.hypot(v @ e1, v @ e2) < 1e-9:
        raise ParameterError("facing", "must not be parallel to up")
    return float(np.arctan2(v @ e2, v @ e1))
