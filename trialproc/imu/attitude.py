"""Orientation of an IMU from its own inertial data, for logs recorded without an orientation output.

Many users record calibrated data only (Acc, Gyr and perhaps Mag). The
orientation a deck-motion or lean analysis needs is then estimated here with
a nonlinear complementary filter on the rotation group (Mahony, Hamel and
Pflimlin 2008, "Nonlinear complementary filters on the special orthogonal
group", IEEE TAC 53(5)): the gyroscope is integrated and pulled towards the
vertical the accelerometer measures (and towards magnetic north, when a
magnetometer is present) with a time constant ``tau_s``, while an integral
term learns the gyro bias.

Because trialproc processes whole records afterwards, the filter runs both
ways: a backward pass gives a converged state (attitude and gyro bias) at the
start, a forward pass from there and a backward pass from its end are then
averaged sample by sample. The correction of the two passes lags in
opposite directions, so the accelerations of a rolling deck leak into the
attitude far less than in one causal pass (at 0.1 Hz and ``tau_s`` = 15 s,
about 1 %), and there is no start-up transient.

Heading (``yaw``) follows magnetic north, Xsens ENU convention (``yaw`` = 0 when
the sensor x axis points east), only when the log has ``mag_*`` columns; a
ship's steel disturbs the magnetometer, so the deck-motion analysis uses roll
and pitch and the rates alone. Without a magnetometer, heading is the gyro's
integral from 0 at the start (relative, and drifting with the gyro bias about
the vertical, which the filter cannot observe).

:func:`with_orientation` gives every IMU stream the canonical ``q_w..q_z``
columns: converted exactly from a log's own rotation matrix or Euler angles,
or estimated here, and says which in ``meta["orientation_source"]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_positive
from ..errors import ParameterError
from ..types import Stream
from .kinematics import euler_to_matrix, matrix_to_euler, matrix_to_quat, quat_to_matrix

__all__ = ["AttitudeOptions", "estimate_orientation", "with_orientation", "ORIENTATION_SOURCES", "ATTITUDE_FILTER"]

Array = NDArray[np.float64]

_Q = ("q_w", "q_x", "q_y", "q_z")
_EULER = ("roll", "pitch", "yaw")
_RM = tuple(f"rm_{i}{j}" for i in "123" for j in "123")

#: what ``meta["orientation_source"]`` says, by where the quaternion came from
ORIENTATION_SOURCES = {
    "matrix": "log (rotation matrix)",
    "euler": "log (Euler angles)",
    "computed": "computed by trialproc",
}

#: a step longer than this many sampling intervals is a gap the gyro cannot bridge
_GAP_STEPS = 10.0

#: the filter's name in summaries and the report
ATTITUDE_FILTER = "complementary filter on SO(3) (Mahony 2008), forward-backward"


@dataclass(frozen=True)
class AttitudeOptions:
    """Settings of :func:`estimate_orientation`.

    Attributes
    ----------
    tau_s : float
        Time constant of the pull towards the accelerometer's vertical and
        the magnetometer's north, s. Longer averages out more of the deck's
        accelerations; shorter forgets gyro errors sooner.
    bias_tau_s : float
        Time constant of the gyro-bias estimate, s (the integral gain is
        ``1 / (tau_s * bias_tau_s)``); 0 switches the bias estimate off.
    init_s : float
        Span of the data averaged for the initial attitude, s.
    use_mag : bool
        Use ``mag_*`` for heading when the stream has them.
    """

    tau_s: float = 15.0
    bias_tau_s: float = 30.0
    init_s: float = 1.0
    use_mag: bool = True


def _initial_matrix(acc: Array, mag: Array | None) -> Array:
    """``R_enu_from_sensor`` from a mean specific force (up) and, if given, a mean magnetic field."""
    f = acc / np.linalg.norm(acc)
    roll = math.atan2(f[1], f[2])
    pitch = math.atan2(-f[0], math.hypot(f[1], f[2]))
    R0 = euler_to_matrix(roll, pitch, 0.0)[0]
    yaw = 0.0
    if mag is not None:
        h = R0 @ mag
        if math.hypot(h[0], h[1]) > 0:
            yaw = math.atan2(h[0], h[1])  # the heading that turns the field's horizontal part onto north (+y)
    return np.asarray(euler_to_matrix(roll, pitch, yaw)[0], dtype=np.float64)


class _Filter:
    """One pass of the complementary filter: state ``q`` (``R_enu_from_sensor``, scalar first) and gyro bias."""

    def __init__(self, q: Array, bias: Array, kp: float, ki: float) -> None:
        self.q = [float(v) for v in q]
        self.b = [float(v) for v in bias]
        self.kp, self.ki = kp, ki

    def error(self, f: list[float], m: list[float] | None) -> list[float]:
        """Correction in sensor axes: measured up x predicted up, plus the heading error about the vertical."""
        w, x, y, z = self.q
        # third row of R (the up axis seen in sensor axes)
        ux, uy, uz = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
        fn = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        if fn == 0.0:
            return [0.0, 0.0, 0.0]
        ax, ay, az = f[0] / fn, f[1] / fn, f[2] / fn
        e = [ay * uz - az * uy, az * ux - ax * uz, ax * uy - ay * ux]
        if m is not None:
            # field in ENU: first two rows of R applied to m
            hx = (1 - 2 * (y * y + z * z)) * m[0] + 2 * (x * y - w * z) * m[1] + 2 * (x * z + w * y) * m[2]
            hy = 2 * (x * y + w * z) * m[0] + (1 - 2 * (x * x + z * z)) * m[1] + 2 * (y * z - w * x) * m[2]
            if hx != 0.0 or hy != 0.0:
                d = math.atan2(hx, hy)  # the estimate's heading error; rotate about the earth vertical by it
                e = [e[0] + d * ux, e[1] + d * uy, e[2] + d * uz]
        return e

    def step(self, gyr: list[float], f: list[float], m: list[float] | None, dt: float, direction: float) -> None:
        """Advance by ``dt`` (s, > 0) forwards (``direction`` 1) or backwards (-1) in time."""
        ex, ey, ez = self.error(f, m)
        c, kp = direction * self.ki * dt, self.kp
        b = self.b
        bx, by, bz = b[0] - c * ex, b[1] - c * ey, b[2] - c * ez
        self.b = [bx, by, bz]
        wx = direction * (gyr[0] - bx) + kp * ex
        wy = direction * (gyr[1] - by) + kp * ey
        wz = direction * (gyr[2] - bz) + kp * ez
        qw, qx, qy, qz = self.q
        h = 0.5 * dt
        # first-order step of q_dot = q * (0, omega) / 2, renormalised
        nw = qw - h * (qx * wx + qy * wy + qz * wz)
        nx = qx + h * (qw * wx + qy * wz - qz * wy)
        ny = qy + h * (qw * wy - qx * wz + qz * wx)
        nz = qz + h * (qw * wz + qx * wy - qy * wx)
        n = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        self.q = [nw / n, nx / n, ny / n, nz / n]


def _run(flt: _Filter, t: Array, gyr: Array, acc: Array, mag: Array | None, order: range) -> tuple[Array, Array]:
    """One pass over the samples in ``order``.

    Returns the quaternion after each sample's update (NaN where data are
    missing) and the time since the pass last crossed a gap (a step over
    :data:`_GAP_STEPS` sampling intervals), s (inf before the first gap).
    """
    n = len(t)
    out = np.full((n, 4), np.nan)
    since = np.full(n, np.inf)
    direction = 1.0 if order.step > 0 else -1.0
    ok = np.all(np.isfinite(gyr), axis=1) & np.all(np.isfinite(acc), axis=1)
    mag_ok = np.all(np.isfinite(mag), axis=1).tolist() if mag is not None else [False] * n
    gap = _GAP_STEPS * float(np.median(np.diff(t[ok]))) if ok.sum() > 1 else math.inf
    tl, gl, al, okl = t.tolist(), gyr.tolist(), acc.tolist(), ok.tolist()
    ml = mag.tolist() if mag is not None else None
    prev: int | None = None
    elapsed = math.inf
    rows: list[int] = []
    qs: list[list[float]] = []
    times: list[float] = []
    for k in order:
        if not okl[k]:
            continue  # missing is missing: the state is held over the gap
        if prev is not None:
            dt = abs(tl[k] - tl[prev])
            elapsed = 0.0 if dt > gap else elapsed + dt
            flt.step(gl[k], al[k], ml[k] if ml is not None and mag_ok[k] else None, dt, direction)
        rows.append(k)
        qs.append(flt.q)
        times.append(elapsed)
        prev = k
    if rows:
        out[rows] = qs
        since[rows] = times
    return out, since


def _combine(forward: tuple[Array, Array], backward: tuple[Array, Array], tau_s: float) -> Array:
    """Sample-wise weighted mean of the two passes (sign-aligned, renormalised); NaN where either is.

    Each pass weighs ``1 - exp(-since / tau_s)``: just after a gap it has only
    the gyro's guess over the gap, while the other pass arrives converged.
    """
    (qa, sa), (qb, sb) = forward, backward
    wa = 1.0 - np.exp(-sa / tau_s) + 1e-9
    wb = 1.0 - np.exp(-sb / tau_s) + 1e-9
    s = np.sign(np.sum(qa * qb, axis=1))
    s[s == 0] = 1.0
    m = wa[:, None] * qa + (wb * s)[:, None] * qb
    return np.asarray(m / np.linalg.norm(m, axis=1, keepdims=True), dtype=np.float64)


def estimate_orientation(
    t: Any, acc: Any, gyr: Any, mag: Any = None, /, *, options: AttitudeOptions | None = None
) -> Array:
    """``R_enu_from_sensor`` as quaternions from accelerometer, gyroscope and (optionally) magnetometer samples.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s, strictly increasing.
    acc : array_like, shape (n, 3)
        Specific force, m/s^2, sensor axes (``+g`` up at rest, as Xsens reports it).
    gyr : array_like, shape (n, 3)
        Rate of turn, rad/s, sensor axes.
    mag : array_like, shape (n, 3), optional
        Magnetic field, any unit, sensor axes; gives the heading.
    options : AttitudeOptions, optional
        Filter settings (defaults: :class:`AttitudeOptions`).

    Returns
    -------
    ndarray, shape (n, 4)
        Unit quaternions ``(w, x, y, z)`` of the sensor in ENU; NaN where
        ``acc`` or ``gyr`` is missing.

    Raises
    ------
    ParameterError
        Bad shapes, times not increasing, fewer than 2 usable samples, bad options.

    Notes
    -----
    Mahony et al. (2008), eq. (32) with the heading term of their section V;
    run backward (more than once for records shorter than four settling
    times), forward and backward again, the last two averaged (each
    weighed down for ``tau_s`` after a gap it crossed).
    """
    o = options or AttitudeOptions()
    check_positive("tau_s", o.tau_s)
    check_positive("init_s", o.init_s)
    if o.bias_tau_s < 0:
        raise ParameterError("bias_tau_s", f"must be >= 0 (0: no gyro-bias estimate), got {o.bias_tau_s}")
    tt, a, g, m = _arrays(t, acc, gyr, mag if o.use_mag else None)
    ok = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(g), axis=1)
    if ok.sum() < 2:
        raise ParameterError("acc/gyr", f"need at least 2 samples with both, got {int(ok.sum())}")
    kp = 1.0 / o.tau_s
    ki = 0.0 if o.bias_tau_s == 0 else 1.0 / (o.tau_s * o.bias_tau_s)
    n = len(tt)
    last = np.flatnonzero(ok)[-1]
    init = ok & (tt >= tt[last] - o.init_s)
    flt = _Filter(matrix_to_quat(_initial_matrix(a[init].mean(axis=0), _mean(m, init)))[0], np.zeros(3), kp, ki)
    for k in range(_warm_up_passes(float(tt[last] - tt[ok][0]), o)):
        # converge (attitude and gyro bias) onto the start; a short record is run through several times
        _run(flt, tt, g, a, m, range(n) if k % 2 else range(n - 1, -1, -1))
        if k % 2:
            _run(flt, tt, g, a, m, range(n - 1, -1, -1))
    forward = _run(flt, tt, g, a, m, range(n))
    backward = _run(flt, tt, g, a, m, range(n - 1, -1, -1))
    q = _combine(forward, backward, o.tau_s)
    return q if m is not None else _heading_from_zero(q)


def _warm_up_passes(span_s: float, o: AttitudeOptions) -> int:
    """Passes before the two kept: about four settling times of filtered data, at most 3.

    More passes over a short record fit its magnetometer's disturbances: on the
    real MT Software log of the tests the heading offset from the Xsens filter
    grows from 8 deg (one pass) to 17 deg (3) and 28 deg (15).
    """
    settle = 4.0 * (o.tau_s + o.bias_tau_s)
    return int(min(3, max(1, math.ceil(settle / max(span_s, 1e-9)))))


def _heading_from_zero(q: Array) -> Array:
    """The series turned about the vertical so that the first heading is 0 (a gyro-only heading is relative)."""
    good = np.flatnonzero(np.all(np.isfinite(q), axis=1))
    yaw0 = float(matrix_to_euler(quat_to_matrix(q[good[0]]))[2][0])
    turn = np.array([math.cos(yaw0 / 2), 0.0, 0.0, -math.sin(yaw0 / 2)])  # Rz(-yaw0), scalar first
    w, x, y, z = q.T
    tw, tz = turn[0], turn[3]
    return np.column_stack([tw * w - tz * z, tw * x - tz * y, tw * y + tz * x, tw * z + tz * w])


def _mean(m: Array | None, sel: NDArray[np.bool_]) -> Array | None:
    if m is None:
        return None
    good = sel & np.all(np.isfinite(m), axis=1)
    return m[good].mean(axis=0) if good.any() else None


def _vectors(name: str, v: Any, n: int) -> Array:
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (n, 3):
        raise ParameterError(name, f"must have shape ({n}, 3) like t, got {arr.shape}")
    return arr


def _arrays(t: Any, acc: Any, gyr: Any, mag: Any) -> tuple[Array, Array, Array, Array | None]:
    tt = np.asarray(t, dtype=np.float64)
    n = len(tt)
    a, g = _vectors("acc", acc, n), _vectors("gyr", gyr, n)
    m = None if mag is None else _vectors("mag", mag, n)
    if n > 1 and not np.all(np.diff(tt) > 0):
        raise ParameterError("t", "must be strictly increasing")
    if m is not None and not np.isfinite(m).all(axis=1).any():
        m = None
    return tt, a, g, m


def _columns(stream: Stream, names: tuple[str, ...]) -> Array:
    return np.column_stack([stream.column(c) for c in names])


def _log_quaternion(stream: Stream) -> tuple[Array, str] | None:
    """The log's own orientation as quaternions, and its form; None when the log has none."""
    cols = set(stream.data.columns)
    n = len(stream)
    if set(_RM) <= cols:
        R = _columns(stream, _RM).reshape(n, 3, 3)
        form = "matrix"
    elif set(_EULER) <= cols:
        e = _columns(stream, _EULER)
        R = np.full((n, 3, 3), np.nan)
        good = np.all(np.isfinite(e), axis=1)
        R[good] = euler_to_matrix(e[good, 0], e[good, 1], e[good, 2])
        form = "euler"
    else:
        return None
    q = np.full((n, 4), np.nan)
    good = np.all(np.isfinite(R), axis=(1, 2))
    if good.any():
        q[good] = matrix_to_quat(R[good])
    return q, form


def with_orientation(stream: Stream, /, *, options: AttitudeOptions | None = None) -> Stream:
    """The stream with ``q_w..q_z`` columns: the log's own, converted from its matrix or Euler angles, or estimated.

    Parameters
    ----------
    stream : Stream
        An IMU stream in canonical Xsens columns (:mod:`trialproc.io.xsens_log`).
    options : AttitudeOptions, optional
        Settings of :func:`estimate_orientation` when the log has no orientation.

    Returns
    -------
    Stream
        The same stream when it already has ``q_*`` (the log's own
        quaternion) or has neither an orientation nor two samples with
        ``acc_*`` and ``gyr_*``; otherwise with ``q_*`` added.
        ``meta["orientation_source"]`` says where the orientation comes from
        (:data:`ORIENTATION_SOURCES`); an estimated one also has
        ``meta["attitude_filter"]`` (the method, ``tau_s`` and whether the
        heading is magnetic) and ``meta["global_frame"] = "ENU"``.

    Raises
    ------
    ParameterError
        As :func:`estimate_orientation`.
    """
    cols = set(stream.data.columns)
    if set(_Q) <= cols:
        return stream
    meta: dict[str, Any] = dict(stream.meta)
    found = _log_quaternion(stream)
    if found is not None:
        q, form = found
        meta["orientation_source"] = ORIENTATION_SOURCES[form]
    elif {"acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"} <= cols:
        o = options or AttitudeOptions()
        acc, gyr = _columns(stream, ("acc_x", "acc_y", "acc_z")), _columns(stream, ("gyr_x", "gyr_y", "gyr_z"))
        if (np.isfinite(acc).all(axis=1) & np.isfinite(gyr).all(axis=1)).sum() < 2:
            return stream  # nothing to estimate from: a stage that needs the orientation says so
        mag = _columns(stream, ("mag_x", "mag_y", "mag_z")) if {"mag_x", "mag_y", "mag_z"} <= cols else None
        q = estimate_orientation(stream.t, acc, gyr, mag, options=o)
        magnetic = o.use_mag and mag is not None and bool(np.isfinite(mag).all(axis=1).any())
        meta |= {"orientation_source": ORIENTATION_SOURCES["computed"], "global_frame": "ENU",
                 "attitude_filter": {"method": ATTITUDE_FILTER, "tau_s": o.tau_s, "bias_tau_s": o.bias_tau_s,
                                     "heading": "magnetic" if magnetic else "gyro only (relative to the start)"}}
    else:
        return stream
    data = stream.data.copy()
    for i, c in enumerate(_Q):
        data[c] = q[:, i]
    return Stream(data, {**stream.units, **{c: "1" for c in _Q}}, stream.frame, stream.source, meta)

