"""Synthetic calibration media with known intrinsics: a chessboard or a circular-target field in front of a camera.

Every picture is rendered through the camera's own model (Brown-Conrady
distortion included): each pixel is cut into ``supersample x supersample``
sub-pixels, each sub-pixel's ray is found by undistorting its position
(OpenCV ``undistortPoints`` iterated to 1e-12, computed once per camera) and intersected
with the target's plane (the chessboard) or with each target's disc. The grey
value is the mean over the sub-pixels (a box-filtered, anti-aliased picture),
then Gaussian sensor noise is added. The truth is therefore exact: a corner or
a disc centre is where :func:`trialproc.photogrammetry.camera.project` puts it.

An interlaced camcorder exposes its two fields ``field_dt_s`` apart (20 ms at
50i, thesis 5.3.2 b): :func:`interlaced_frames` renders each field at its own
instant with the target's pose at that instant and weaves them, so a target
that moves between the fields gives the combed frames real calibration videos
show; a target held still gives frames whose fields agree.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._check import check_option, check_positive
from ..errors import ParameterError
from ..photogrammetry.camera import CameraModel, project_with_jacobians, rotation_from_rvec

__all__ = [
    "TargetMotion",
    "CalibrationRenderer",
    "target_motions",
    "interlaced_frames",
    "chessboard_points",
    "chessboard_outline",
    "make_target_field",
]

Array = NDArray[np.float64]
#: renders the target at a pose ``(R_camera_from_target, t_camera)`` as a float picture
RenderFn = Callable[[Array, Array], Array]


@dataclass(frozen=True)
class TargetMotion:
    """A target's pose as a function of time: constant linear and angular velocity about its pose at ``t = 0``.

    Attributes
    ----------
    rvec : ndarray, shape (3,)
        Rotation vector of ``R_camera_from_target`` at ``t = 0``, rad.
    tvec : ndarray, shape (3,)
        Target origin in the camera frame at ``t = 0``, m.
    velocity_mps : ndarray, shape (3,)
        Velocity of the target origin in the camera frame, m/s.
    omega_rps : ndarray, shape (3,)
        Angular velocity in the camera frame, rad/s.
    """

    rvec: Array
    tvec: Array
    velocity_mps: Array
    omega_rps: Array

    @property
    def moving(self) -> bool:
        """Whether the target moves at all."""
        return bool(np.any(self.velocity_mps != 0.0) or np.any(self.omega_rps != 0.0))

    def at(self, t: float) -> tuple[Array, Array]:
        """``(R_camera_from_target, t_camera)`` at time ``t`` (s)."""
        R = rotation_from_rvec(self.omega_rps * t) @ rotation_from_rvec(self.rvec)
        return R, self.tvec + self.velocity_mps * t


def chessboard_points(n_cols: int, n_rows: int, square_m: float) -> Array:
    """Inner corners of a board of ``n_cols x n_rows`` squares, target frame (z = 0), m, shape (n, 3).

    Corner ``(i, j)`` is at ``(i, j, 0) * square_m``, the order of
    :func:`trialproc.photogrammetry.calibrate.detect_target`.
    """
    g = np.zeros(((n_rows - 1) * (n_cols - 1), 3))
    g[:, :2] = np.indices((n_cols - 1, n_rows - 1)).T.reshape(-1, 2) * square_m
    return g


def chessboard_outline(n_cols: int, n_rows: int, square_m: float) -> Array:
    """The outer edge of the board's light margin (one square wide), target frame, m, shape (40, 3).

    With :func:`chessboard_points` the points :func:`target_motions` must keep
    in view: a detector needs the margin around the squares.
    """
    s = np.linspace(0.0, 1.0, 10, endpoint=False)
    x0, y0, x1, y1 = -2 * square_m, -2 * square_m, n_cols * square_m, n_rows * square_m
    xs = np.concatenate([x0 + (x1 - x0) * s, np.full(10, x1), x1 - (x1 - x0) * s, np.full(10, x0)])
    ys = np.concatenate([np.full(10, y0), y0 + (y1 - y0) * s, np.full(10, y1), y1 - (y1 - y0) * s])
    return np.column_stack([xs, ys, np.zeros(40)])


def make_target_field(
    *, cols: int = 7, rows: int = 5, spacing_m: float = 0.12, depth_m: float = 0.1, diameter_m: float = 0.02,
    reference_scale: float = 2.0, seed: int = 0,
) -> tuple[list[str], Array, Array]:
    """A test field of circular targets on a grid, raised on posts of random height (3-D) or flat.

    Six reference targets, ``reference_scale`` times larger, sit at
    asymmetric places (three corners, three inside), so the field's layout
    identifies them (:mod:`trialproc.photogrammetry.target_field`).

    Parameters
    ----------
    cols, rows : int
        Grid size (targets).
    spacing_m : float
        Grid spacing, m.
    depth_m : float
        Largest post height, m (0 for a planar field).
    diameter_m : float
        Diameter of the ordinary targets, m.
    reference_scale : float
        Diameter ratio reference / ordinary.
    seed : int

    Returns
    -------
    ids : list of str
    points : ndarray, shape (n, 3)
        Target centres, target frame, m (x along the columns, z the posts, towards the camera's side).
    diameters : ndarray, shape (n,)
        m.
    """
    if cols < 3 or rows < 3:
        raise ParameterError("cols/rows", f"need at least 3 each, got {cols}x{rows}")
    rng = np.random.default_rng([seed, 29])
    ij = np.indices((cols, rows)).T.reshape(-1, 2)
    pts = np.zeros((ij.shape[0], 3))
    pts[:, :2] = ij * spacing_m
    pts[:, 2] = -rng.uniform(0.0, depth_m, ij.shape[0]) if depth_m > 0 else 0.0
    diam = np.full(ij.shape[0], diameter_m)
    refs = [(0, 0), (cols - 1, 0), (0, rows - 1), (cols // 2 + 1, rows // 2), (1, rows - 2), (cols - 2, rows - 1)]
    for i, j in refs:
        diam[j * cols + i] = diameter_m * reference_scale
    ids = [f"T{k:03d}" for k in range(ij.shape[0])]
    return ids, pts, diam


class CalibrationRenderer:
    """Renders targets through one camera model (distortion included), anti-aliased.

    Parameters
    ----------
    model : CameraModel
        The frame camera (its image size is the picture's).
    supersample : int
        Sub-pixels per pixel along each axis.
    blur_px : float
        Standard deviation of a Gaussian point spread (lens and optical low-pass filter), frame pixels; 0 for
        none. Without it a field, which samples every other row of a sharp picture, is aliased and its
        corners move by up to half a row with the sampling phase.
    """

    def __init__(self, model: CameraModel, *, supersample: int = 3, blur_px: float = 0.8) -> None:
        import cv2

        if int(supersample) < 1:
            raise ParameterError("supersample", f"must be at least 1, got {supersample}")
        self.model = model
        self.blur_px = float(blur_px)
        n = int(supersample)
        sub = (np.arange(n) + 0.5) / n - 0.5
        # exact undistortion on a 2-px grid, bilinear interpolation to every sub-pixel: the map is smooth (its
        # curvature is ~6 k1 r / f px per px^2), so the interpolation error is below 1e-3 px
        step = 2.0
        gv, gu = np.mgrid[-2 : model.height + 2 : step, -2 : model.width + 2 : step].astype(np.float64)
        pts = np.stack([gu, gv], -1).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)
        grid = np.asarray(cv2.undistortPoints(pts, model.K, model.dist, criteria=crit), np.float64)
        grid = grid.reshape(*gu.shape, 2)
        v, u = np.mgrid[0 : model.height, 0 : model.width].astype(np.float64)
        ab = np.empty((n * n, model.height, model.width, 2))
        for k, (dy, dx) in enumerate((dy, dx) for dy in sub for dx in sub):
            ab[k] = _bilinear(grid, (v + dy + 2) / step, (u + dx + 2) / step)
        #: normalised ray coordinates (a, b) of every sub-pixel, shape (n_sub, height, width)
        self.a, self.b = ab[..., 0].astype(np.float32), ab[..., 1].astype(np.float32)

    def chessboard(self, R: Array, t: Array, *, n_cols: int, n_rows: int, square_m: float, dark: float = 30.0,
                   light: float = 200.0, surround: float = 90.0) -> Array:
        """A board of ``n_cols x n_rows`` squares with a light margin one square wide, float picture.

        The inner corners are :func:`chessboard_points`; square ``(i, j)``
        (counted from the board's outer corner) is dark when ``i + j`` is even.
        """
        out = np.full(self.a.shape, surround)
        box = self._box(chessboard_outline(n_cols, n_rows, square_m) @ R.T + t)
        if box is not None:
            r0, r1, c0, c1 = box
            a, b = self.a[:, r0:r1, c0:c1], self.b[:, r0:r1, c0:c1]
            Hi = np.linalg.inv(np.column_stack([R[:, 0], R[:, 1], t]))  # normalised image -> plane z = 0
            w = Hi[2, 0] * a + Hi[2, 1] * b + Hi[2, 2]
            X = (Hi[0, 0] * a + Hi[0, 1] * b + Hi[0, 2]) / w / square_m + 1.0
            Y = (Hi[1, 0] * a + Hi[1, 1] * b + Hi[1, 2]) / w / square_m + 1.0
            board = (X >= 0) & (n_cols > X) & (Y >= 0) & (n_rows > Y)
            margin = (X >= -1) & (n_cols + 1 > X) & (Y >= -1) & (n_rows + 1 > Y)
            val = np.where(margin, light, surround)
            out[:, r0:r1, c0:c1] = np.where(board & ((np.floor(X) + np.floor(Y)) % 2 == 0), dark, val)
        return self._finish(out)

    def target_field(self, R: Array, t: Array, points: Array, diameters: Array, *, polarity: str = "bright",
                     background: float = 40.0, target: float = 220.0) -> Array:
        """Flat circular targets at ``points`` (target frame, m) facing the target frame's -z, float picture.

        Parameters
        ----------
        R, t : ndarray
            ``R_camera_from_target`` (3, 3) and the target origin in the camera frame (3,), m.
        points : ndarray, shape (n, 3)
        diameters : ndarray, shape (n,)
            m.
        polarity : {"bright", "dark"}
            Bright discs on a dark ground (retro-reflective targets) or dark on bright.
        background, target : float
            Grey values of the ground and of a bright disc (swapped for ``"dark"``).
        """
        check_option("polarity", polarity, ("bright", "dark"))
        ground, disc = (background, target) if polarity == "bright" else (target, background)
        n_c = R[:, 2]
        acc = np.full(self.a.shape, ground)
        for X, d in zip(np.asarray(points, dtype=np.float64), np.asarray(diameters, dtype=np.float64), strict=True):
            C = R @ X + t
            ang = np.linspace(0, 2 * math.pi, 24, endpoint=False)
            box = self._box(C + (d / 2) * (np.outer(np.cos(ang), R[:, 0]) + np.outer(np.sin(ang), R[:, 1])))
            if box is None:
                continue
            r0, r1, c0, c1 = box
            a, b = self.a[:, r0:r1, c0:c1], self.b[:, r0:r1, c0:c1]
            s = float(n_c @ C) / (n_c[0] * a + n_c[1] * b + n_c[2])
            P = np.stack([s * a - C[0], s * b - C[1], s - C[2]])
            inside = (np.einsum("k...,k...->...", P, P) <= (d / 2) ** 2) & (s > 0)
            acc[:, r0:r1, c0:c1] = np.where(inside, disc, acc[:, r0:r1, c0:c1])
        return self._finish(acc)

    def _finish(self, sub: Array) -> Array:
        """Mean over the sub-pixels, then the point spread."""
        import cv2

        out: Array = sub.mean(axis=0)
        if self.blur_px > 0:
            out = np.asarray(cv2.GaussianBlur(out, (0, 0), self.blur_px, borderType=cv2.BORDER_REPLICATE), np.float64)
        return out

    def _box(self, outline: Array) -> tuple[int, int, int, int] | None:
        """Pixel rows/columns (end exclusive) around the projection of ``outline`` (camera frame, m), with a
        margin; None when it is behind the camera or outside the image."""
        if np.any(outline[:, 2] <= 0):
            return None
        uv, _, _ = project_with_jacobians(outline, self.model.params)
        c0, r0 = np.floor(uv.min(axis=0)).astype(int) - 3
        c1, r1 = np.ceil(uv.max(axis=0)).astype(int) + 4
        r0, c0 = max(r0, 0), max(c0, 0)
        r1, c1 = min(r1, self.model.height), min(c1, self.model.width)
        return None if r0 >= r1 or c0 >= c1 else (int(r0), int(r1), int(c0), int(c1))


def _bilinear(grid: Array, r: Array, c: Array) -> Array:
    """``grid`` (rows, cols, 2) at fractional positions ``(r, c)``, bilinear."""
    r0 = np.clip(np.floor(r).astype(int), 0, grid.shape[0] - 2)
    c0 = np.clip(np.floor(c).astype(int), 0, grid.shape[1] - 2)
    fr, fc = (r - r0)[..., None], (c - c0)[..., None]
    out: Array = ((1 - fr) * ((1 - fc) * grid[r0, c0] + fc * grid[r0, c0 + 1])
                  + fr * ((1 - fc) * grid[r0 + 1, c0] + fc * grid[r0 + 1, c0 + 1]))
    return out


def target_motions(
    model: CameraModel, points: Array, n_views: int, *, seed: int, distance_m: tuple[float, float] = (0.8, 1.5),
    moving: Sequence[bool] | bool = False, motion_px: float = 3.0, field_dt_s: float = 0.02, margin_px: float = 8.0,
    max_tilt_rad: float = 0.55,
) -> list[TargetMotion]:
    """Target poses spread over the image, tilted, the whole target in view; some moving.

    The target's centre is aimed at cells of a 4 x 3 grid over the image
    (with jitter); each pose is drawn again (up to 200 times) until every
    point is ``margin_px`` inside the image at both field instants.

    Parameters
    ----------
    model : CameraModel
    points : ndarray, shape (n, 3)
        Target points that must stay in view (e.g. the corners and :func:`chessboard_outline`), target
        frame, m.
    n_views : int
    seed : int
    distance_m : (float, float)
        Range of the target centre's depth, m.
    moving : bool or sequence of bool
        Per view (or for all): whether the target moves.
    motion_px : float
        Image motion of a moving target's centre between two fields, px (random direction).
    field_dt_s : float
        Time between the fields, s.
    margin_px : float
    max_tilt_rad : float
        Largest tilt about the target's x and y axes.

    Returns
    -------
    list of TargetMotion
    """
    check_positive("field_dt_s", field_dt_s)
    rng = np.random.default_rng([seed, 31])
    P = np.asarray(points, dtype=np.float64)
    centre = 0.5 * (P.min(axis=0) + P.max(axis=0))
    flags = [bool(moving)] * n_views if isinstance(moving, bool) else [bool(m) for m in moving]
    if len(flags) != n_views:
        raise ParameterError("moving", f"needs one flag per view ({n_views}), got {len(flags)}")
    out = []
    for i in range(n_views):
        for _ in range(200):
            mo = _draw_motion(model, centre, i, rng, distance_m, flags[i], motion_px, field_dt_s, max_tilt_rad)
            if all(_inside(model, P, *mo.at(t), margin_px) for t in (0.0, field_dt_s)):
                out.append(mo)
                break
        else:
            raise ParameterError("distance_m", f"no pose keeps the whole target in view for view {i}; move it away")
    return out


def _draw_motion(model: CameraModel, centre: Array, i: int, rng: np.random.Generator, distance_m: tuple[float, float],
                 moving: bool, motion_px: float, dt: float, max_tilt: float) -> TargetMotion:
    z = rng.uniform(*distance_m)
    gx, gy = (i % 4 + 0.5) / 4, ((i // 4) % 3 + 0.5) / 3
    u = model.width * (0.2 + 0.6 * gx + rng.uniform(-0.05, 0.05))
    v = model.height * (0.2 + 0.6 * gy + rng.uniform(-0.05, 0.05))
    aim = np.array([(u - model.cx) / model.fx * z, (v - model.cy) / model.fy * z, z])
    tilt = np.array([rng.uniform(-max_tilt, max_tilt), rng.uniform(-max_tilt, max_tilt), rng.uniform(-0.3, 0.3)])
    R = rotation_from_rvec(tilt)
    rvec = tilt
    tvec = aim - R @ centre
    vel, omega = np.zeros(3), np.zeros(3)
    if moving:
        ang = rng.uniform(0, 2 * math.pi)
        vel = np.array([math.cos(ang), math.sin(ang), 0.0]) * motion_px * z / model.fx / dt
        omega = rng.normal(scale=0.2, size=3)
    return TargetMotion(rvec, tvec, vel, omega)


def _inside(model: CameraModel, P: Array, R: Array, t: Array, margin: float) -> bool:
    Xc = P @ R.T + t
    if np.any(Xc[:, 2] <= 0.05):
        return False
    uv, _, _ = project_with_jacobians(Xc, model.params)
    return bool(np.all((uv >= margin) & (uv <= np.array([model.width, model.height]) - 1 - margin)))


def interlaced_frames(
    render: RenderFn, motions: Sequence[TargetMotion], *, noise: float = 1.5, seed: int = 0,
    field_dt_s: float = 0.02, field_order: str = "tff", frames_per_view: int = 1, label: str = "synth",
) -> Iterator[tuple[str, NDArray[np.uint8]]]:
    """Woven interlaced frames ``(label, grey frame)``: each field rendered at its own instant.

    Frame ``k`` of a view exposes its first field at ``t = 2 k field_dt_s``
    and its second ``field_dt_s`` later; the first is the top field for
    ``"tff"``. A still target gives frames whose two fields agree.

    Parameters
    ----------
    render : callable ``(R_camera_from_target, t_camera) -> float picture``
        E.g. a bound :meth:`CalibrationRenderer.chessboard`.
    motions : sequence of TargetMotion
        One per view.
    noise : float
        Standard deviation of the Gaussian sensor noise, grey levels.
    seed : int
    field_dt_s : float
    field_order : {"tff", "bff"}
    frames_per_view : int
    label : str
        Labels are ``"<label>#<frame>"``.

    Yields
    ------
    (str, ndarray of uint8, shape (height, width))
    """
    check_option("field_order", field_order, ("tff", "bff"))
    rng = np.random.default_rng([seed, 37])
    k = 0
    for mo in motions:
        for f in range(int(frames_per_view)):
            t0 = 2.0 * f * field_dt_s
            first = render(*mo.at(t0))
            second = render(*mo.at(t0 + field_dt_s)) if mo.moving else first
            top, bottom = (first, second) if field_order == "tff" else (second, first)
            frame = top.copy()
            frame[1::2] = bottom[1::2]
            noisy = frame + rng.normal(scale=noise, size=frame.shape)
            yield f"{label}#{k}", np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
            k += 1
