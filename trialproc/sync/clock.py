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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._check import check_finite, check_positive
from ..errors import ParameterError, SyncError
from ..rigid import fit_rotation
from ..types import ClockMap, Stream

__all__ = [
    "LagResult",
    "fit_clock_map",
    "compose_clock_maps",
    "match_events",
    "detect_switch_events",
    "estimate_lag",
    "refine_lag",
    "fit_clock_by_correlation",
]

log = logging.getLogger(__name__)

#: two pairings whose spreads (sum of squared distances, s^2) differ by less than this are a tie
_TIE_S2 = 1e-12


def fit_clock_map(
    events_device: Sequence[float] | NDArray[np.float64],
    events_reference: Sequence[float] | NDArray[np.float64],
    *,
    sigma_s: float | Sequence[float] | None = None,
    fix_rate: float | None = None,
    kinds: Sequence[str] | None = None,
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
        offset = float(np.sum(w * (tr - rate * td)) / np.sum(w))
        var_o, var_r, cov_or = 1.0 / float(np.sum(w)), 0.0, 0.0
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
        var_o, var_r, cov_or = var_o * s2, var_r * s2, cov_or * s2
    labels = list(kinds) if kinds is not None else ["event"] * n
    events = tuple(
        {"kind": k, "t_device": float(a), "t_reference": float(b), "residual_s": float(r)}
        for k, a, b, r in zip(labels, td, tr, res, strict=True)
    )
    return ClockMap(float(offset), float(rate), float(np.sqrt(var_o)), float(np.sqrt(var_r)), events)


def compose_clock_maps(device_to_mid: ClockMap, mid_to_reference: ClockMap) -> ClockMap:
    """The map device -> reference through an intermediate clock (first-order uncertainty propagation)."""
    a, b = device_to_mid, mid_to_reference
    offset = b.offset_s + b.rate * a.offset_s
    rate = b.rate * a.rate
    s_o = float(np.sqrt(b.offset_sigma_s**2 + (b.rate * a.offset_sigma_s) ** 2 + (a.offset_s * b.rate_sigma) ** 2))
    s_r = float(np.sqrt((b.rate * a.rate_sigma) ** 2 + (a.rate * b.rate_sigma) ** 2))
    return ClockMap(offset, rate, s_o, s_r, tuple(a.events) + tuple(b.events))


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
    the sub-sample lag. The uncertainty follows from the peak's curvature
    ``kappa`` (1/s^2), the correlation ``rho`` and the overlap ``N`` samples:
    ``sigma^2 ~ (1 - rho^2) / (rho^2 N kappa / fs)`` (a Cramer-Rao-like
    approximation; treat it as indicative).

    Returns
    -------
    LagResult
    """
    ta, ya = check_finite("t_a", t_a), check_finite("y_a", y_a)
    tb, yb = check_finite("t_b", t_b), check_finite("y_b", y_b)
    check_positive("max_lag_s", max_lag_s)
    if fs_hz is None:
        fs_hz = min(1.0 / float(np.median(np.diff(ta))), 1.0 / float(np.median(np.diff(tb))))
    dt = 1.0 / check_positive("fs_hz", fs_hz)
    grid = np.arange(max(ta[0], tb[0] - max_lag_s), min(ta[-1], tb[-1] + max_lag_s), dt)
    if grid.size < 16:
        raise SyncError("cross-correlation: the two records barely overlap in time")
    a = np.interp(grid, ta, ya)
    b = np.interp(grid, tb, yb, left=np.nan, right=np.nan)
    m = int(np.ceil(max_lag_s / dt))
    lags = np.arange(-m, m + 1)
    corr = np.full(lags.size, -np.inf)
    # one fixed stretch of b (all lags see the same samples of it) against a sliding stretch of a
    y = b[m : b.size - m]
    ok = np.isfinite(y)
    if ok.sum() < 16:
        raise SyncError("cross-correlation: the two records barely overlap in time")
    ys = y[ok] - y[ok].mean()
    syy = float(np.sum(ys * ys))
    for i, L in enumerate(lags):  # b[k] vs a[k - L]
        x = a[m - L : a.size - m - L][ok]
        xs = x - x.mean()
        den = float(np.sqrt(np.sum(xs * xs) * syy))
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
    n = int(ok.sum())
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


def _refine_window(coarse: LagResult, ta: NDArray[np.float64], va: NDArray[np.float64], tb: NDArray[np.float64],
                   vb: NDArray[np.float64]) -> LagResult:
    """Least-squares lag around a correlation peak, on the vectors when the two sensors are mounted rigidly.

    The parabola through a correlation peak is biased by a fraction of a
    sample, and a magnitude throws away the direction (and is noisy near
    zero). The reference vectors are turned into the device's frame by the
    rotation that fits them best at the coarse lag (:func:`~trialproc.rigid.fit_rotation`); the three
    components then give the lag (:func:`refine_lag`). A sensor that turns
    against the other (the MTx on a swaying person) fits worse that way than
    by the magnitudes; the estimate with the smaller sigma is kept.
    """
    dt = float(np.median(np.diff(tb)))
    kw = {"max_lag_s": 2 * dt, "around_s": coarse.lag_s, "step_s": dt / 20}
    a_at_b = np.stack([np.interp(tb - coarse.lag_s, ta, va[:, k]) for k in range(va.shape[1])], axis=1)
    R = fit_rotation(vb, a_at_b).T  # va ~ R^T vb, so vb ~ R va
    found = [refine_lag(ta, np.linalg.norm(va, axis=1), tb, np.linalg.norm(vb, axis=1), **kw),
             refine_lag(ta, va @ R.T, tb, vb, **kw)]
    good = [f for f in found if abs(f.lag_s - coarse.lag_s) < 2 * dt]
    return min(good, key=lambda f: f.sigma_s) if good else coarse


def fit_clock_by_correlation(
    reference: Stream,
    device: Stream,
    *,
    columns: Sequence[str] = ("gyr_x", "gyr_y", "gyr_z"),
    max_lag_s: float = 10.0,
    n_windows: int = 2,
    approx_offset_s: float = 0.0,
    edge_hint: str = "give an approximate offset (approx_offset_s) or widen max_lag_s",
) -> ClockMap:
    """Device -> reference clock from the magnitude of a vector both sense (ship angular rate).

    The device record (when shifted by ``approx_offset_s``, only the part the
    reference record covers) is cut into ``n_windows`` windows; each window's lag
    (the correlation peak of the magnitudes, then least squares around it,
    :func:`_refine_window`) against the reference is one event
    ``(t_device_mid, t_device_mid + lag)``,
    and :func:`fit_clock_map` turns them into offset and rate (one window: rate 1).
    ``approx_offset_s`` shifts the search when the clocks differ by more than ``max_lag_s``.

    Raises
    ------
    SyncError
        No window long enough, or a window's correlation peak at the edge of
        ``approx_offset_s +- max_lag_s`` (the message ends with ``edge_hint``).
    """
    if n_windows < 1:
        raise ParameterError("n_windows", f"must be >= 1, got {n_windows}")
    va = np.stack([reference.column(c) for c in columns], axis=1)
    vb = np.stack([device.column(c) for c in columns], axis=1)
    ya, yb = np.linalg.norm(va, axis=1), np.linalg.norm(vb, axis=1)
    ta, tb = reference.t, device.t + approx_offset_s
    # a shifted search (clocks that start anywhere): windows over the part of the device record the reference
    # covers, as most of a log started earlier or stopped later has nothing to correlate with; unshifted, the
    # whole device record (a few seconds past the reference's ends, as with the sample trial's person log)
    lo_t, hi_t = (max(tb[0], ta[0]), min(tb[-1], ta[-1])) if approx_offset_s != 0 else (tb[0], tb[-1])
    if hi_t <= lo_t:
        raise SyncError(f"cross-correlation: {device.source!r} shifted by {approx_offset_s:+.3f} s does not overlap "
                        f"the reference record; {edge_hint}")
    edges = np.linspace(lo_t, hi_t, n_windows + 1)
    dev_t, ref_t, sig = [], [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (tb >= lo) & (tb <= hi)
        if sel.sum() < 32:
            continue
        # b = device record shifted onto the reference clock; b(t) ~ a(t - lag) means reference = shifted + (-lag)
        r = estimate_lag(ta, ya, tb[sel], yb[sel], max_lag_s=max_lag_s)
        if r.at_edge:
            raise SyncError(f"cross-correlation peak of {device.source!r} at the edge of the search "
                            f"({approx_offset_s:+.3f} +- {max_lag_s:.3f} s): {edge_hint}")
        r = _refine_window(r, ta, va, tb[sel], vb[sel])
        mid = 0.5 * (lo + hi)
        dev_t.append(mid - approx_offset_s)
        ref_t.append(mid - r.lag_s)
        sig.append(max(r.sigma_s, 1e-6))
    if not dev_t:
        raise SyncError("cross-correlation: no window long enough (need 32 samples)")
    kinds = ["xcorr"] * len(dev_t)
    return fit_clock_map(dev_t, ref_t, sigma_s=sig, kinds=kinds, fix_rate=1.0 if len(dev_t) == 1 else None)
