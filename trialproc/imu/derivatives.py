"""Time derivatives of sampled signals.

The thesis obtains the angular accelerations of the ship "by making the
time derivative of the filtered gyro outputs" (section 5.5.3). Two methods:

``"central"``
    Second-order central differences inside, second-order one-sided at the
    ends (:func:`numpy.gradient` with ``edge_order=2``), on the actual time
    stamps. Its gain at frequency ``f`` is ``sin(2 pi f dt) / dt`` instead
    of ``2 pi f``: an error of ``(2 pi f dt)^2 / 6``, 0.07 % at 1 Hz and 100 Hz.
``"spectral"``
    Multiply the FFT by ``i 2 pi f`` (Nyquist bin zeroed for even lengths),
    optionally inside a pass band. Exact for signals periodic in the record
    and consistent with the ideal band-pass: the spectral derivative of an
    ideally filtered signal is the ideally filtered derivative. Non-periodic
    records leak at the ends, as the ideal filter does.

Both work segment by segment: short gaps (at most ``max_gap_samples``
missing samples) are first bridged by linear interpolation
(:func:`trialproc.filters.bridge_gaps`), longer NaN runs and time gaps split
the record (see :func:`trialproc.filters.finite_runs`); a segment shorter
than 3 samples yields NaN.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_option, check_positive
from ..errors import ParameterError
from ..filters import DEFAULT_MAX_GAP_SAMPLES, bridge_gaps, finite_runs, sample_rate
from ..types import Stream

__all__ = ["differentiate", "differentiate_central", "differentiate_spectral", "differentiate_stream"]

Array = NDArray[np.float64]

_METHODS = ("central", "spectral")

_DERIVED_UNIT = {"rad": "rad/s", "rad/s": "rad/s^2", "m": "m/s", "m/s": "m/s^2"}


def differentiate_central(x: Any, t: Any) -> Array:
    """Second-order finite-difference derivative on (possibly uneven) time stamps.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, m)
        Finite samples, time first, ``n >= 3``.
    t : array_like, shape (n,)
        Seconds, strictly increasing.

    Returns
    -------
    ndarray, same shape as ``x``
        Units of ``x`` per second.
    """
    a = np.asarray(x, dtype=np.float64)
    tt = np.asarray(t, dtype=np.float64)
    if a.shape[0] != tt.size or a.shape[0] < 3:
        raise ParameterError("x", f"needs >= 3 samples matching t ({tt.size}), got shape {a.shape}")
    result: Array = np.gradient(a, tt, axis=0, edge_order=2)
    return result


def differentiate_spectral(x: Any, *, fs_hz: float, band_hz: tuple[float, float] | None = None) -> Array:
    """FFT derivative of one uniformly sampled record.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, m)
        Finite samples, time first.
    fs_hz : float
        Sampling rate, Hz.
    band_hz : (float, float), optional
        Keep only bins with ``low < |f| <= high`` (an ideal band-pass of the
        derivative, the same bins as :func:`trialproc.filters.ideal_filter` and
        MATLAB's ``idealfilter``).

    Returns
    -------
    ndarray, same shape as ``x``
    """
    check_positive("fs_hz", fs_hz)
    a = np.asarray(x, dtype=np.float64)
    n = a.shape[0]
    f = np.fft.rfftfreq(n, d=1.0 / fs_hz)
    gain = 2j * np.pi * f
    if n % 2 == 0:
        gain[-1] = 0.0  # the Nyquist bin has no defined sign: its derivative is not real
    if band_hz is not None:
        lo, hi = band_hz
        tol = 1e-9 * fs_hz
        gain[~((f > lo + tol) & (f <= hi + tol))] = 0.0
    shape = (-1,) + (1,) * (a.ndim - 1)
    X = np.fft.rfft(a, axis=0) * gain.reshape(shape)
    result: Array = np.fft.irfft(X, n=n, axis=0)
    return result


def differentiate(
    x: Any,
    t: Any,
    *,
    method: str = "central",
    band_hz: tuple[float, float] | None = None,
    max_gap_samples: int = DEFAULT_MAX_GAP_SAMPLES,
) -> Array:
    """Derivative of a sampled signal with gaps, segment by segment.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, m)
        Samples; NaN marks missing ones.
    t : array_like, shape (n,)
        Seconds, strictly increasing.
    method : {"central", "spectral"}
    band_hz : (float, float), optional
        Pass band of the spectral method (ignored by ``"central"``).
    max_gap_samples : int
        Longest gap bridged by interpolation first, in missing samples
        (:func:`trialproc.filters.bridge_gaps`); 0 bridges nothing.

    Returns
    -------
    ndarray, same shape as ``x``
        NaN where ``x`` is missing (and not bridged) or a segment is shorter
        than 3 samples; a bridged NaN sample gets the derivative of the
        interpolated record.
    """
    check_option("method", method, _METHODS)
    a = np.asarray(x, dtype=np.float64)
    tt = np.asarray(t, dtype=np.float64)
    if a.shape[0] != tt.size:
        raise ParameterError("x", f"has {a.shape[0]} samples but t has {tt.size}")
    out = np.full_like(a, np.nan)
    if tt.size < 3:
        return out
    fs = sample_rate(tt)
    br = bridge_gaps(tt, a, max_samples=max_gap_samples)
    if br.n_gaps:
        tt, a, out = br.t, br.x, np.full_like(br.x, np.nan)
    for i0, i1 in finite_runs(tt, a):
        if i1 - i0 < 3:
            continue
        if method == "central":
            out[i0:i1] = differentiate_central(a[i0:i1], tt[i0:i1])
        else:
            out[i0:i1] = differentiate_spectral(a[i0:i1], fs_hz=fs, band_hz=band_hz)
    if br.n_gaps:
        kept: Array = out[br.index]
        return kept
    return out


def differentiate_stream(
    stream: Stream,
    /,
    *,
    columns: list[str],
    suffix: str = "_dot",
    method: str = "central",
    band_hz: tuple[float, float] | None = None,
) -> Stream:
    """A new stream holding the derivatives of some columns.

    Parameters
    ----------
    stream : Stream
    columns : list of str
        Columns to differentiate; each must carry a unit with a known
        derivative (rad, rad/s, m, m/s).
    suffix : str
        Appended to each column name.
    method : {"central", "spectral"}
    band_hz : (float, float), optional
        Pass band of the spectral method.

    Returns
    -------
    Stream
        Only the derivative columns, same index, frame and source.
    """
    cols: dict[str, Array] = {}
    units: dict[str, str] = {}
    for c in columns:
        x = stream.column(c)
        unit = stream.units[c]
        if unit not in _DERIVED_UNIT:
            raise ParameterError("columns", f"column {c!r} has unit {unit!r} whose derivative is not defined here")
        cols[c + suffix] = differentiate(x, stream.t, method=method, band_hz=band_hz)
        units[c + suffix] = _DERIVED_UNIT[unit]
    return Stream.from_arrays(stream.t, cols, units, frame=stream.frame, source=stream.source, meta=dict(stream.meta))
