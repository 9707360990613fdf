"""Body parameters against thesis 4.3 and the regressions' definitions."""

from __future__ import annotations

import pytest

from trialproc.errors import ParameterError
from trialproc.posture import STANDARD_GRAVITY, anthropometry


def test_thesis_subject_matches_printed_values(thesis_body):
    b = thesis_body
    # (4.21)-(4.25) and (4.90), to the printed precision
    assert round(b.com_height, 3) == 0.982
    assert round(b.ankle_height, 3) == 0.070
    assert round(b.h, 3) == 0.912
    assert round(b.J_COM, 2) == 13.67
    assert round(b.J_A, 2) == 77.98
    assert round(b.h_ot, 3) == 1.579
    assert round(b.open_loop_pole, 2) == 2.98  # (4.27)
    assert b.g == STANDARD_GRAVITY


def test_parallel_axis_and_overrides():
    b = anthropometry(70.0, 1.80, com_height_m=1.00, ankle_height_m=0.08, J_COM_kgm2=12.0, otolith_height_m=1.70)
    assert b.h == pytest.approx(0.92)
    assert pytest.approx(12.0 + 70.0 * 0.92**2, rel=1e-12) == b.J_A
    assert b.h_ot == pytest.approx(1.62)
    assert b.mgh == pytest.approx(70.0 * STANDARD_GRAVITY * 0.92)


def test_matsuo_regression_scales_with_height_and_mass():
    a, b = anthropometry(70.0, 1.70), anthropometry(80.0, 1.90)
    assert pytest.approx(3.44 * (1.90**2 - 1.70**2) + 0.144 * 10.0, rel=1e-12) == b.J_COM - a.J_COM


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass_kg": -77.3, "height_m": 1.754}, "mass_kg: must be finite and > 0"),
        ({"mass_kg": 77.3, "height_m": 0.0}, "height_m: must be finite and > 0"),
        ({"mass_kg": 77.3, "height_m": 175.4}, "height_m: must be a human height in metres"),
        (
            {"mass_kg": 77.3, "height_m": 1.754, "com_height_m": 0.05},
            "com_height_m: the CoM .* must lie above the ankle",
        ),
        (
            {"mass_kg": 77.3, "height_m": 1.754, "com_height_m": 1.9},
            "com_height_m: the CoM .* below the top of the head",
        ),
        ({"mass_kg": 77.3, "height_m": 1.754, "otolith_height_m": 0.9}, "otolith_height_m: the otolith"),
        ({"mass_kg": 20.0, "height_m": 1.0}, "J_COM_kgm2: the Matsuo et al. regression gives"),
        ({"mass_kg": 77.3, "height_m": 1.754, "g": float("nan")}, "g: must be finite"),
    ],
)
def test_non_physical_parameters_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        anthropometry(**kwargs)


def test_com_above_the_ankle_is_the_pendulum_length():
    b = anthropometry(77.3, 1.754, com_above_ankle_m=0.912)
    assert b.h == pytest.approx(0.912) and b.com_height == pytest.approx(0.912 + 0.04 * 1.754)
    parallel_axis = b.J_COM + 77.3 * 0.912**2
    assert abs(b.J_A - parallel_axis) < 1e-9
    with pytest.raises(ParameterError, match="com_above_ankle_m: give the CoM height above the sole or above the "
                                             "ankle, not both"):
        anthropometry(77.3, 1.754, com_above_ankle_m=0.9, com_height_m=1.0)
    with pytest.raises(ParameterError, match="com_above_ankle_m: must be finite and > 0"):
        anthropometry(77.3, 1.754, com_above_ankle_m=-0.9)
