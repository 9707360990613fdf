"""Inputs of the postural model: deck motion in the sway plane, and synthetic cases.

Sway plane of a subject facing ``f`` (a horizontal unit vector of the ship
frame, x forward, y port, z up): the sway axis is ``n = f x z``; a positive
rotation about ``n`` tilts ``f`` upward and leans the body *backward*. The
sway inputs are

* ``phi`` [rad]: deck tilt about ``n``, ``atan2(-N.f, N.z)`` with ``N`` the deck
  normal ``R_y(pitch) R_x(roll) e_z`` in the heading-aligned level frame;
* ``a_lat`` [m/s^2]: deck acceleration at the ankle along ``f``;
* ``a_vert`` [m/s^2]: deck acceleration at the ankle along ``z``.

=========  ============  ========  ===========  ==========
facing     f             n         phi (small)  a_lat
=========  ============  ========  ===========  ==========
port       (0, 1, 0)     +x        +roll        +acc_y
starboard  (0, -1, 0)    -x        -roll        -acc_y
forward    (1, 0, 0)     -y        -pitch       +acc_x
aft        (-1, 0, 0)    +y        +pitch       -acc_x
=========  ============  ========  ===========  ==========

"port" is the thesis' case (subject facing the positive lateral direction,
4.2 and 5.5.3), where ``phi`` is the roll angle and ``a_lat`` is ``Y''_A``.
Ship-motion synthesis from RAOs lives in :mod:`trialproc.seakeeping`; here are
only the simple test inputs of the thesis (steps, sinusoids, a sum of
sinusoids from a given spectrum).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_finite, check_option, check_positive
from ..errors import ParameterError
from ..types import Stream

__all__ = ["sway_inputs", "step_input", "sine_input", "irregular_sea_input", "FACINGS", "SWAY_UNITS"]

#: facing direction -> unit vector of the ship frame
FACINGS: dict[str, tuple[float, float, float]] = {
    "port": (0.0, 1.0, 0.0),
    "starboard": (0.0, -1.0, 0.0),
    "forward": (1.0, 0.0, 0.0),
    "aft": (-1.0, 0.0, 0.0),
}
#: units of the sway-plane columns
SWAY_UNITS = {"phi": "rad", "a_lat": "m/s^2", "a_vert": "m/s^2", "r_gamma": "rad", "phi_dot": "rad/s",
              "phi_ddot": "rad/s^2"}

Array = NDArray[np.float64]


def sway_inputs(deck: Stream, *, facing: str, rates: bool = False) -> Stream:
    """Deck motion at the ankle -> sway-plane inputs of the pendulum.

    Parameters
    ----------
    deck : Stream
        Columns ``roll, pitch`` [rad] (``yaw`` is ignored: the facing is
        relative to the ship) and ``acc_x, acc_y, acc_z`` [m/s^2, gravity
        excluded] along the ship axes at the ankle.
    facing : {"port", "starboard", "forward", "aft"}
        Direction the subject faces.
    rates : bool
        Also give ``phi_dot`` [rad/s] and ``phi_ddot`` [rad/s^2] from the
        deck's rate gyro: the body rates ``roll_rate, pitch_rate`` and their
        derivatives ``roll_acc, pitch_acc`` about the sway axis ``n``
        (``phi' = omega . n``, exact to first order in the angles), as thesis
        5.5.3 takes the angular accelerations from the filtered gyro outputs.
        Without them the simulation differentiates ``phi``, which amplifies
        the noise of a measured angle; a synthetic deck made of exact angles
        may leave them out.

    Returns
    -------
    Stream
        Columns ``phi`` [rad], ``a_lat``, ``a_vert`` [m/s^2] (and ``phi_dot``,
        ``phi_ddot`` with ``rates``); frame ``"sway:<facing>"``; same time index.

    Raises
    ------
    ParameterError
        Unknown facing or a missing column.
    """
    check_option("facing", facing, FACINGS)
    f = np.array(FACINGS[facing])
    roll, pitch = deck.column("roll"), deck.column("pitch")
    acc = np.column_stack([deck.column("acc_x"), deck.column("acc_y"), deck.column("acc_z")])
    # deck normal R_y(pitch) R_x(roll) e_z in the heading-aligned level frame
    N = np.column_stack([np.cos(roll) * np.sin(pitch), -np.sin(roll), np.cos(roll) * np.cos(pitch)])
    phi = np.arctan2(-(N @ f), N[:, 2])
    cols = {"phi": phi, "a_lat": acc @ f, "a_vert": acc[:, 2]}
    if rates:
        n = np.cross(f, [0.0, 0.0, 1.0])
        cols["phi_dot"] = n[0] * deck.column("roll_rate") + n[1] * deck.column("pitch_rate")
        cols["phi_ddot"] = n[0] * deck.column("roll_acc") + n[1] * deck.column("pitch_acc")
    return Stream.from_arrays(
        deck.t,
        cols,
        {k: SWAY_UNITS[k] for k in cols},
        frame=f"sway:{facing}",
        source=f"sway_inputs({deck.source})",
        meta={"facing": facing},
    )


def _time(duration_s: float, sample_rate_hz: float) -> Array:
    T = check_positive("duration_s", duration_s)
    fs = check_positive("sample_rate_hz", sample_rate_hz)
    n = int(round(T * fs)) + 1
    return np.arange(n, dtype=np.float64) / fs


def _stream(t: Array, cols: dict[str, Array], what: str) -> Stream:
    return Stream.from_arrays(t, cols, {k: SWAY_UNITS[k] for k in cols}, frame="sway:synthetic", source=what)


def step_input(
    duration_s: float,
    sample_rate_hz: float,
    *,
    phi_rad: float = 0.0,
    a_lat: float = 0.0,
    reference_rad: float = 0.0,
    t_step_s: float = 0.0,
) -> Stream:
    """Steps of deck tilt, lateral acceleration and/or voluntary reference.

    Parameters
    ----------
    duration_s, sample_rate_hz : float
        Length (s) and rate (Hz) of the uniform time grid starting at 0.
    phi_rad : float
        Deck tilt step, rad (Figure 4.34: 5 deg).
    a_lat : float
        Lateral acceleration step, m/s^2 (Figure 4.35: 0.02 g).
    reference_rad : float
        Step of the voluntary lean reference ``r_gamma``, rad (Figure 4.7).
    t_step_s : float
        Time of the step, s; the value switches on at the first sample with
        ``t > t_step_s``.
    """
    t = _time(duration_s, sample_rate_hz)
    on = (t > float(t_step_s)).astype(np.float64)
    cols = {"phi": phi_rad * on, "a_lat": a_lat * on, "a_vert": np.zeros_like(t)}
    if reference_rad:
        cols["r_gamma"] = reference_rad * on
    return _stream(t, cols, "step_input")


def sine_input(
    duration_s: float,
    sample_rate_hz: float,
    *,
    omega: float,
    phi_rad: float = 0.0,
    a_lat: float = 0.0,
    reference_rad: float = 0.0,
    phase_rad: float = 0.0,
) -> Stream:
    """Sinusoidal deck tilt, lateral acceleration and/or voluntary reference.

    Each signal is ``amplitude * sin(omega t + phase_rad)``; ``omega`` in
    rad/s (Figure 4.8: 4 deg at 1.26 rad/s). Amplitudes as in :func:`step_input`.
    """
    t = _time(duration_s, sample_rate_hz)
    w = check_positive("omega", omega)
    s = np.sin(w * t + float(phase_rad))
    cols = {"phi": phi_rad * s, "a_lat": a_lat * s, "a_vert": np.zeros_like(t)}
    if reference_rad:
        cols["r_gamma"] = reference_rad * s
    return _stream(t, cols, "sine_input")


def irregular_sea_input(
    duration_s: float,
    sample_rate_hz: float,
    *,
    omega: Any,
    phi_psd: Any,
    a_lat_psd: Any = None,
    a_vert_psd: Any = None,
    seed: int = 0,
) -> Stream:
    """A simple irregular sea: a sum of sinusoids with random phases.

    Each component ``i`` has the amplitude ``sqrt(2 S(omega_i) d_omega_i)``
    (the usual random-phase realisation of a one-sided spectrum).

    Parameters
    ----------
    duration_s, sample_rate_hz : float
        Length (s) and rate (Hz).
    omega : array_like, shape (n,)
        Increasing angular frequencies, rad/s.
    phi_psd : array_like, shape (n,)
        One-sided spectrum of the deck tilt, rad^2 s/rad.
    a_lat_psd, a_vert_psd : array_like, shape (n,), optional
        Spectra of the accelerations, (m/s^2)^2 s/rad (independent phases).
    seed : int
        Seed of the phases.
    """
    t = _time(duration_s, sample_rate_hz)
    w = check_finite("omega", omega).ravel()
    if w.size < 2 or np.any(np.diff(w) <= 0) or w[0] <= 0:
        raise ParameterError("omega", "must be at least two increasing positive frequencies (rad/s)")
    dw = np.gradient(w)
    rng = np.random.default_rng(seed)
    cols: dict[str, Array] = {}
    for name, psd in (("phi", phi_psd), ("a_lat", a_lat_psd), ("a_vert", a_vert_psd)):
        if psd is None:
            cols[name] = np.zeros_like(t)
            continue
        S = check_finite(f"{name}_psd", psd).ravel()
        if S.shape != w.shape or np.any(S < 0):
            raise ParameterError(f"{name}_psd", f"must be {w.size} non-negative values (one per omega)")
        amp = np.sqrt(2.0 * S * dw)
        ph = rng.uniform(0.0, 2.0 * np.pi, w.size)
        cols[name] = np.sin(np.outer(t, w) + ph) @ amp
    return _stream(t, cols, "irregular_sea_input")
