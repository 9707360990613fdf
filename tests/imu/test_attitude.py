"""Orientation from Acc/Gyr/Mag (trialproc.imu.attitude): synthetic truth, the Xsens filter on real logs, every form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.imu.attitude import AttitudeOptions, estimate_orientation, with_orientation
from trialproc.imu.deck import orientation_from_stream
from trialproc.imu.kinematics import (
    STANDARD_GRAVITY,
    R_enu_from_global,
    euler_rates_to_body_rates,
    euler_to_matrix,
    matrix_to_euler,
    matrix_to_quat,
    quat_to_matrix,
)
from trialproc.io.imu_log import read_trial_imu
from trialproc.types import Stream

Array = np.ndarray

#: an MT Software 2009 export holding Acc/Gyr/Mag and the Xsens filter's quaternion (tests/data/xsens/LICENSE-NOTES.md)
QUAT = "xsens/01_oldMTM_fw2.5.1_50Hz_quat_skinematics_data_xsens.txt"


def _deck(rng: np.random.Generator, *, seconds: float = 120.0, rate: float = 100.0,
          bias: float = 0.002) -> tuple[Array, Array, Array, Array, Array]:
    """A rolling, pitching, yawing deck: times, true R_enu_from_sensor, and noisy acc, gyr, mag."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    w = 2 * np.pi * np.array([0.1, 0.15, 0.02])
    amp = np.radians([5.0, 2.0, 10.0])
    ph = np.array([0.0, 1.0, 2.0])
    ang = amp * np.sin(np.outer(t, w) + ph) + np.array([0.0, 0.0, np.radians(30.0)])
    rates = amp * w * np.cos(np.outer(t, w) + ph)
    R = euler_to_matrix(ang[:, 0], ang[:, 1], ang[:, 2])
    omega, _ = euler_rates_to_body_rates(ang, rates)
    # the deck heaves and sways: 0.5 m/s^2 in ENU at wave frequencies
    a_lin = 0.5 * np.column_stack([np.sin(2 * np.pi * 0.1 * t), np.cos(2 * np.pi * 0.12 * t),
                                   np.sin(2 * np.pi * 0.09 * t + 0.3)])
    up = np.array([0.0, 0.0, STANDARD_GRAVITY])
    acc = np.einsum("nji,nj->ni", R, a_lin + up) + rng.normal(0, 0.02, (len(t), 3))
    gyr = omega + bias + rng.normal(0, 0.002, (len(t), 3))
    field = np.array([0.0, 0.2, -0.4])  # magnetic north along ENU y, dipping down
    mag = np.einsum("nji,j->ni", R, field) + rng.normal(0, 0.002, (len(t), 3))
    return t, R, acc, gyr, mag


def _angle_deg(Ra: Array, Rb: Array) -> Array:
    """Angle of the rotation between two series of matrices, deg."""
    D = np.einsum("nji,njk->nik", Ra, Rb)
    return np.asarray(np.degrees(np.arccos(np.clip((np.trace(D, axis1=1, axis2=2) - 1) / 2, -1, 1))))


def _tilt_deg(Ra: Array, Rb: Array) -> Array:
    """Angle between the up axes the two series see in sensor axes, deg (heading left out)."""
    return np.asarray(np.degrees(np.arccos(np.clip(np.sum(Ra[:, 2, :] * Rb[:, 2, :], axis=1), -1, 1))))


def test_a_rolling_deck_s_attitude_and_heading_are_recovered(rng: np.random.Generator) -> None:
    t, R, acc, gyr, mag = _deck(rng)
    Rq = quat_to_matrix(estimate_orientation(t, acc, gyr, mag))
    tilt = _tilt_deg(Rq, R)
    # 0.5 m/s^2 of deck acceleration would tilt a plain accelerometer vertical by up to 3 deg
    assert np.sqrt(np.mean(tilt**2)) < 0.25 and tilt.max() < 0.6
    assert np.sqrt(np.mean(_angle_deg(Rq, R) ** 2)) < 0.6
    roll, pitch, _ = matrix_to_euler(Rq)
    true_roll, true_pitch, _ = matrix_to_euler(R)
    assert np.abs(np.degrees(roll - true_roll)).max() < 0.4
    assert np.abs(np.degrees(pitch - true_pitch)).max() < 0.4


def test_without_a_magnetometer_the_tilt_is_kept_and_heading_starts_at_zero(rng: np.random.Generator) -> None:
    t, R, acc, gyr, _ = _deck(rng, seconds=60.0, bias=0.0)
    Rq = quat_to_matrix(estimate_orientation(t, acc, gyr))
    assert np.sqrt(np.mean(_tilt_deg(Rq, R) ** 2)) < 0.3
    yaw = np.degrees(np.unwrap(matrix_to_euler(Rq)[2]))
    true_yaw = np.degrees(np.unwrap(matrix_to_euler(R)[2]))
    # relative heading: the true swing about a start that is the gyro's zero, drifting by 1.2 deg in the minute
    assert abs(yaw[0]) < 1e-9
    np.testing.assert_allclose(yaw, true_yaw - true_yaw[0], atol=2.0)


def test_the_gyro_bias_is_learnt(rng: np.random.Generator) -> None:
    t, R, acc, gyr, mag = _deck(rng, seconds=60.0, bias=0.01)  # 0.6 deg/s: 36 deg over the record if integrated
    with_bias = quat_to_matrix(estimate_orientation(t, acc, gyr, mag))
    no_bias = quat_to_matrix(estimate_orientation(t, acc, gyr, mag, options=AttitudeOptions(bias_tau_s=0)))
    assert np.sqrt(np.mean(_tilt_deg(with_bias, R) ** 2)) < 0.3
    # without the integral term the steady pull leaves bias * tau of tilt (0.01 rad/s * 20 s ~ 11 deg, less by mag)
    assert np.sqrt(np.mean(_tilt_deg(no_bias, R) ** 2)) > 3 * np.sqrt(np.mean(_tilt_deg(with_bias, R) ** 2))


def test_missing_samples_stay_missing_and_the_rest_is_unharmed(rng: np.random.Generator) -> None:
    t, R, acc, gyr, mag = _deck(rng, seconds=60.0)
    gyr[1000:1100] = np.nan
    acc[3000] = np.nan
    q = estimate_orientation(t, acc, gyr, mag)
    bad = ~np.all(np.isfinite(q), axis=1)
    assert np.flatnonzero(bad).tolist() == [*range(1000, 1100), 3000]
    # the second of gyro lost while the deck rolls costs a degree or so, for about tau_s on either side
    tilt = _tilt_deg(quat_to_matrix(q[~bad]), R[~bad])
    assert np.sqrt(np.mean(tilt**2)) < 0.5 and np.median(tilt) < 0.3


def test_the_xsens_filter_s_orientation_is_matched_on_a_real_log(shared_data: Path) -> None:
    s = read_trial_imu(shared_data / QUAT, imu_id="x").stream
    cols = {p: np.column_stack([s.column(f"{p}_{a}") for a in "xyz"]) for p in ("acc", "gyr", "mag")}
    q = estimate_orientation(s.t, cols["acc"], cols["gyr"], cols["mag"])
    # MT Software of that era gave the orientation in NWU (x to magnetic north)
    ref = R_enu_from_global("NWU") @ quat_to_matrix(np.column_stack([s.column(f"q_{a}") for a in "wxyz"]))
    est = quat_to_matrix(q)
    tilt = _tilt_deg(est, ref)
    # a sensor turned by hand by up to 60 deg in 19 s: measured 2.2 deg RMS of tilt
    assert np.sqrt(np.mean(tilt**2)) < 3.0 and tilt.max() < 6.0
    dyaw = np.degrees(np.unwrap(matrix_to_euler(est)[2]) - np.unwrap(matrix_to_euler(ref)[2]))
    # heading changes agree within 1.7 deg RMS; the magnetic heading itself differs by 17 deg
    # (the two filters trust this log's disturbed magnetometer differently)
    assert np.std(dyaw) < 3.0 and abs(np.mean(dyaw)) < 20.0


def _stream(cols: dict[str, Array], n: int) -> Stream:
    t = np.arange(n) / 100.0
    units = {k: ("1" if k.startswith(("q_", "rm_")) else "rad") for k in cols}
    return Stream.from_arrays(t, cols, units, frame="sensor:x", source="x")


def test_every_orientation_form_gives_the_same_quaternion(rng: np.random.Generator) -> None:
    t, R, acc, gyr, mag = _deck(rng, seconds=2.0)
    n = len(t)
    roll, pitch, yaw = matrix_to_euler(R)
    rm = {f"rm_{i + 1}{j + 1}": R[:, i, j] for i in range(3) for j in range(3)}
    forms = {"log (rotation matrix)": _stream(rm, n),
             "log (Euler angles)": _stream({"roll": roll, "pitch": pitch, "yaw": yaw}, n)}
    for source, s in forms.items():
        out = with_orientation(s)
        assert out.meta["orientation_source"] == source
        np.testing.assert_allclose(orientation_from_stream(out), R, atol=1e-9)
        q = np.column_stack([out.column(f"q_{a}") for a in "wxyz"])
        np.testing.assert_allclose(np.abs(np.sum(q * matrix_to_quat(R), axis=1)), 1.0, atol=1e-9)
    q0 = matrix_to_quat(R)
    own = _stream({f"q_{a}": q0[:, i] for i, a in enumerate("wxyz")}, n)
    assert with_orientation(own) is own


def test_a_log_without_orientation_gets_one_flagged_as_computed(rng: np.random.Generator) -> None:
    t, R, acc, gyr, _ = _deck(rng, seconds=20.0)
    cols = {f"{p}_{a}": v[:, i] for p, v in (("acc", acc), ("gyr", gyr)) for i, a in enumerate("xyz")}
    units = {k: "m/s^2" if k.startswith("acc") else "rad/s" for k in cols}
    s = Stream.from_arrays(t, cols, units, frame="sensor:x", source="x", meta={"global_frame": "NWU"})
    out = with_orientation(s, options=AttitudeOptions(tau_s=5.0))
    assert out.meta["orientation_source"] == "computed by trialproc"
    assert out.meta["global_frame"] == "ENU"
    f = out.meta["attitude_filter"]
    assert f["tau_s"] == 5.0 and f["heading"] == "gyro only (relative to the start)"
    assert out.units["q_w"] == "1"
    # tau_s = 5 s lets 9 % of the deck's 0.1 Hz acceleration through: about 0.3 deg, plus the bias learning
    assert np.sqrt(np.mean(_tilt_deg(orientation_from_stream(out), R) ** 2)) < 1.0
    bare = Stream.from_arrays(t, {"acc_x": acc[:, 0]}, {"acc_x": "m/s^2"}, frame="sensor:x", source="x")
    assert with_orientation(bare) is bare
    empty = s.replace(data=s.data * np.nan)  # the columns, no value: left to the stage that needs an orientation
    assert with_orientation(empty) is empty


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"options": AttitudeOptions(tau_s=0.0)}, "tau_s"),
    ({"options": AttitudeOptions(bias_tau_s=-1.0)}, r"bias_tau_s: must be >= 0"),
])
def test_bad_options_are_refused(rng: np.random.Generator, kwargs: dict[str, AttitudeOptions], match: str) -> None:
    t, _, acc, gyr, _ = _deck(rng, seconds=1.0)
    with pytest.raises(ParameterError, match=match):
        estimate_orientation(t, acc, gyr, **kwargs)


def test_bad_data_are_refused(rng: np.random.Generator) -> None:
    t, _, acc, gyr, _ = _deck(rng, seconds=1.0)
    with pytest.raises(ParameterError, match=r"gyr: must have shape \(100, 3\) like t, got \(99, 3\)"):
        estimate_orientation(t, acc, gyr[1:])
    with pytest.raises(ParameterError, match="t: must be strictly increasing"):
        estimate_orientation(t[::-1], acc, gyr)
    with pytest.raises(ParameterError, match="need at least 2 samples with both, got 0"):
        estimate_orientation(t, acc, np.full_like(gyr, np.nan))
