"""Clock maps from events, spikes and cross-correlation (no video needed)."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.errors import ParameterError, SyncError
from trialproc.sync.clock import (
    compose_clock_maps,
    detect_switch_events,
    estimate_lag,
    fit_clock_by_correlation,
    fit_clock_map,
    match_events,
    refine_lag,
)
from trialproc.types import ClockMap, Stream


def test_exact_events_give_the_exact_map() -> None:
    dev = np.array([1.0, 50.0, 120.0])
    m = fit_clock_map(dev, 3.25 + 1.0001 * dev, sigma_s=1e-3, kinds=["led_on", "led_off", "led_on"])
    assert m.offset_s == pytest.approx(3.25, abs=1e-12) and m.rate == pytest.approx(1.0001, abs=1e-14)
    assert [e["kind"] for e in m.events] == ["led_on", "led_off", "led_on"]
    assert max(abs(e["residual_s"]) for e in m.events) < 1e-12
    one = fit_clock_map([10.0], [12.5])
    assert (one.offset_s, one.rate, one.offset_sigma_s) == (2.5, 1.0, pytest.approx(1e-3))


def test_rate_within_10_ppm_and_honest_uncertainty(rng) -> None:
    """Two hours of LED blinks every minute, 1 ms timing noise, a camera running 37 ppm fast."""
    t_trial = np.arange(0.0, 7200.0, 60.0) + rng.uniform(0, 5, 120)
    rate_true, offset_true = 1 / (1 + 37e-6), 12.3456
    errs_rate, z = [], []
    for _ in range(40):
        t_dev = (t_trial - offset_true) / rate_true + rng.normal(0, 1e-3, t_trial.size)
        m = fit_clock_map(t_dev, t_trial, sigma_s=1e-3)
        errs_rate.append(m.rate - rate_true)
        z.append((m.to_trial(3600.0) - (offset_true + rate_true * 3600.0)) / 1e-3)
        assert abs(m.rate - rate_true) < 10e-6
    sd = float(np.std(errs_rate))
    assert sd == pytest.approx(m.rate_sigma, rel=0.35)  # the stated sigma matches the scatter
    assert abs(np.mean(z)) < 0.5
    # without given sigmas, the a-posteriori scatter is used
    m2 = fit_clock_map(t_dev, t_trial)
    assert m2.rate_sigma == pytest.approx(m.rate_sigma, rel=0.3)


def test_compose_and_round_trip() -> None:
    a, b = ClockMap(2.0, 1.001, 1e-3, 1e-6), ClockMap(-5.0, 0.999, 2e-3, 2e-6)
    ab = compose_clock_maps(a, b)
    t = np.array([0.0, 10.0, 1000.0])
    np.testing.assert_allclose(ab.to_trial(t), b.to_trial(a.to_trial(t)))
    np.testing.assert_allclose(ab.to_device(ab.to_trial(t)), t)
    assert ab.offset_sigma_s > b.offset_sigma_s


def test_match_events_with_a_missing_one() -> None:
    a = np.array([1.0, 5.2, 9.9, 20.0])
    b = np.array([5.2, 9.9, 20.0]) + 123.4  # the first event was not recorded by b
    ia, ib = match_events(a, b)
    assert ia.tolist() == [1, 2, 3] and ib.tolist() == [0, 1, 2]
    assert match_events(a, b, max_shift_s=100.0)[0].size <= 1  # the true shift, 123.4 s, is not proposed
    assert match_events(a, [])[0].size == 0


def test_match_events_ties_and_anchor() -> None:
    """No shift pairs two events: every proposal pairs one, and the first (earliest of a, of b) wins the tie
    whatever the rounding of its spread; an anchor keeps only the proposals that pair that event of b."""
    a = np.array([5.0, 6.0, 7.3, 9.1]) + 0.3171  # spacings 1.0 1.3 1.8 2.3 3.1 4.1
    b = np.array([3.0, 5.0]) - 0.42  # 2.0 apart
    assert [x.tolist() for x in match_events(a, b, tolerance_s=0.1)] == [[0], [0]]
    assert [x.tolist() for x in match_events(a, b, tolerance_s=0.1, pair_b=1)] == [[0], [1]]
    b3 = np.r_[b, b[0] + 4.1]  # a third spike 4.1 s after the first: as a[3] after a[0]
    for anchor in (None, 0, 2):  # the pairing of two wins, anchored on either of its spikes or not
        ia, ib = match_events(a, b3, tolerance_s=0.1, pair_b=anchor)
        assert ia.tolist() == [0, 3] and ib.tolist() == [0, 2]
    assert [x.tolist() for x in match_events(a, b3, tolerance_s=0.1, pair_b=1)] == [[0], [1]]
    with pytest.raises(ParameterError, match="pair_b: must index one of the 2 events of times_b, got 2"):
        match_events(a, b, pair_b=2)


def _imu(t: np.ndarray, acc: np.ndarray, gyr: np.ndarray | None = None) -> Stream:
    cols = {"acc_x": acc[:, 0], "acc_y": acc[:, 1], "acc_z": acc[:, 2]}
    units = {k: "m/s^2" for k in cols}
    if gyr is not None:
        cols.update({"gyr_x": gyr[:, 0], "gyr_y": gyr[:, 1], "gyr_z": gyr[:, 2]})
        units.update({k: "rad/s" for k in ("gyr_x", "gyr_y", "gyr_z")})
    return Stream.from_arrays(t, cols, units, frame="sensor:mtx", source="person")


def spike_acc(t: np.ndarray, hits: list[float], rng: np.random.Generator, *, rise_s: float = 0.004) -> np.ndarray:
    """Gravity + noise + a switch hit at each instant: a linear rise over rise_s then an exponential decay."""
    acc = np.tile([0.3, -0.2, 9.81], (t.size, 1)) + rng.normal(0, 0.05, (t.size, 3))
    for h in hits:
        dt = t - h
        pulse = np.where(dt < 0, 0.0, np.where(dt < rise_s, dt / rise_s, np.exp(-np.clip(dt - rise_s, 0, None) / 0.01)))
        acc[:, 2] += 40.0 * pulse  # along gravity: |acc| rises linearly with the pulse
    return acc


def test_switch_spikes_are_found_within_half_a_sample(rng) -> None:
    t = np.arange(0, 60, 0.01)
    hits = sorted(rng.uniform(1, 59, 12))
    hits = [h for i, h in enumerate(hits) if i == 0 or h - hits[i - 1] > 1.5]
    found = detect_switch_events(_imu(t, spike_acc(t, hits, rng)))
    assert found.size == len(hits)
    err = found - np.array(hits)
    assert np.all(np.abs(err) <= 0.006)  # a 4-ms hit sampled at 100 Hz: about half a sample
    assert abs(err.mean()) < 0.003
    slow = detect_switch_events(_imu(t, spike_acc(t, [10.0], rng, rise_s=0.05)), level=0.2)
    assert slow[0] == pytest.approx(10.0 + 0.2 * 0.05, abs=1e-3)  # a resolved rise: interpolated crossing
    none = detect_switch_events(_imu(t, spike_acc(t, [], rng)))
    assert none.size == 0
    with pytest.raises(ParameterError, match="imu: needs at least 5 samples"):
        detect_switch_events(_imu(t[:3], spike_acc(t[:3], [], rng)))


def ship_rate(t: np.ndarray) -> np.ndarray:
    """Roll/pitch/yaw rates of a ship in waves: a few incommensurate sinusoids, rad/s."""
    w = np.array([0.55, 0.83, 1.31, 0.37])
    g = np.stack([
        0.05 * np.sin(w[0] * t) + 0.02 * np.sin(w[2] * t + 1.0),
        0.03 * np.sin(w[1] * t + 0.4) + 0.01 * np.sin(w[3] * t),
        0.01 * np.sin(w[3] * t + 2.0) + 0.004 * np.sin(w[2] * t),
    ], axis=1)  # fmt: skip
    return g


def test_lag_from_cross_correlation_is_sub_sample(rng) -> None:
    t = np.arange(0, 120, 0.01)

    def sig(t: np.ndarray) -> np.ndarray:
        return np.sin(1.3 * t) + 0.5 * np.sin(3.1 * t + 0.2)

    lag = 0.01234  # b(t) = a(t - lag): 1.234 samples
    exact = estimate_lag(t, sig(t), t, sig(t - lag), max_lag_s=1.0)
    assert exact.lag_s == pytest.approx(lag, abs=1e-5)  # parabolic sub-sample peak
    r = estimate_lag(
        t, sig(t) + rng.normal(0, 0.01, t.size), t, sig(t - lag) + rng.normal(0, 0.01, t.size), max_lag_s=1.0
    )
    assert r.lag_s == pytest.approx(lag, abs=1e-3)
    assert abs(r.lag_s - lag) < 3 * r.sigma_s
    assert r.correlation > 0.99 and 0 < r.sigma_s < 0.005


@pytest.mark.parametrize("lag", [0.0, 0.00337, -0.0121])
def test_refined_lag_between_unaligned_noisy_records_is_unbiased(lag) -> None:
    """b samples a(t - lag) at other instants than a, with noise, a bias and a drift; 20 noise draws."""

    def sig(t: np.ndarray) -> np.ndarray:
        return np.sin(1.3 * t) + 0.5 * np.sin(3.1 * t + 0.2) + 0.2 * np.sin(7.0 * t)

    t_a = np.arange(0, 60, 0.01)
    t_b = np.arange(5, 50, 0.02) + 0.0033  # 50 Hz, off the 100-Hz grid
    errs, sigmas = [], []
    for seed in range(20):
        g = np.random.default_rng(seed)
        a = sig(t_a) + g.normal(0, 0.01, t_a.size)
        b = sig(t_b - lag) + 0.3 + 0.01 * (t_b - 27) + g.normal(0, 0.01, t_b.size)
        r = refine_lag(t_a, a, t_b, b, max_lag_s=0.02)
        errs.append(r.lag_s - lag)
        sigmas.append(r.sigma_s)
        assert r.correlation > 0.999
    errs_a = np.array(errs)
    assert abs(errs_a.mean()) < 3 * np.std(errs_a) / np.sqrt(errs_a.size) + 2e-5  # no bias
    assert np.std(errs_a) < 1.5 * np.mean(sigmas) and np.std(errs_a) > 0.5 * np.mean(sigmas)  # honest sigma
    assert np.abs(errs_a).max() < 5 * np.mean(sigmas) < 1e-3  # a tenth of a 100-Hz sample at worst


def test_refined_lag_of_a_vector_beats_its_magnitude() -> None:
    """Three rate components with one lag: the vector fit is tighter than the magnitude's, both near the truth."""
    t = np.arange(0, 60, 0.01)
    lag = 0.0047
    errs_v, errs_m, sig_v = [], [], []
    for seed in range(10):
        g = np.random.default_rng(seed)
        a = ship_rate(t) + g.normal(0, 2e-3, (t.size, 3))
        b = ship_rate(t - lag) + g.normal(0, 2e-3, (t.size, 3))
        rv = refine_lag(t, a, t, b, max_lag_s=0.02)
        rm = refine_lag(t, np.linalg.norm(a, axis=1), t, np.linalg.norm(b, axis=1), max_lag_s=0.02)
        errs_v.append(rv.lag_s - lag)
        errs_m.append(rm.lag_s - lag)
        sig_v.append(rv.sigma_s)
        assert rv.sigma_s < rm.sigma_s
    assert np.sqrt(np.mean(np.square(errs_v))) < np.sqrt(np.mean(np.square(errs_m)))
    assert np.all(np.abs(errs_v) < 5 * np.array(sig_v))  # the sigma leaves out the noise of a (docstring)


def test_refined_lag_bad_input() -> None:
    t = np.arange(0, 10, 0.01)
    with pytest.raises(ParameterError, match="t_a: needs four or more strictly increasing times"):
        refine_lag(t[::-1], t, t, t, max_lag_s=0.01)
    with pytest.raises(SyncError, match="lag refinement: the two records barely overlap"):
        refine_lag(t, np.sin(t), t + 100, np.sin(t), max_lag_s=0.01)
    with pytest.raises(ParameterError, match="max_lag_s"):
        refine_lag(t, np.sin(t), t, np.sin(t), max_lag_s=0.0)
    with pytest.raises(ParameterError, match="y_a, y_b: must have one row per time and the same columns"):
        refine_lag(t, np.c_[t, t], t, np.sin(t), max_lag_s=0.01)


@pytest.mark.parametrize("mount_deg", [(0, 0, 0), (10, -80, 135)])
def test_person_imu_clock_from_the_ship_motion(rng, mount_deg) -> None:
    """The second MTx sits on the deck in any orientation: its rates are the ship's, turned."""
    from scipy.spatial.transform import Rotation

    t_ship = np.arange(0, 600, 0.01)
    ship = _imu(
        t_ship, np.tile([0, 0, 9.81], (t_ship.size, 1)), ship_rate(t_ship) + rng.normal(0, 1e-3, (t_ship.size, 3))
    )
    offset, rate = 4.321, 1 + 20e-6  # trial = offset + rate * person
    t_person = np.arange(0, 590, 0.01)
    R = Rotation.from_euler("xyz", mount_deg, degrees=True).as_matrix()
    g = ship_rate(offset + rate * t_person) @ R.T + rng.normal(0, 2e-3, (t_person.size, 3))
    person = _imu(t_person, np.tile([0, 0, 9.81], (t_person.size, 1)), g)
    m = fit_clock_by_correlation(ship, person, max_lag_s=2.0, approx_offset_s=4.0, n_windows=3)
    # the correlation peak, then least squares around it: well within a tenth of a 100-Hz sample
    assert m.to_trial(300.0) == pytest.approx(offset + rate * 300.0, abs=1e-3)
    assert m.rate == pytest.approx(rate, abs=30e-6)


def test_clock_bad_input() -> None:
    with pytest.raises(ParameterError, match="events_reference: must pair one to one"):
        fit_clock_map([1.0, 2.0], [1.0])
    with pytest.raises(ParameterError, match="events_device: must be finite"):
        fit_clock_map([np.nan, 2.0], [1.0, 2.0])
    with pytest.raises(SyncError, match="rate is undetermined"):
        fit_clock_map([5.0, 5.0], [1.0, 2.0])
    with pytest.raises(ParameterError, match="sigma_s: must be finite and > 0"):
        fit_clock_map([1.0, 2.0], [1.0, 2.0], sigma_s=0.0)
    t = np.arange(0, 1, 0.01)
    with pytest.raises(SyncError, match="barely overlap"):
        estimate_lag(t, t, t + 100, t, max_lag_s=0.01)
