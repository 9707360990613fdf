"""assess_motion: MII counts and risk, personnel criteria and the model comparison of one deck record."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.types import Stream
from trialproc.validation.criteria import mii_risk_level
from trialproc.validation.mii import FACING_RAD, MIIParameters, count_mii
from trialproc.validation.motion_assessment import assess_motion

G = 9.80665
FS = 20.0
T = np.arange(0, 120, 1 / FS)


def _deck(**cols: np.ndarray) -> Stream:
    z = np.zeros_like(T)
    full = {k: cols.get(k, z) for k in ("roll", "pitch", "yaw", "acc_x", "acc_y", "acc_z")}
    units = {k: "rad" if k in ("roll", "pitch", "yaw") else "m/s^2" for k in full}
    return Stream.from_arrays(T, full, units, frame="ship", source="deck")


def _pulses(times: list[float], width: float = 0.5) -> np.ndarray:
    return sum(np.exp(-(((T - t0) / width) ** 2)) for t0 in times)


def test_three_lateral_jerks_are_three_graham_interruptions():
    # each jerk: F_lat = 5 m/s^2 > (b/h) g = 2.45 m/s^2 tips the subject facing port forwards or backwards once
    deck = _deck(acc_y=-5.0 * _pulses([30.0, 60.0, 90.0]))
    res = assess_motion(deck, com_height_m=1.0, facing="port")
    summ = res.summary()
    duration = float(T[-1] - T[0])
    assert summ["graham_per_minute"] == pytest.approx(3 * 60.0 / duration)
    assert summ["graham_risk"] == mii_risk_level(3 * 60.0 / duration).name
    # the table is count_mii's, estimator by estimator
    counts = count_mii(deck, params=MIIParameters(height_m=1.0, facing_rad=FACING_RAD["port"]))
    rows = {r["estimator"]: r for r in summ["table"]}
    assert set(rows) == set(counts.estimators)
    for name, e in counts.estimators.items():
        assert rows[name]["count"] == len(e.times) and rows[name]["model"] == "Graham"
        assert rows[name]["per_minute"] == pytest.approx(len(e.times) * 60.0 / duration)
        assert rows[name]["risk"] == mii_risk_level(rows[name]["per_minute"]).name
    assert summ["notes"] == ["subject CoM height 1.000 m; mu 0.7, b/h 0.25, d/h 0.17"]
    assert "comparison" not in summ and "observed" not in summ
    json.dumps(summ)  # plain data for summary.json


def test_a_still_deck_has_no_interruption_and_passes_every_criterion():
    summ = assess_motion(_deck(), com_height_m=1.0, facing="forward").summary()
    assert summ["graham_per_minute"] == 0.0 and summ["graham_risk"] == "negligible"
    assert all(r["count"] == 0 for r in summ["table"])
    assert summ["criteria"] and all(c["passed"] for c in summ["criteria"])


def test_criteria_of_a_rolling_deck():
    # 12 whole periods of roll with amplitude A: RMS A / sqrt 2; the lateral acceleration a deck-fixed
    # accelerometer feels is g roll, RMS g A / sqrt 2
    A = 0.12
    res = assess_motion(_deck(roll=A * np.sin(2 * np.pi * 0.1 * T)), com_height_m=1.0, facing="port")
    crit = {(c.standard, c.quantity): c for c in res.criteria}
    roll = crit[("stanag4154", "roll")]
    assert roll.value == pytest.approx(A / math.sqrt(2), rel=1e-9) and roll.limit == pytest.approx(math.radians(4))
    assert not roll.passed  # 4.9 deg RMS against 4 deg
    assert crit[("nordforsk:heavy_manual", "roll")].value == pytest.approx(A / math.sqrt(2), rel=1e-9)
    assert crit[("stanag4154", "lateral_acc")].value == pytest.approx(G * A / math.sqrt(2), rel=1e-9)
    assert [c["standard"] for c in res.summary()["criteria"]][:1] == ["stanag4154"]
    low = assess_motion(_deck(roll=0.05 * np.sin(2 * np.pi * 0.1 * T)), com_height_m=1.0, facing="port")
    assert {(c.standard, c.quantity): c for c in low.criteria}[("stanag4154", "roll")].passed


def test_a_measured_lean_is_compared_with_the_predictions():
    deck = _deck(acc_y=-5.0 * _pulses([30.0, 60.0]))
    alpha = Stream.from_arrays(T, {"alpha": 0.3 * _pulses([30.5], 1.0)}, {"alpha": "rad"}, frame="vertical",
                               source="mtx")
    summ = assess_motion(deck, com_height_m=1.0, facing="port", alpha=alpha).summary()
    assert summ["observed"] == 1 and summ["comparison"]["observed"]["source"] == "alpha"
    g = summ["comparison"]["predicted"]["graham"]
    assert (g["count"], g["hits"], g["false_alarms"]) == (2, 1, 1)


def test_bad_inputs_are_named():
    deck = _deck()
    with pytest.raises(ParameterError, match="facing: must be one of 'forward', 'port', 'aft', 'starboard', got 'up'"):
        assess_motion(deck, com_height_m=1.0, facing="up")
    with pytest.raises(ParameterError, match="height_m: must be finite and > 0, got 0.0"):
        assess_motion(deck, com_height_m=0.0, facing="port")
    with pytest.raises(ParameterError, match="task: must be one of"):
        assess_motion(deck, com_height_m=1.0, facing="port", nordforsk_task="fishing")


def test_a_steady_heel_the_band_pass_removed_is_put_back_before_counting():
    # 3 deg of heel and 12 deg of roll at 0.1 Hz: the subject facing forward tips sideways (b/h = 0.25: a tilt
    # of 0.25 rad, 14.3 deg, reaches the threshold g b/h) once per cycle, where 3 + 12 = 15 deg > 14.3 deg;
    # without the heel 12 deg never reaches it
    from trialproc.filters import bandpass

    roll = np.radians(3.0) + np.radians(12.0) * np.sin(2 * np.pi * 0.1 * T)
    raw = _deck(roll=roll)
    filtered = bandpass(raw, low_hz=0.05, high_hz=2.0, columns=["roll"])
    assert abs(np.mean(filtered.column("roll"))) < 1e-9  # the band-pass took the heel away
    on_raw = assess_motion(raw, com_height_m=1.0, facing="forward").summary()
    lost = assess_motion(filtered, com_height_m=1.0, facing="forward").summary()
    kept = assess_motion(filtered, com_height_m=1.0, facing="forward", unfiltered=raw)
    assert on_raw["graham_per_minute"] == pytest.approx(6.0, rel=0.05)  # once per 10 s cycle
    assert lost["graham_per_minute"] == 0.0
    assert kept.summary()["table"] == on_raw["table"]
    assert kept.steady_rad == pytest.approx((math.radians(3.0), 0.0), abs=1e-9)
    assert any("steady heel 3.00 deg" in n for n in kept.summary()["notes"])
    # the personnel criteria stay RMS figures of the motion about its mean
    assert kept.summary()["criteria"] == lost["criteria"]
    bad = raw.with_columns({"roll": np.full_like(T, np.nan)}, {"roll": "rad"})
    with pytest.raises(ParameterError, match="unfiltered: has no finite roll to take the steady heel and trim from"):
        assess_motion(filtered, com_height_m=1.0, facing="forward", unfiltered=bad)
