"""The least-squares lag and drift between two IMUs sensing one ship motion (trialproc.sync.clock.fit_lag_drift).

The ship's angular rate is a random sea (40 incommensurate components from 0.08 to 0.5 Hz) known at every
instant; each sensor samples it on its own clock, turned by its mount, with white noise and a bias, so the
true lag, drift and clock map of every case are known.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from trialproc.errors import ParameterError, SyncError
from trialproc.sync.clock import (
    BAND_MAX_FRAC,
    HELD_RATE_SIGMA,
    fit_clock_by_correlation,
    fit_clock_map,
    fit_lag_drift,
    signal_band_frac,
)
from trialproc.types import Stream

FS = 100.0
MOUNT = Rotation.from_euler("xyz", (10, -80, 135), degrees=True).as_matrix()


class Sea:
    """Body rates of a ship in a random sea, rad/s, at any instant."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.f = rng.uniform(0.08, 0.5, (40, 3))
        self.ph = rng.uniform(0, 2 * np.pi, (40, 3))
        self.amp = rng.uniform(0.002, 0.008, (40, 3))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return np.stack([np.sum(self.amp[:, i] * np.sin(2 * np.pi * self.f[:, i] * t[:, None] + self.ph[:, i]),
                                axis=1) for i in range(3)], axis=1)


def _stream(t: np.ndarray, g: np.ndarray, source: str) -> Stream:
    cols = {f"gyr_{a}": g[:, i] for i, a in enumerate("xyz")}
    return Stream.from_arrays(t, cols, {k: "rad/s" for k in cols}, frame=f"sensor:{source}", source=source)


def _pair(rng: np.random.Generator, *, offset: float = -1.3, rate: float = 1 + 35e-6, ship_s: float = 20.0,
          extra_s: float = 1.3, sway: np.ndarray | None = None) -> tuple[Stream, Stream]:
    """Ship IMU on the trial clock; a deck MTx (turned by MOUNT) whose record starts ``extra_s`` earlier and
    ends ``extra_s`` later than the ship's: ``trial = offset + rate * device``."""
    sea = Sea(rng)
    t_ship = np.arange(int(ship_s * FS)) / FS
    ship = sea(t_ship) + rng.normal(0, 0.004, (t_ship.size, 3)) + rng.normal(0, 0.001, 3)
    t_dev = np.arange(int((ship_s + 2 * extra_s) * FS)) / FS
    t_trial = offset + rate * t_dev
    dev = sea(t_trial) @ MOUNT.T + rng.normal(0, 0.006, (t_dev.size, 3)) + rng.normal(0, 0.002, 3)
    if sway is not None:
        dev = dev + sway
    return _stream(t_ship, ship, "ship"), _stream(t_dev, dev, "deck")


def _centre_error(clock, offset: float, rate: float) -> tuple[float, float]:
    ev = clock.events[0]
    return float(clock.to_trial(ev["t_device"]) - (offset + rate * ev["t_device"])), float(ev["sigma_s"])


def test_a_device_record_that_outlasts_the_reference_leaves_the_lag_unbiased(rng: np.random.Generator) -> None:
    """The person log runs 1.3 s before and after the ship's: only the shared part may turn and time the sensors.

    Read outside the ship's record, the ship's rates are no measurement at all (an interpolation holds the end
    values): a rotation fitted there is degrees off and pulls the lag by milliseconds.
    """
    errs, sigs = [], []
    for _ in range(6):
        ship, deck = _pair(rng, extra_s=3.0)
        c = fit_clock_by_correlation(ship, deck, max_lag_s=3.0, approx_offset_s=-1.3)
        e, s = _centre_error(c, -1.3, 1 + 35e-6)
        errs.append(e)
        sigs.append(s)
    assert np.sqrt(np.mean(np.square(errs))) < 1.5e-3
    assert np.sqrt(np.mean(np.square(np.asarray(errs) / sigs))) < 2.0


def test_the_sigma_covers_the_error_over_many_draws(rng: np.random.Generator) -> None:
    """z = error / sigma of the lag over 32 records (20 s, rate held or fitted): its RMS near 1.

    Measured: 0.9-1.6 over sets of 30 draws (the correlated-residual covariance is an estimate from the same
    record); 2 would be a sigma half the size of the error.
    """
    z_mid, z_off = [], []
    for k in range(32):
        ship, deck = _pair(rng)
        c = fit_clock_by_correlation(ship, deck, max_lag_s=3.0, approx_offset_s=-1.3, n_windows=None if k % 2 else 1)
        e, s = _centre_error(c, -1.3, 1 + 35e-6)
        z_mid.append(e / s)
        z_off.append((c.offset_s + 1.3) / c.offset_sigma_s)
    for z in (z_mid, z_off):
        assert 0.5 < np.sqrt(np.mean(np.square(z))) < 2.0
        assert np.max(np.abs(z)) < 4.5


def test_a_residual_correlated_in_time_widens_the_sigma(rng: np.random.Generator) -> None:
    """A slow motion of one sensor alone (0.3-0.6 Hz, like a sway; no dominant axis) is no independent noise.

    Counted as independent samples it would give a sigma several times too small; the correlated residual's
    covariance widens it (inflation > 2) and the truth lies within it.
    """
    z = []
    for _ in range(8):
        t = np.arange(int(22.6 * FS)) / FS
        f, ph = rng.uniform(0.3, 0.6, (6, 3)), rng.uniform(0, 2 * np.pi, (6, 3))
        wobble = np.stack([np.sum(0.006 * np.sin(2 * np.pi * f[:, i] * t[:, None] + ph[:, i]), axis=1)
                           for i in range(3)], axis=1)
        ship, deck = _pair(rng, sway=wobble)
        c = fit_clock_by_correlation(ship, deck, max_lag_s=3.0, approx_offset_s=-1.3)
        assert c.events[0]["inflation"] > 2.0
        e, s = _centre_error(c, -1.3, 1 + 35e-6)
        z.append(e / s)
    assert np.sqrt(np.mean(np.square(z))) < 1.6


def test_lost_samples_and_a_gap_are_left_out_not_interpolated(rng: np.random.Generator) -> None:
    """2 % isolated lost samples and a 1 s gap in both records: the tie keeps its accuracy.

    No device sample whose partner instant lies in the reference's gap is used (the 1 s alone removes 100),
    and the error stays within the sigma, which grows only as much as the samples lost.
    """
    ship, deck = _pair(rng, ship_s=30.0)
    good = fit_clock_by_correlation(ship, deck, max_lag_s=3.0, approx_offset_s=-1.3)

    def damage(s: Stream) -> Stream:
        n = len(s.data)
        lost = np.union1d(np.arange(n // 2, n // 2 + 100), rng.choice(np.arange(5, n - 5, 3), int(0.02 * n), False))
        return s.replace(data=s.data.iloc[np.setdiff1d(np.arange(n), lost)])

    bad = fit_clock_by_correlation(damage(ship), damage(deck), max_lag_s=3.0, approx_offset_s=-1.3)
    n_good, n_bad = good.events[0]["n_samples"], bad.events[0]["n_samples"]
    assert n_bad <= n_good - 200  # the device's own 1 s gap, and its samples facing the ship's gap
    e_good, s_good = _centre_error(good, -1.3, 1 + 35e-6)
    e_bad, s_bad = _centre_error(bad, -1.3, 1 + 35e-6)
    assert abs(e_good) < 3 * s_good and abs(e_bad) < 3 * s_bad
    assert abs(e_bad - e_good) < s_good  # the damage moves the answer by less than its sigma
    assert 0.8 * s_good < s_bad < 1.5 * s_good  # and widens it no more than the samples lost


def test_a_swaying_sensor_is_compared_across_its_sway_axis(rng: np.random.Generator) -> None:
    """An MTx on a person: the ship's rates plus a sway rate about one axis that follows the ship's motion.

    Along that axis the two sensors disagree by a signal that answers the ship (it would pull the lag); the
    fit compares the two directions across it, and says how much less that tells.
    """
    sea = Sea(rng)
    ship_s, offset, rate = 30.0, -1.3, 1 + 35e-6
    t_ship = np.arange(int(ship_s * FS)) / FS
    ship = sea(t_ship) + rng.normal(0, 0.004, (t_ship.size, 3))
    t_dev = np.arange(int((ship_s + 2.6) * FS)) / FS
    tt = offset + rate * t_dev
    answer = 3.0 * sea(tt - 0.06)[:, 0]  # the person answers the roll 60 ms later, three times as fast
    dev = (sea(tt) + np.outer(answer, [1.0, 0.0, 0.0])) @ MOUNT.T + rng.normal(0, 0.006, (t_dev.size, 3))
    c = fit_clock_by_correlation(_stream(t_ship, ship, "ship"), _stream(t_dev, dev, "person"), max_lag_s=3.0,
                                 approx_offset_s=-1.3)
    e, s = _centre_error(c, offset, rate)
    assert abs(e) < 3 * s and abs(e) < 3e-3


def _weak_pair(rng: np.random.Generator, scale: float) -> tuple[np.ndarray, ...]:
    """A ship record at 100 Hz and an 18 s deck record 12.3 ms behind it, of a sea ``scale`` times the usual."""
    sea = Sea(rng)
    sea.amp *= scale
    t_a = np.arange(2000) / FS
    t_b = np.arange(100, 1900) / FS + 0.0037
    return (t_a, sea(t_a) + rng.normal(0, 0.004, (t_a.size, 3)),
            t_b, sea(t_b - 0.0123) + rng.normal(0, 0.006, (t_b.size, 3)))


def test_a_noisy_reference_does_not_count_its_own_noise_as_information(rng: np.random.Generator) -> None:
    """A sea half the usual: the reference's noise is a good part of its derivative, the lag's regressor.

    Gauss-Newton's ``J^T J`` counts that noise's derivative as information on the lag; the cost's full
    curvature takes it away again. Measured on 24 draws: z RMS 1.61 with ``J^T J``, 0.81 with the curvature
    (on one 20 s synthetic trial of a slow, weak sea, 2.8 against 0.9 over 40 noise draws).
    """
    z = []
    for _ in range(24):
        t_a, a, t_b, b = _weak_pair(rng, 0.5)
        f = fit_lag_drift(t_a, a, t_b, b, around_s=0.0123, rotate=True)
        z.append((f.lag_s - 0.0123) / f.lag_sigma_s)
    assert 0.5 < np.sqrt(np.mean(np.square(z))) < 1.3
    assert np.max(np.abs(z)) < 3.5


def test_a_coarse_lag_a_quarter_second_off_is_searched_wider() -> None:
    """The magnitudes' peak of a weak sea may miss by more than the first 0.1 s: the search doubles."""
    t_a, a, t_b, b = _weak_pair(np.random.default_rng(4), 1.0)
    f = fit_lag_drift(t_a, a, t_b, b, around_s=0.0123 + 0.25, rotate=True)
    assert abs(f.lag_s - 0.0123) < 3 * f.lag_sigma_s
    # a swell 3 s from where the search looks: the cost falls all the way to the widest edge
    swell = Sea(np.random.default_rng(5))
    swell.f *= 0.3
    t = np.arange(3000) / FS
    with pytest.raises(SyncError, match=r"falls to the edge of its search, 0.80 s around the correlation peak"):
        fit_lag_drift(t, swell(t), t[500:2500], swell(t[500:2500] - 3.0), around_s=0.0, rotate=True)


def test_a_slow_swell_whose_coarse_lag_is_a_third_of_a_second_off_is_searched_to_its_minimum() -> None:
    """A swell of 0.02-0.15 Hz, the fit started 0.36 s from its lag: the search's grid ends at the edge and widens.

    The edge was judged by the distance from the start, which rounding put a hair inside it: the fit then
    started at the edge and walked half a sample per step until it was refused for moving from the peak.
    """
    for seed in (4, 5, 6):
        rng = np.random.default_rng(seed)
        sea = Sea(rng)
        sea.f *= 0.3
        t_a, t_b = np.arange(2000) / FS, np.arange(100, 1900) / FS + 0.0037
        a = sea(t_a) + rng.normal(0, 0.004, (t_a.size, 3))
        b = sea(t_b - 0.0123) + rng.normal(0, 0.006, (t_b.size, 3))
        f = fit_lag_drift(t_a, a, t_b, b, around_s=0.0123 + 0.36, rotate=True)
        assert abs(f.lag_s - 0.0123) < 3 * f.lag_sigma_s < 0.03


def test_a_weak_slow_sea_is_timed_on_its_own_band_with_an_honest_sigma() -> None:
    """A sea a tenth the usual: the reference is cut where its spectrum meets its noise floor, not at 5 Hz.

    Above the sea's band the reference's derivative, the lag's regressor, is its noise. Cut at 5 Hz, 2 of
    24 such records were refused and the others scattered 66 ms RMS at z RMS 2.7; cut at the band
    (:func:`~trialproc.sync.clock.signal_band_frac`, about 2 Hz here) 33 ms at z RMS 0.9, none refused.
    """
    rng = np.random.default_rng(1)
    z = []
    for _ in range(16):
        t_a, a, t_b, b = _weak_pair(rng, 0.1)
        f = fit_lag_drift(t_a, a, t_b, b, around_s=0.0123, rotate=True)
        assert 1.0 < f.lowpass_hz < 3.0
        z.append((f.lag_s - 0.0123) / f.lag_sigma_s)
    assert 0.6 < np.sqrt(np.mean(np.square(z))) < 1.3
    assert np.max(np.abs(z)) < 3.5


def test_the_band_is_where_the_spectrum_meets_the_noise_floor(rng: np.random.Generator) -> None:
    """A 0.3 Hz sine in white noise: three times its (smoothed) edge; white noise alone or no noise: the cap."""
    t = np.arange(6000) / FS
    sine = np.sin(2 * np.pi * 0.3 * t)[:, None]
    hz = signal_band_frac(sine + rng.normal(0, 0.5, (t.size, 1)), 1 / FS) * FS
    assert 0.9 <= hz <= 2.1  # 3 x (0.3 Hz + the few 0.1 Hz bins the window and the smoothing spread it over)
    assert signal_band_frac(rng.normal(0, 1, (t.size, 3)), 1 / FS) == BAND_MAX_FRAC
    assert signal_band_frac(sine, 1 / FS) == BAND_MAX_FRAC


def test_a_lag_the_signal_cannot_time_is_refused() -> None:
    """A sea a twentieth the usual: the cost's curvature, the noise counted, has a direction of no minimum."""
    t_a, a, t_b, b = _weak_pair(np.random.default_rng(2), 0.05)
    with pytest.raises(SyncError, match="the cost has no minimum at the fitted lag once the reference's own noise "
                                        "is counted"):
        fit_lag_drift(t_a, a, t_b, b, around_s=0.0123, rotate=True)


def test_a_short_record_keeps_the_rate_near_its_prior_with_that_sigma(rng: np.random.Generator) -> None:
    ship, deck = _pair(rng, ship_s=20.0)
    c = fit_clock_by_correlation(ship, deck, max_lag_s=3.0, approx_offset_s=-1.3)
    assert 0.7 * HELD_RATE_SIGMA < c.rate_sigma <= HELD_RATE_SIGMA
    assert abs(c.rate - (1 + 35e-6)) < 3 * c.rate_sigma
    # the map's covariance gives the lag's own sigma back at the centre of the samples used; the rate was fitted
    ev = c.events[0]
    assert float(c.sigma_at(ev["t_device"])) == pytest.approx(ev["sigma_s"], rel=1e-9) and c.held == ()
    assert c.offset_sigma_s > ev["sigma_s"]  # device time 0 is 11 s from there: the rate's share


def test_a_held_rate_widens_the_offset_by_its_tolerance() -> None:
    """Events 100 s into a record, the rate held: the offset (device time 0) is 100 s x the rate sigma less sure."""
    td = np.array([99.0, 100.0, 101.0])
    m = fit_clock_map(td, td + 2.0, sigma_s=1e-3, fix_rate=1.0, held_rate_sigma=HELD_RATE_SIGMA)
    assert m.rate == 1.0 and m.rate_sigma == HELD_RATE_SIGMA
    assert m.offset_sigma_s == pytest.approx(np.hypot(1e-3 / np.sqrt(3), 100.0 * HELD_RATE_SIGMA))
    with pytest.raises(ParameterError, match="held_rate_sigma: must be finite and >= 0, got -1.0"):
        fit_clock_map(td, td, fix_rate=1.0, held_rate_sigma=-1.0)


def test_lag_fit_bad_input(rng: np.random.Generator) -> None:
    t = np.arange(0, 10, 0.01)
    y = Sea(rng)(t)
    with pytest.raises(ParameterError, match="rotate: needs three components, got 1"):
        fit_lag_drift(t, y[:, 0], t, y[:, 0], around_s=0.0, rotate=True)
    with pytest.raises(ParameterError, match="y_a, y_b: must have one row per time and the same columns"):
        fit_lag_drift(t, y, t, y[:, :2], around_s=0.0)
    with pytest.raises(ParameterError, match="t_a, t_b: need 64 or more strictly increasing times"):
        fit_lag_drift(t[::-1], y, t, y, around_s=0.0)
    with pytest.raises(ParameterError, match="max_bridge_samples: must be >= 0, got -1"):
        fit_lag_drift(t, y, t, y, around_s=0.0, max_bridge_samples=-1)
    with pytest.raises(ParameterError, match="search_s: must be finite and >= 0"):
        fit_lag_drift(t, y, t, y, around_s=0.0, search_s=-0.1)
    with pytest.raises(ParameterError, match="drift_sigma: must be"):
        fit_lag_drift(t, y, t, y, around_s=0.0, drift_sigma=0.0)
    with pytest.raises(SyncError, match="barely overlap"):
        fit_lag_drift(t, y, t + 100.0, y, around_s=0.0)
    with pytest.raises(SyncError, match="no gap-free stretch of 64 samples"):
        keep = (np.arange(t.size) % 100) < 40  # 0.4 s of every second: each stretch 40 samples
        fit_lag_drift(t[keep], y[keep], t, y, around_s=0.0)


def test_halves_that_disagree_widen_the_lag_to_their_difference(rng: np.random.Generator) -> None:
    """A 20 s deck record whose clock slipped 0.2 s half way: one window fits one lag to both halves, between
    the two, with a sigma its curvature gives. The halves, timed on their own, disagree by about 0.2 s, far
    beyond their sigmas: the lag's sigma becomes half that difference, and the event says so. A record that
    did not slip keeps its sigma (test_the_sigma_covers_the_error_over_many_draws)."""
    sea = Sea(rng)
    t_ship = np.arange(int(24 * FS)) / FS
    ship = sea(t_ship) + rng.normal(0, 0.004, (t_ship.size, 3))
    t_dev = np.arange(int(20 * FS)) / FS
    slip = np.where(t_dev < 10.0, 0.0, 0.2)
    dev = sea(2.0 + t_dev + slip) @ MOUNT.T + rng.normal(0, 0.006, (t_dev.size, 3))
    c = fit_clock_by_correlation(_stream(t_ship, ship, "ship"), _stream(t_dev, dev, "deck"), max_lag_s=1.0,
                                 approx_offset_s=2.1)
    (event,) = c.events
    lags = event["halves"]["lag_s"]
    assert abs(abs(lags[0] - lags[1]) - 0.2) < 0.02
    assert event["sigma_s"] >= 0.5 * abs(lags[0] - lags[1]) - 1e-12 and c.offset_sigma_s > 0.09
