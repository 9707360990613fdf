"""analyse_posture: the model on a trial's deck motion, compared with and fitted to a lean of known origin."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.filters import bandpass
from trialproc.manifest import ModelInfo
from trialproc.posture import design_controller, simulate_posture, sway_inputs
from trialproc.posture.trial import analyse_posture
from trialproc.types import Stream
from trialproc.validation.compare import compare_signals

FS = 50.0
DECK_UNITS = {"roll": "rad", "pitch": "rad", "acc_x": "m/s^2", "acc_y": "m/s^2", "acc_z": "m/s^2"}


@pytest.fixture(scope="module")
def deck() -> Stream:
    """40 s of deck motion at the ankle of a subject facing port: roll and sway at wave periods."""
    t = np.arange(0.0, 40.0, 1.0 / FS)
    roll = 0.05 * np.sin(2 * np.pi * 0.2 * t) + 0.02 * np.sin(2 * np.pi * 0.45 * t + 0.7)
    cols = {"roll": roll, "pitch": 0.01 * np.sin(2 * np.pi * 0.3 * t), "acc_x": 0.0 * t,
            "acc_y": 0.4 * np.sin(2 * np.pi * 0.2 * t + 1.1), "acc_z": 0.3 * np.sin(2 * np.pi * 0.35 * t)}
    return Stream.from_arrays(t, cols, DECK_UNITS, frame="ship", source="deck")


def _lean(deck: Stream, body, **design) -> Stream:
    """The lean the model gives for ``design`` on this deck motion: a measurement of known truth."""
    sim = simulate_posture(sway_inputs(deck, facing="port"), body, design_controller(body, **design),
                           observer="combined")
    return Stream.from_arrays(sim.t, {"alpha": sim.outputs["alpha"]}, {"alpha": "rad"}, frame="vertical",
                              source="mtx")


def test_a_lean_the_model_made_agrees_exactly_and_is_kept_as_compared(deck, thesis_body):
    meas = _lean(deck, thesis_body)
    res = analyse_posture(deck, thesis_body, facing="port", model=ModelInfo(identify=False), measured_alpha=meas)
    a = res.agreement
    assert a is not None and a.rmse < 1e-12 and a.fit_percent == pytest.approx(100.0) and a.lag_s == 0.0
    assert a.n == len(deck)
    comp = res.compared
    assert comp is not None and list(comp.data.columns) == ["alpha_measured", "alpha_simulated"]
    np.testing.assert_array_equal(comp.t, res.simulation.t)
    np.testing.assert_array_equal(comp.column("alpha_simulated"), res.simulation.outputs["alpha"])
    assert comp.meta["agreement"] == a.to_dict() and comp.meta["max_lag_s"] == 2.0 and comp.meta["band_hz"] is None
    summ = res.summary()
    assert summ["agreement"] == a.to_dict() and summ["observer"] == "combined" and "identification" not in summ
    assert summ["gains"]["K_P"] == res.design.K_P and summ["comparison"]["filter"] == "ideal"


def test_the_measured_lean_is_band_passed_like_the_deck_and_compared_on_the_simulation_instants(deck, thesis_body):
    t = deck.t
    offset = 0.02 + 0.01 * np.sin(2 * np.pi * 0.01 * t)  # a slow drift the band-pass removes
    meas = _lean(deck, thesis_body)
    meas = meas.with_columns({"alpha": meas.column("alpha") + offset}, {"alpha": "rad"})
    res = analyse_posture(deck, thesis_body, facing="port", model=ModelInfo(identify=False), measured_alpha=meas,
                          band_hz=(0.1, 2.0), filter="butterworth", filter_order=2)
    y = bandpass(meas, low_hz=0.1, high_hz=2.0, method="butterworth", order=2).column("alpha")
    np.testing.assert_array_equal(res.compared.column("alpha_measured"), y)
    expect = compare_signals(y, res.simulation.outputs["alpha"], dt=float(np.median(np.diff(deck.t))), max_lag_s=2.0)
    assert res.agreement == expect
    assert res.summary()["comparison"] == {"band_hz": [0.1, 2.0], "filter": "butterworth", "filter_order": 2,
                                           "max_lag_s": 2.0}
    # the order is not dropped on the way: order 4 compares another signal
    res4 = analyse_posture(deck, thesis_body, facing="port", model=ModelInfo(identify=False), measured_alpha=meas,
                           band_hz=(0.1, 2.0), filter="butterworth", filter_order=4)
    assert np.abs(res4.compared.column("alpha_measured") - y).max() > 1e-6


def test_a_lean_recorded_over_part_of_the_trial_is_nan_elsewhere(deck, thesis_body):
    meas = _lean(deck, thesis_body)
    part = meas.replace(data=meas.data[(meas.t >= 10.0) & (meas.t <= 30.0)])
    res = analyse_posture(deck, thesis_body, facing="port", model=ModelInfo(identify=False), measured_alpha=part)
    y = res.compared.column("alpha_measured")
    inside = (deck.t >= 10.0) & (deck.t <= 30.0)
    assert np.isnan(y[~inside]).all() and np.isfinite(y[inside]).all() and res.agreement.n == int(inside.sum())
    later = meas.replace(data=meas.data.set_axis(meas.t + 100.0, axis=0).rename_axis("t"))
    with pytest.raises(ParameterError, match="measured_alpha: has fewer than 3 samples inside the simulated record"):
        analyse_posture(deck, thesis_body, facing="port", model=ModelInfo(), measured_alpha=later)


def test_model_settings_reach_the_design_and_the_simulation(deck, thesis_body):
    model = ModelInfo(wn=2.5, zeta=0.8, third_pole=0.9, ff_kp_frac=0.1, ff_kd_frac=0.5, observer="none",
                      delay_s=0.05, identify=False)
    res = analyse_posture(deck, thesis_body, facing="port", model=model)
    d = res.design
    # [model].third_pole is the magnitude of the integral pole: the design places it at -0.9 rad/s
    assert d.third_pole == -0.9 and d.wn == 2.5 and d.zeta == 0.8
    assert np.min(np.abs(d.poles() + 0.9)) < 1e-9  # the closed loop of (4.54) holds the pole asked for
    assert d.K_Pff == pytest.approx(0.1 * d.K_P) and d.K_Dff == pytest.approx(0.5 * d.K_D)
    p = res.simulation.params
    assert p["observer"] == "none" and p["delay_s"] == 0.05 and res.summary()["observer"] == "none"
    assert res.compared is None and res.agreement is None and "agreement" not in res.summary()


def test_the_fit_recovers_the_poles_and_starts_from_the_model_settings(deck, thesis_body):
    meas = _lean(deck, thesis_body, wn=2.6, zeta=0.85)
    model = ModelInfo(wn=2.3, zeta=1.0, delay_s=0.0)
    res = analyse_posture(deck, thesis_body, facing="port", model=model, measured_alpha=meas)
    ident = res.identification
    assert ident is not None and ident.success
    assert ident.params["wn"] == pytest.approx(2.6, rel=1e-3) and ident.params["zeta"] == pytest.approx(0.85, rel=1e-3)
    np.testing.assert_allclose(res.compared.column("alpha_identified"), meas.column("alpha"), atol=1e-6)
    rows = {p["name"]: p for p in res.summary()["identification"]["parameters"]}
    assert set(rows) == {"wn", "zeta", "ff_kp_frac", "ff_kd_frac"} and rows["wn"]["value"] == ident.params["wn"]
    # a delay and a third pole in [model] are held in the fit, as in the design
    held = dataclasses.replace(model, delay_s=0.08, third_pole=0.6)
    res = analyse_posture(deck, thesis_body, facing="port", model=held, measured_alpha=meas)
    sim = res.identification.simulation
    assert sim.params["delay_s"] == 0.08 and res.identification.design.third_pole == -0.6


def test_bad_settings_are_named(deck, thesis_body):
    with pytest.raises(ParameterError, match="observer: must be one of 'none', 'roll', 'lateral', 'combined', "
                                             "'kalman', got 'luenberger'"):
        analyse_posture(deck, thesis_body, facing="port", model=ModelInfo(observer="luenberger"))
    with pytest.raises(ParameterError, match="facing: must be one of"):
        analyse_posture(deck, thesis_body, facing="up", model=ModelInfo())
