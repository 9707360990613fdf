"""The trial's moving frames and GPS track for Foxglove and ROS users (REP 103/105 names).

Frames: ``world`` (ENU, REP 103: x east, y north, z up; origin at the first
GPS fix, or the ship's own origin without a fix), ``ship`` (x forward, y port,
z up), ``person`` (the measured inverted pendulum: origin at the ankle, z
along the body axis, leaning by gamma about the sway axis) and
``person_simulated`` (the same from the model's gamma).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..biomech.angles import sway_axis
from ..biomech.rotations import R_from_euler_zyx
from ..imu.kinematics import matrix_to_quat
from ..io.mcap_out import GpsTrack, TransformTrack
from ..types import Stream

__all__ = ["ship_transforms", "person_transforms", "gps_track", "enu_from_geodetic", "EARTH_RADIUS_M", "camera_clock",
           "trial_transforms"]

#: WGS-84 equatorial radius, m (the local tangent plane of a ship's track: a few km at most)
EARTH_RADIUS_M = 6378137.0
_GEO = ("lat", "lon", "alt")


def _valid_fixes(imu: Stream | None) -> NDArray[np.bool_] | None:
    if imu is None or not set(_GEO) <= set(imu.data.columns):
        return None
    ok = np.all(np.isfinite(imu.data[list(_GEO)].to_numpy()), axis=1)
    return ok if ok.any() else None


def _thin_step(t: NDArray[np.float64], max_rate_hz: float) -> int:
    """Every how many samples to keep so ``t`` is at most ``max_rate_hz``."""
    if len(t) < 2:
        return 1
    return max(1, int(round(1.0 / (max_rate_hz * float(np.median(np.diff(t)))))))


def enu_from_geodetic(lat_deg: NDArray[np.float64], lon_deg: NDArray[np.float64], alt_m: NDArray[np.float64],
                      origin: Sequence[float]) -> NDArray[np.float64]:
    """East, north, up (m) of geodetic points from ``origin = (lat, lon, alt)`` on the local tangent plane.

    The equirectangular approximation: under 1 mm error per km from the origin
    at the latitudes ships work in, far below a GPS fix's metres.
    """
    lat0, lon0, alt0 = (float(v) for v in origin)
    east = np.radians(np.asarray(lon_deg) - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    north = np.radians(np.asarray(lat_deg) - lat0) * EARTH_RADIUS_M
    return np.column_stack([east, north, np.asarray(alt_m) - alt0])


def ship_transforms(deck: Stream, *, imu: Stream | None = None, sensor_position_m: Sequence[float] = (0, 0, 0),
                    max_rate_hz: float = 50.0) -> TransformTrack:
    """``world -> ship``: the ship's attitude from the MTi-G and, with a GPS fix, its position.

    Parameters
    ----------
    deck : Stream
        Ship attitude ``roll, pitch, yaw`` (rad, Z-Y-X Euler angles of the ship
        frame in ENU, trial clock): ``ship_at_subject_unfiltered`` or ``ship_at_sensor``.
    imu : Stream, optional
        The ship IMU on the trial clock with ``lat, lon`` (deg) and ``alt`` (m).
    sensor_position_m : (3,) floats
        The GPS antenna (the MTi-G) in the ship frame, m: the ship's origin is
        placed so the antenna is where the fix says.
    max_rate_hz : float
        The track is thinned to at most this rate (a viewer needs no more).

    Returns
    -------
    TransformTrack
    """
    t = deck.t
    keep = slice(None, None, _thin_step(t, max_rate_hz))
    R = R_from_euler_zyx(deck.column("roll")[keep], deck.column("pitch")[keep], deck.column("yaw")[keep])
    q = matrix_to_quat(R)  # (w, x, y, z)
    xyz = np.zeros((len(q), 3))
    ok = _valid_fixes(imu)
    if imu is not None and ok is not None:
        geo = imu.data[list(_GEO)].to_numpy()[ok]
        enu = enu_from_geodetic(geo[:, 0], geo[:, 1], geo[:, 2], geo[0])
        ti = imu.t[ok]
        antenna = np.column_stack([np.interp(t[keep], ti, enu[:, k]) for k in range(3)])
        xyz = antenna - R @ np.asarray(sensor_position_m, dtype=float)
    return TransformTrack("world", "ship", t[keep], xyz, q)


def person_transforms(gamma_t: NDArray[np.float64], gamma: NDArray[np.float64], *, facing: str,
                      ankle_m: Sequence[float], child: str = "person") -> TransformTrack:
    """``ship -> person``: the inverted pendulum at the ankle, leaning by gamma from the deck normal.

    Parameters
    ----------
    gamma_t, gamma : ndarray, shape (n,)
        Trial time (s) and the lean from the deck normal (rad, thesis gamma; positive about the sway axis).
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces (fixes the sway axis, :func:`trialproc.biomech.angles.sway_axis`).
    ankle_m : (3,) floats
        The ankle in the ship frame, m.
    child : str
        The frame's name.
    """
    a = sway_axis(facing)
    g = np.asarray(gamma, dtype=float)
    keep = np.isfinite(g)
    half = 0.5 * g[keep]
    q = np.column_stack([np.cos(half), np.outer(np.sin(half), a)])
    xyz = np.tile(np.asarray(ankle_m, dtype=float), (int(keep.sum()), 1))
    return TransformTrack("ship", child, np.asarray(gamma_t, dtype=float)[keep], xyz, q)


def gps_track(imu: Stream | None, *, max_rate_hz: float = 5.0) -> GpsTrack | None:
    """The valid GPS fixes of the ship IMU (trial clock), thinned to ``max_rate_hz``; None without a fix."""
    ok = _valid_fixes(imu)
    if imu is None or ok is None:
        return None
    t = imu.t[ok]
    geo = imu.data[list(_GEO)].to_numpy()[ok]
    step = _thin_step(t, max_rate_hz)
    return GpsTrack("gps", t[::step], geo[::step, 0], geo[::step, 1], geo[::step, 2])


def camera_clock(led: Stream | None) -> tuple[float, float] | None:
    """``(offset_s, rate)`` with trial time = offset + rate x video time, from a camera's synchronised LED track.

    The track (``led_<camera>``) holds both clocks per field (``t`` and
    ``t_device``); their straight line is the clock map the sync fitted.
    None without a track (a camera whose clock is unknown).
    """
    if led is None or "t_device" not in led.data.columns or len(led.t) < 2:
        return None
    rate, offset = np.polyfit(led.column("t_device"), led.t, 1)
    return float(offset), float(rate)


def trial_transforms(streams: Mapping[str, Stream], *, facing: str, ankle_m: Sequence[float],
                     sensor_position_m: Sequence[float]) -> list[TransformTrack]:
    """Every moving frame the streams give: ``world -> ship``, ``ship -> person`` and ``ship -> person_simulated``.

    Parameters
    ----------
    streams : mapping of name to Stream
        ``out/streams``: the ship's attitude (``ship_at_subject_unfiltered`` or
        ``ship_at_sensor``), ``imu_ship_trial`` (GPS), ``alpha_measured`` with
        ``phi`` (gamma = alpha - phi, thesis 5.5) and ``simulation`` (gamma).
    facing, ankle_m, sensor_position_m
        The manifest's ``[subject].facing``, ``[subject].ankle_position_m`` and the ship IMU's ``position_m``.
    """
    out: list[TransformTrack] = []
    deck = streams.get("ship_at_subject_unfiltered", streams.get("ship_at_sensor"))
    if deck is not None and {"roll", "pitch", "yaw"} <= set(deck.data.columns):
        out.append(ship_transforms(deck, imu=streams.get("imu_ship_trial"), sensor_position_m=sensor_position_m))
    alpha, phi = streams.get("alpha_measured"), streams.get("phi")
    if alpha is not None and phi is not None:
        gamma = alpha.column("alpha") - np.interp(alpha.t, phi.t, phi.column("phi"), left=np.nan, right=np.nan)
        out.append(person_transforms(alpha.t, gamma, facing=facing, ankle_m=ankle_m))
    sim = streams.get("simulation")
    if sim is not None and "gamma" in sim.data.columns:
        out.append(person_transforms(sim.t, sim.column("gamma"), facing=facing, ankle_m=ankle_m,
                                     child="person_simulated"))
    return out
