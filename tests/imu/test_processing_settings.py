"""The documented ``[processing]``, ``[model]`` and ``[mii]`` settings change what ``trialproc process`` writes.

An IMU-only trial (the sample trial's ship IMU) through the IMU, model and MII
stages; each setting is checked against the library function the stage runs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from trialproc.cli import main
from trialproc.imu.deck import deck_motion_record
from trialproc.io.streams import read_stream

R_SHIP_FROM_SENSOR = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # the sample ship IMU's (conftest)


@pytest.fixture
def process(tmp_path, imu_only_trial_writer):
    """``process(extra_toml)``: a fresh IMU-only trial with ``extra_toml`` added to trial.toml, processed."""
    count = iter(range(100))

    def run(extra: str = "") -> Path:
        trial = tmp_path / f"trial{next(count)}"
        pipe = imu_only_trial_writer(trial, stages=("ingest_imu", "deck_motion", "posture", "mii"), extra=extra)
        assert main(["process", str(trial), "--pipeline", str(pipe), "--quiet"]) == 0
        return trial / "out"

    return run


def _deck(out: Path, **settings: object) -> dict[str, np.ndarray]:
    """What the library gives for these settings on the ingested log, to compare with what the stage wrote."""
    rec = deck_motion_record(read_stream(out / "streams" / "imu_ship.parquet"), position_sensor_m=[1.1, 0.35, 0.9],
                             R_ship_from_sensor=R_SHIP_FROM_SENSOR, global_frame="auto",
                             points={"subject": [2.0, -0.1, 0.9]}, **settings)  # type: ignore[arg-type]
    return {k: s.data.to_numpy() for k, s in rec.streams.items()}


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_filter_and_filter_order_reach_the_deck_motion_and_the_model(process):
    ideal = process()
    b2 = process('[processing]\nband_hz = [0.083, 2.0]\nfilter = "butterworth"\nfilter_order = 2\n')
    b4 = process('[processing]\nband_hz = [0.083, 2.0]\nfilter = "butterworth"\nfilter_order = 4\n')
    subj = {k: read_stream(o / "streams" / "ship_at_subject.parquet").data.to_numpy() for k, o in
            (("ideal", ideal), ("b2", b2), ("b4", b4))}
    # each is the library's result for its own settings: the order is not dropped on the way
    np.testing.assert_array_equal(subj["ideal"], _deck(ideal, band_hz=(0.083, 2.0))["subject"])
    np.testing.assert_array_equal(subj["b2"], _deck(b2, band_hz=(0.083, 2.0), filter="butterworth",
                                                    filter_order=2)["subject"])
    np.testing.assert_array_equal(subj["b4"], _deck(b4, band_hz=(0.083, 2.0), filter="butterworth",
                                                    filter_order=4)["subject"])
    assert np.nanmax(np.abs(subj["b2"] - subj["b4"])) > 1e-4 and np.nanmax(np.abs(subj["b4"] - subj["ideal"])) > 1e-4
    s2, s4 = _summary(b2), _summary(b4)
    assert (s2["deck_motion"]["filter"], s2["deck_motion"]["filter_order"]) == ("butterworth", 2)
    assert s4["deck_motion"]["filter_order"] == 4
    assert s2["deck_motion"]["ship_at_subject"] != s4["deck_motion"]["ship_at_subject"]
    # the model is driven by that deck motion
    sim2 = read_stream(b2 / "streams" / "simulation.parquet").column("alpha")
    sim4 = read_stream(b4 / "streams" / "simulation.parquet").column("alpha")
    assert np.abs(sim2 - sim4).max() > 1e-6
    # the unfiltered motion does not depend on the filter
    raw = [read_stream(o / "streams" / "ship_at_subject_unfiltered.parquet").data.to_numpy() for o in (ideal, b2)]
    np.testing.assert_array_equal(raw[0], raw[1])


@pytest.mark.parametrize("method", ["ideal", "butterworth"])
def test_a_band_from_zero_is_a_low_pass(process, method):
    low = process(f'[processing]\nband_hz = [0.0, 2.0]\nfilter = "{method}"\n')
    band = process(f'[processing]\nband_hz = [0.083, 2.0]\nfilter = "{method}"\n')
    raw = read_stream(low / "streams" / "ship_at_subject_unfiltered.parquet")
    lp = read_stream(low / "streams" / "ship_at_subject.parquet")
    bp = read_stream(band / "streams" / "ship_at_subject.parquet")
    np.testing.assert_array_equal(lp.data.to_numpy(), _deck(low, band_hz=(0.0, 2.0), filter=method)["subject"])
    # a low-pass keeps the mean heading and heel, a band-pass from 0.083 Hz removes them
    yaw_mean = float(np.mean(raw.column("yaw")))
    assert abs(yaw_mean) > 0.1
    assert float(np.mean(lp.column("yaw"))) == pytest.approx(yaw_mean, abs=1e-3 if method == "ideal" else 2e-2)
    assert abs(float(np.mean(bp.column("yaw")))) < 1e-2
    assert _summary(low)["deck_motion"]["band_hz"] == [0.0, 2.0]


def test_model_and_mii_settings_reach_their_stages(process):
    base = process()
    tuned = process("[model]\nthird_pole = 0.9\ndelay_s = 0.05\nobserver = \"none\"\n"
                    "[mii]\nmu = 0.5\nb_over_h = 0.2\nd_over_h = 0.15\n")
    from trialproc.posture import anthropometry, design_controller

    body = anthropometry(77.3, 1.754)
    g0, g1 = _summary(base)["posture"]["gains"], _summary(tuned)["posture"]["gains"]
    assert g0["K_I"] == pytest.approx(design_controller(body).K_I)
    assert g1["K_I"] == pytest.approx(design_controller(body, third_pole=-0.9).K_I)  # the pole's magnitude
    sim = read_stream(tuned / "streams" / "simulation.parquet")
    assert sim.meta["delay_s"] == 0.05 and sim.meta["observer"] == "none"
    assert _summary(tuned)["posture"]["observer"] == "none"
    notes0, notes1 = _summary(base)["mii"]["notes"][0], _summary(tuned)["mii"]["notes"][0]
    assert "mu 0.7, b/h 0.25, d/h 0.17" in notes0 and "mu 0.5, b/h 0.2, d/h 0.15" in notes1
    crit = {c["quantity"] for c in _summary(base)["mii"]["criteria"]}
    assert {"roll", "pitch", "vertical_acc", "lateral_acc"} <= crit


def test_a_band_above_nyquist_names_the_manifest_key(tmp_path, imu_only_trial_writer, capsys):
    trial = tmp_path / "trial"
    pipe = imu_only_trial_writer(trial, stages=("ingest_imu", "deck_motion"),
                                 extra='[processing]\nband_hz = [0.083, 60.0]\n')
    assert main(["process", str(trial), "--pipeline", str(pipe), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "trial.toml:" in err and ": processing.band_hz: expected an upper edge" in err  # with its line
    assert "below the ship log's Nyquist frequency 50 Hz (it is sampled at 100 Hz)" in err
    assert "high_hz" not in err
