import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.validation.compare import compare_signals, transfer_estimate


def test_identical_signals_agree_perfectly():
    t = np.arange(0, 60, 0.01)
    y = np.sin(2 * np.pi * 0.3 * t)
    a = compare_signals(y, y, dt=0.01)
    assert a.rmse == 0 and a.fit_percent == 100 and a.r2 == 1 and a.correlation == pytest.approx(1)
    assert a.lag_s == pytest.approx(0, abs=1e-9)


def test_known_lag_bias_and_gain_are_recovered():
    dt = 0.01
    t = np.arange(0, 120, dt)
    rng = np.random.default_rng(1)
    x = np.convolve(rng.normal(size=t.size + 400), np.ones(50) / 50, mode="same")[200:-200]
    lag = 0.237  # s, a non-integer number of samples
    y_model = 0.5 * np.interp(t - lag, t, x) + 0.1
    a = compare_signals(x, y_model, dt=dt)
    assert a.lag_s == pytest.approx(lag, abs=0.01)
    assert a.bias == pytest.approx(0.1 - 0.5 * x.mean(), abs=1e-3)
    s = transfer_estimate(x, 0.5 * x, dt=dt)
    band = (s.f_hz > 0.05) & (s.f_hz < 1.0)
    assert np.allclose(s.gain[band], 0.5, atol=1e-9) and np.allclose(s.coherence[band], 1.0, atol=1e-9)


def test_fit_percent_matches_definition():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    yh = np.array([0.0, 1.0, 2.0, 2.0])
    # ||y - yh|| = 1; ||y - mean|| = sqrt(1.5^2 + 0.5^2 + 0.5^2 + 1.5^2) = sqrt(5)
    assert compare_signals(y, yh, dt=1).fit_percent == pytest.approx(100 * (1 - 1 / np.sqrt(5)))


def test_bad_inputs():
    with pytest.raises(ParameterError, match=r"y_model: must be 1-D with the shape of y_meas \(3,\), got \(2,\)"):
        compare_signals([1, 2, 3], [1, 2], dt=0.1)
    with pytest.raises(ParameterError, match=r"dt: must be finite and > 0"):
        compare_signals([1, 2, 3], [1, 2, 3], dt=0)
    with pytest.raises(ParameterError, match=r"needs at least 3 samples where both signals are finite"):
        compare_signals([1, np.nan, 3], [1, 2, np.nan], dt=0.1)


def test_cross_correlation_peaks_at_the_delay_and_is_what_compare_signals_searches():
    from trialproc.validation.compare import cross_correlation

    dt = 0.01
    t = np.arange(0, 60, dt)
    rng = np.random.default_rng(4)
    x = np.convolve(rng.standard_normal(len(t)), np.ones(25) / 25, mode="same")
    lags, rho = cross_correlation(x, np.roll(x, 37), dt=dt, max_lag_s=1.0)
    assert lags[np.argmax(rho)] == pytest.approx(0.37, abs=1e-9) and rho.max() == pytest.approx(1.0, abs=0.02)
    assert lags.min() >= -1.0 and lags.max() <= 1.0
    # compare_signals' lag is the peak of this curve within its window (refined between samples)
    a = compare_signals(x, np.roll(x, 37), dt=dt, max_lag_s=1.0)
    assert a.lag_s == pytest.approx(0.37, abs=dt / 2)
    # a negated model correlates -1; a window shorter than the delay misses the peak
    _, rho_neg = cross_correlation(x, -np.roll(x, 37), dt=dt, max_lag_s=1.0)
    assert rho_neg.min() == pytest.approx(-rho.max())
    lags_short, rho_short = cross_correlation(x, np.roll(x, 37), dt=dt, max_lag_s=0.2)
    assert lags_short.max() <= 0.2 and rho_short.max() < 0.5


def test_cross_correlation_bad_input():
    from trialproc.validation.compare import cross_correlation

    with pytest.raises(ParameterError, match="dt: must be finite and > 0"):
        cross_correlation(np.ones(5), np.ones(5), dt=0.0, max_lag_s=1.0)
    with pytest.raises(ParameterError, match=r"y_model: must be 1-D with the shape of y_meas \(5,\)"):
        cross_correlation(np.ones(5), np.ones(4), dt=0.1, max_lag_s=1.0)
    with pytest.raises(ParameterError, match="max_lag_s: must be finite and >= 0"):
        cross_correlation(np.ones(5), np.ones(5), dt=0.1, max_lag_s=-1.0)
