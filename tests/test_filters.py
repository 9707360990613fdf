"""Band-pass and low-pass filters: analytic sinusoids, Butterworth cutoff gain, gaps."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.errors import InputError, ParameterError
from trialproc.filters import bandpass, bridge_gaps, bridged_mask, find_gaps, finite_runs, ideal_filter, lowpass
from trialproc.types import Stream

FS = 100.0


def _stream(t, **cols):
    return Stream.from_arrays(t, cols, {k: "m/s^2" for k in cols}, frame="ship", source="test")


def _mix(t, comps):
    return sum(a * np.sin(2 * np.pi * f * t + p) for f, a, p in comps)


def test_ideal_bandpass_periodic_sinusoids_exact():
    T = 60.0
    t = np.arange(0, T, 1 / FS)
    inside = [(0.2, 1.0, 0.3), (0.5, 0.7, 1.1), (1.95, 0.4, -0.5)]  # all k / T Hz: exact FFT bins
    outside = [(0.0333333333333333, 2.0, 0.0), (3.0, 0.8, 0.2), (10.0, 0.5, 2.0)]
    x = 5.0 + _mix(t, inside) + _mix(t, outside)
    y = bandpass(_stream(t, a=x), low_hz=0.05, high_hz=2.0).column("a")
    err = y - _mix(t, inside)
    assert np.abs(err).max() < 1e-6
    # stop band residue: projection of the output on each rejected sinusoid
    for f, _, _ in outside:
        resid = np.abs(np.mean(y * np.exp(-2j * np.pi * f * t))) * 2
        assert resid < 1e-6
    # pass band amplitude per component
    for f, a, _ in inside:
        assert abs(np.abs(np.mean(y * np.exp(-2j * np.pi * f * t))) * 2 - a) < 1e-6


def test_ideal_band_keeps_low_below_f_up_to_and_including_high():
    # MATLAB idealfilter 'pass': low < f <= high; both tones sit exactly on FFT bins of the 50 s record
    T = 50.0
    t = np.arange(0, T, 1 / FS)
    on_low, on_high = np.sin(2 * np.pi * 0.1 * t), np.sin(2 * np.pi * 1.0 * t)
    y = ideal_filter(on_low + on_high, fs_hz=FS, low_hz=0.1, high_hz=1.0)
    np.testing.assert_allclose(y, on_high, atol=1e-9)
    # the next bin above the low edge passes
    above = np.sin(2 * np.pi * (0.1 + 1 / T) * t)
    np.testing.assert_allclose(ideal_filter(above, fs_hz=FS, low_hz=0.1, high_hz=1.0), above, atol=1e-9)


def test_ideal_non_periodic_record_stated_tolerance():
    # 0.237 Hz is not on an FFT bin of a 61.3 s record: leakage, worst at the ends
    t = np.arange(0, 61.3, 1 / FS)
    x = np.sin(2 * np.pi * 0.237 * t + 0.4) + 0.5 * np.sin(2 * np.pi * 7.13 * t)
    truth = np.sin(2 * np.pi * 0.237 * t + 0.4)
    y = bandpass(_stream(t, a=x), low_hz=0.05, high_hz=2.0).column("a")
    yr = bandpass(_stream(t, a=x), low_hz=0.05, high_hz=2.0, edge="reflect").column("a")
    mid = (t > 10) & (t < 51)
    # stated tolerance: 5 % of the amplitude away from the ends, 6 % RMS over the record
    for out in (y, yr):
        assert np.abs(out - truth)[mid].max() < 0.05
        assert np.sqrt(np.mean((out - truth) ** 2)) < 0.06
    # the periodic wrap-around jump shows at the ends; the mirror extension halves it
    assert np.abs(y - truth).max() > 0.4
    assert np.abs(yr - truth).max() < 0.25


@pytest.mark.parametrize("order", [2, 4])
def test_butterworth_sosfiltfilt_half_amplitude_at_cutoff(order):
    t = np.arange(0, 400, 1 / FS)
    mid = (t > 100) & (t < 300)
    for fc in (1.5,):
        y = lowpass(_stream(t, a=np.sin(2 * np.pi * fc * t)), cutoff_hz=fc, method="butterworth",
                    order=order).column("a")
        amp = np.abs(np.mean((y * np.exp(-2j * np.pi * fc * t))[mid])) * 2
        assert abs(amp - 0.5) < 1e-3
    for f in (0.05, 2.0):  # both edges of a band-pass
        y = bandpass(_stream(t, a=np.sin(2 * np.pi * f * t)), low_hz=0.05, high_hz=2.0, method="butterworth",
                     order=order).column("a")
        amp = np.abs(np.mean((y * np.exp(-2j * np.pi * f * t))[mid])) * 2
        assert abs(amp - 0.5) < 5e-3
    # deep in the pass band: gain 1, zero phase
    y = bandpass(_stream(t, a=np.sin(2 * np.pi * 0.4 * t)), low_hz=0.05, high_hz=2.0, method="butterworth",
                 order=order).column("a")
    np.testing.assert_allclose(y[mid], np.sin(2 * np.pi * 0.4 * t)[mid], atol=2e-3)


def test_ideal_lowpass_keeps_mean():
    t = np.arange(0, 20, 1 / FS)
    x = 3.0 + np.sin(2 * np.pi * 0.5 * t) + np.sin(2 * np.pi * 5 * t)
    y = lowpass(_stream(t, a=x), cutoff_hz=1.0).column("a")
    np.testing.assert_allclose(y, 3.0 + np.sin(2 * np.pi * 0.5 * t), atol=1e-9)


def test_gaps_split_segments_and_short_ones_are_counted(caplog):
    t = np.arange(0, 60, 1 / FS)
    x = np.sin(2 * np.pi * 0.5 * t) + 0.3 * np.sin(2 * np.pi * 8 * t)
    x[2000:2010] = np.nan  # a NaN run at 20 s
    x[5890:5900] = np.nan  # leaves a 1 s tail, shorter than half a period of 0.4 Hz (1.25 s)
    t = t.copy()
    t[3000:] += 5.0  # a time gap of 5 s at 30 s
    s = _stream(t, a=x, b=np.ones_like(t))
    with caplog.at_level("WARNING"):
        y = bandpass(s, low_hz=0.4, high_hz=2.0, columns=["a"])
    assert "shorter than" in caplog.text
    f = y.meta["filter"]
    assert f["min_samples"] == 250
    assert f["damage"]["kinds"]["short_segment"]["count"] == 1
    assert f["damage"]["kinds"]["short_segment"]["first_offset"] == 5900
    assert "bridged" not in f  # 10 missing samples are more than the 5 bridged by default
    a = y.column("a")
    assert np.isnan(a[2000:2010]).all() and np.isnan(a[5890:]).all()
    assert np.isfinite(a[:2000]).all() and np.isfinite(a[2010:5890]).all()
    np.testing.assert_array_equal(y.column("b"), np.ones_like(t))  # untouched column
    # NaNs were not interpolated: segments are filtered separately, each close to the 0.5 Hz part
    truth = np.sin(2 * np.pi * 0.5 * (np.arange(0, 60, 1 / FS)))
    assert np.abs(a[100:1900] - truth[100:1900]).max() < 0.05
    msg = r"test: 1 segment\(s\) shorter than 125 samples left NaN \(first at sample 5900\)"
    with pytest.raises(InputError, match=msg):
        bandpass(s, low_hz=0.4, high_hz=2.0, columns=["a"], strict=True)
    assert finite_runs(t, x) == [(0, 2000), (2010, 3000), (3000, 5890), (5900, 6000)]


def test_uneven_steps_are_counted_not_hidden(caplog):
    t = np.arange(0, 30, 1 / FS)
    t[1000:] += 0.002  # one step of 12 ms instead of 10 ms
    with caplog.at_level("WARNING"):
        y = bandpass(_stream(t, a=np.sin(t)), low_hz=0.1, high_hz=2)
    kinds = y.meta["filter"]["damage"]["kinds"]
    assert kinds["uneven_step"] == {"count": 1, "first_offset": 1000, "unit": "sample"}
    assert "1 time steps differ from the median" in caplog.text


def test_taper_and_meta():
    t = np.arange(0, 30, 1 / FS)
    y = bandpass(_stream(t, a=np.sin(2 * np.pi * 1 * t)), low_hz=0.1, high_hz=2, taper=0.1)
    assert y.meta["filter"]["taper"] == 0.1
    mid = (t > 5) & (t < 25)
    # the window smears the line over neighbouring bins; the brick wall keeps most of them
    np.testing.assert_allclose(y.column("a")[mid], np.sin(2 * np.pi * t)[mid], atol=5e-3)


def test_bad_parameters_are_named():
    t = np.arange(0, 10, 1 / FS)
    s = _stream(t, a=np.sin(t))
    with pytest.raises(ParameterError, match="low_hz: must be below high_hz"):
        bandpass(s, low_hz=2.0, high_hz=1.0)
    with pytest.raises(ParameterError, match="high_hz: must be below the Nyquist frequency 50 Hz"):
        bandpass(s, low_hz=1.0, high_hz=60.0)
    with pytest.raises(ParameterError, match=r"low_hz: must be finite and >= 0, got -0.1"):
        bandpass(s, low_hz=-0.1, high_hz=1.0)
    with pytest.raises(ParameterError, match="low_hz: must be finite and >= 0, got nan"):
        bandpass(s, low_hz=float("nan"), high_hz=1.0)
    with pytest.raises(ParameterError, match="method: must be one of 'ideal', 'butterworth', got 'cheby'"):
        bandpass(s, low_hz=0.1, high_hz=1.0, method="cheby")
    with pytest.raises(ParameterError, match="order: must be an integer from 1 to 12"):
        bandpass(s, low_hz=0.1, high_hz=1.0, method="butterworth", order=0)
    with pytest.raises(ParameterError, match="taper: must be within"):
        bandpass(s, low_hz=0.1, high_hz=1.0, taper=2)
    with pytest.raises(ParameterError, match="column: 'zz' not in stream"):
        bandpass(s, low_hz=0.1, high_hz=1.0, columns=["zz"])
    with pytest.raises(ParameterError, match="cutoff_hz: must be finite and > 0"):
        lowpass(s, cutoff_hz=-1)


def test_ideal_filter_is_a_projection(rng):
    # zeroing FFT bins is an orthogonal projection: linear, idempotent, and band + complement = signal
    x, z = rng.normal(size=(2, 3000))
    kw = dict(fs_hz=FS, low_hz=0.3, high_hz=4.0)
    once = ideal_filter(x, **kw)
    np.testing.assert_allclose(ideal_filter(once, **kw), once, atol=1e-12)
    np.testing.assert_allclose(ideal_filter(2 * x + 3 * z, **kw), 2 * once + 3 * ideal_filter(z, **kw), atol=1e-12)
    # half-open bands (low, high] tile the spectrum: [0, 0.3] (the mean too), (0.3, 4], (4, fs/2]
    low = ideal_filter(x, fs_hz=FS, low_hz=0.0, high_hz=0.3)
    high = ideal_filter(x, fs_hz=FS, low_hz=4.0, high_hz=FS / 2)
    np.testing.assert_allclose(low + once + high, x, atol=1e-12)
    assert abs(np.dot(once, x - once)) < 1e-9 * np.dot(x, x)


def _amplitude(y, t, f, keep):
    """Amplitude of the f Hz component of y over the samples ``keep``."""
    return np.abs(np.mean((y * np.exp(-2j * np.pi * f * t))[keep])) * 2


@pytest.mark.parametrize("method", ["ideal", "butterworth"])
def test_band_from_zero_is_a_lowpass(method):
    # band_hz = [0, high] in trial.toml: the band reaches 0 Hz, so the mean (a steady heel) passes
    t = np.arange(0, 400, 1 / FS)
    x = 0.3 + np.sin(2 * np.pi * 0.25 * t) + np.sin(2 * np.pi * 8.0 * t)
    y = bandpass(_stream(t, a=x), low_hz=0.0, high_hz=2.0, method=method, order=4)
    ref = lowpass(_stream(t, a=x), cutoff_hz=2.0, method=method, order=4)
    np.testing.assert_array_equal(y.column("a"), ref.column("a"))
    assert y.meta["filter"]["low_hz"] == 0.0 and y.meta["filter"]["high_hz"] == 2.0
    mid = (t > 100) & (t < 300)
    a = y.column("a")
    assert abs(np.mean(a[mid]) - 0.3) < 1e-3  # DC passes with gain 1
    assert abs(_amplitude(a, t, 0.25, mid) - 1.0) < 2e-3  # deep in the pass band: gain 1
    assert _amplitude(a, t, 8.0, mid) < 1e-3  # far in the stop band: removed


@pytest.mark.parametrize("order", [1, 2, 4, 6])
def test_butterworth_band_from_zero_has_half_gain_at_the_cutoff_for_every_order(order):
    # forward-backward: |H(fc)|^2 = 1/2 per pass, so 1/2 in amplitude whatever the order
    t = np.arange(0, 400, 1 / FS)
    mid = (t > 100) & (t < 300)
    y = bandpass(_stream(t, a=np.sin(2 * np.pi * 1.5 * t)), low_hz=0.0, high_hz=1.5, method="butterworth",
                 order=order).column("a")
    assert abs(_amplitude(y, t, 1.5, mid) - 0.5) < 2e-3


def test_butterworth_order_sets_the_roll_off():
    # an octave above the cutoff the zero-phase gain is 1 / (1 + 2^(2 n)) (|H|^2 of order n, squared by filtfilt)
    t = np.arange(0, 400, 1 / FS)
    mid = (t > 100) & (t < 300)
    fc, f = 1.0, 2.0
    gains = {}
    for order in (2, 4):
        y = lowpass(_stream(t, a=np.sin(2 * np.pi * f * t)), cutoff_hz=fc, method="butterworth",
                    order=order).column("a")
        gains[order] = _amplitude(y, t, f, mid)
        assert gains[order] == pytest.approx(1.0 / (1.0 + (f / fc) ** (2 * order)), rel=2e-2)
    assert gains[4] < gains[2] / 3
    assert bandpass(_stream(t, a=np.sin(t)), low_hz=0.1, high_hz=2.0, method="butterworth",
                    order=3).meta["filter"]["order"] == 3


def test_ideal_band_from_zero_keeps_the_mean_exactly():
    t = np.arange(0, 20, 1 / FS)
    x = 3.0 + np.sin(2 * np.pi * 0.5 * t) + np.sin(2 * np.pi * 5 * t)
    y = bandpass(_stream(t, a=x), low_hz=0.0, high_hz=1.0).column("a")
    np.testing.assert_allclose(y, 3.0 + np.sin(2 * np.pi * 0.5 * t), atol=1e-9)
    # from 0.05 Hz instead, the mean goes
    z = bandpass(_stream(t, a=x), low_hz=0.05, high_hz=1.0).column("a")
    np.testing.assert_allclose(z, np.sin(2 * np.pi * 0.5 * t), atol=1e-9)


def test_find_gaps_counts_steps_over_the_factor():
    t = np.arange(0, 1, 0.01)
    assert find_gaps(t) == (0, pytest.approx(0.01))
    t_gap = np.delete(t, np.arange(40, 60))  # 0.21 s step
    assert find_gaps(t_gap) == (1, pytest.approx(0.21))
    t_two = np.concatenate([t_gap[:70], t_gap[70:] + 0.014])  # a 0.024 s step: over 1.5 median steps
    assert find_gaps(t_two) == (2, pytest.approx(0.21))
    assert find_gaps(t_two, factor=3.0) == (1, pytest.approx(0.21))
    assert find_gaps([0.0, 1.0]) == (0, 0.0)


def _lossy(t, x, n_lost, seed):
    """Drop ``n_lost`` isolated samples (at least two kept between, none at the ends)."""
    rng = np.random.default_rng(seed)
    drop = rng.choice(np.arange(10, t.size - 10, 3), n_lost, replace=False)
    keep = np.setdiff1d(np.arange(t.size), drop)
    return keep, _stream(t[keep], a=x[keep])


@pytest.mark.parametrize("method", ["ideal", "butterworth"])
def test_isolated_lost_samples_are_bridged_not_spread(method):
    t = np.arange(0, 24, 1 / FS)  # the sample trial's length: 2400 samples, a band from 0.083 Hz
    x = np.sin(2 * np.pi * 0.5 * t + 0.2) + 0.4 * np.sin(2 * np.pi * 1.3 * t) + 0.2 * np.sin(2 * np.pi * 6 * t)
    ref = bandpass(_stream(t, a=x), low_hz=0.083, high_hz=2.0, method=method).column("a")
    keep, s = _lossy(t, x, 48, seed=5)  # 2 % lost, one sample each
    y = bandpass(s, low_hz=0.083, high_hz=2.0, method=method)
    a = y.column("a")
    assert np.isfinite(a).all()
    flagged = bridged_mask(y)
    info = y.meta["filter"]["bridged"]
    assert info["gaps"] == 48 and info["samples"] == 48 and info["max_gap_samples"] == 5
    assert flagged.sum() == 96  # the two neighbours of each lost sample
    # a linear bridge of one 10 ms sample errs by at most (2 pi f dt)^2 / 8 of the 6 Hz component (0.2):
    # 7e-3 at the gap, spread thin by the filter, whose 6 Hz is in the stop band anyway
    err = np.abs(a - ref[keep])
    assert err.max() < 2e-3
    assert err[~flagged].max() < 2e-3


def test_bridged_nan_rows_get_filtered_values():
    t = np.arange(0, 24, 1 / FS)
    x = np.sin(2 * np.pi * 0.5 * t)
    ref = bandpass(_stream(t, a=x), low_hz=0.083, high_hz=2.0).column("a")
    x2 = x.copy()
    x2[[300, 1200, 1201, 1202]] = np.nan
    y = bandpass(_stream(t, a=x2), low_hz=0.083, high_hz=2.0)
    np.testing.assert_allclose(y.column("a"), ref, atol=2e-4)
    assert np.flatnonzero(bridged_mask(y)).tolist() == [299, 300, 301, 1199, 1200, 1201, 1202, 1203]
    # max_gap_samples=0: no bridge; 3 s before the first NaN is less than half a period of 0.083 Hz (6 s)
    z = bandpass(_stream(t, a=x2), low_hz=0.083, high_hz=2.0, max_gap_samples=0)
    assert "bridged" not in z.meta["filter"]
    kinds = z.meta["filter"]["damage"]["kinds"]
    assert kinds["short_segment"]["count"] == 1 and kinds["reflected_segment"]["count"] == 2
    a = z.column("a")
    assert np.isnan(a[:301]).all() and np.isnan(a[1200:1203]).all()
    assert np.isfinite(a[301:1200]).all() and np.isfinite(a[1203:]).all()


def test_a_one_second_gap_leaves_both_sides_valid():
    t = np.arange(0, 24, 1 / FS)
    x = np.cos(2 * np.pi * 0.5 * t) + 0.3 * np.cos(2 * np.pi * 5 * t)
    keep = np.r_[0:800, 900:2400]  # 1 s lost at 8 s: 8 s before, 15 s after; one period of 0.083 Hz is 12 s
    s = _stream(t[keep], a=x[keep])
    y = bandpass(s, low_hz=0.083, high_hz=2.0)
    a = y.column("a")
    assert np.isfinite(a).all()
    kinds = y.meta["filter"]["damage"]["kinds"]
    assert kinds["reflected_segment"] == {"count": 1, "first_offset": 0, "unit": "sample"}
    assert "bridged" not in y.meta["filter"]  # 100 missing samples: split, not bridged
    # each side is filtered on its own: exactly what the filter makes of that side alone
    before = ideal_filter(x[:800], fs_hz=FS, low_hz=0.083, high_hz=2.0, edge="reflect")
    after = ideal_filter(x[900:], fs_hz=FS, low_hz=0.083, high_hz=2.0)
    np.testing.assert_allclose(a[:800], before, atol=1e-12)
    np.testing.assert_allclose(a[800:], after, atol=1e-12)
    # cosines of whole periods in 8 s are nearly periodic on the mirror extension (which repeats the end
    # samples, half a step off the cosine's symmetry): the 0.5 Hz part within 2 % at the ends, 0.3 % inside
    err = np.abs(a[:800] - np.cos(2 * np.pi * 0.5 * t[:800]))
    assert err.max() < 0.02 and err[200:600].max() < 3e-3
    # Butterworth: 5 s or more from the gap and the record's ends, within 2 % of the amplitude of the gap-free result
    ref = bandpass(_stream(t, a=x), low_hz=0.3, high_hz=2.0, method="butterworth").column("a")
    b = bandpass(s, low_hz=0.3, high_hz=2.0, method="butterworth").column("a")
    assert np.isfinite(b).all()
    far = (np.abs(t[keep] - 8.5) > 5.0) & (t[keep] > 5.0) & (t[keep] < 19.0)
    assert np.abs(b[far] - ref[keep][far]).max() < 0.02


def test_bridge_gaps_inserts_the_missing_samples():
    t = np.arange(20) / FS
    x = 2.0 * t + 1.0
    keep = np.r_[0:5, 8:12, 13:20]  # 3 then 1 samples lost
    x2 = x[keep].copy()
    x2[14] = np.nan  # one NaN row (input position 14: t = 0.18)
    br = bridge_gaps(t[keep], x2, max_samples=3)
    np.testing.assert_allclose(br.t, t, atol=1e-12)
    np.testing.assert_allclose(br.x, x, atol=1e-12)  # linear in time: exact for a line
    assert br.n_gaps == 3
    np.testing.assert_array_equal(br.t[br.index], t[keep])
    assert np.flatnonzero(br.filled).tolist() == [5, 6, 7, 12, 18]
    assert np.flatnonzero(br.flagged()).tolist() == [4, 5, 8, 9, 13, 14, 15]  # input positions
    # a gap longer than max_samples, at an end, or not a whole number of steps is left alone
    t3 = np.r_[t[:10], t[10:] + 0.0151]
    x3 = x.copy()
    x3[0] = np.nan
    br = bridge_gaps(t3, x3, max_samples=2)
    assert br.n_gaps == 0 and br.t.size == 20 and np.isnan(br.x[0])
    assert bridge_gaps(t[keep], x[keep], max_samples=2).n_gaps == 1  # only the 1-sample gap


def test_bad_max_gap_samples_is_named():
    s = _stream(np.arange(100) / FS, a=np.zeros(100))
    for bad in (-1, 2.5, True):
        with pytest.raises(ParameterError, match="max_gap_samples"):
            bandpass(s, low_hz=1.0, high_hz=5.0, max_gap_samples=bad)  # type: ignore[arg-type]


def test_unsound_share_counts_bridged_nan_and_missing_samples():
    from trialproc.filters import unsound_share

    t = np.arange(0.0, 10.0, 0.01)  # 1000 samples
    x = np.sin(t)
    x[[10, 11]] = np.nan  # 2 NaN rows
    s = _stream(t, a=x)
    assert unsound_share(s) == pytest.approx(2 / 1000)
    s = s.replace(meta={"bridged_samples": [100, 101, 102]})
    assert unsound_share(s) == pytest.approx(5 / 1000)
    keep = (t < 5.0) | (t >= 6.0)  # 100 rows lost: a jump in time the stream does not show as NaN
    gap = _stream(t[keep], a=np.sin(t[keep]))
    assert unsound_share(gap) == pytest.approx(100 / 1000)
    assert unsound_share(gap.replace(data=gap.data.iloc[:0])) == 0.0
