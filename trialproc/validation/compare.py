"""Measured against simulated (or IMU against video): agreement statistics.

All functions take two signals sampled on the same time base (resample first
with :func:`align`); NaN samples are left out pairwise.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from .._check import check_positive
from ..errors import ParameterError
from ..types import Stream

__all__ = ["Agreement", "Spectra", "compare_signals", "cross_correlation", "transfer_estimate", "align"]


@dataclass(frozen=True)
class Agreement:
    """How well ``y_model`` follows ``y_meas``.

    rmse : root-mean-square of the difference (units of the signal)
    bias : mean of (model - measured)
    fit_percent : normalised fit 100 (1 - ||y - y_hat|| / ||y - mean(y)||), as MATLAB's ``compare``
    r2 : coefficient of determination 1 - SS_res / SS_tot
    correlation : Pearson correlation coefficient
    lag_s : time shift of the model that maximises the cross-correlation (positive: model lags)
    n : samples used
    """

    rmse: float
    bias: float
    fit_percent: float
    r2: float
    correlation: float
    lag_s: float
    n: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Spectra:
    """Coherence and the model/measured frequency response, from Welch averages."""

    f_hz: NDArray[np.float64]
    coherence: NDArray[np.float64]
    gain: NDArray[np.float64]
    phase_rad: NDArray[np.float64]


def _pair(y_meas: Any, y_model: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    a = np.asarray(y_meas, dtype=np.float64)
    b = np.asarray(y_model, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ParameterError("y_model", f"must be 1-D with the shape of y_meas {a.shape}, got {b.shape}")
    return a, b


def compare_signals(y_meas: Any, y_model: Any, *, dt: float, max_lag_s: float = 2.0) -> Agreement:
    """Agreement statistics of two equally sampled signals (sampling step ``dt`` in s)."""
    dt = check_positive("dt", dt)
    a, b = _pair(y_meas, y_model)
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        raise ParameterError("y_meas", "needs at least 3 samples where both signals are finite")
    am, bm = a[ok], b[ok]
    d = bm - am
    rmse = float(np.sqrt(np.mean(d**2)))
    sst = float(np.sum((am - am.mean()) ** 2))
    fit = float(100.0 * (1.0 - np.sqrt(np.sum(d**2)) / np.sqrt(sst))) if sst > 0 else float("nan")
    r2 = float(1.0 - np.sum(d**2) / sst) if sst > 0 else float("nan")
    corr = float(np.corrcoef(am, bm)[0, 1]) if am.std() > 0 and bm.std() > 0 else float("nan")
    return Agreement(rmse, float(d.mean()), fit, r2, corr, _lag(a, b, dt, max_lag_s), int(ok.sum()))


def _centred_correlation(
    a: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Centred signals (NaN as zero), their cross-correlation ``sum b[n + k] a[n]`` and the lags k (samples)."""
    x = np.where(np.isfinite(a), a - np.nanmean(a), 0.0)
    y = np.where(np.isfinite(b), b - np.nanmean(b), 0.0)
    cc = signal.correlate(y, x, mode="full", method="fft")
    lags = signal.correlation_lags(len(y), len(x), mode="full")
    return np.stack([x, y]), np.asarray(cc, dtype=np.float64), np.asarray(lags, dtype=np.int64)


def cross_correlation(y_meas: Any, y_model: Any, *, dt: float,
                      max_lag_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised cross-correlation of model against measured for lags within ``+-max_lag_s``.

    Parameters
    ----------
    y_meas, y_model : array_like, shape (n,)
        Equally sampled signals (NaN samples count as zero after the mean is removed).
    dt : float
        Sampling step, s.
    max_lag_s : float
        Largest lag kept, s.

    Returns
    -------
    lag_s : ndarray
        Lags, s; positive: the model lags (the sign of :func:`compare_signals`' ``lag_s``,
        whose peak it is).
    rho : ndarray
        The correlation, 1 for identical shapes at that lag.
    """
    dt = check_positive("dt", dt)
    check_positive("max_lag_s", max_lag_s, strict=False)
    a, b = _pair(y_meas, y_model)
    xy, cc, lags = _centred_correlation(a, b)
    den = float(np.sqrt(np.sum(xy[0] ** 2) * np.sum(xy[1] ** 2)))
    lag_s = lags * dt
    keep = np.abs(lag_s) <= max_lag_s
    return np.asarray(lag_s[keep], dtype=np.float64), cc[keep] / (den if den > 0 else 1.0)


def _lag(a: NDArray[np.float64], b: NDArray[np.float64], dt: float, max_lag_s: float) -> float:
    """Lag of b behind a by the cross-correlation peak, refined by a parabola through the peak."""
    _, cc, lags = _centred_correlation(a, b)
    keep = np.abs(lags) <= int(round(max_lag_s / dt))
    cc, lags = cc[keep], lags[keep]
    k = int(np.argmax(cc))
    shift = 0.0
    if 0 < k < len(cc) - 1:
        den = cc[k - 1] - 2 * cc[k] + cc[k + 1]
        if den != 0:
            shift = 0.5 * (cc[k - 1] - cc[k + 1]) / den
    return float((lags[k] + shift) * dt)


def transfer_estimate(y_meas: Any, y_model: Any, *, dt: float, segment_s: float = 20.0) -> Spectra:
    """Coherence and the frequency response model/measured (Welch, Hann windows, 50 % overlap)."""
    dt = check_positive("dt", dt)
    a, b = _pair(y_meas, y_model)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    nper = int(min(len(a), max(16, round(segment_s / dt))))
    f, pxx = signal.welch(a, fs=1 / dt, nperseg=nper)
    _, pxy = signal.csd(a, b, fs=1 / dt, nperseg=nper)
    _, coh = signal.coherence(a, b, fs=1 / dt, nperseg=nper)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = pxy / pxx
    return Spectra(f, coh, np.abs(h), np.angle(h))


def align(a: Stream, b: Stream, column_a: str, column_b: str | None = None) -> tuple[NDArray[np.float64], ...]:
    """Sample ``b``'s column at ``a``'s instants (linear interpolation inside b's span, NaN outside).

    Returns ``(t, ya, yb)``.
    """
    ta, tb = a.t, b.t
    ya = a.column(column_a)
    yb = np.interp(ta, tb, b.column(column_b or column_a), left=np.nan, right=np.nan)
    return ta, ya, yb
