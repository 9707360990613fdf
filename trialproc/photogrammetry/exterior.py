"""Exterior orientation of a trial's cameras from their LED tracks, with the camera clocks refined on the way.

:func:`orient_from_tracks` is the orientation of a whole trial (thesis 5.C):
the LED tracks are brought to common instants (the reference camera's
fields, :func:`~trialproc.photogrammetry.timing.common_instants`); the
reference points (fixed LEDs measured in the ship frame) are found where
their LED is lit and still (:func:`named_points`); the tie points are spread
over the reference camera's picture (:func:`spread_points`); an initial
relative orientation, scaled by the known distances, is moved onto the ship
frame by a similarity fit to the reference points; then all poses and
points are bundle-adjusted with the known distances and reference points as
weighted observations. The bundle residuals refine the camera clocks
(:func:`~trialproc.photogrammetry.timing.refine_time_offsets`) and the
adjustment is repeated on the corrected instants until the correction
settles. Every camera's view of the switch then ties the cameras to the IMU
clock together (:func:`~trialproc.photogrammetry.timing.tie_to_switch`),
and the cameras are tested for a move or vibration during the trial.

:func:`led_points` triangulates every LED instant seen by two or more cameras.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._check import check_positive
from ..errors import CalibrationError, ParameterError
from ..rigid import fit_similarity
from ..types import Stream
from .bundle import POSE_PARAMETERS, BundleResult, KnownDistance, bundle_adjust
from .camera import CameraModel, CameraPose, describe_model
from .point_sigma import pose_covariance, timing_covariance
from .relative import initial_orientation
from .stability import CameraStability, detect_camera_motion
from .timing import ClockShift, SwitchTie, common_instants, refine_time_offsets, tie_to_switch
from .triangulate import triangulate

__all__ = ["ReferencePointLike", "KnownDistanceLike", "DatumStrength", "datum_strength", "DATUM_WARN_RAD",
           "NamedPoints", "OrientOptions", "Round", "ExteriorResult",
           "LedPoints", "named_points", "spread_points", "orient_from_tracks", "led_points"]

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


class ReferencePointLike(Protocol):
    """A fixed LED measured in the ship frame (the manifest's ``[orientation].reference_points`` entries)."""

    @property
    def name(self) -> str: ...
    @property
    def position_m(self) -> Sequence[float]: ...
    @property
    def sigma_m(self) -> float: ...
    @property
    def t_s(self) -> float: ...


class KnownDistanceLike(Protocol):
    """A measured distance between two named reference points (``[orientation].known_distances``)."""

    @property
    def between(self) -> tuple[str, str]: ...
    @property
    def m(self) -> float: ...
    @property
    def sigma_m(self) -> float: ...


@dataclass(frozen=True)
class NamedPoints:
    """Outcome of :func:`named_points`.

    Attributes
    ----------
    uv : ndarray, shape (n_cams, n_named, 2)
        One observation per reference point and camera, px (NaN where not seen).
    names : tuple of str
    near : ndarray of bool, shape (n,)
        Instants close to a reference point's (not to be used as tie points).
    """

    uv: Array
    names: tuple[str, ...]
    near: NDArray[np.bool_]


def named_points(t: ArrayLike, uv: ArrayLike, reference_points: Sequence[ReferencePointLike], *,
                 half_s: float = 0.12, exclude_s: float = 0.6) -> NamedPoints:
    """One observation per reference point: the median image position while its LED is lit and still.

    Parameters
    ----------
    t : array_like, shape (n,)
        Instants of ``uv`` (trial clock), s.
    uv : array_like, shape (n_cams, n, 2)
        LED image positions, px, NaN where not seen.
    reference_points : sequence
        Each with ``name`` and ``t_s`` (an instant when its LED is lit and still).
    half_s : float
        The median is taken over ``t_s +- half_s``; the reference camera must see the LED three times there.
    exclude_s : float
        Instants within this of a ``t_s`` are flagged in :attr:`NamedPoints.near`.

    Raises
    ------
    CalibrationError
        A reference point's LED is not seen around its ``t_s``.
    """
    ts = np.asarray(t, dtype=np.float64)
    obs = np.asarray(uv, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[1] != ts.size or obs.shape[2] != 2:
        raise ParameterError("uv", f"must have shape (n_cams, n={ts.size}, 2), got {obs.shape}")
    found, names, near = [], [], np.zeros(ts.size, bool)
    for rp in reference_points:
        sel = np.abs(ts - rp.t_s) <= half_s
        if sel.sum() < 3:
            raise CalibrationError(f"reference point {rp.name!r}: no LED seen within {half_s} s of t_s = {rp.t_s} s "
                                   "in the reference camera; check [orientation].reference_points t_s")
        found.append(np.nanmedian(obs[:, sel, :], axis=1))
        names.append(rp.name)
        near |= np.abs(ts - rp.t_s) <= exclude_s
    points = np.stack(found, axis=1) if found else np.zeros((obs.shape[0], 0, 2))
    return NamedPoints(points, tuple(names), near)


def spread_points(uv_ref: ArrayLike, candidates: ArrayLike, n_max: int, *, width: int, height: int,
                  grid: tuple[int, int] = (16, 9)) -> NDArray[np.intp]:
    """At most ``n_max`` tie points, spread over the reference image (an even share per occupied cell).

    A long trial holds minutes of the subject's LED swaying on a small arc
    and seconds of the wand sweeping the volume; taking every k-th instant
    would orient the cameras on a nearly flat cluster. Capping each cell of
    a grid over the picture keeps the geometry the wand gives: every cell
    keeps up to the largest common quota that holds the total within
    ``n_max``, evenly spaced in time within the cell.

    Parameters
    ----------
    uv_ref : array_like, shape (n, 2)
        The reference camera's LED positions, px.
    candidates : array_like of int, shape (k,)
        Indices into ``uv_ref`` that may be tie points, increasing.
    n_max : int
    width, height : int
        The reference image's size, px.
    grid : (columns, rows)

    Returns
    -------
    ndarray of int
        The chosen candidates, sorted.
    """
    cand = np.asarray(candidates, dtype=np.intp)
    if int(n_max) < 1:
        raise ParameterError("n_max", f"must be at least 1, got {n_max}")
    if cand.size <= n_max:
        return cand
    uv = np.asarray(uv_ref, dtype=np.float64)
    cx = np.clip((uv[cand, 0] / width * grid[0]).astype(int), 0, grid[0] - 1)
    cy = np.clip((uv[cand, 1] / height * grid[1]).astype(int), 0, grid[1] - 1)
    cell = np.where(np.isfinite(uv[cand, 0]), cy * grid[0] + cx, -1)
    cells, counts = np.unique(cell, return_counts=True)
    # the largest per-cell quota that keeps the total within n_max
    quota = 1
    while quota < counts.max() and np.minimum(counts, quota + 1).sum() <= n_max:
        quota += 1
    keep = [cand[cell == c][np.linspace(0, n - 1, min(n, quota)).astype(int)]
            for c, n in zip(cells, counts, strict=True)]
    out: NDArray[np.intp] = np.sort(np.concatenate(keep))
    return out


@dataclass(frozen=True)
class OrientOptions:
    """Options of :func:`orient_from_tracks` (the pipeline's defaults are the ``orientation`` stage's parameters).

    Attributes
    ----------
    clock_iterations : int
        Bundle adjustment and clock refinement rounds at most.
    max_points : int
        Tie points at most (:func:`spread_points`).
    sigma_px : float
        A priori image measurement sigma, px.
    min_shift_px : float
        A camera is flagged as moved from this image shift on, px.
    refine_intrinsics : bool
        Adjust the intrinsics with the poses, each term the interior
        calibration gave a sigma (in every camera) held to that value by a
        weighted prior: the poses' covariance then carries the interior
        calibration's uncertainty (a bundle on fixed intrinsics would leave it
        out and understate the poses' sigmas).
    """

    clock_iterations: int
    max_points: int
    sigma_px: float
    min_shift_px: float
    refine_intrinsics: bool = True

    def __post_init__(self) -> None:
        if self.clock_iterations < 1:
            raise ParameterError("clock_iterations", f"must be at least 1, got {self.clock_iterations}")
        if self.max_points < 1:
            raise ParameterError("max_points", f"must be at least 1, got {self.max_points}")
        check_positive("sigma_px", self.sigma_px)
        check_positive("min_shift_px", self.min_shift_px, strict=False)


@dataclass(frozen=True)
class Round:
    """One round of bundle adjustment and clock refinement."""

    iteration: int
    rms_px: float
    n_outliers: int
    step_s: float


@dataclass(frozen=True)
class ExteriorResult:
    """Outcome of :func:`orient_from_tracks`.

    Attributes
    ----------
    camera_ids : tuple of str
        Camera order of the bundle; the first is the reference camera.
    bundle : BundleResult
        The last adjustment: the reference points first, then the tie points.
    reference_names : tuple of str
    reference_residual_m : dict name -> float
        Distance of each adjusted reference point from its measured position, m.
    t_s : ndarray, shape (n_tie,)
        Trial instants of the tie points, s.
    uv : ndarray, shape (n_cams, n_tie, 2)
        Their observations, px.
    shifts : dict camera id -> ClockShift
        Clock corrections after the refinement rounds and the switch tie.
    switch : SwitchTie
    rounds : tuple of Round
    stability : list of CameraStability
    min_shift_px : float
    median_point_sigma_m : float
        Median length of the tie points' sigma vectors, m.
    datum : DatumStrength or None
        How well the reference points found fix the frame's rotation.
    """

    camera_ids: tuple[str, ...]
    bundle: BundleResult
    reference_names: tuple[str, ...]
    reference_residual_m: dict[str, float]
    t_s: Array
    uv: Array
    shifts: dict[str, ClockShift]
    switch: SwitchTie
    rounds: tuple[Round, ...]
    stability: list[CameraStability] = field(default_factory=list)
    min_shift_px: float = 0.0
    median_point_sigma_m: float = float("nan")
    datum: DatumStrength | None = None

    def __post_init__(self) -> None:
        if set(self.shifts) != set(self.camera_ids):
            raise ParameterError("shifts", f"need one per camera {list(self.camera_ids)}, got {list(self.shifts)}")

    @property
    def models(self) -> list[CameraModel]:
        """Intrinsics after adjustment, camera order."""
        return list(self.bundle.models)

    @property
    def poses(self) -> list[CameraPose]:
        """Adjusted poses, ship frame, camera order."""
        return list(self.bundle.poses)

    @property
    def residuals_px(self) -> Array:
        """Bundle residuals of the tie points, shape (n_cams, n_tie, 2), px."""
        out: Array = self.bundle.residuals_px[:, len(self.reference_names):, :]
        return out

    def summary(self, shifts: Mapping[str, ClockShift] | None = None) -> dict[str, Any]:
        """Key figures for people; ``shifts`` are the final clock corrections (default :attr:`shifts`)."""
        res = self.bundle
        stab = {st.camera: {"moved": bool(st.moved), "min_shift_px": self.min_shift_px,
                            "vibrating": bool(st.vibrating), "change_s": float(st.change_time_s),
                            "shift_px": [float(v) for v in st.shift_px], "statistic": float(st.statistic),
                            "threshold": float(st.threshold), "timing_px": float(st.timing_px)}
                for st in self.stability}
        final = self.shifts if shifts is None else shifts
        return {
            "switch_tie": self.switch.summary(),
            "clock_refinement": {
                "shifts": {k: {"offset_ms": 1e3 * v.offset_s, "rate_ppm": 1e6 * v.rate, "t_ref_s": v.t_ref_s}
                           for k, v in final.items()},
                "iterations": [{"iteration": r.iteration, "rms_px": r.rms_px, "n_outliers": r.n_outliers,
                                "step_ms": 1e3 * r.step_s} for r in self.rounds]},
            "sigma0_px": float(res.sigma0), "reprojection_rms_px": float(res.reprojection_rms_px),
            "n_points": int(res.points.shape[0]), "n_outliers": int(res.n_outliers), "n_iter": int(res.n_iter),
            "reference_points": {n: {"residual_m": v} for n, v in self.reference_residual_m.items()},
            "median_point_sigma_m": self.median_point_sigma_m,
            "any_camera_moved": any(v["moved"] for v in stab.values()), "stability": stab,
            "intrinsics": {cid: describe_model(mod) for cid, mod in zip(self.camera_ids, res.models, strict=True)},
            "datum": None if self.datum is None else self.datum.summary(),
        }


#: a datum whose weakest rotation is known to worse than this (rad, 0.2 deg) is warned about: with an exact
#: datum the video lean angle gamma is within 0.1 deg of the truth on average (tests/test_end_to_end.py)
DATUM_WARN_RAD = float(np.radians(0.2))


@dataclass(frozen=True)
class DatumStrength:
    """How well the reference points fix the ship frame's rotation (:func:`datum_strength`).

    Attributes
    ----------
    rotation_sigma_rad : float
        Sigma of the frame's rotation about its weakest axis, from the points' stated sigmas alone, rad.
    axis : ndarray, shape (3,)
        That axis (unit vector, ship frame).
    lever_m : float
        The points' RMS distance from that axis (through their weighted centroid), m.
    """

    rotation_sigma_rad: float
    axis: Array
    lever_m: float

    def summary(self) -> dict[str, Any]:
        """For ``summary.json``."""
        return {"rotation_sigma_deg": float(np.degrees(self.rotation_sigma_rad)),
                "weak_axis": [float(v) for v in self.axis], "lever_m": self.lever_m,
                "warn_deg": float(np.degrees(DATUM_WARN_RAD))}


def datum_strength(positions_m: ArrayLike, sigmas_m: ArrayLike) -> DatumStrength:
    """The rotation of the frame that the reference points determine least, and its sigma.

    A small rotation ``theta`` about a unit axis ``u`` through the centroid moves point ``p`` by
    ``theta u x p``; with independent isotropic sigmas ``s_i`` the information on ``theta`` is ``u^T M u``
    with ``M = sum (|p_i|^2 I - p_i p_i^T) / s_i^2``, the points' weighted inertia tensor. Its smallest
    eigenvalue gives the weakest axis and ``sigma = 1 / sqrt(lambda_min)``. Points nearly on a line fix the
    rotation about that line only through their small distances from it: 3 mm on points 10 cm off the line
    leaves about 2 deg.
    """
    P = np.asarray(positions_m, dtype=np.float64).reshape(-1, 3)
    w = 1.0 / np.asarray(sigmas_m, dtype=np.float64).reshape(-1) ** 2
    if P.shape[0] != w.size or P.shape[0] < 2:
        raise ParameterError("positions_m", f"need two or more points with one sigma each, got {P.shape[0]} and "
                             f"{w.size}")
    p = P - (w[:, None] * P).sum(axis=0) / w.sum()
    M = sum(wi * (float(pi @ pi) * np.eye(3) - np.outer(pi, pi)) for wi, pi in zip(w, p, strict=True))
    lam, vec = np.linalg.eigh(M)
    u = vec[:, 0]
    lever = float(np.sqrt(np.mean(np.sum(np.cross(p, u) ** 2, axis=1))))
    sig = float(1.0 / np.sqrt(lam[0])) if lam[0] > 0 else float("inf")
    return DatumStrength(sig, u, lever)


def _known(distances: Sequence[KnownDistanceLike], names: Sequence[str]) -> list[KnownDistance]:
    """The known distances between reference points that were found, by point index."""
    index = {n: i for i, n in enumerate(names)}
    return [KnownDistance(index[d.between[0]], index[d.between[1]], d.m, d.sigma_m) for d in distances
            if d.between[0] in index and d.between[1] in index]


def _initial(pts: Array, models: list[CameraModel], dists: list[KnownDistance], ref_xyz: Array
             ) -> tuple[list[CameraPose], Array]:
    """Relative orientation scaled by the known distances, moved onto the ship frame by the reference points."""
    poses0, X0 = initial_orientation(pts, models, CameraPose(np.eye(3), np.zeros(3)), known_distances=dists)
    s, R, c0 = fit_similarity(X0[: len(ref_xyz)], ref_xyz)
    poses = [CameraPose(R @ p.R_ship_from_camera, s * R @ p.position_m + c0) for p in poses0]
    return poses, np.where(np.isfinite(X0), (s * (R @ X0.T)).T + c0, 0.0)


def _check_inputs(tracks: Mapping[str, Stream], models: Mapping[str, CameraModel],
                  reference_points: Sequence[ReferencePointLike]) -> None:
    if len(tracks) < 2:
        raise ParameterError("tracks", f"need the LED tracks of two cameras or more, got {len(tracks)}")
    missing = [c for c in tracks if c not in models]
    if missing:
        raise ParameterError("models", f"no camera model for {', '.join(missing)}")
    if len(reference_points) < 3:
        raise CalibrationError("[orientation].reference_points: need three or more fixed LEDs measured in the ship "
                               f"frame (the datum); got {len(reference_points)}")


def orient_from_tracks(tracks: Mapping[str, Stream], models: Mapping[str, CameraModel],
                       reference_points: Sequence[ReferencePointLike], known_distances: Sequence[KnownDistanceLike],
                       *, options: OrientOptions, switch_t_s: ArrayLike = ()) -> ExteriorResult:
    """Bundle-adjusted camera poses in the ship frame, with the camera clocks refined and camera stability.

    Parameters
    ----------
    tracks : mapping camera id -> Stream
        LED tracks on the trial clock, in camera order (the first is the
        reference camera); see :mod:`trialproc.photogrammetry.timing`.
    models : mapping camera id -> CameraModel
        Interior orientation of every camera.
    reference_points : sequence
        Three or more fixed LEDs: ``name``, ``position_m`` (ship frame),
        ``sigma_m``, ``t_s`` (an instant when the LED is lit and still).
    known_distances : sequence
        ``between`` (two reference point names), ``m``, ``sigma_m``.
    options : OrientOptions
    switch_t_s : array_like
        The switch hits on the IMU clock mapped to the trial clock, s (empty: no switch tie).

    Returns
    -------
    ExteriorResult

    Raises
    ------
    CalibrationError
        Fewer than three reference points, one not seen, or an orientation that fails.
    """
    _check_inputs(tracks, models, reference_points)
    ids = list(tracks)
    mlist = [models[c] for c in ids]
    shifts = {c: ClockShift() for c in ids}
    ref_xyz = np.array([rp.position_m for rp in reference_points], dtype=np.float64)
    refs = {i: (np.asarray(rp.position_m, dtype=np.float64), rp.sigma_m) for i, rp in enumerate(reference_points)}
    rounds: list[Round] = []
    res: BundleResult | None = None
    for it in range(options.clock_iterations):
        t, uv = common_instants(tracks, ids[0], shifts=shifts)
        named = named_points(t, uv, reference_points)
        seen = np.isfinite(uv[..., 0]).sum(0) >= 2
        tie = spread_points(uv[0], np.flatnonzero(seen & ~named.near), options.max_points,
                            width=mlist[0].width, height=mlist[0].height)
        pts = np.concatenate([named.uv, uv[:, tie, :]], axis=1)
        dists = _known(known_distances, named.names)
        if res is None:
            poses0, X0 = _initial(pts, mlist, dists, ref_xyz)
        else:
            poses0, X0 = res.poses, np.nan_to_num(triangulate(pts, mlist, res.poses).points)
        res = bundle_adjust(pts, mlist, poses0, X0, known_distances=dists, reference_points=refs, fix_camera=None,
                            sigma_px=options.sigma_px,
                            refine_intrinsics=_with_priors(mlist) if options.refine_intrinsics else ())
        new = refine_time_offsets(tracks, ids, t[tie], res.residuals_px[:, len(named.names):, :], shifts)
        moved = max(abs(float(new[k].apply(new[k].t_ref_s)) - float(shifts[k].apply(new[k].t_ref_s))) for k in ids)
        rounds.append(Round(it, float(res.reprojection_rms_px), int(res.n_outliers), moved))
        shifts = new
        if moved < 1e-4:
            break
    if res is None:  # not reached: OrientOptions holds clock_iterations >= 1
        raise ParameterError("clock_iterations", "must be at least 1")
    shifts, switch = tie_to_switch(tracks, shifts, switch_t_s)
    # LED tracks are correlated in time, so a step of a few hundredths of a pixel over thousands of points
    # is "significant"; a camera is flagged as moved from min_shift_px (effect size) on
    stab = detect_camera_motion(uv[:, tie, :], res.models, res.poses, t[tie], camera_ids=ids,
                                min_shift_px=options.min_shift_px)
    tri = triangulate(uv[:, tie, :], res.models, res.poses)
    used = [rp for rp in reference_points if rp.name in named.names]
    datum = datum_strength([rp.position_m for rp in used], [rp.sigma_m for rp in used]) if len(used) >= 2 else None
    if datum is not None and datum.rotation_sigma_rad > DATUM_WARN_RAD:
        ax = ", ".join(f"{v:+.2f}" for v in datum.axis)
        log.warning("the reference points fix the ship frame's rotation about the axis (%s) to %.2f deg only (their "
                    "sigmas over a lever of %.3f m): every camera pose and lean angle may be turned that much; "
                    "measure a fixed LED farther from that axis", ax, np.degrees(datum.rotation_sigma_rad),
                    datum.lever_m)
    return ExteriorResult(
        tuple(ids), res, named.names,
        {n: float(np.linalg.norm(res.points[i] - ref_xyz[i])) for i, n in enumerate(named.names)},
        t[tie], uv[:, tie, :], shifts, switch, tuple(rounds), stab, options.min_shift_px,
        float(np.nanmedian(np.linalg.norm(tri.sigmas, axis=1))), datum)


@dataclass(frozen=True)
class LedPoints:
    """Outcome of :func:`led_points`.

    Attributes
    ----------
    stream : Stream
        Frame ``"ship"``, at the reference camera's corrected field instants;
        columns ``x``, ``y``, ``z``, ``sigma_x``, ``sigma_y``, ``sigma_z``
        (m) and ``n_cameras``.
    """

    stream: Stream

    @property
    def n_points(self) -> int:
        """Instants triangulated."""
        return int(self.stream.data.shape[0])

    @property
    def median_sigma_m(self) -> float:
        """Median length of the points' sigma vectors, m (NaN without points)."""
        sig = self.stream.data[["sigma_x", "sigma_y", "sigma_z"]].to_numpy(dtype=np.float64)
        return float(np.nanmedian(np.linalg.norm(sig, axis=1))) if sig.size else float("nan")


def _with_priors(models: Sequence[CameraModel]) -> tuple[str, ...]:
    """The intrinsic terms every camera's interior calibration gave a sigma (the priors of a refinement)."""
    from .camera import INTRINSIC_NAMES

    return tuple(n for n in INTRINSIC_NAMES if all(float(m.sigmas.get(n, 0.0)) > 0 for m in models))


def led_points(tracks: Mapping[str, Stream], models: Sequence[CameraModel], poses: Sequence[CameraPose],
               shifts: Mapping[str, ClockShift], *, sigma_px: float = 1.0, source: str = "triangulate",
               pose_cov: ArrayLike | None = None, cov_parameters: Sequence[str] = POSE_PARAMETERS,
               clock_sigma_s: Mapping[str, float] | None = None) -> LedPoints:
    """Every LED instant seen by two or more cameras, in the ship frame.

    Parameters
    ----------
    tracks : mapping camera id -> Stream
        LED tracks on the trial clock, in the order of ``models`` and ``poses``; the first is the reference camera.
    models, poses : sequences, one per camera
    shifts : mapping camera id -> ClockShift
        The clock refinement (:func:`orient_from_tracks`).
    sigma_px : float
        Standard deviation of an image coordinate, px (the point covariances).
    source : str
        The stream's source.
    pose_cov : array_like, shape (k n_cams, k n_cams), optional
        The cameras' joint covariance, per camera the ``k`` ``cov_parameters``
        (``orientation.json``'s ``camera_covariance``, or its
        ``pose_covariance``): its share of each point's covariance
        (:func:`~trialproc.photogrammetry.point_sigma.pose_covariance`).
    cov_parameters : sequence of str
        The pose's x, y, z, rx, ry, rz, then any intrinsics (default the pose alone).
    clock_sigma_s : mapping camera id -> s, optional
        Each camera's clock sigma on the trial clock (``sync.json``): a moving
        LED's share (:func:`~trialproc.photogrammetry.point_sigma.timing_covariance`).
        Without either, the covariance is the image noise's alone.

    Returns
    -------
    LedPoints
    """
    ids = list(tracks)
    if not ids or len(models) != len(ids) or len(poses) != len(ids):
        raise ParameterError("models, poses", f"need one per track ({len(ids)}), got {len(models)} and {len(poses)}")
    t, uv = common_instants(tracks, ids[0], shifts=shifts)
    keep = np.isfinite(uv[..., 0]).sum(0) >= 2
    tri = triangulate(uv[:, keep, :], models, poses, sigma_px=sigma_px)
    X, cov = tri.points, tri.covariances.copy()
    if pose_cov is not None:
        cov += pose_covariance(uv[:, keep, :], models, poses, pose_cov, sigma_px=sigma_px, parameters=cov_parameters)
    if clock_sigma_s is not None:
        seen = np.isfinite(uv[:, keep, 0])
        st2 = np.array([float(clock_sigma_s.get(c, 0.0)) ** 2 for c in ids])[:, None] * seen
        cov += timing_covariance(t[keep], X, np.sqrt(st2.sum(0) / np.maximum(seen.sum(0), 1)))
    sig = np.sqrt(np.einsum("pii->pi", cov))
    cols = {"x": X[:, 0], "y": X[:, 1], "z": X[:, 2], "sigma_x": sig[:, 0], "sigma_y": sig[:, 1],
            "sigma_z": sig[:, 2], "n_cameras": np.isfinite(uv[:, keep, 0]).sum(0).astype(float)}
    units = {k: "m" for k in cols} | {"n_cameras": "count"}
    return LedPoints(Stream.from_arrays(t[keep], cols, units, frame="ship", source=source))
