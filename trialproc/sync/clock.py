"""Clock synchronisation: every device clock onto the trial clock of the ship IMU.

Each device ``d`` gets ``trial_time = offset_s + rate * device_time``
(:class:`trialproc.types.ClockMap`, ``out/sync.json``). The evidence:

* LED switch-on/-off events seen by every camera (thesis 5.3.2 b: "the first
  (last) instant time in which the LED is visible is taken as the
  synchronization event"), measured to a fraction of a field by
  :func:`trialproc.video.led.track_leds`: camera-to-camera maps.
* The mechanical switch that turns the LED on while hitting the person's MTx
  (thesis 5.4): an acceleration spike in that IMU at the instant of an LED
  onset: camera-to-IMU maps.
* The ship motion that both IMUs sense: the lag that maximises the
  cross-correlation of their angular-rate magnitudes (with parabolic sub-sample
  interpolation), in two or more windows for the rate: person-IMU-to-ship maps.
* A signal two kinds of device both measure, once the coarse ties exist: the
  subject's lean from video against the same lean from the MTx and the ship
  IMU (:func:`refine_lag`, a least-squares delay with a bias and a drift):
  the fine camera-to-IMU offset, where a switch knock sampled at 100 Hz
  alone leaves +-5 ms.

Every fit is a weighted least-squares line through matched event pairs, with
the parameter covariance ``(A^T W A)^-1`` (scaled by the residual variance
when the event uncertainty is not given and there are more than two events).
Nothing here reads or writes files (:mod:`trialproc.io.sync_json` does).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_finite, check_positive
from ..errors import ParameterError, SyncError
from ..rigid import fit_rotation
from ..types import ClockMap, Stream

__all__ = [
    "CLOCK_TOLERANCE",
    "HELD_RATE_SIGMA",
    "LagResult",
    "LagDrift",
    "fit_clock_map",
    "compose_clock_maps",
    "match_events",
    "detect_switch_events",
    "estimate_lag",
    "refine_lag",
    "fit_lag_drift",
    "fit_clock_by_correlation",
    "signal_band_frac",
    "BAND_MAX_FRAC",
]

log = logging.getLogger(__name__)

#: two pairings whose spreads (sum of squared distances, s^2) differ by less than this are a tie
_TIE_S2 = 1e-12
#: the recorders' crystal clocks keep their nominal rate within this (Xsens trackers and camcorders: tens of ppm)
CLOCK_TOLERANCE = 100e-6
#: a rate held at 1, or the prior of a fitted one: 1 with this sigma (uniform within +-CLOCK_TOLERANCE)
HELD_RATE_SIGMA = CLOCK_TOLERANCE / float(np.sqrt(3.0))


def fit_clock_map(
    events_device: Sequence[float] | NDArray[np.float64],
    events_reference: Sequence[float] | NDArray[np.float64],
    *,
    sigma_s: float | Sequence[float] | None = None,
    fix_rate: float | None = None,
    kinds: Sequence[str] | None = None,
    held_rate_sigma: float = 0.0,
) -> ClockMap:
    """Offset and rate mapping device time onto reference time from matched events.

    Parameters
    ----------
    events_device, events_reference : array, shape (n,)
        The same events timed on the device clock and on the reference clock, s.
    sigma_s : float or array of shape (n,), optional
        Timing uncertainty of each pair (both clocks combined), s. Without it
        the residual scatter is used (n > 2), else 1 ms.
    fix_rate : float, optional
        Fit only the offset with this rate; the default for a single event is 1.
    kinds : sequence of str, optional
        Event labels kept in :attr:`ClockMap.events` (``"led_on"`` ...).
    held_rate_sigma : float
        With ``fix_rate``: how far the true rate may be from it (1-sigma,
        e.g. :data:`HELD_RATE_SIGMA`). It is the map's ``rate_sigma`` and
        widens the offset's sigma by the events' mean device time times it
        (the offset is the trial time at device time 0, far from the events).

    Returns
    -------
    ClockMap
        ``reference = offset_s + rate * device``, with 1-sigma uncertainties
        and one entry per event (device and reference time, residual).

    Raises
    ------
    ParameterError
        Different lengths, no events, non-finite times.
    SyncError
        All device events at the same instant (rate undetermined).
    """
    td = check_finite("events_device", events_device).ravel()
    tr = check_finite("events_reference", events_reference).ravel()
    if td.size != tr.size or td.size == 0:
        raise ParameterError("events_reference", f"must pair one to one with events_device ({td.size} vs {tr.size})")
    n = td.size
    if sigma_s is None:
        sig = np.full(n, 1e-3)
    else:
        sig = np.broadcast_to(np.asarray(sigma_s, dtype=np.float64), (n,)).copy()
        if not np.all(np.isfinite(sig) & (sig > 0)):
            raise ParameterError("sigma_s", "must be finite and > 0")
    if fix_rate is None and n == 1:
        fix_rate = 1.0
    w = 1.0 / sig**2
    if fix_rate is not None:
        rate = check_positive("fix_rate", fix_rate)
        if not (np.isfinite(held_rate_sigma) and held_rate_sigma >= 0):
            raise ParameterError("held_rate_sigma", f"must be finite and >= 0, got {held_rate_sigma!r}")
        offset = float(np.sum(w * (tr - rate * td)) / np.sum(w))
        c = float(np.sum(w * td) / np.sum(w))
        var_o, var_r, cov_or = 1.0 / float(np.sum(w)), float(held_rate_sigma) ** 2, 0.0
        dof = n - 1
    else:
        c = float(np.sum(w * td) / np.sum(w))  # centre the device times: uncorrelated parameters
        x = td - c
        sxx = float(np.sum(w * x * x))
        if sxx <= 0:
            raise SyncError("clock fit: every device event is at the same instant; the rate is undetermined")
        rate = float(np.sum(w * x * tr) / sxx)
        mid = float(np.sum(w * tr) / np.sum(w))
        offset = mid - rate * c
        var_mid, var_r = 1.0 / float(np.sum(w)), 1.0 / sxx
        var_o, cov_or = var_mid + c * c * var_r, -c * var_r
        dof = n - 2
    res = tr - (offset + rate * td)
    if sigma_s is None and dof > 0:
        s2 = float(np.sum(w * res**2) / dof)  # a posteriori variance factor
        var_o, cov_or = var_o * s2, cov_or * s2
        var_r = var_r if fix_rate is not None else var_r * s2
    if fix_rate is not None:  # the held rate's own uncertainty, carried from the events' centre to device time 0
        var_o, cov_or = var_o + c * c * var_r, -c * var_r
    labels = list(kinds) if kinds is not None else ["event"] * n
    events = tuple(
        {"kind": k, "t_device": float(a), "t_reference": float(b), "residual_s": float(r)}
        for k, a, b, r in zip(labels, td, tr, res, strict=True)
    )
    return ClockMap(float(offset), float(rate), float(np.sqrt(var_o)), float(np.sqrt(var_r)), events, float(cov_or),
                    ("rate",) if fix_rate is not None else ())


def compose_clock_maps(device_to_mid: ClockMap, mid_to_reference: ClockMap) -> ClockMap:
    """The map device -> reference through an intermediate clock (first-order uncertainty propagation)."""
    a, b = device_to_mid, mid_to_reference
    offset = b.offset_s + b.rate * a.offset_s
    rate = b.rate * a.rate
    # d offset = d b.o + a.o d b.r + b.r d a.o;  d rate = a.r d b.r + b.r d a.r  (a and b independent)
    var_o = (b.offset_sigma_s**2 + (a.offset_s * b.rate_sigma) ** 2 + 2 * a.offset_s * b.offset_rate_cov
             + (b.rate * a.offset_sigma_s) ** 2)
    var_r = (a.rate * b.rate_sigma) ** 2 + (b.rate * a.rate_sigma) ** 2
    cov = a.rate * b.offset_rate_cov + a.offset_s * a.rate * b.rate_sigma**2 + b.rate**2 * a.offset_rate_cov
    held = tuple(sorted(set(a.held) | set(b.held)))
    return ClockMap(offset, rate, float(np.sqrt(max(var_o, 0.0))), float(np.sqrt(var_r)),
                    tuple(a.events) + tuple(b.events), float(cov), held)


def match_events(
    times_a: Sequence[float] | NDArray[np.float64],
    times_b: Sequence[float] | NDArray[np.float64],
    *,
    tolerance_s: float = 0.5,
    pair_b: int | None = None,
    max_shift_s: float | None = None,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Pair events of two clocks that differ by an unknown offset.

    Every pairing of an event of ``a`` with one of ``b`` proposes an offset;
    the proposal that pairs most events (each within ``tolerance_s`` of its
    partner after the shift) wins, ties going to the smaller spread (sum of
    squared distances, by more than ``(1 us)^2``), then to the proposal from
    the earlier event of ``a``, then of ``b``.

    Parameters
    ----------
    times_a, times_b : array, shape (n_a,), (n_b,)
        Event times on the two clocks, s (any order: they are sorted).
    tolerance_s : float
        Largest distance of a pair after the shift, s.
    pair_b : int, optional
        Only offsets that pair this event of ``b`` (an index into the sorted
        ``times_b``) with some event of ``a`` are proposed: an event known
        to be one of the pairs anchors the matching.
    max_shift_s : float, optional
        Only offsets within ``+-max_shift_s`` are proposed.

    Returns
    -------
    (index_a, index_b) : ndarrays of int
        Indices of the paired events into the sorted times, in time order
        (empty when nothing pairs).

    Raises
    ------
    ParameterError
        Non-finite times, or ``pair_b`` not an index of ``times_b``.
    """
    a = np.sort(check_finite("times_a", times_a).ravel())
    b = np.sort(check_finite("times_b", times_b).ravel())
    if pair_b is not None and not 0 <= pair_b < b.size:
        raise ParameterError("pair_b", f"must index one of the {b.size} events of times_b, got {pair_b}")
    shifts = ((b[None, :] - a[:, None]) if pair_b is None else (b[pair_b] - a)).ravel()
    if max_shift_s is not None:
        shifts = shifts[np.abs(shifts) <= max_shift_s]
    best: tuple[int, float, NDArray[np.intp], NDArray[np.intp]] = (0, np.inf, np.array([], int), np.array([], int))
    for shift in shifts:
        d = np.abs((a + shift)[:, None] - b[None, :])
        j = np.argmin(d, axis=1)
        ok = d[np.arange(a.size), j] <= tolerance_s
        ia, ib = np.flatnonzero(ok), j[ok]
        if np.unique(ib).size != ib.size or (pair_b is not None and pair_b not in ib):
            continue
        spread = float(np.sum(d[ia, ib] ** 2))
        # a tie is a spread within (1 us)^2 of the best: rounding alone never decides between pairings
        if ia.size > best[0] or (ia.size == best[0] and spread < best[1] - _TIE_S2):
            best = (int(ia.size), spread, ia, ib)
    return best[2], best[3]


def detect_switch_events(
    imu: Stream,
    *,
    min_peak_m_s2: float = 8.0,
    level: float = 0.5,
    dead_time_s: float = 1.0,
) -> NDArray[np.float64]:
    """Instants of the switch hits in an IMU record (spikes of specific-force magnitude).

    Parameters
    ----------
    imu : Stream
        With ``acc_x``, ``acc_y``, ``acc_z`` (m/s^2), device clock.
    min_peak_m_s2 : float
        A spike must rise this much above the running median of ``|acc|``.
    level : float
        The event is where the rising edge crosses ``level`` x the spike's
        height (linear interpolation between samples: sub-sample timing).
        When the whole rise falls between two samples (a hard hit at 100 Hz)
        the event is their midpoint, uncertain by ``dt / sqrt(12)``.
    dead_time_s : float
        Spikes closer than this to the previous one belong to it.

    Returns
    -------
    ndarray, shape (n_events,)
        Device times, s (empty when there is no spike).
    """
    from scipy.ndimage import median_filter

    check_positive("min_peak_m_s2", min_peak_m_s2)
    t = imu.t
    if t.size < 5:
        raise ParameterError("imu", f"needs at least 5 samples, got {t.size}")
    mag = np.sqrt(sum(imu.column(f"acc_{a}") ** 2 for a in "xyz"))
    fs = 1.0 / float(np.median(np.diff(t)))
    base = median_filter(mag, size=max(int(0.5 * fs) | 1, 5), mode="nearest")
    h = mag - base
    out: list[float] = []
    i, n = 1, h.size
    while i < n:
        if h[i] < min_peak_m_s2:
            i += 1
            continue
        j_end = int(np.searchsorted(t, t[i] + 0.1))
        peak_i = i + int(np.argmax(h[i : max(j_end, i + 1)]))
        thr = level * h[peak_i]
        k = peak_i
        while k > 0 and h[k - 1] >= thr:
            k -= 1
        if k == 0:
            te = t[0]
        elif k == peak_i:
            # the whole rise falls between two samples: the hit is anywhere in between (sigma dt / sqrt(12))
            te = 0.5 * (t[k - 1] + t[k])
        else:
            te = t[k - 1] + (thr - h[k - 1]) / (h[k] - h[k - 1]) * (t[k] - t[k - 1])
        out.append(float(te))
        i = int(np.searchsorted(t, t[peak_i] + dead_time_s))
    return np.array(out)


@dataclass(frozen=True)
class LagResult:
    """Lag of signal b behind signal a (``b(t) ~ a(t - lag_s)``), its 1-sigma and the peak correlation."""

    lag_s: float
    sigma_s: float
    correlation: float
    n_samples: int
    #: the peak is the first or last lag searched: the true one may lie beyond
    at_edge: bool = False


def _on_gap_free_steps(t: NDArray[np.float64], grid: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Per grid instant: does it fall between two samples of ``t`` that are one sample interval apart?

    An instant inside a gap (a lost sample or more) would read an interpolation, not a measurement.
    """
    dt = float(np.median(np.diff(t)))
    j = np.clip(np.searchsorted(t, grid), 1, t.size - 1)
    step = t[j] - t[j - 1]
    ok: NDArray[np.bool_] = (step <= 1.5 * dt) & (grid >= t[0]) & (grid <= t[-1])
    return ok


def estimate_lag(
    t_a: NDArray[np.float64],
    y_a: NDArray[np.float64],
    t_b: NDArray[np.float64],
    y_b: NDArray[np.float64],
    *,
    max_lag_s: float,
    fs_hz: float | None = None,
) -> LagResult:
    """Delay between two recordings of one signal by cross-correlation.

    Both are resampled onto a common uniform grid (``fs_hz``, default the
    slower one's rate), standardised, and correlated over lags within
    ``+-max_lag_s``; a parabola through the peak and its two neighbours gives
    the sub-sample lag. Grid instants that fall in a gap of either record
    (lost samples: a step longer than 1.5 sample intervals) are left out of
    every sum, never interpolated over. The uncertainty follows from the
    peak's curvature ``kappa`` (1/s^2), the correlation ``rho`` and the
    overlap ``N`` samples: ``sigma^2 ~ (1 - rho^2) / (rho^2 N kappa / fs)``
    (a Cramer-Rao-like approximation for independent samples; it is only
    the coarse step: :func:`fit_lag_drift` gives the lag and its sigma).

    Returns
    -------
    LagResult
    """
    ta, ya = check_finite("t_a", t_a), check_finite("y_a", y_a)
    tb, yb = check_finite("t_b", t_b), check_finite("y_b", y_b)
    check_positive("max_lag_s", max_lag_s)
    if ta.size < 2 or tb.size < 2:
        raise SyncError("cross-correlation: the two records barely overlap in time")
    if fs_hz is None:
        fs_hz = min(1.0 / float(np.median(np.diff(ta))), 1.0 / float(np.median(np.diff(tb))))
    dt = 1.0 / check_positive("fs_hz", fs_hz)
    grid = np.arange(max(ta[0], tb[0] - max_lag_s), min(ta[-1], tb[-1] + max_lag_s), dt)
    if grid.size < 16:
        raise SyncError("cross-correlation: the two records barely overlap in time")
    a = np.where(_on_gap_free_steps(ta, grid), np.interp(grid, ta, ya), np.nan)
    b = np.where(_on_gap_free_steps(tb, grid), np.interp(grid, tb, yb), np.nan)
    m = int(np.ceil(max_lag_s / dt))
    lags = np.arange(-m, m + 1)
    corr = np.full(lags.size, -np.inf)
    # one fixed stretch of b (all lags see the same samples of it) against a sliding stretch of a
    y = b[m : b.size - m]
    ok_b = np.isfinite(y)
    if ok_b.sum() < 16:
        raise SyncError("cross-correlation: the two records barely overlap in time")
    n_min = max(16, int(0.5 * ok_b.sum()))
    for i, L in enumerate(lags):  # b[k] vs a[k - L]
        x = a[m - L : a.size - m - L]
        ok = ok_b & np.isfinite(x)
        if ok.sum() < n_min:
            continue
        xs, ys = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
        den = float(np.sqrt(np.sum(xs * xs) * np.sum(ys * ys)))
        corr[i] = float(np.sum(xs * ys) / den) if den > 0 else -np.inf
    k = int(np.argmax(corr))
    if not np.isfinite(corr[k]):
        raise SyncError("cross-correlation: no lag with enough overlap (or a constant signal)")
    frac, kappa = 0.0, 0.0
    if 0 < k < lags.size - 1 and np.isfinite(corr[k - 1]) and np.isfinite(corr[k + 1]):
        c0, c1, c2 = corr[k - 1], corr[k], corr[k + 1]
        den = c0 - 2 * c1 + c2
        if den < 0:
            frac = float(0.5 * (c0 - c2) / den)
            kappa = float(-den / (dt * dt) / max(c1, 1e-12))
    rho = float(min(max(corr[k], 1e-6), 1 - 1e-9))
    n = int(ok_b.sum())
    sigma = float(np.sqrt((1 - rho**2) / (rho**2 * n * kappa * dt))) if kappa > 0 else dt
    at_edge = k == 0 or k == lags.size - 1
    if at_edge:
        log.warning("cross-correlation peak at the edge of +-%.3f s: widen max_lag_s", max_lag_s)
    return LagResult(float((lags[k] + frac) * dt), sigma, rho, n, at_edge)


def refine_lag(
    t_a: NDArray[np.float64],
    y_a: NDArray[np.float64],
    t_b: NDArray[np.float64],
    y_b: NDArray[np.float64],
    *,
    max_lag_s: float,
    around_s: float = 0.0,
    step_s: float = 0.0005,
    lowpass_frac: float = 0.05,
) -> LagResult:
    """Small delay of b behind a by least squares: ``y_b(t) ~ y_a(t - lag) + c0 + c1 (t - t_mid)``.

    ``y_a`` and ``y_b`` are one signal (shape (n,)) or several measured
    together (shape (n, m), e.g. the three components of an angular rate
    in one frame: one lag, a bias and a drift per component).

    For two measurements of one signal whose clocks already agree to a field
    or so (e.g. a lean angle from video and from an IMU): ``a`` is
    interpolated (cubic spline) at ``t_b - lag`` on a grid of lags within
    ``around_s +- max_lag_s``; a constant bias and a linear drift between the two
    sensors are fitted away at each lag; a parabola through the smallest
    residual sum and its neighbours gives the lag. Its 1-sigma is the
    least-squares one, ``s / sqrt(sum (dy_a/dt)^2)`` with ``s`` the residual
    RMS and the slope taken after the bias and drift are projected out (it
    assumes independent residuals: read it as a lower bound when they are
    correlated).

    ``a`` is first low-passed without phase (Butterworth, forward and back)
    at ``lowpass_frac`` times its sampling rate (5 Hz at 100 Hz: ship motion
    and body sway lie below 2 Hz): a spline through noisy samples has less
    noise between them than at them, which pulls an unfiltered fit towards
    lags that put ``t_b`` between the samples of ``a`` (by a good part of a
    sample), and the noise left in ``a`` also moves the lag, which the sigma
    does not count (with equal noise on both sides the scatter is about 1.5x
    the sigma); 0 turns it off.

    Returns
    -------
    LagResult
        ``correlation`` is that of ``y_b`` with the shifted ``y_a``, both without bias and drift.
    """
    from scipy.interpolate import CubicSpline

    ta, ya = check_finite("t_a", t_a), check_finite("y_a", y_a)
    tb, yb = check_finite("t_b", t_b), check_finite("y_b", y_b)
    check_positive("max_lag_s", max_lag_s)
    check_positive("step_s", step_s)
    if ya.shape[0] != ta.size or yb.shape[0] != tb.size or ya.shape[1:] != yb.shape[1:]:
        raise ParameterError("y_a, y_b", f"must have one row per time and the same columns, got {ya.shape} at "
                             f"{ta.size} times and {yb.shape} at {tb.size} times")
    if ta.size < 4 or np.any(np.diff(ta) <= 0):
        raise ParameterError("t_a", "needs four or more strictly increasing times")
    sel = (tb - around_s - max_lag_s >= ta[0]) & (tb - around_s + max_lag_s <= ta[-1])
    if sel.sum() < 16:
        raise SyncError("lag refinement: the two records barely overlap in time")
    tb, yb = tb[sel], yb[sel]
    if lowpass_frac > 0 and ta.size > 30:
        from scipy.signal import butter, sosfiltfilt

        fs = 1.0 / float(np.median(np.diff(ta)))
        ya = sosfiltfilt(butter(4, min(lowpass_frac, 0.45) * fs, fs=fs, output="sos"), ya, axis=0)
    spline = CubicSpline(ta, ya)
    tm = 0.5 * (tb[0] + tb[-1])
    X = np.stack([np.ones_like(tb), tb - tm], axis=1)
    Xp = np.linalg.pinv(X)

    def detrend(v: NDArray[np.float64]) -> NDArray[np.float64]:  # bias and drift projected out
        out: NDArray[np.float64] = v - X @ (Xp @ v)
        return out

    def sse(lag: float) -> float:
        r = detrend(yb - spline(tb - lag))
        return float(np.sum(r * r))

    lags = around_s + np.arange(-max_lag_s, max_lag_s + 0.5 * step_s, step_s)
    cost = np.array([sse(float(L)) for L in lags])
    k = int(np.argmin(cost))
    lag = float(lags[k])
    if 0 < k < lags.size - 1:
        c0, c1, c2 = cost[k - 1 : k + 2]
        den = c0 - 2 * c1 + c2
        if den > 0:
            lag += float(0.5 * (c0 - c2) / den * step_s)
    else:
        log.warning("lag refinement: minimum at the edge of %+.4f +- %.4f s: the coarse tie is off by more",
                    around_s, max_lag_s)
    fit = spline(tb - lag)
    r = detrend(yb - fit)
    n = int(tb.size)
    s2 = float(np.sum(r * r)) / max(r.size - 3, 1)
    slope = detrend(spline(tb - lag, 1))
    g = float(np.sum(slope * slope))
    sigma = float(np.sqrt(s2 / g)) if g > 0 else float("inf")
    fc, bc = detrend(fit).ravel(), detrend(yb).ravel()
    den = float(np.sqrt((fc @ fc) * (bc @ bc)))
    return LagResult(lag, sigma, float(fc @ bc / den) if den > 0 else 0.0, n)


@dataclass(frozen=True)
class LagDrift:
    """What :func:`fit_lag_drift` found: ``b(t) ~ R a(t - lag_s - drift (t - t_mid_s))`` plus a bias and a trend.

    Attributes
    ----------
    lag_s : float
        The lag at ``t_mid_s`` (b's clock), s.
    drift : float
        d lag / dt: the two clocks' rates differ by it (0 when held).
    cov : ndarray, shape (2, 2)
        Covariance of ``(lag_s, drift)``: the data's (correlated residual
        counted), combined with the prior on the drift.
    t_mid_s : float
        Centre of the device samples used (b's clock), s.
    correlation : float
        Of b with the shifted a, both without bias and trend.
    n_samples : int
        Device samples used (those whose partner instant lies on a good stretch of a).
    inflation : float
        The lag's variance over what independent residuals would give (>= 1).
    drift_held : bool
        The drift was held at 0 (its sigma is the prior's).
    lowpass_hz : float
        The reference's low-pass cut-off, Hz (0: not filtered).
    """

    lag_s: float
    drift: float
    cov: NDArray[np.float64]
    t_mid_s: float
    correlation: float
    n_samples: int
    inflation: float
    drift_held: bool
    lowpass_hz: float = 0.0

    @property
    def lag_sigma_s(self) -> float:
        """1-sigma of :attr:`lag_s`, s."""
        return float(np.sqrt(self.cov[0, 0]))

    @property
    def drift_sigma(self) -> float:
        """1-sigma of :attr:`drift`."""
        return float(np.sqrt(self.cov[1, 1]))


#: the reference is low-passed at this multiple of the highest frequency where its spectrum stands out of its
#: noise floor (:func:`signal_band_frac`): the filter's own roll-off stays clear of the shared signal
BAND_MARGIN = 3.0
#: a frequency is signal where the (smoothed) spectrum is this many times the noise floor
BAND_SNR = 3.0
#: the automatic cut-off never exceeds this fraction of the sampling rate (5 Hz at 100 Hz)
BAND_MAX_FRAC = 0.05


def signal_band_frac(y: NDArray[np.float64], dt: float) -> float:
    """The low-pass cut-off for a lag fit's reference, as a fraction of its sampling rate, from its own spectrum.

    The lag's regressor is the reference's derivative. Above the band of the motion both sensors share, the
    reference holds only its own noise, and the derivative weights that noise by the frequency: a ship's
    angular rate in a following sea (0.05-0.3 Hz) low-passed at 5 Hz gives a derivative that is mostly
    noise. The least-squares lag then scatters up to twice its stated sigma and its cost often has no minimum
    (a 20 s synthetic trial in a quartering sea, 40 draws of the sensors' noise: cut at 5 Hz, 48 ms RMS off
    with a z RMS of 2.4 and 7 fits of 40 refused; cut at its band, about 1.5 Hz, 24 ms with a z RMS of 1.2
    and none refused).

    The spectrum (Welch, 10 s segments, summed over the components, smoothed over five bins) is compared
    with its noise floor, the median over the upper half of the band (above a quarter of the sampling rate):
    the cut-off is :data:`BAND_MARGIN` times the highest frequency at which it is :data:`BAND_SNR` times the
    floor, within five frequency bins and :data:`BAND_MAX_FRAC`. A reference with no noise floor (a smooth
    signal, or one too short to tell) is cut at :data:`BAND_MAX_FRAC`.
    """
    from scipy.signal import welch

    v = y.reshape(y.shape[0], -1)
    n_seg = int(min(v.shape[0], max(64, round(10.0 / dt))))
    f, psd = welch(v - v.mean(axis=0), fs=1.0 / dt, nperseg=n_seg, axis=0)
    psd = np.convolve(psd.sum(axis=1), np.ones(5) / 5.0, mode="same")
    high = f >= 0.25 / dt
    floor = float(np.median(psd[high])) if high.sum() >= 8 else 0.0
    if not floor > 0 or not np.isfinite(floor):
        return BAND_MAX_FRAC
    threshold = BAND_SNR * floor
    above = np.flatnonzero((psd > threshold) & (f > 0))
    if above.size == 0:
        return BAND_MAX_FRAC
    fc = max(BAND_MARGIN * float(f[above[-1]]), 5.0 * float(f[1]))
    return float(min(fc * dt, BAND_MAX_FRAC))


class _Stretches:
    """A record cut at its long gaps, each stretch low-passed and splined; short gaps filled for that alone.

    :meth:`covers` says which instants lie on a stretch, at least ``margin_s`` from its ends and from
    every filled gap: only those are ever compared with the other record.
    """

    def __init__(self, t: NDArray[np.float64], y: NDArray[np.float64], *, max_bridge: int, lowpass_frac: float,
                 margin_s: float) -> None:
        from scipy.interpolate import CubicSpline
        from scipy.signal import butter, sosfiltfilt

        dt = float(np.median(np.diff(t)))
        steps = np.rint(np.diff(t) / dt).astype(np.int64)
        cuts = np.flatnonzero(steps > max_bridge + 1)
        starts, ends = np.r_[0, cuts + 1], np.r_[cuts, t.size - 1]
        sos = butter(4, min(lowpass_frac, 0.45) / dt, fs=1.0 / dt, output="sos") if lowpass_frac > 0 else None
        self.splines: list[Any] = []
        self.spans: list[tuple[float, float]] = []
        holes: list[tuple[float, float]] = []
        for i0, i1 in zip(starts, ends, strict=True):
            if i1 - i0 < 64:  # too short to filter and to fit anything on
                continue
            idx = np.r_[0, np.cumsum(steps[i0:i1])]
            full = np.arange(idx[-1] + 1)
            tf = np.interp(full, idx, t[i0:i1 + 1])
            yf = np.stack([np.interp(full, idx, y[i0:i1 + 1, k]) for k in range(y.shape[1])], axis=1)
            if sos is not None:
                yf = sosfiltfilt(sos, yf, axis=0)
            self.splines.append(CubicSpline(tf, yf))
            self.spans.append((float(tf[0]) + margin_s, float(tf[-1]) - margin_s))
            for g in np.flatnonzero(steps[i0:i1] > 1):
                holes.append((float(t[i0 + g]), float(t[i0 + g + 1])))
        self.holes = np.array(sorted(holes), dtype=np.float64).reshape(-1, 2)

    def covers(self, s: NDArray[np.float64], edge_pad_s: float, hole_pad_s: float | None) -> NDArray[np.bool_]:
        """Instants ``edge_pad_s`` inside a stretch and ``hole_pad_s`` clear of every filled gap (None: any)."""
        ok = np.zeros(s.size, dtype=bool)
        for lo, hi in self.spans:
            ok |= (s - edge_pad_s >= lo) & (s + edge_pad_s <= hi)
        if self.holes.size and hole_pad_s is not None:
            k = np.searchsorted(self.holes[:, 0], s + hole_pad_s, side="right") - 1
            hi_so_far = np.maximum.accumulate(self.holes[:, 1])
            hit = (k >= 0) & (hi_so_far[np.clip(k, 0, None)] >= s - hole_pad_s)
            ok &= ~hit
        return ok

    def __call__(self, s: NDArray[np.float64], nu: int = 0) -> NDArray[np.float64]:
        """Value (or derivative ``nu``) at instants that :meth:`covers` accepted."""
        out = np.full((s.size, self.splines[0].c.shape[-1]), np.nan)
        for sp in self.splines:
            sel = (s >= sp.x[0]) & (s <= sp.x[-1]) & np.isnan(out[:, 0])
            out[sel] = sp(s[sel], nu)
        return out


def _correlated_covariance(tb: NDArray[np.float64], r: NDArray[np.float64], J: NDArray[np.float64],
                           window_s: float, hessian: NDArray[np.float64] | None = None,
                           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Covariance of a least-squares solution ``H^-1 J^T r`` when the residual ``r`` is correlated in time.

    ``r`` (n, m) and ``J`` (n, m, p) at the device instants ``tb``, which may have gaps. The residual's
    auto- and cross-covariances between components are estimated per lag up to ``window_s`` (a Bartlett
    taper), each multiplied by the regressor's own lagged products (known exactly): the variance of the
    score ``sum J r`` for a stationary residual. ``H`` is the cost's curvature (``hessian``, default the
    Gauss-Newton ``J^T J``). Returns the covariance and the one independent residuals would give.
    """
    dt = float(np.median(np.diff(tb)))
    k_of = np.rint((tb - tb[0]) / dt).astype(np.int64)
    n_full = int(k_of[-1]) + 1
    m, p = r.shape[1], J.shape[2]
    rr = np.zeros((n_full, m))
    jj = np.zeros((n_full, m, p))
    have = np.zeros(n_full)
    rr[k_of], jj[k_of], have[k_of] = r, J, 1.0
    A = np.einsum("tcp,tcq->pq", jj, jj)
    K = int(min(round(window_s / dt), n_full // 4))
    X = jj.reshape(n_full, m * p)  # the regressor's lagged products as one matrix product per lag (BLAS)

    def term(k: int) -> NDArray[np.float64]:
        n_pairs = float(np.sum(have[: n_full - k] * have[k:]))
        if n_pairs < 8:
            return np.zeros((p, p))
        C = rr[: n_full - k].T @ rr[k:] / n_pairs  # (m, m): E r_c(t) r_c'(t + k)
        S = (X[: n_full - k].T @ X[k:]).reshape(m, p, m, p)  # sum_t J_cp(t) J_dq(t + k)
        out: NDArray[np.float64] = np.einsum("cd,cpdq->pq", C, S)
        return out

    T0 = term(0)
    B = T0.copy()
    for k in range(1, K + 1):
        Tk = term(k)
        B += (1.0 - k / (K + 1.0)) * (Tk + Tk.T)
    Ai = np.linalg.inv(A if hessian is None else hessian)
    return Ai @ B @ Ai, Ai @ T0 @ Ai


def _block_scatter(t: NDArray[np.float64], tm: float, r: NDArray[np.float64], g: NDArray[np.float64],
                   curv: NDArray[np.float64], n_blocks: int, window_s: float, n_lag: int) -> float:
    """How much more the lag scatters between contiguous blocks of the record than their sigmas say.

    Each block's lag (one Newton step from the whole record's solution, ``g`` the lag's column of the
    Jacobian, ``curv`` the cost's curvature in the lag per sample and component) against a line through
    them (a constant when the drift is held): the reduced chi-square
    (Birge ratio) of that fit, each block with its own correlated-residual variance. Near 1 when the
    covariance model holds; above it when the residual holds more than it sees (it then widens the sigma).
    """
    if n_blocks < n_lag + 2:
        return 1.0
    edges = np.linspace(0, t.size, n_blocks + 1).astype(int)
    d, w, tk = [], [], []
    for i0, i1 in zip(edges[:-1], edges[1:], strict=True):
        gb, rb = g[i0:i1], r[i0:i1]
        a = float(np.sum(curv[i0:i1]))
        if i1 - i0 < 32 or a <= 0:
            return 1.0
        var = _correlated_covariance(t[i0:i1], rb, gb[:, :, None], window_s, np.array([[a]]))[0][0, 0]
        d.append(-float(np.sum(gb * rb)) / a)
        w.append(1.0 / max(float(var), 1e-300))
        tk.append(float(np.mean(t[i0:i1])) - tm)
    X = np.stack([np.ones(len(d)), np.asarray(tk)], axis=1)[:, :n_lag]
    W = np.asarray(w)
    beta = np.linalg.solve(X.T @ (W[:, None] * X), X.T @ (W * np.asarray(d)))
    chi2 = float(np.sum(W * (np.asarray(d) - X @ beta) ** 2))
    return chi2 / (len(d) - n_lag)


def _small_rotation(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation by the vector ``w`` (rad; Rodrigues)."""
    th = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    out: NDArray[np.float64] = np.eye(3) + K
    if th >= 1e-12:
        out = np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * (K @ K)
    return out


#: the widest search of the components' least-squares cost around the magnitudes' correlation peak, s
SEARCH_MAX_S = 0.8


#: the finite-difference step of the cost's curvature, in reference samples of lag (and its drift's equivalent)
CURVATURE_STEP = 0.05
#: the finite-difference step of the curvature in the rotation between the mounts, rad
CURVATURE_STEP_RAD = 1e-4


def _curvature(score: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
               p: NDArray[np.float64], n_par: int, n_lag: int, steps: tuple[float, float]) -> NDArray[np.float64]:
    """The cost's full curvature (Hessian) from central differences of its gradient ``score(p, w)``.

    ``p`` holds the lag and the drift (the first ``n_lag`` of them fitted), ``w`` the small rotation
    after the fitted one. Gauss-Newton's ``J^T J`` leaves out the residual times the model's second
    derivative; when the reference record is noisy that term is not small: the noise's own derivative
    adds to ``J^T J`` as if it were information on the lag (its expected share is the noise's
    derivative power, which the left-out term takes away again). The curvature is symmetrised.
    """
    H = np.empty((n_par, n_par))
    for k in range(n_par):
        h = steps[k] if k < n_lag else CURVATURE_STEP_RAD
        sides = []
        for sign in (1.0, -1.0):
            q, w = p.copy(), np.zeros(3)
            if k < n_lag:
                q[k] += sign * h
            else:
                w[k - n_lag] = sign * h
            sides.append(score(q, w))
        H[:, k] = (sides[0] - sides[1]) / (2.0 * h)
    out: NDArray[np.float64] = 0.5 * (H + H.T)
    return out


#: the least-squares drift is kept within this many prior sigmas while it is fitted (the prior then pulls it in)
DRIFT_BOX = 5.0


#: a residual direction holding this many times the variance of each other one is a motion of one sensor alone
DOMINANT_AXIS_RATIO = 4.0


def _without_dominant_axis(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """The directions to compare: all, or the two across the one the residual lives on (a person's sway axis).

    A sensor on a swaying person turns against the deck about one axis: its angular rate is the ship's
    plus the sway rate along that axis, a residual that follows the ship's motion (the person answers it)
    and so pulls the lag. Across that axis the two sensors agree.
    """
    w, v = np.linalg.eigh(r.T @ r)
    if w.size == 3 and w[2] > DOMINANT_AXIS_RATIO * w[1]:
        out: NDArray[np.float64] = v[:, :2]
        return out
    return np.eye(r.shape[1])


def fit_lag_drift(
    t_a: NDArray[np.float64],
    y_a: NDArray[np.float64],
    t_b: NDArray[np.float64],
    y_b: NDArray[np.float64],
    *,
    around_s: float,
    fit_drift: bool = True,
    drift_sigma: float | None = None,
    rotate: bool = False,
    lowpass_frac: float | None = None,
    max_bridge_samples: int = 3,
    correlation_window_s: float = 5.0,
    search_s: float = 0.1,
    n_blocks: int = 6,
) -> LagDrift:
    """Lag of b behind a and its drift by least squares, on the good stretches of a only.

    The model is ``y_b(t) ~ R y_a(t - lag - drift (t - t_mid)) + c0 + c1 (t - t_mid)`` per
    component (``R`` the rotation between two rigidly mounted vector sensors
    when ``rotate``, else the identity; a bias and a trend per component
    projected out), solved by Gauss-Newton from ``around_s``: the lag comes
    out with no grid and no parabola, at a fraction of a sample.

    * ``a`` is cut at every gap of more than ``max_bridge_samples`` lost
      samples; shorter gaps are filled (linearly) only to low-pass a
      stretch (Butterworth, forward and back, at ``lowpass_frac`` times its
      rate, by default where its spectrum meets its noise floor,
      :func:`signal_band_frac`: its noise would otherwise pull the lag
      towards its sample instants, see :func:`refine_lag`, and weigh in the
      lag's regressor, its derivative). A device sample is used only when
      its partner instant lies on a stretch, a sample interval or more from
      its ends and from every filled gap: nothing is read from a gap.
    * ``R`` is fitted on the used samples only (the part the two records
      share), at the coarse lag and again at the fitted one.
    * The covariance counts the correlation of the residual in time and
      between components (:func:`_correlated_covariance`, up to
      ``correlation_window_s``): a residual that is not white noise (the
      sway of a person carrying the sensor, the low-passed noise of ``a``)
      holds fewer independent samples than it has. It is never below the
      independent-residual one. Its curvature is the cost's full one
      (:func:`_curvature`), not Gauss-Newton's ``J^T J``: the derivative of
      a noisy reference is the lag's regressor, and its noise would count as
      information. A cost with no minimum there is refused.
    * The drift (the clocks' rate difference) has a prior ``N(0,
      drift_sigma^2)`` (default :data:`HELD_RATE_SIGMA`): a short record
      that says little about it leaves it near 0 with about that sigma, a
      long one fits it. ``fit_drift=False`` holds it at 0 with that sigma.

    Raises
    ------
    ParameterError
        Mismatched shapes, times not increasing, a bad option.
    SyncError
        Fewer than 64 device samples whose partner lies on a good stretch of a; a lag the signal cannot time
        (the search or the fit at an edge, no settled lag, a curvature with no minimum).
    """
    ta, ya = check_finite("t_a", t_a), check_finite("y_a", y_a)
    tb, yb = check_finite("t_b", t_b), check_finite("y_b", y_b)
    ya, yb = ya.reshape(ya.shape[0], -1), yb.reshape(yb.shape[0], -1)
    if ya.shape[0] != ta.size or yb.shape[0] != tb.size or ya.shape[1] != yb.shape[1]:
        raise ParameterError("y_a, y_b", f"must have one row per time and the same columns, got {ya.shape} at "
                             f"{ta.size} times and {yb.shape} at {tb.size} times")
    if ta.size < 64 or np.any(np.diff(ta) <= 0) or np.any(np.diff(tb) <= 0):
        raise ParameterError("t_a, t_b", "need 64 or more strictly increasing times")
    if rotate and ya.shape[1] != 3:
        raise ParameterError("rotate", f"needs three components, got {ya.shape[1]}")
    if max_bridge_samples < 0:
        raise ParameterError("max_bridge_samples", f"must be >= 0, got {max_bridge_samples}")
    tau = HELD_RATE_SIGMA if drift_sigma is None else check_positive("drift_sigma", drift_sigma)
    check_positive("correlation_window_s", correlation_window_s)
    if not (np.isfinite(search_s) and search_s >= 0):
        raise ParameterError("search_s", f"must be finite and >= 0, got {search_s!r}")
    dt_a = float(np.median(np.diff(ta)))
    if lowpass_frac is None:
        lowpass_frac = signal_band_frac(ya, dt_a)
    a = _Stretches(ta, ya, max_bridge=max_bridge_samples, lowpass_frac=lowpass_frac, margin_s=dt_a)
    if not a.splines:
        raise SyncError("lag fit: the reference record has no gap-free stretch of 64 samples")
    pad = 3 * dt_a

    def samples(lag: float, edge_pad: float, hole_pad: float | None) -> tuple[NDArray[np.float64], ...]:
        use = a.covers(tb - lag, edge_pad, hole_pad)
        if use.sum() < 64:
            raise SyncError(f"lag fit: only {int(use.sum())} device samples fall on good stretches of the reference "
                            "(need 64): the two records barely overlap")
        t = tb[use]
        X = np.stack([np.ones_like(t), t - 0.5 * (t[0] + t[-1])], axis=1)
        return t, X, np.linalg.pinv(X), yb[use]

    def detrend(v: NDArray[np.float64], X: NDArray[np.float64], Xp: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = v - X @ (Xp @ v.reshape(v.shape[0], -1)).reshape((2, *v.shape[1:]))
        return out

    def turn(t: NDArray[np.float64], X: NDArray[np.float64], Xp: NDArray[np.float64], y3: NDArray[np.float64],
             lag: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if not rotate:
            return np.eye(ya.shape[1]), np.eye(ya.shape[1])
        a_s = detrend(a(t - lag), X, Xp)
        R = fit_rotation(a_s, y3)
        return R, _without_dominant_axis(y3 - a_s @ R.T)

    # the correlation peak of magnitudes is only near the lag when one sensor also turns on its own (a person's
    # sway): the least-squares cost of the components compared, on a grid of half samples around it, picks the
    # start (on every sample the search may use; the filled gaps are left out from then on). A weak or
    # narrow-band signal puts the magnitudes' peak farther off: a minimum at the edge doubles the search, up to
    # SEARCH_MAX_S (the components' cost has its next minimum a wave period away)
    while True:
        t, X, Xp, y = samples(around_s, pad + search_s, None)
        y3 = detrend(y, X, Xp)
        grid = around_s + np.arange(-search_s, search_s + 0.25 * dt_a, 0.5 * dt_a)
        at = around_s
        for _ in range(4):  # the mounts' rotation is fitted at the lag the grid picks, until the two agree
            R, keep = turn(t, X, Xp, y3, at)
            cost = [float(np.sum((y3 @ keep - detrend(a(t - g) @ R.T @ keep, X, Xp)) ** 2)) for g in grid]
            k_min = int(np.argmin(cost))
            start = float(grid[k_min])
            if abs(start - at) <= dt_a:
                break
            at = start
        if 0 < k_min < grid.size - 1 or search_s == 0:  # 0: no search, the fit starts at around_s
            break
        if search_s >= SEARCH_MAX_S:
            raise SyncError(f"lag fit: the least-squares cost falls to the edge of its search, "
                            f"{search_s:.2f} s around the correlation peak (the coarse lag is wrong, or the signal "
                            "holds too little)")
        search_s = min(2.0 * search_s, SEARCH_MAX_S)
    n_lag = 2 if fit_drift else 1

    def jacobian(p: NDArray[np.float64], R: NDArray[np.float64], t: NDArray[np.float64], tm: float,
                 yd: NDArray[np.float64], keep: NDArray[np.float64], X: NDArray[np.float64],
                 Xp: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        s = t - p[0] - p[1] * (t - tm)
        a_s = a(s)
        if not np.all(np.isfinite(a_s)):
            raise SyncError("lag fit: the least-squares lag left the reference record")
        r = yd - detrend(a_s @ R.T @ keep, X, Xp)
        g = detrend(a(s, 1) @ R.T @ keep, X, Xp)
        cols = [g, g * (t - tm)[:, None]][:n_lag]
        if rotate:  # R (a + dtheta x a): the rotation's three small angles, fitted with the lag
            cols += [-detrend(np.cross(e, a_s) @ R.T @ keep, X, Xp) for e in np.eye(3)]
        return r, np.stack(cols, axis=2)

    p = np.array([start, 0.0])
    settled = False
    for _ in range(8):  # the samples used: every partner instant a sample clear of the filled gaps
        at = float(p[0])
        t, X, Xp, y = samples(at, pad, dt_a)
        tm = float(0.5 * (t[0] + t[-1]))
        p[0] += p[1] * (tm - (p[2] if p.size > 2 else tm))
        half = float(np.max(np.abs(t - tm)))
        y3 = detrend(y, X, Xp)
        R, keep = turn(t, X, Xp, y3, at)
        yd = y3 @ keep

        step_max = 0.5 * dt_a
        moved = False
        for it in range(40):
            r, J = jacobian(p[:2], R, t, tm, yd, keep, X, Xp)
            A = np.einsum("tcp,tcq->pq", J, J)
            step = -np.linalg.solve(A, np.einsum("tcp,tc->p", J, r))
            shift = abs(step[0]) + (abs(step[1]) * half if n_lag == 2 else 0.0)
            step *= min(1.0, step_max / max(shift, 1e-300))  # no partner instant moves more than half a sample
            p[:n_lag] += step[:n_lag]
            if n_lag == 2:  # a rate no crystal clock has would only fit the residual (a sway): kept within 5 sigma
                p[1] = float(np.clip(p[1], -DRIFT_BOX * tau, DRIFT_BOX * tau))
            if rotate:
                R = R @ _small_rotation(step[n_lag:])
            if abs(p[0] - start) > pad + search_s:
                raise SyncError("lag fit: the least-squares lag moved a few samples from the correlation peak "
                                "(the coarse lag is wrong, or the signal holds too little)")
            if abs(p[0] - at) + abs(p[1]) * half > pad - dt_a:  # near the samples' cover: choose them anew
                moved = True
                break
            if it >= 2 and abs(step[0]) < 1e-9 and (n_lag == 1 or abs(step[1]) < 1e-10):
                break
        p = np.r_[p[:2], tm]
        if not moved and abs(p[0] - at) < 0.5 * dt_a:  # the partner instants moved too little to meet a gap
            settled = True
            break
    if not settled:
        raise SyncError("lag fit: the least-squares lag did not settle (the signal holds too little to time it)")
    p = p[:2]
    r, J = jacobian(p, R, t, tm, yd, keep, X, Xp)

    def score(q: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
        rq, Jq = jacobian(q, R @ _small_rotation(w) if rotate else R, t, tm, yd, keep, X, Xp)
        out: NDArray[np.float64] = np.einsum("tcp,tc->p", Jq, rq)
        return out

    H = _curvature(score, p, J.shape[2], n_lag, (CURVATURE_STEP * dt_a, CURVATURE_STEP * dt_a / max(half, dt_a)))
    if not (np.all(np.isfinite(H)) and np.all(np.linalg.eigvalsh(H) > 0)):
        raise SyncError("lag fit: the cost has no minimum at the fitted lag once the reference's own noise is "
                        "counted (the signal holds too little to time it)")
    # the lag's curvature per sample: the Gauss-Newton part and the residual times the model's second derivative
    lag_curv = J[:, :, 0] ** 2 - r * detrend(a(t - p[0] - p[1] * (t - tm), 2) @ R.T @ keep, X, Xp)
    f = yd - r
    n_par = 2 * yd.shape[1] + J.shape[2]
    r = r * np.sqrt(r.size / max(r.size - n_par, 1))
    cov_c, cov_w = _correlated_covariance(t, r, J, correlation_window_s, H)
    sd = np.sqrt(np.maximum(np.diag(cov_c), np.diag(cov_w)))
    dc = np.sqrt(np.maximum(np.diag(cov_c), 1e-300))
    cov_data = cov_c / np.outer(dc, dc) * np.outer(sd, sd)
    birge = _block_scatter(t, tm, r, J[:, :, 0], lag_curv, n_blocks, correlation_window_s, n_lag)
    cov_data = cov_data * max(birge, 1.0)
    inflation = float(cov_data[0, 0] / cov_w[0, 0])
    if fit_drift:
        info = np.linalg.inv(cov_data)
        prior = np.zeros_like(info)
        prior[1, 1] = 1.0 / tau**2
        cov_all = np.linalg.inv(info + prior)
        q = np.r_[p, np.zeros(J.shape[2] - 2)]
        p = (cov_all @ (info @ q))[:2]  # the data's estimate, drawn to the prior drift of 0
        cov = cov_all[:2, :2]
    else:
        cov = np.array([[cov_data[0, 0], 0.0], [0.0, tau**2]])
    fc, bc = f.ravel(), yd.ravel()
    den = float(np.sqrt((fc @ fc) * (bc @ bc)))
    return LagDrift(float(p[0]), float(p[1]), cov, tm, float(fc @ bc / den) if den > 0 else 0.0, int(t.size),
                    inflation, not fit_drift, min(lowpass_frac, 0.45) / dt_a if lowpass_frac > 0 else 0.0)


#: the record's two halves disagree when their lags differ by more than this many of their joint sigmas
SPLIT_SIGMAS = 3.0


def _split_halves(ta: NDArray[np.float64], va: NDArray[np.float64], tb: NDArray[np.float64],
                  vb: NDArray[np.float64], *, max_lag_s: float, rotate: bool) -> list[tuple[float, float]] | None:
    """The lag and its sigma of each half of the device record (drift held), or None when a half cannot be timed.

    A second opinion on a one-window fit: a short record's lag cost can be nearly flat over a tenth of a second
    with ripples, and the curvature at the fitted one describes a ripple, not the basin. Two halves that disagree
    by more than :data:`SPLIT_SIGMAS` of their joint sigma say how wide it is: the whole record's lag is then
    given at least half their difference as its sigma (the variance of a mean of two halves is a quarter of
    their difference's). On a 20 s synthetic trial the person's MTx was tied 68 ms off against 16 ms stated;
    its halves said +72 and -160 ms.
    """
    mid = 0.5 * (tb[0] + tb[-1])
    out = []
    for sel in (tb < mid, tb >= mid):
        if sel.sum() < 64:
            return None
        try:
            h = _window_fit(ta, va, tb, vb, sel, max_lag_s=max_lag_s, rotate=rotate, fit_drift=False)
        except SyncError:
            return None
        if h is None:
            return None
        out.append((float(h.lag_s), float(h.lag_sigma_s)))
    return out


def _window_fit(ta: NDArray[np.float64], va: NDArray[np.float64], tb: NDArray[np.float64],
                vb: NDArray[np.float64], sel: NDArray[np.bool_], *, max_lag_s: float, rotate: bool,
                fit_drift: bool) -> LagDrift | None:
    """The lag of the device samples ``sel``: the magnitudes' correlation peak within ``max_lag_s``, then
    :func:`fit_lag_drift` on the components from there; None when the peak is at the edge of that search."""
    # b = device record shifted onto the reference clock; b(t) ~ a(t - lag) means reference = shifted + (-lag)
    r = estimate_lag(ta, np.linalg.norm(va, axis=1), tb[sel], np.linalg.norm(vb[sel], axis=1), max_lag_s=max_lag_s)
    if r.at_edge:
        return None
    return fit_lag_drift(ta, va, tb[sel], vb[sel], around_s=r.lag_s, rotate=rotate, fit_drift=fit_drift)


def fit_clock_by_correlation(
    reference: Stream,
    device: Stream,
    *,
    columns: Sequence[str] = ("gyr_x", "gyr_y", "gyr_z"),
    max_lag_s: float = 10.0,
    n_windows: int | None = None,
    approx_offset_s: float = 0.0,
    edge_hint: str = "give an approximate offset (approx_offset_s) or widen max_lag_s",
) -> ClockMap:
    """Device -> reference clock from a vector both sense (the ship's angular rate).

    The part of the device record that the reference covers (once shifted
    by ``approx_offset_s``) is correlated with it: the peak of the
    correlation of the magnitudes (:func:`estimate_lag`, gaps left out)
    places it to a sample, then :func:`fit_lag_drift` on the three
    components (turned by the rotation between the two mounts) gives the
    lag at the centre and the rates' difference, with a covariance that
    counts the correlated residual and the rate prior
    (:data:`HELD_RATE_SIGMA`). ``n_windows`` of 2 or more instead fits one
    lag per window (rate held within it) and a line through them
    (:func:`fit_clock_map`); 1 holds the rate at 1 (its sigma the prior's).
    With one window the record's two halves are timed too
    (:func:`_split_halves`): when they disagree beyond their sigmas, the lag's
    sigma is at least half their difference (the event's ``halves``).

    The map's one event (``"xcorr"``) is at the centre of the samples used:
    ``t_device``, ``t_reference`` and ``sigma_s`` (the offset's sigma
    there, where it is uncorrelated with the rate), with ``inflation`` (how
    much the correlated residual widened it) and ``n_samples``.

    Raises
    ------
    SyncError
        Records that do not overlap, no window long enough, a correlation
        peak at the edge of ``approx_offset_s +- max_lag_s`` (the message
        ends with ``edge_hint``).
    """
    if n_windows is not None and n_windows < 1:
        raise ParameterError("n_windows", f"must be >= 1, got {n_windows}")
    va = np.stack([reference.column(c) for c in columns], axis=1)
    vb = np.stack([device.column(c) for c in columns], axis=1)
    oka, okb = np.all(np.isfinite(va), axis=1), np.all(np.isfinite(vb), axis=1)
    ta, va = reference.t[oka], va[oka]
    tb, vb = device.t[okb] + approx_offset_s, vb[okb]
    if ta.size < 64 or tb.size < 64:
        raise SyncError("cross-correlation: a record with fewer than 64 samples of angular rate")
    lo_t, hi_t = max(tb[0], ta[0]), min(tb[-1], ta[-1])
    if hi_t <= lo_t:
        raise SyncError(f"cross-correlation: {device.source!r} shifted by {approx_offset_s:+.3f} s does not overlap "
                        f"the reference record; {edge_hint}")
    rotate = len(columns) == 3
    edges = np.linspace(tb[0], tb[-1], (n_windows or 1) + 1)
    fits: list[LagDrift] = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (tb >= lo) & (tb <= hi)
        if sel.sum() < 64:
            continue
        fit = _window_fit(ta, va, tb, vb, sel, max_lag_s=max_lag_s, rotate=rotate, fit_drift=n_windows is None)
        if fit is None:
            raise SyncError(f"cross-correlation peak of {device.source!r} at the edge of the search "
                            f"({approx_offset_s:+.3f} +- {max_lag_s:.3f} s): {edge_hint}")
        fits.append(fit)
    if not fits:
        raise SyncError("cross-correlation: no window long enough (need 64 samples)")
    if len(fits) > 1:
        mids = [f.t_mid_s - approx_offset_s for f in fits]
        return fit_clock_map(mids, [f.t_mid_s - f.lag_s for f in fits], sigma_s=[f.lag_sigma_s for f in fits],
                             kinds=["xcorr"] * len(fits))
    f = fits[0]
    halves = _split_halves(ta, va, tb, vb, max_lag_s=max_lag_s, rotate=rotate)
    cov = f.cov.copy()
    if halves is not None:
        d, s12 = abs(halves[0][0] - halves[1][0]), float(np.hypot(halves[0][1], halves[1][1]))
        if d > SPLIT_SIGMAS * s12 and 0.5 * d > f.lag_sigma_s:  # the halves disagree: the lag is wider than its basin
            k = 0.5 * d / f.lag_sigma_s
            cov[0, :] *= k
            cov[:, 0] *= k
    lag_sigma = float(np.sqrt(cov[0, 0]))
    # reference = t_b - lag - drift (t_b - t_mid), t_b = device + approx
    c_dev = f.t_mid_s - approx_offset_s
    rate = 1.0 - f.drift
    offset = approx_offset_s - f.lag_s + f.drift * c_dev
    var_o = cov[0, 0] + c_dev**2 * cov[1, 1] - 2 * c_dev * cov[0, 1]
    cov_or = float(cov[0, 1] - c_dev * cov[1, 1])  # cov(-lag + drift c, -drift)
    event = {"kind": "xcorr", "t_device": c_dev, "t_reference": f.t_mid_s - f.lag_s, "residual_s": 0.0,
             "sigma_s": lag_sigma, "inflation": f.inflation, "n_samples": f.n_samples, "lowpass_hz": f.lowpass_hz,
             "rate": "held" if f.drift_held else "fitted"}
    if halves is not None:
        event["halves"] = {"lag_s": [h[0] for h in halves], "sigma_s": [h[1] for h in halves]}
    return ClockMap(float(offset), float(rate), float(np.sqrt(var_o)), f.drift_sigma, (event,), cov_or,
                    ("rate",) if f.drift_held else ())
