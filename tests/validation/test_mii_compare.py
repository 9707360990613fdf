"""Predicted (Graham, Boccadamo, active model) against observed MIIs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.types import Stream
from trialproc.validation.mii import MIIParameters
from trialproc.validation.mii_compare import compare_mii, detect_interruptions

FS = 20.0
T = np.arange(0, 120, 1 / FS)


def _pulse(t0: float, width: float) -> np.ndarray:
    return np.exp(-(((T - t0) / width) ** 2))


def _motion() -> Stream:
    """Still deck but for one lateral jerk at 30 s: acc_y = -5 m/s^2 peak, so F_lat = +5 > (b/h) g = 2.45."""
    z = np.zeros_like(T)
    cols = {"roll": z, "pitch": z, "yaw": z, "acc_x": z, "acc_y": -5.0 * _pulse(30.0, 0.5), "acc_z": z}
    units = {k: "rad" if k in ("roll", "pitch", "yaw") else "m/s^2" for k in cols}
    return Stream.from_arrays(T, cols, units, frame="ship", source="pulse")


def test_detect_interruptions_rule() -> None:
    # slow sway of 2.9 deg, a lean of 14 deg peak at 50 s (|alpha| > 10 deg from about 49.4 s),
    # and a 6 deg step within 0.2 s at 90 s (change > 5 deg within 0.5 s at about 90.17 s)
    alpha = 0.05 * np.sin(0.5 * T) + 0.25 * _pulse(50.0, 1.0) + np.radians(6.0) * np.clip((T - 90.0) / 0.2, 0, 1)
    got = detect_interruptions(T, alpha)
    assert len(got) == 2
    lean_start = 50.0 - math.sqrt(-math.log((math.radians(10.0) - 0.05 * math.sin(25.0)) / 0.25))
    assert got[0] == pytest.approx(lean_start, abs=0.6)  # the step rule may fire a little earlier on the flank
    assert got[1] == pytest.approx(90.0 + 0.2 * 5 / 6, abs=0.06)
    assert len(detect_interruptions(T, alpha, step_rad=None)) == 1
    gappy = alpha.copy()
    gappy[(T > 85) & (T < 95)] = np.nan  # the step falls in a gap of the measurement
    assert detect_interruptions(T, gappy) == pytest.approx(got[:1])


def test_compare_with_observed_list() -> None:
    p = MIIParameters(height_m=1.0)
    gamma = Stream.from_arrays(T, {"gamma": 0.3 * _pulse(30.0, 1.0)}, {"gamma": "rad"}, frame="ship", source="lean")
    # active model: ankle load F_y peaks at 1500 N at 80 s with F_z = 700 N, d = 0.17 m:
    # C_C = d F_y / (2 mu d F_z) = 1500 / 980 = 1.53 > 1 (2.48)
    forces = Stream.from_arrays(
        T, {"F_y": 1500.0 * _pulse(80.0, 0.5), "F_z": np.full_like(T, 700.0), "M_x": np.zeros_like(T)},
        {"F_y": "N", "F_z": "N", "M_x": "N m"}, frame="ship", source="model",
    )  # fmt: skip
    res = compare_mii(_motion(), params=p, observed_times=[80.0, 30.2], gamma=gamma, model_forces=forces)
    g = res.predicted["graham"]
    assert g.count == 1 and g.times[0] == pytest.approx(30.0 - 0.5 * math.sqrt(math.log(5.0 / 2.4516625)), abs=0.05)
    assert (g.hits, g.false_alarms, g.misses) == (1, 0, 1)
    # leaning 0.3 rad into the jerk: T_p^B = 5 - 0.3 g = 2.06 < 2.45, no tip predicted (2.46)
    b = res.predicted["boccadamo"]
    assert (b.count, b.hits, b.misses) == (0, 0, 2)
    m = res.predicted["model"]
    assert m.count == 1 and (m.hits, m.false_alarms, m.misses) == (1, 0, 1)
    d = json.loads(json.dumps(res.to_dict()))
    assert d["observed"]["count"] == 2 and d["observed"]["source"] == "list"
    assert d["predicted"]["graham"]["rate_per_min"] == pytest.approx(60.0 / res.duration_s)


def test_compare_with_measured_alpha() -> None:
    alpha = Stream.from_arrays(T, {"alpha": 0.3 * _pulse(30.5, 1.0)}, {"alpha": "rad"}, frame="ship", source="mtx")
    res = compare_mii(_motion(), params=MIIParameters(height_m=1.0), alpha=alpha)
    assert res.observed_source == "alpha" and len(res.observed_times) == 1
    assert set(res.predicted) == {"graham"}
    assert res.predicted["graham"].hits == 1


def test_compare_errors() -> None:
    p = MIIParameters(height_m=1.0)
    with pytest.raises(ParameterError, match="give exactly one of observed_times or alpha"):
        compare_mii(_motion(), params=p)
    short = Stream.from_arrays(T[:100], {"gamma": np.zeros(100)}, {"gamma": "rad"}, frame="ship", source="lean")
    with pytest.raises(ParameterError, match="gamma: covers 0.000-4.950 s"):
        compare_mii(_motion(), params=p, observed_times=[1.0], gamma=short)
    with pytest.raises(ParameterError, match="alpha_limit_rad: must be finite and > 0"):
        detect_interruptions(T, np.zeros_like(T), alpha_limit_rad=0.0)


def test_model_forces_from_posture_static_case() -> None:
    # rigid subject (alpha = 0) on a deck accelerating 1 m/s^2 along the facing direction:
    # the model's ankle torque is T = -m h a_lat = -80 N m (m = 80 kg, h = 1 m), so
    # F_y = 80 N, F_z = 80 g = 784.532 N, M_x = -T = 80 N m; with mu 0.7, d 0.17 m:
    # C_S = 80/(0.7*784.532) = 0.145673, C_T = 80/(0.17*784.532) = 80/133.37044 = 0.599833,
    # C_C = |0.17*80 + 0.7*80|/(2*0.7*0.17*784.532) = 69.6/186.7186 = 0.372753 = (C_S + C_T)/2
    from trialproc.validation.mii import langlois_indices
    from trialproc.validation.mii_compare import model_forces_from_posture

    n = len(T)
    outs = {"alpha": np.zeros(n), "torque": np.full(n, -80.0)}
    outputs = Stream.from_arrays(T, outs, {"alpha": "rad", "torque": "N m"}, frame="sway", source="model")
    inputs = Stream.from_arrays(T, {"a_lat": np.ones(n)}, {"a_lat": "m/s^2"}, frame="sway", source="deck")
    f = model_forces_from_posture(outputs, inputs, mass_kg=80.0, com_height_m=1.0)
    assert f.column("F_y") == pytest.approx(np.full(n, 80.0))
    assert f.column("F_z") == pytest.approx(np.full(n, 784.532))
    assert f.column("M_x") == pytest.approx(np.full(n, 80.0))
    idx = langlois_indices(f.column("F_y"), f.column("F_z"), f.column("M_x"), mu_s=0.7, d_m=0.17)
    assert idx["C_S"][0] == pytest.approx(0.145673, rel=1e-5)
    assert idx["C_T"][0] == pytest.approx(0.599833, rel=1e-5)
    assert idx["C_C"][0] == pytest.approx(0.372753, rel=1e-5)
    with pytest.raises(ParameterError, match="mass_kg: must be finite and > 0"):
        model_forces_from_posture(outputs, inputs, mass_kg=0.0, com_height_m=1.0)


def test_boccadamo_correction_direction_form() -> None:
    from trialproc.validation.mii import boccadamo_correction, boccadamo_tipping

    # port (90 deg) and starboard (270 deg) reproduce eqs 2.46-2.47; forward (0 deg) is unchanged
    tp, ts = boccadamo_tipping([1.0], [-0.5], [0.02])
    assert boccadamo_correction([1.0], [0.02], direction_rad=math.pi / 2) == pytest.approx(tp)
    assert boccadamo_correction([-0.5], [0.02], direction_rad=1.5 * math.pi) == pytest.approx(ts)
    assert boccadamo_correction([1.0], [0.02], direction_rad=0.0) == pytest.approx([1.0])


def test_chain_with_the_postural_model() -> None:
    """Deck motion -> sway inputs -> postural model -> Graham, Boccadamo and model predictions.

    The truths used: in a sea scaled up step by step every method predicts at least
    as many interruptions as in the milder one, and without lean the Boccadamo
    prediction is Graham's (eqs 2.46-2.47 with gamma = 0).
    """
    posture = pytest.importorskip("trialproc.posture")
    from trialproc.posture.inputs import sway_inputs
    from trialproc.validation.mii_compare import model_forces_from_posture

    fs, dur = 50.0, 600.0
    n = int(fs * dur)
    t = np.arange(n) / fs
    w = np.arange(n // 2 + 1) * 2 * np.pi / dur
    wp = 2 * np.pi / 6.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        S = np.nan_to_num(np.where(w > 0, 5 / 16 * 4.0 * wp**4 / w**5 * np.exp(-1.25 * (wp / w) ** 4), 0.0))
    S[w > 2 * np.pi] = 0.0
    zeta = np.sqrt(2 * S * w[1]) * np.exp(1j * np.random.default_rng(3).uniform(0, 2 * np.pi, len(w)))
    raos = {"roll": 0.08 * w**2 / (1.1**2 - w**2 + 0.176j * w), "acc_y": -(w**2) * 0.35 * np.exp(0.6j) / (1 + 0.5j * w),
            "acc_z": -(w**2) / (1 - (w / 1.6) ** 2 + 0.3125j * w)}  # fmt: skip
    body = posture.anthropometry(77.3, 1.754)
    design = posture.design_controller(body)
    p = MIIParameters(height_m=body.com_height, facing_rad=math.pi / 2)
    counts = []
    for k in (0.5, 1.0, 1.5):
        cols = {c: k * np.fft.irfft(zeta * h * n / 2, n=n) for c, h in raos.items()}
        cols.update(pitch=np.zeros(n), yaw=np.zeros(n), acc_x=np.zeros(n))
        units = {c: "rad" if c in ("roll", "pitch", "yaw") else "m/s^2" for c in cols}
        deck = Stream.from_arrays(t, cols, units, frame="ship", source="sea")
        inputs = sway_inputs(deck, facing="port")  # sway axis +x: the model's gamma is in the roll sense
        out = posture.simulate_posture(inputs, body, design, observer="combined").to_stream()
        forces = model_forces_from_posture(out, inputs, mass_kg=body.m, com_height_m=body.com_height)
        res = compare_mii(deck, params=p, observed_times=[], gamma=out.select(["gamma"]), model_forces=forces)
        counts.append({m: v.count for m, v in res.predicted.items()})
    for method in ("graham", "boccadamo", "model"):
        seq = [c[method] for c in counts]
        assert seq == sorted(seq), (method, seq)
    assert counts[-1]["model"] > 0 and counts[0]["graham"] > 0
    still = out.select(["gamma"]).with_columns({"gamma": np.zeros(n)}, {"gamma": "rad"})
    res0 = compare_mii(deck, params=p, observed_times=[], gamma=still)
    assert np.array_equal(res0.predicted["boccadamo"].times, res0.predicted["graham"].times)


def test_observed_interruptions_only_inside_the_trial_and_per_minute_of_the_person() -> None:
    # the lean is recorded from -20 s to 140 s (the person's logger runs before and after the trial); it shows
    # interruptions at -10 s, 30.5 s, 60 s and 130 s; the deck record is 0-119.95 s; the person's lean covers
    # only 20-119.95 s of it (NaN before 20 s: not yet recording)
    ta = np.arange(-20.0, 140.0, 1 / FS)
    pulses = sum(np.exp(-(((ta - t0) / 1.0) ** 2)) for t0 in (-10.0, 30.5, 60.0, 130.0))
    a = 0.3 * pulses
    a[(ta >= 0) & (ta < 20.0)] = np.nan
    alpha = Stream.from_arrays(ta, {"alpha": a}, {"alpha": "rad"}, frame="ship", source="mtx")
    res = compare_mii(_motion(), params=MIIParameters(height_m=1.0), alpha=alpha)
    assert len(res.observed_times) == 2 and np.all((res.observed_times > 20) & (res.observed_times < 70))
    seen = ta[(ta >= T[0]) & (ta <= T[-1]) & np.isfinite(a)]
    observed_s = seen[-1] - seen[0]  # about 100 s: the lean's samples inside the trial
    assert observed_s == pytest.approx(100.0, abs=0.1)
    assert res.observed_rate_per_min == pytest.approx(2 * 60.0 / observed_s)
    assert res.to_dict()["observed"]["duration_s"] == pytest.approx(observed_s)
    # a list of times: those outside the deck's record are not the trial's
    listed = compare_mii(_motion(), params=MIIParameters(height_m=1.0), observed_times=[-5.0, 30.0, 200.0])
    assert list(listed.observed_times) == [30.0] and listed.observed_rate_per_min == pytest.approx(60.0 / T[-1])
