"""Camera stability over a trial: did a camera move or vibrate?

The exterior orientation is computed once for the whole recording, which is
only right "if the cameras remain still in their positions" (thesis
5.3.2 b). A camera knocked on a rolling ship shifts all its image points at
once: its reprojection residuals, time-ordered, change their mean at that
instant. A camera that vibrates (loose clamp, engine) shows bursts of larger
residual scatter.

Each camera is checked against points intersected from the other cameras
(leave one out), and the worst camera is explained away before the others are
judged again (see :func:`detect_camera_motion`). The part of the residuals
that follows the point's velocity (clock offsets between the cameras) is
taken out before both tests (:func:`_timing_part`).

* Moves: the likelihood-ratio change-point statistic for a shift of the mean
  of the 2D residual vector, ``T_k = k (n - k) / n * |m_1 - m_2|^2 / sigma^2``
  maximised over the split k (the CUSUM of Page 1954 in its two-sample form;
  Csorgo & Horvath 1997, "Limit theorems in change-point analysis", ch. 1),
  against the chi-square(2) quantile at ``alpha / n`` (Bonferroni over
  splits). ``sigma`` comes from first differences (robust to one step).
* Vibration: the mean square of sliding windows of residuals against what
  the measurement noise of the same observations predicts, judged with a
  chi-square(2 w) bound (and at least ``min_vibration_ratio``), and only
  where the image motion left over, ``sqrt(mean square - predicted)``, is at
  least ``min_vibration_px``. The noise is measured on the camera's own
  residuals: per coordinate ``sigma^2 = s0^2 + (tau v)^2``, a still LED's
  centroid noise ``s0`` and a timing-like term that grows with the LED's
  image speed ``v`` (the speed of the point the other cameras intersect, so
  a shaking camera does not explain its own shake): the wand swept at a few
  hundred pixels a second scatters several times more than the subject's
  slow LED (motion blur, interpolation between fields, sub-millisecond clock
  errors), which judged against the median window made every rigid rig
  "vibrate" during the wand. The fit is iteratively reweighted and leaves out
  residuals beyond the chi-square(2) 0.999 quantile, so a burst does not
  raise its own yardstick.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_positive
from ..errors import CalibrationError, ParameterError
from .camera import CameraModel, CameraPose, project
from .triangulate import triangulate

__all__ = ["CameraStability", "detect_camera_motion"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]


@dataclass(frozen=True)
class CameraStability:
    """Stability verdict for one camera.

    Attributes
    ----------
    camera : str
    moved : bool
        A mean shift of the residuals was found.
    change_time_s : float
        When (trial clock), NaN if not moved.
    shift_px : ndarray, shape (2,)
        Residual mean after minus before, px (the image shift the adjustment did not absorb).
    statistic, threshold : float
        Change-point statistic and its critical value.
    vibrating : bool
        Windows of excess residual scatter were found.
    vibration_windows_s : list of (float, float)
        Their time spans.
    sigma_px : float
        Robust residual scatter of one coordinate, px.
    n_obs : int
    vibration_px : float
        Largest image motion a window holds beyond the measurement noise
        (RMS per coordinate, px); vibrating windows reach ``min_vibration_px``.
    noise_px, noise_tau_s : float
        The camera's measurement noise model, per coordinate
        ``sigma^2 = noise_px^2 + (noise_tau_s * speed)^2`` (speed in px/s).
    timing_px : float
        RMS of the residuals' part that follows the point's velocity (clock offsets between the cameras,
        :func:`_timing_part`), px; taken out before both tests.
    """

    camera: str
    moved: bool
    change_time_s: float
    shift_px: Array
    statistic: float
    threshold: float
    vibrating: bool
    vibration_windows_s: list[tuple[float, float]]
    sigma_px: float
    n_obs: int
    vibration_px: float = 0.0
    noise_px: float = float("nan")
    noise_tau_s: float = float("nan")
    timing_px: float = 0.0

    @property
    def stable(self) -> bool:
        """Neither moved nor vibrating."""
        return not (self.moved or self.vibrating)


def _chi2_isf(p: float, dof: int) -> float:
    from scipy.stats import chi2

    return float(chi2.isf(p, dof))


#: a move lasts: each side of a split holds at least this much of the record (s); a change of the residuals'
#: mean over a shorter stretch at either end is a transient (the first fields of the wand's sweep), not a move
MIN_SIDE_S = 1.0


def _change_point(r: Array, sigma: float, t: Array | None = None) -> tuple[int, float]:
    """The split ``k`` (the residuals ``r[:k]`` before, ``r[k:]`` after) of the largest statistic, and the
    statistic; ``t`` the time-ordered instants (each side then spans at least ``MIN_SIDE_S``)."""
    n = r.shape[0]
    c = np.cumsum(r, axis=0)
    k = np.arange(1, n)
    m1 = c[:-1] / k[:, None]
    m2 = (c[-1] - c[:-1]) / (n - k)[:, None]
    T = k * (n - k) / n * np.sum((m1 - m2) ** 2, axis=1) / sigma**2
    edge = max(2, n // 50)  # a split needs samples on both sides
    T[: edge - 1] = 0.0
    T[n - edge :] = 0.0
    if t is not None:
        T[(t[k] - t[0] < MIN_SIDE_S) | (t[-1] - t[k - 1] < MIN_SIDE_S)] = 0.0
    i = int(np.argmax(T))
    return i + 1, float(T[i])


#: the noise model's speeds come from points at most this far apart in time (one LED track), s
_SPEED_GAP_S = 0.1


def _neighbour_mean(t: Array, steps: Array) -> Array:
    """Per time-ordered point, the mean of the per-second ``steps`` (n - 1, d) to its two neighbours, using only
    neighbours within ``_SPEED_GAP_S`` (one LED track); 0 where it has none."""
    dt = np.diff(t)
    near = (dt > 0) & (dt <= _SPEED_GAP_S)
    s = np.full(steps.shape, np.nan)
    s[near] = steps[near] / dt[near, None]
    gap = np.full((1, steps.shape[1]), np.nan)
    both = np.stack([np.r_[gap, s], np.r_[s, gap]])
    n = np.isfinite(both[..., 0]).sum(axis=0)
    out: Array = np.where(n[:, None] > 0, np.nansum(both, axis=0) / np.maximum(n, 1)[:, None], 0.0)
    return out


def _image_speed(t: Array, uv: Array) -> Array:
    """Image speed at each time-ordered point, px/s (0 where its neighbours are too far apart in time)."""
    if t.size < 2:
        return np.zeros(t.size)
    out: Array = _neighbour_mean(t, np.hypot(*np.diff(uv, axis=0).T)[:, None])[:, 0]
    return out


def _velocity(t: Array, x: Array) -> Array:
    """Velocity (n, d) of a time-ordered point (n, d), in units of ``x`` per s (see :func:`_neighbour_mean`)."""
    if t.size < 2:
        return np.zeros(x.shape)
    return _neighbour_mean(t, np.diff(x, axis=0))


def _timing_part(r: Array, vel: Array) -> Array:
    """The part of the residuals (n, 2) linear in the point's velocity ``vel`` ((n, 3), m/s), least squares.

    A camera whose clock is off by ``d`` against the others sees a moving point where it was ``d`` earlier:
    its residual is its image velocity times ``d`` (the wand swept at 400 px/s and 3 ms make 1.2 px); another
    camera's offset shifts the point the others intersect along its velocity, which projects into the camera
    judged as a linear function of that velocity too. Such residuals come and go with the motion: left in,
    the end of the wand's sweep is a step of the mean (a "move") and a fast stretch excess scatter
    ("vibration"). A knock or a shake does not follow the point's velocity, so it stays in what is left.
    Residuals beyond 5 robust sigmas of the fit (a slip of the tracking) are left out of it.
    """
    keep = np.ones(r.shape[0], dtype=bool)
    part = np.zeros_like(r)
    for _ in range(5):
        if keep.sum() <= 3 * vel.shape[1] or not np.any(vel[keep]):
            return np.zeros_like(r)
        M = np.linalg.lstsq(vel[keep], r[keep], rcond=None)[0]
        part = vel @ M
        e = np.hypot(*(r - part).T)
        scale = 1.4826 * float(np.median(e)) / 1.1774  # the median of a 2D Gaussian's norm is 1.1774 sigma
        new = e <= 5.0 * max(scale, 1e-9)
        if np.array_equal(new, keep):
            break
        keep = new
    return part


def _noise_model(q: Array, v2: Array) -> tuple[float, float]:
    """``(s0^2, tau^2)`` of ``E[q] = s0^2 + tau^2 v^2``: iteratively reweighted, bursts left out."""
    from scipy.optimize import nnls

    cut = _chi2_isf(1e-3, 2) / 2.0  # q / E[q] of a sound residual is chi-square(2) / 2
    # start: the median of each tenth of the speeds (a chi-square(2) / 2 variable's median is ln 2 of its mean):
    # an unweighted fit of every residual follows its few largest ones, and from a start with no speed term the
    # fast points all look like outliers and the term never comes back
    edges = np.quantile(v2, np.linspace(0.0, 1.0, 11))
    bins = np.clip(np.searchsorted(edges, v2, side="right") - 1, 0, 9)
    filled = [k for k in range(10) if np.any(bins == k)]
    med = np.array([np.median(q[bins == k]) / np.log(2.0) for k in filled])
    mv2 = np.array([np.mean(v2[bins == k]) for k in filled])
    sol = nnls(np.c_[np.ones(med.size), mv2], med)[0]
    a, b = max(float(sol[0]), 1e-12), float(sol[1])
    for _ in range(20):
        pred = a + b * v2
        keep = q / pred < cut
        if keep.sum() < 3:
            break
        w = 1.0 / pred[keep]  # chi-square(2): the spread of q grows with its mean
        A = np.c_[np.ones(int(keep.sum())), v2[keep]] * w[:, None]
        sol = nnls(A, q[keep] * w)[0]  # neither term negative
        a_new, b_new = max(float(sol[0]), 1e-12), float(sol[1])
        done = abs(a_new - a) <= 1e-6 * a and abs(b_new - b) <= 1e-6 * max(b, 1e-12)
        a, b = a_new, b_new
        if done:
            break
    return a, b


def _vibration(t: Array, r: Array, v: Array, window: int, alpha: float, min_ratio: float, min_px: float
               ) -> tuple[list[tuple[float, float]], float, float, tuple[float, float]]:
    """Windows whose mean square exceeds the noise the model predicts for them (module notes).

    Returns (spans, worst excess, largest leftover RMS px of a window, (s0 px, tau s)).
    """
    n = r.shape[0]
    if n < 3 * window:
        return [], 0.0, 0.0, (float("nan"), float("nan"))
    q = 0.5 * np.sum(r**2, axis=1)  # mean square per coordinate
    a, b = _noise_model(q, v**2)
    pred = a + b * v**2
    cq = np.cumsum(np.concatenate([[0.0], q]))
    cp = np.cumsum(np.concatenate([[0.0], pred]))
    got = (cq[window:] - cq[:-window]) / window
    want = (cp[window:] - cp[:-window]) / window
    ratio = got / want
    left_px = np.sqrt(np.maximum(got - want, 0.0))
    # time-correlated residuals (a track rather than independent points) widen the spread of window energies
    # beyond chi-square: a floor on the ratio, and on the image motion left over
    thr = max(_chi2_isf(alpha / max(n // window, 1), 2 * window) / (2 * window), min_ratio)
    flagged = (ratio > thr) & (left_px >= min_px)
    spans: list[tuple[float, float]] = []
    for i in np.flatnonzero(flagged):
        t0, t1 = float(t[i]), float(t[i + window - 1])
        if spans and t0 <= spans[-1][1]:
            spans[-1] = (spans[-1][0], t1)
        else:
            spans.append((t0, t1))
    big = left_px >= min_px  # the windows that hold image motion enough to count, ranked by their significance
    excess = float((ratio[big] / thr).max()) if big.any() else 0.0
    return spans, excess, float(left_px.max()), (float(np.sqrt(a)), float(np.sqrt(b)))


def _lasting(r: Array, k: int, min_shift_px: float) -> bool:
    """Does the step at ``k`` hold on both halves of each side? A move is a step: the mean is constant before
    and after. Each side is halved; the step from the inner halves (just before to just after) and from the
    outer halves (the start to the end) must both reach ``min_shift_px`` and point the same way. A transient
    at one end moves one outer half only."""
    before, after = r[:k], r[k:]
    if before.shape[0] < 2 or after.shape[0] < 2:
        return False
    b1, b2 = before[: before.shape[0] // 2].mean(axis=0), before[before.shape[0] // 2 :].mean(axis=0)
    a1, a2 = after[: after.shape[0] // 2].mean(axis=0), after[after.shape[0] // 2 :].mean(axis=0)
    inner, outer = a1 - b2, a2 - b1
    return bool(min(np.hypot(*inner), np.hypot(*outer)) >= min_shift_px and float(inner @ outer) > 0)


def _judge(cid: str, r: Array, tc: Array, v: Array, alpha: float, window: int, min_shift_px: float,
           min_ratio: float, min_vibration_px: float, vel: Array | None = None) -> tuple[CameraStability, float]:
    """Verdict for one time-ordered residual series and its excess (> 1 = flagged); ``vel`` (n, 3) the velocity
    of the points, m/s, whose timing part (:func:`_timing_part`) is taken out first."""
    n = r.shape[0]
    part = _timing_part(r, vel) if vel is not None else np.zeros_like(r)
    r = r - part
    d = np.diff(r, axis=0).ravel()
    sigma = max(1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(2.0), 1e-9)
    k, T = _change_point(r, sigma, tc)
    thr = _chi2_isf(alpha / n, 2)
    step = r[k:].mean(axis=0) - r[:k].mean(axis=0)
    moved = thr < T and float(np.hypot(*step)) >= min_shift_px and _lasting(r, k, min_shift_px)
    shift = step if moved else np.zeros(2)
    when = 0.5 * (tc[k - 1] + tc[k]) if moved else float("nan")
    flat = r - np.where(np.arange(n)[:, None] >= k, shift, 0.0) if moved else r
    spans, vib, left, (s0, tau) = _vibration(tc, flat, v, window, alpha, min_ratio, min_vibration_px)
    timing = float(np.sqrt(np.mean(np.sum(part**2, axis=1)))) if n else 0.0
    st = CameraStability(cid, bool(moved), float(when), shift, T, thr, bool(spans), spans, sigma, n, left, s0, tau,
                         timing)
    return st, max(T / thr if moved else 0.0, vib)


def _loo_residuals(uv: Array, models: Sequence[CameraModel], poses: Sequence[CameraPose], c: int,
                   trusted: list[int]) -> tuple[Array, Array]:
    """Residuals of camera c against points intersected from the trusted cameras other than c, and the points."""
    others = [i for i in trusted if i != c]
    use = others if len(others) >= 2 else sorted(set(others) | {c})
    sub = np.full_like(uv, np.nan)
    sub[use] = uv[use]
    X = triangulate(sub, models, poses).points
    ok = np.isfinite(X[:, 0])
    res = np.full((uv.shape[1], 2), np.nan)
    res[ok] = uv[c, ok] - project(X[ok], models[c], poses[c])
    return res, X


def detect_camera_motion(
    points_2d: Any,
    models: Sequence[CameraModel],
    poses: Sequence[CameraPose],
    t: Any,
    *,
    camera_ids: Sequence[str] | None = None,
    alpha: float = 1e-3,
    window: int = 25,
    min_obs: int = 30,
    min_shift_px: float = 0.0,
    min_vibration_ratio: float = 4.0,
    min_vibration_px: float = 0.75,
    strict: bool = False,
) -> list[CameraStability]:
    """Test every camera for a move or vibration during the trial.

    Each camera's residuals are taken against points intersected from the
    *other* cameras (leave one camera out), so a camera's own move does not
    hide in the adjustment. Because a moved camera also spoils the points the
    others are checked against, the worst camera is flagged first and the
    rest are judged again without it (explaining away), until no camera
    exceeds its threshold.

    Parameters
    ----------
    points_2d : array_like, shape (n_cams, n_points, 2)
        Image observations (NaN where not seen), px.
    models, poses : sequences of length n_cams
        Orientation of the whole trial (e.g. from :func:`bundle_adjust`).
    t : array_like, shape (n_points,)
        Trial time of each point (the LED's instant), s.
    camera_ids : sequence of str, optional
    alpha : float
        False-alarm probability per camera and test.
    window : int
        Observations per vibration window.
    min_obs : int
        Cameras with fewer residuals are not judged (reported still, with a warning).
    min_shift_px : float
        A significant step smaller than this (norm of the residual shift, px)
        is not called a move. The test assumes residuals independent in time;
        the residuals of an LED track are correlated, which inflates the
        statistic, so give a floor of a few tenths of a pixel on real tracks.
    min_vibration_ratio : float
        A window is vibrating only if its mean square residual is at least
        this many times what the measurement noise predicts for it (4 =
        twice the RMS; the noise model is in the module notes).
    min_vibration_px : float
        ... and only if the image motion it holds beyond that noise (RMS per
        coordinate) is at least this, px. On rigid synthetic rigs (640x360,
        50i and 59.94i, the wand swept at up to 350 px/s) windows reach about
        0.5 px from centroid errors of the fast wand in another camera, which
        a leave-one-out intersection of two cameras magnifies.
    strict : bool
        Raise :class:`CalibrationError` when a camera moved or vibrated.

    Returns
    -------
    list of CameraStability
        One per camera; a moved or vibrating camera is also logged as a warning.
    """
    uv = np.asarray(points_2d, dtype=np.float64)
    tt = np.asarray(t, dtype=np.float64)
    nc = len(models)
    if uv.ndim != 3 or uv.shape[0] != nc or uv.shape[2] != 2 or tt.shape != (uv.shape[1],) or len(poses) != nc:
        raise ParameterError("points_2d/t", f"need shapes (n_cams={nc}, n_points, 2) and (n_points,), got "
                             f"{uv.shape} and {tt.shape}")
    check_positive("alpha", alpha)
    if nc < 3:
        raise CalibrationError("camera stability needs at least 3 cameras (two to check the third against)")
    ids = [str(c) for c in (camera_ids or [f"cam{i}" for i in range(nc)])]
    verdicts: dict[int, CameraStability] = {}
    trusted = list(range(nc))
    while True:
        best, best_excess, best_st = -1, 1.0, None
        for c in trusted:
            r, X = _loo_residuals(uv, models, poses, c, trusted)
            ok = np.all(np.isfinite(r), axis=1) & np.isfinite(tt)
            order = np.argsort(tt[ok], kind="stable")
            rc, tc = r[ok][order], tt[ok][order]
            speed = _image_speed(tc, uv[c][ok][order] - rc)  # of the point the other cameras intersect
            vel = _velocity(tc, X[ok][order])
            if rc.shape[0] < min_obs:
                log.warning("camera %s: only %d residuals, stability not judged", ids[c], rc.shape[0])
                verdicts[c] = CameraStability(ids[c], False, float("nan"), np.zeros(2), 0.0, float("inf"), False,
                                              [], float("nan"), int(rc.shape[0]))
                continue
            st, excess = _judge(ids[c], rc, tc, speed, alpha, window, min_shift_px, min_vibration_ratio,
                                min_vibration_px, vel)
            verdicts[c] = st
            if excess > best_excess:
                best, best_excess, best_st = c, excess, st
        if best < 0 or best_st is None or len(trusted) <= 2:
            break
        verdicts[best] = best_st
        trusted.remove(best)
    out = []
    for c in range(nc):
        st = verdicts[c]
        out.append(st)
        if st.moved:
            log.warning("camera %s MOVED at t = %.2f s: residuals shift by (%.2f, %.2f) px (statistic %.0f > %.1f); "
                        "orient the parts of the trial before and after separately", st.camera, st.change_time_s,
                        st.shift_px[0], st.shift_px[1], st.statistic, st.threshold)
        if st.vibrating:
            log.warning("camera %s VIBRATES in %d time span(s), first %.1f-%.1f s: up to %.2f px of image motion "
                        "beyond the measurement noise", st.camera, len(st.vibration_windows_s),
                        *st.vibration_windows_s[0], st.vibration_px)
    bad = [s.camera for s in out if not s.stable]
    if bad and strict:
        raise CalibrationError(f"camera(s) {', '.join(bad)} moved or vibrated during the trial; orient each still "
                               "period separately or drop the camera")
    return out
