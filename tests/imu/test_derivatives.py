"""Derivatives: spectral exact on periodic records, central at its analytic error, gaps."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.filters import ideal_filter
from trialproc.imu.derivatives import differentiate, differentiate_spectral, differentiate_stream
from trialproc.types import Stream

FS = 100.0


def test_spectral_derivative_exact_for_periodic_signal():
    t = np.arange(0, 20, 1 / FS)
    x = np.sin(2 * np.pi * 0.5 * t) + 0.3 * np.cos(2 * np.pi * 3.05 * t)
    dx = 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * t) - 0.3 * 2 * np.pi * 3.05 * np.sin(2 * np.pi * 3.05 * t)
    np.testing.assert_allclose(differentiate_spectral(x, fs_hz=FS), dx, atol=1e-10)


def test_spectral_band_keeps_low_below_f_up_to_high_as_idealfilter():
    t = np.arange(2000) / FS  # 0.05 Hz bins: both edges of (0.1, 2.0) Hz are bins
    x = np.sin(2 * np.pi * 0.1 * t) + np.sin(2 * np.pi * 2.0 * t)  # a tone on each edge
    d = differentiate_spectral(x, fs_hz=FS, band_hz=(0.1, 2.0))
    np.testing.assert_allclose(d, 2 * np.pi * 2.0 * np.cos(2 * np.pi * 2.0 * t), atol=1e-9)  # 0.1 Hz dropped
    rng = np.random.default_rng(5)
    y = rng.normal(size=2000)
    np.testing.assert_allclose(differentiate_spectral(ideal_filter(y, fs_hz=FS, low_hz=0.1, high_hz=2.0), fs_hz=FS),
                               differentiate_spectral(y, fs_hz=FS, band_hz=(0.1, 2.0)), atol=1e-10)


def test_spectral_derivative_commutes_with_ideal_filter():
    rng = np.random.default_rng(3)
    x = rng.normal(size=4096)
    a = differentiate_spectral(ideal_filter(x, fs_hz=FS, low_hz=0.1, high_hz=2.0), fs_hz=FS)
    b = differentiate_spectral(x, fs_hz=FS, band_hz=(0.1, 2.0))
    c = ideal_filter(differentiate_spectral(x, fs_hz=FS), fs_hz=FS, low_hz=0.1, high_hz=2.0)
    np.testing.assert_allclose(a, b, atol=1e-10)
    np.testing.assert_allclose(a, c, atol=1e-10)


def test_central_difference_error_matches_theory():
    f = 1.0
    t = np.arange(0, 10, 1 / FS)
    x = np.sin(2 * np.pi * f * t)
    d = differentiate(x, t, method="central")
    w = 2 * np.pi * f
    # inside, the central difference has gain sin(w dt)/dt
    expected = np.sin(w / FS) * FS * np.cos(w * t)
    np.testing.assert_allclose(d[1:-1], expected[1:-1], atol=1e-9)
    assert np.abs(d - w * np.cos(w * t))[1:-1].max() / w < (w / FS) ** 2 / 6 * 1.01


def test_gaps_give_nan_not_interpolation():
    t = np.arange(0, 5, 1 / FS)
    x = t**2
    x[100:103] = np.nan
    x[300] = np.nan
    x[302] = np.nan  # leaves a 1-sample segment at 301
    d = differentiate(x, t, max_gap_samples=0)
    assert np.isnan(d[100:103]).all() and np.isnan(d[300:303]).all()
    np.testing.assert_allclose(d[:100], 2 * t[:100], atol=1e-9)  # second order: exact for a parabola
    np.testing.assert_allclose(d[103:300], 2 * t[103:300], atol=1e-9)


def test_stream_wrapper_units_and_errors():
    t = np.arange(0, 2, 1 / FS)
    s = Stream.from_arrays(t, {"roll": np.sin(t), "n": t}, {"roll": "rad", "n": "count"}, frame="ship", source="x")
    d = differentiate_stream(s, columns=["roll"], suffix="_rate")
    assert d.units["roll_rate"] == "rad/s"
    np.testing.assert_allclose(d.column("roll_rate")[1:-1], np.cos(t)[1:-1], atol=1e-4)
    with pytest.raises(ParameterError, match="columns: column 'n' has unit 'count'"):
        differentiate_stream(s, columns=["n"])
    with pytest.raises(ParameterError, match="method: must be one of 'central', 'spectral'"):
        differentiate(t, t, method="euler")
    with pytest.raises(ParameterError, match="x: has 3 samples but t has 200"):
        differentiate(t[:3], t)


@pytest.mark.parametrize("method", ["central", "spectral"])
def test_short_gaps_are_bridged_before_differentiating(method):
    t = np.arange(0, 10, 1 / FS)  # 10 s: whole periods of 0.5 Hz, the spectral method is exact
    x = np.sin(2 * np.pi * 0.5 * t)
    keep = np.setdiff1d(np.arange(t.size), [200, 500, 501, 777])  # one, two and one samples lost
    d = differentiate(x[keep], t[keep], method=method)
    assert np.isfinite(d).all()
    # a linear bridge over <= 30 ms of a 0.5 Hz sine: the derivative stays within 2 % of its amplitude
    assert np.abs(d - np.pi * np.cos(np.pi * t[keep])).max() < 0.02 * np.pi
    # without the bridge the record is split: the central method still works, the segments are shorter
    nb = differentiate(x[keep], t[keep], method=method, max_gap_samples=0)
    assert np.isfinite(nb).all() if method == "central" else np.abs(nb - d).max() > 0.01
