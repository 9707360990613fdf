"""Deck motion stage: ship IMU log -> ship motion at the sensor and at named points.

The chain follows thesis section 5.5.3: gravity is removed from the measured
proper accelerations, the Euler angles, rates of turn and accelerations are
band-passed (ideal filter by default), and the angular accelerations are the
time derivative of the filtered rates of turn. The translational
acceleration is then carried from the sensor to each named point (e.g. the
subject's ankle) by exact rigid-body kinematics
(:func:`trialproc.imu.kinematics.transfer_acceleration`).

Output columns of every stream (frame ``"ship"``):

=============================== ======== ===============================================
``roll``, ``pitch``, ``yaw``     rad      Z-Y-X Euler angles of the ship frame in ENU
``roll_rate`` ... ``yaw_rate``   rad/s    body rates (gyro) about ship x, y, z
``roll_acc`` ... ``yaw_acc``     rad/s^2  their time derivatives
``acc_x``, ``acc_y``, ``acc_z``  m/s^2    acceleration of the point relative to the
                                          earth, gravity excluded, ship axes
=============================== ======== ===============================================

``acc_y`` is the lateral and ``acc_z`` the vertical deck acceleration. The
``*_rate`` columns are body rates, as the thesis uses the gyro outputs; they
equal the Euler-angle rates only for small angles
(:func:`~trialproc.imu.kinematics.body_rates_to_euler_rates` converts).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_finite, check_option, check_shape
from ..errors import ParameterError
from ..filters import bandpass, bridge_gaps, bridged_mask
from ..types import Stream
from .derivatives import differentiate
from .kinematics import (
    GLOBAL_FRAMES,
    STANDARD_GRAVITY,
    R_enu_from_global,
    euler_to_matrix,
    matrix_to_euler,
    quat_to_matrix,
    remove_gravity,
    transfer_acceleration,
)

__all__ = ["deck_motion", "deck_motion_record", "DeckMotionRecord", "DECK_UNITS", "orientation_from_stream",
           "resolve_global_frame"]

Array = NDArray[np.float64]

#: columns of every deck-motion stream and their units
DECK_UNITS: Mapping[str, str] = {
    **{k: "rad" for k in ("roll", "pitch", "yaw")},
    **{f"{k}_rate": "rad/s" for k in ("roll", "pitch", "yaw")},
    **{f"{k}_acc": "rad/s^2" for k in ("roll", "pitch", "yaw")},
    **{f"acc_{a}": "m/s^2" for a in "xyz"},
}

_ANGLES = ("roll", "pitch", "yaw")
_RM = tuple(f"rm_{i}{j}" for i in "123" for j in "123")


def orientation_from_stream(stream: Stream) -> Array:
    """``R_global_from_sensor`` per sample from ``q_*`` or ``roll/pitch/yaw`` columns.

    Parameters
    ----------
    stream : Stream
        Canonical Xsens columns: ``q_w, q_x, q_y, q_z`` (preferred), Z-Y-X
        Euler ``roll, pitch, yaw`` in rad, or the matrix ``rm_11 .. rm_33``.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        NaN for samples whose orientation is missing.
    """
    cols = set(stream.data.columns)
    n = len(stream)
    R = np.full((n, 3, 3), np.nan)
    if {"q_w", "q_x", "q_y", "q_z"} <= cols:
        q = np.column_stack([stream.column(f"q_{a}") for a in "wxyz"])
        ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(np.nan_to_num(q), axis=1) > 0)
        R[ok] = quat_to_matrix(q[ok])
    elif set(_ANGLES) <= cols:
        e = np.column_stack([stream.column(a) for a in _ANGLES])
        ok = np.all(np.isfinite(e), axis=1)
        R[ok] = euler_to_matrix(e[ok, 0], e[ok, 1], e[ok, 2])
    elif set(_RM) <= cols:
        # rm_ij is row i, column j of R_global_from_sensor (checked on MT Manager exports)
        m = np.stack([stream.column(c) for c in _RM], axis=1).reshape(n, 3, 3)
        ok = np.all(np.isfinite(m), axis=(1, 2))
        R[ok] = m[ok]
    else:
        raise ParameterError(
            "ship_imu",
            f"needs orientation columns q_w..q_z, roll/pitch/yaw or rm_11..rm_33; {stream.source!r} has {sorted(cols)}",
        )
    return R


def resolve_global_frame(global_frame: str, ship_imu: Stream) -> str:
    """The Xsens global frame to use: ``global_frame``, or for ``"auto"`` what the log says (ENU if nothing).

    Raises
    ------
    ParameterError
        Not one of ``ENU``, ``NED``, ``NWU`` (or ``auto``), given or found in the log.
    """
    frame = str(ship_imu.meta.get("global_frame", "ENU")) if global_frame == "auto" else str(global_frame)
    return str(check_option("global_frame", frame.upper(), GLOBAL_FRAMES))


def _vectors(stream: Stream, prefix: str) -> Array:
    names = [f"{prefix}_{a}" for a in "xyz"]
    missing = [c for c in names if c not in stream.data.columns]
    if missing:
        raise ParameterError("ship_imu", f"{stream.source!r} lacks column(s) {missing}")
    return np.column_stack([stream.column(c) for c in names])


def _check_rotation(R: Array) -> Array:
    R = check_finite("R_ship_from_sensor", check_shape("R_ship_from_sensor", R, (3, 3)))
    err = float(np.abs(R @ R.T - np.eye(3)).max())
    if err > 1e-6 or np.linalg.det(R) < 0:
        why = f"must be a proper rotation (orthonormal, det +1); |R R^T - I| = {err:.2g}"
        raise ParameterError("R_ship_from_sensor", why)
    return R


def _ship_quantities(ship_imu: Stream, R_ship_from_sensor: Array, global_frame: str, g: float) -> dict[str, Array]:
    """Angles, body rates and sensor acceleration in ship axes, unfiltered."""
    R_enu_from_sensor = R_enu_from_global(global_frame) @ orientation_from_stream(ship_imu)
    R_enu_from_ship = R_enu_from_sensor @ R_ship_from_sensor.T
    ok = np.all(np.isfinite(R_enu_from_ship), axis=(1, 2))
    n = len(ship_imu)
    angles = np.full((n, 3), np.nan)
    roll, pitch, yaw = matrix_to_euler(R_enu_from_ship[ok])
    angles[ok] = np.column_stack([roll, pitch, np.unwrap(yaw)])
    omega = _vectors(ship_imu, "gyr") @ R_ship_from_sensor.T
    f = _vectors(ship_imu, "acc")
    acc = np.full((n, 3), np.nan)
    a_enu = remove_gravity(f[ok], R_enu_from_sensor[ok], g=g)
    acc[ok] = np.einsum("nji,nj->ni", R_enu_from_ship[ok], a_enu)
    return {"angles": angles, "omega": omega, "acc": acc}


def deck_motion(
    ship_imu: Stream,
    *,
    position_sensor_m: Any,
    R_ship_from_sensor: Any,
    global_frame: str,
    points: Mapping[str, Any],
    band_hz: tuple[float, float] | None = None,
    filter: str = "ideal",
    filter_order: int = 4,
    derivative: str | None = None,
    g: float = STANDARD_GRAVITY,
    strict: bool = False,
) -> dict[str, Stream]:
    """Ship motion at the IMU and at named points of the deck.

    Parameters
    ----------
    ship_imu : Stream
        Canonical Xsens columns (:mod:`trialproc.io.xsens_log`): ``acc_*``
        (specific force, m/s^2, sensor axes), ``gyr_*`` (rad/s, sensor axes)
        and ``q_*``, ``roll/pitch/yaw`` or ``rm_*`` (sensor in the global frame).
    position_sensor_m : array_like, shape (3,)
        IMU position in the ship frame, m.
    R_ship_from_sensor : array_like, shape (3, 3)
        Mounting rotation of the IMU (``v_ship = R @ v_sensor``).
    global_frame : {"ENU", "NED", "NWU", "auto"}
        Xsens global frame of the orientation columns; ``"auto"`` takes the
        log's own ``meta["global_frame"]``, else ENU (:func:`resolve_global_frame`).
    points : mapping of str to array_like, shape (3,)
        Named points in the ship frame, m (e.g. ``{"subject": ankle_position_m}``).
    band_hz : (float, float), optional
        Band-pass applied to angles, rates and accelerations; ``None`` =
        unfiltered; a low edge of 0 makes it a low-pass (the mean heel, trim
        and heading stay).
    filter : {"ideal", "butterworth"}
        Band-pass method (:func:`trialproc.filters.bandpass`).
    filter_order : int
        Butterworth order per pass (1-12; ignored by the ideal filter).
    derivative : {"central", "spectral"}, optional
        How ``*_acc`` angular accelerations are taken from the rates; default
        ``"spectral"`` inside the band with the ideal filter, else ``"central"``.
    g : float
        Gravity magnitude, m/s^2.
    strict : bool
        Raise instead of leaving NaN when a gap-free segment is too short to
        band-pass (:func:`trialproc.filters.bandpass`).

    Returns
    -------
    dict of str to Stream
        ``"sensor"`` and one entry per point, columns :data:`DECK_UNITS`,
        frame ``"ship"``; NaN where the input is missing, apart from short
        gaps bridged by interpolation (:func:`trialproc.filters.bridge_gaps`):
        then ``meta["bridged_share"]`` is the share of the samples that are
        interpolated or border an interpolated one, and
        ``meta["bridged_samples"]`` their positions.

    Raises
    ------
    ParameterError
        Missing columns, a non-rotation mounting matrix, a point named
        ``"sensor"``, bad positions or filter settings.

    Notes
    -----
    Thesis section 5.5.3; rigid-body transfer ``a_P = a_O + omega_dot x r +
    omega x (omega x r)`` (the exact form of eq. 1.19-1.20).
    """
    p_sensor = check_finite("position_sensor_m", check_shape("position_sensor_m", position_sensor_m, (3,)))
    R_ss = _check_rotation(np.asarray(R_ship_from_sensor, dtype=np.float64))
    global_frame = resolve_global_frame(global_frame, ship_imu)
    check_option("filter", filter, ("ideal", "butterworth"))
    if derivative is None:
        derivative = "spectral" if (filter == "ideal" and band_hz is not None) else "central"
    check_option("derivative", derivative, ("central", "spectral"))
    if band_hz is not None and (len(band_hz) != 2 or not all(np.isfinite(np.asarray(band_hz, dtype=float)))):
        raise ParameterError("band_hz", f"must be (low_hz, high_hz) in Hz, got {band_hz!r}")
    if "sensor" in points:
        raise ParameterError("points", "the name 'sensor' is reserved for the IMU position")
    pos = {
        name: check_finite(f"points[{name!r}]", check_shape(f"points[{name!r}]", p, (3,)))
        for name, p in points.items()
    }
    q = _ship_quantities(ship_imu, R_ss, str(global_frame).upper(), g)
    cols: dict[str, Array] = {}
    for i, a in enumerate(_ANGLES):
        cols[a] = q["angles"][:, i]
        cols[f"{a}_rate"] = q["omega"][:, i]
    for i, a in enumerate("xyz"):
        cols[f"acc_{a}"] = q["acc"][:, i]
    units = {k: DECK_UNITS[k] for k in cols}
    base = Stream.from_arrays(ship_imu.t, cols, units, frame="ship", source=f"deck:{ship_imu.source}")
    if band_hz is not None:
        base = bandpass(base, low_hz=float(band_hz[0]), high_hz=float(band_hz[1]), method=filter, order=filter_order,
                        strict=strict)
    omega = np.column_stack([base.column(f"{a}_rate") for a in _ANGLES])
    spectral_band = tuple(band_hz) if (band_hz is not None and derivative == "spectral") else None
    omega_dot = differentiate(omega, base.t, method=derivative, band_hz=spectral_band)  # type: ignore[arg-type]
    a_sensor = np.column_stack([base.column(f"acc_{a}") for a in "xyz"])
    bridged = bridged_mask(base) | bridge_gaps(base.t, omega).flagged()
    meta: dict[str, Any] = {
        "global_frame": str(global_frame).upper(),
        "earth_frame": "ENU",
        "band_hz": None if band_hz is None else [float(band_hz[0]), float(band_hz[1])],
        "filter": filter if band_hz is not None else None,
        "derivative": derivative,
        "R_ship_from_sensor": R_ss.tolist(),
    }
    if bridged.any():
        # only then: a gap-free record's metadata stays what it was
        meta["bridged_share"] = float(bridged.mean())
        meta["bridged_samples"] = np.flatnonzero(bridged).tolist()
    out: dict[str, Stream] = {}
    for name, p in [("sensor", p_sensor), *pos.items()]:
        a_p = transfer_acceleration(a_sensor, omega, omega_dot, p - p_sensor)
        c = {k: base.column(k) for k in (*_ANGLES, *(f"{a}_rate" for a in _ANGLES))}
        c.update({f"{a}_acc": omega_dot[:, i] for i, a in enumerate(_ANGLES)})
        c.update({f"acc_{a}": a_p[:, i] for i, a in enumerate("xyz")})
        out[name] = Stream.from_arrays(
            base.t, c, {k: DECK_UNITS[k] for k in c}, frame="ship", source=f"deck:{ship_imu.source}:{name}",
            meta={**meta, "point": name, "position_m": p.tolist()},
        )
    return out


@dataclass(frozen=True)
class DeckMotionRecord:
    """What the ``deck_motion`` stage writes: the deck motion at the sensor and the points, and before the band-pass.

    Attributes
    ----------
    streams : Mapping[str, Stream]
        ``"sensor"`` and one entry per point, band-passed, then
        ``"<point>_unfiltered"`` for each point: the same motion without the
        band-pass (the report's before/after figures). Columns :data:`DECK_UNITS`.
    band_hz : (float, float) or None
    filter : str
    filter_order : int
    """

    streams: Mapping[str, Stream]
    band_hz: tuple[float, float] | None
    filter: str
    filter_order: int

    def bridged_share(self) -> float:
        """Share of the band-passed samples at the sensor that rest on bridged input (0 without gaps)."""
        return float(self.streams["sensor"].meta.get("bridged_share", 0.0))

    def rms(self) -> dict[str, dict[str, float]]:
        """RMS (finite samples; NaN if none) of roll, pitch and the accelerations of every stream."""
        return {name: {c: _rms(s.column(c)) for c in ("roll", "pitch", "acc_x", "acc_y", "acc_z") if c in s.data}
                for name, s in self.streams.items()}


def _rms(x: Array) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")


def deck_motion_record(
    ship_imu: Stream,
    *,
    position_sensor_m: Any,
    R_ship_from_sensor: Any,
    global_frame: str,
    points: Mapping[str, Any],
    band_hz: tuple[float, float] | None,
    filter: str = "ideal",
    filter_order: int = 4,
) -> DeckMotionRecord:
    """:func:`deck_motion` band-passed, plus each point's motion before the band-pass.

    Parameters
    ----------
    ship_imu, position_sensor_m, R_ship_from_sensor, global_frame, points, band_hz, filter, filter_order
        As in :func:`deck_motion` (``global_frame="auto"``: the log's own).

    Returns
    -------
    DeckMotionRecord

    Raises
    ------
    ParameterError
        As :func:`deck_motion`.
    """
    common: dict[str, Any] = dict(position_sensor_m=position_sensor_m, R_ship_from_sensor=R_ship_from_sensor,
                                  global_frame=resolve_global_frame(global_frame, ship_imu), points=points)
    streams = deck_motion(ship_imu, band_hz=band_hz, filter=filter, filter_order=filter_order, **common)
    raw = deck_motion(ship_imu, band_hz=None, **common)
    for name in points:
        streams[f"{name}_unfiltered"] = raw[name]
    band = None if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
    return DeckMotionRecord(streams, band, filter, filter_order)
