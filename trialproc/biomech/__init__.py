"""trialproc.biomech: the 21-marker body CoM (Winter's 14 segments) and the lean angles gamma and alpha."""

from .angles import (
    alpha_from_imu,
    check_alpha_gamma_phi,
    check_inverted_pendulum,
    gamma_from_led,
    lean_from_deck_sensor,
    phi_from_ship_attitude,
)
from .com import ComResult, estimate_com
from .segments import MARKERS, SEGMENTS

__all__ = [
    "MARKERS",
    "SEGMENTS",
    "ComResult",
    "estimate_com",
    "gamma_from_led",
    "alpha_from_imu",
    "lean_from_deck_sensor",
    "phi_from_ship_attitude",
    "check_alpha_gamma_phi",
    "check_inverted_pendulum",
]
