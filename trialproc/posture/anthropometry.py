"""Body parameters of the single-link inverted pendulum (thesis section 4.3).

The subject is reduced to a rigid body rotating about the ankle joint. Its
parameters follow from body mass and height by published regressions, each
overridable by a measured value (for instance the CoM height from the
21-marker static capture):

=====================  ===================================  ==========================
quantity               formula                              source
=====================  ===================================  ==========================
CoM height (ground)    ``h_COM = 0.56 H``                   Gambino et al. 2006, (4.21)
ankle height           ``h_A = 0.04 H``                     Winter 2005 after Drillis
                                                            & Contini 1966, (4.22)
CoM above the ankle    ``h = h_COM - h_A``                  (4.23)
inertia about the CoM  ``J_COM = 3.44 H^2 + 0.144 m - 8.04`` Matsuo et al. 1995, (4.24)
inertia at the ankle   ``J_A = J_COM + m h^2``              parallel-axis theorem, (4.25)
otolith above ankle    ``h_ot = (0.94 - 0.04) H``           Drillis & Contini 1966 via
                                                            Winter 2005, (4.90)
=====================  ===================================  ==========================

Heights are in metres, mass in kg, inertias in kg m^2.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from .._check import check_positive
from ..errors import ParameterError

__all__ = ["BodyParams", "anthropometry", "STANDARD_GRAVITY", "THESIS_SUBJECT"]

#: standard gravity, m/s^2 (CGPM 1901); the thesis' printed gains need exactly this value
STANDARD_GRAVITY = 9.80665

#: the archetypal mid-size man of thesis (4.19)-(4.20): mass kg, height m [Moss et al. 2000]
THESIS_SUBJECT = (77.3, 1.754)

# regression coefficients, cited in the module docstring
_COM_FRACTION = 0.56  # Gambino et al. 2006
_ANKLE_FRACTION = 0.04  # Winter 2005, Drillis & Contini 1966
_OTOLITH_FRACTION = 0.94  # ear height / body height, Drillis & Contini 1966
_MATSUO = (3.44, 0.144, -8.04)  # J_COM = a H^2 + b m + c, Matsuo et al. 1995 (supine, sagittal)


@dataclass(frozen=True)
class BodyParams:
    """Parameters of the inverted pendulum standing on the deck.

    Attributes
    ----------
    m : float
        Body mass, kg.
    height : float
        Body height ``H``, m.
    com_height : float
        Height of the CoM above the sole ``h_COM``, m.
    ankle_height : float
        Height of the ankle joint above the sole ``h_A``, m.
    h : float
        Distance CoM - ankle joint, m (4.23).
    J_COM : float
        Sagittal moment of inertia about the CoM, kg m^2 (4.24).
    J_A : float
        Moment of inertia about the ankle joint, kg m^2 (4.25).
    h_ot : float
        Height of the otolith organ above the ankle joint, m (4.90).
    g : float
        Gravitational acceleration, m/s^2.
    """

    m: float
    height: float
    com_height: float
    ankle_height: float
    h: float
    J_COM: float
    J_A: float
    h_ot: float
    g: float

    @property
    def mgh(self) -> float:
        """Gravitational stiffness ``m g h``, N m/rad (4.4 linearised)."""
        return self.m * self.g * self.h

    @property
    def open_loop_pole(self) -> float:
        """``sqrt(m g h / J_A)``, rad/s: the unstable pole of (4.26)-(4.27)."""
        return math.sqrt(self.mgh / self.J_A)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (SI units)."""
        return asdict(self)


def anthropometry(
    mass_kg: float,
    height_m: float,
    *,
    com_height_m: float | None = None,
    ankle_height_m: float | None = None,
    com_above_ankle_m: float | None = None,
    J_COM_kgm2: float | None = None,
    otolith_height_m: float | None = None,
    g: float = STANDARD_GRAVITY,
) -> BodyParams:
    """Body parameters from mass and height, thesis (4.19)-(4.25) and (4.90).

    Parameters
    ----------
    mass_kg : float
        Body mass, kg.
    height_m : float
        Body height, m.
    com_height_m : float, optional
        Measured CoM height above the sole, m; default ``0.56 H`` [Gambino 2006].
    ankle_height_m : float, optional
        Measured ankle height above the sole, m; default ``0.04 H`` [Winter 2005].
    com_above_ankle_m : float, optional
        Measured CoM height above the ankle joint ``h``, m (what
        ``[subject].com_height_m`` gives): the pendulum's length itself; the
        CoM above the sole is then ``h + h_A``. Excludes ``com_height_m``.
    J_COM_kgm2 : float, optional
        Measured moment of inertia about the CoM, kg m^2; default the
        regression of Matsuo et al. (1995), (4.24).
    otolith_height_m : float, optional
        Otolith height above the sole, m; default ``0.94 H``.
    g : float
        Gravity, m/s^2 (standard gravity by default).

    Returns
    -------
    BodyParams

    Raises
    ------
    ParameterError
        For a non-physical value (non-positive mass or height, CoM below the
        ankle, otolith below the CoM, non-positive inertia).

    Examples
    --------
    >>> body = anthropometry(77.3, 1.754)
    >>> round(body.J_A, 2)
    77.98
    """
    m = check_positive("mass_kg", mass_kg)
    H = check_positive("height_m", height_m)
    gg = check_positive("g", g)
    if H > 3.0:
        raise ParameterError("height_m", f"must be a human height in metres (< 3 m), got {height_m!r}")
    h_a = _ANKLE_FRACTION * H if ankle_height_m is None else check_positive("ankle_height_m", ankle_height_m)
    if com_above_ankle_m is not None:
        if com_height_m is not None:
            raise ParameterError("com_above_ankle_m", "give the CoM height above the sole or above the ankle, not both")
        h_com = check_positive("com_above_ankle_m", com_above_ankle_m) + h_a
    else:
        h_com = _COM_FRACTION * H if com_height_m is None else check_positive("com_height_m", com_height_m)
    if h_com <= h_a:
        raise ParameterError("com_height_m", f"the CoM ({h_com:.3f} m) must lie above the ankle ({h_a:.3f} m)")
    if h_com >= H:
        raise ParameterError("com_height_m", f"the CoM ({h_com:.3f} m) must lie below the top of the head ({H:.3f} m)")
    h = h_com - h_a
    if J_COM_kgm2 is None:
        a, b, c = _MATSUO
        j_com = a * H * H + b * m + c
        if j_com <= 0:
            raise ParameterError(
                "J_COM_kgm2",
                f"the Matsuo et al. regression gives {j_com:.2f} kg m^2 for {m} kg, {H} m; give a measured value",
            )
    else:
        j_com = check_positive("J_COM_kgm2", J_COM_kgm2)
    h_ot_ground = (
        _OTOLITH_FRACTION * H if otolith_height_m is None else check_positive("otolith_height_m", otolith_height_m)
    )
    if h_ot_ground <= h_com:
        raise ParameterError(
            "otolith_height_m", f"the otolith ({h_ot_ground:.3f} m) must lie above the CoM ({h_com:.3f} m)"
        )
    return BodyParams(
        m=m,
        height=H,
        com_height=h_com,
        ankle_height=h_a,
        h=h,
        J_COM=j_com,
        J_A=j_com + m * h * h,
        h_ot=h_ot_ground - h_a,
        g=gg,
    )
