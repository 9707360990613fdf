"""Zero-phase band-pass and low-pass filters on :class:`~trialproc.types.Stream`.

Two methods:

``"ideal"``
    A brick-wall filter in the frequency domain, what the thesis used
    (section 5.5.3, MATLAB ``timeseries/idealfilter`` with ``'pass'``). Per
    segment: remove the mean, take the FFT, zero every bin whose frequency
    ``|f|`` lies outside ``low_hz < |f| <= high_hz`` (as ``idealfilter``: a
    bin on the low edge is dropped, one on the high edge kept), inverse FFT.
    It is non-causal and has zero phase. MATLAB documents that its input
    "must have zero mean" and its example adds the mean back by hand after
    filtering; here the mean is removed explicitly, so the output of a
    band-pass has zero mean (``lowpass`` adds it back, as it passes 0 Hz).
    The FFT treats each segment as one period of a periodic signal: a
    record that does not hold a whole number of periods of a component
    leaks, and the wrap-around jump shows at both ends. ``edge="reflect"``
    filters the even (mirror) extension instead, which removes the jump;
    ``taper`` applies a Tukey window of that fraction before filtering.
``"butterworth"``
    :func:`scipy.signal.butter` in second-order sections, run forward and
    backward by :func:`scipy.signal.sosfiltfilt` (odd padding, scipy's
    default length). The forward-backward run squares the magnitude, so the
    gain at each cutoff is ``(1/sqrt 2)^2 = 1/2`` (-6 dB), and the effective
    order doubles.

Gaps: MATLAB's ``idealfilter`` resamples a non-uniform series and
interpolates NaNs. trialproc bridges only short gaps: a gap of at most
``max_gap_samples`` missing samples (default 5: a lost packet or a few), either
NaN rows or a jump in time of a whole number of steps, is filled by linear
interpolation in time before filtering (:func:`bridge_gaps`); the output keeps
the input's index (a sample that was NaN gets its interpolated, filtered
value) and ``meta["filter"]["bridged"]`` names the output samples that rest on
bridged input (:func:`bridged_mask`). Any longer gap, a NaN run or a jump in
time larger than 1.5 sampling intervals, splits the record into segments that
are filtered separately; smaller steps more than 5 % off the median are counted
as ``uneven_step`` damage and filtered as if uniform. Segments shorter than ``min_samples`` (default: one
period of the lowest pass frequency for ``"ideal"``, the sosfiltfilt pad
length for ``"butterworth"``) are left NaN and counted in
``meta["filter"]["damage"]``; with ``strict=True`` they raise instead. One
exception for ``"ideal"`` with the default ``min_samples``: a segment of at
least half a period of ``low_hz`` is filtered on its mirror extension (as
``edge="reflect"``, whose bin spacing ``fs/2n`` still resolves ``low_hz``) and
counted as ``reflected_segment``, so that a gap does not cost a neighbouring
stretch of less than one period.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ._check import check_option, check_positive
from .errors import InputError, ParameterError
from .types import DamageCounter, Stream

__all__ = ["bandpass", "lowpass", "ideal_filter", "sample_rate", "finite_runs", "find_gaps", "Bridge", "bridge_gaps",
           "bridged_mask", "unsound_share", "DEFAULT_MAX_GAP_SAMPLES"]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

_METHODS = ("ideal", "butterworth")
_EDGES = ("periodic", "reflect")

#: the longest gap bridged by interpolation by default, in missing samples
DEFAULT_MAX_GAP_SAMPLES = 5


def sample_rate(t: Any) -> float:
    """Sampling rate (Hz) of a time vector, from its median step.

    Parameters
    ----------
    t : array_like, shape (n,)
        Seconds, strictly increasing, ``n >= 2``.

    Returns
    -------
    float
        ``1 / median(diff(t))``.
    """
    tt = np.asarray(t, dtype=np.float64)
    if tt.size < 2:
        raise ParameterError("t", f"needs at least 2 samples to know the sampling rate, got {tt.size}")
    return float(1.0 / np.median(np.diff(tt)))


def finite_runs(t: Any, x: Any, *, max_step_factor: float = 1.5) -> list[tuple[int, int]]:
    """Index ranges ``[start, stop)`` of gap-free runs of finite samples.

    A run ends at a NaN/inf sample or where the time step exceeds
    ``max_step_factor`` times the median step.

    Parameters
    ----------
    t : array_like, shape (n,)
        Seconds.
    x : array_like, shape (n,) or (n, m)
        Samples (a row with any non-finite value breaks the run).
    max_step_factor : float
        Largest tolerated step, in median steps.

    Returns
    -------
    list of (int, int)
    """
    tt = np.asarray(t, dtype=np.float64)
    xx = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(xx) if xx.ndim == 1 else np.all(np.isfinite(xx), axis=1)
    n = tt.size
    breaks = np.zeros(n, dtype=bool)
    if n > 1:
        step = np.diff(tt)
        breaks[1:] = step > max_step_factor * np.median(step)
    prev_ok = np.concatenate([[False], ok[:-1]]) if n else ok
    next_ok = np.concatenate([ok[1:], [False]]) if n else ok
    next_break = np.concatenate([breaks[1:], [True]]) if n else breaks
    starts = np.flatnonzero(ok & (~prev_ok | breaks))
    stops = np.flatnonzero(ok & (~next_ok | next_break)) + 1
    runs = [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]
    return runs


def find_gaps(t: Any, *, factor: float = 1.5) -> tuple[int, float]:
    """Gaps in a record: steps longer than ``factor`` times the median step.

    Parameters
    ----------
    t : array_like, shape (n_samples,)
        Sample times, s, increasing.
    factor : float
        A step counts as a gap above ``factor`` x the median step.

    Returns
    -------
    n_gaps : int
        How many steps are gaps (0 for fewer than three samples).
    longest_s : float
        The longest step, s (0 for fewer than three samples).
    """
    tt = np.asarray(t, dtype=np.float64)
    if tt.size < 3:
        return 0, 0.0
    d = np.diff(tt)
    return int(np.sum(d > factor * np.median(d))), float(d.max())


@dataclass(frozen=True)
class Bridge:
    """A record with its short gaps filled: what :func:`bridge_gaps` returns.

    Attributes
    ----------
    t : ndarray, shape (n_aug,)
        Sample times, s: the input's plus one per missing sample of each bridged time gap.
    x : ndarray, shape (n_aug,) or (n_aug, m)
        Samples; bridged rows linearly interpolated in time, longer gaps left as they were.
    index : ndarray of int, shape (n,)
        Position of each input sample in ``t`` (``t[index]`` is the input's time vector).
    filled : ndarray of bool, shape (n_aug,)
        Rows whose values were interpolated.
    n_gaps : int
        How many gaps were bridged.
    """

    t: Array
    x: Array
    index: NDArray[np.intp]
    filled: NDArray[np.bool_]
    n_gaps: int

    def flagged(self) -> NDArray[np.bool_]:
        """Per input sample: interpolated itself, or next to an interpolated row (its neighbours' gap).

        Returns
        -------
        ndarray of bool, shape (n,)
        """
        near = self.filled.copy()
        near[1:] |= self.filled[:-1]
        near[:-1] |= self.filled[1:]
        out: NDArray[np.bool_] = near[self.index]
        return out


def _row_ok(x: Array) -> NDArray[np.bool_]:
    ok: NDArray[np.bool_] = np.isfinite(x) if x.ndim == 1 else np.all(np.isfinite(x), axis=1)
    return ok


def bridge_gaps(t: Any, x: Any, *, max_samples: int = DEFAULT_MAX_GAP_SAMPLES) -> Bridge:
    """Fill the short gaps of a record by linear interpolation in time.

    A gap is bridged when it lacks at most ``max_samples`` samples and has
    good samples on both sides: either a run of non-finite rows, or a step in
    time of ``k + 1`` median steps (within a quarter step, ``1 <= k``), for
    which ``k`` rows are inserted, evenly spaced. Longer gaps, gaps at the
    ends and steps that are not a whole number of sampling intervals are left
    alone (:func:`finite_runs` splits the record there).

    Parameters
    ----------
    t : array_like, shape (n,)
        Seconds, strictly increasing, ``n >= 2``.
    x : array_like, shape (n,) or (n, m)
        Samples, time first; a row with any non-finite value is missing.
    max_samples : int
        Longest gap bridged, in missing samples; 0 bridges nothing.

    Returns
    -------
    Bridge

    Raises
    ------
    ParameterError
        ``max_samples`` negative or not an integer; ``x`` not matching ``t``.
    """
    if not isinstance(max_samples, int) or isinstance(max_samples, bool) or max_samples < 0:
        raise ParameterError("max_gap_samples", f"must be an integer >= 0 (missing samples), got {max_samples!r}")
    tt = np.asarray(t, dtype=np.float64)
    xx = np.asarray(x, dtype=np.float64)
    if xx.shape[0] != tt.size:
        raise ParameterError("x", f"has {xx.shape[0]} samples but t has {tt.size}")
    n = tt.size
    index = np.arange(n, dtype=np.intp)
    if n < 3 or max_samples == 0:
        return Bridge(tt, xx, index, np.zeros(n, dtype=bool), 0)
    step = np.diff(tt)
    dt = float(np.median(step))
    k = np.rint(step / dt).astype(np.int64) - 1
    insert = (k >= 1) & (k <= max_samples) & (np.abs(step - (k + 1) * dt) <= 0.25 * dt)
    if insert.any():
        extra = np.where(insert, k, 0)
        index = index + np.concatenate([[0], np.cumsum(extra)]).astype(np.intp)
        t_aug = np.empty(n + int(extra.sum()))
        t_aug[index] = tt
        x_aug = np.full((t_aug.size, *xx.shape[1:]), np.nan)
        x_aug[index] = xx
        for i in np.flatnonzero(insert):
            j = np.arange(1, extra[i] + 1)
            t_aug[index[i] + j] = tt[i] + j * step[i] / (extra[i] + 1)
        tt, xx = t_aug, x_aug
    else:
        xx = xx.copy()
    filled = np.zeros(tt.size, dtype=bool)
    # runs of missing rows (inserted or NaN) with good rows on both sides and no time break inside
    edges = np.diff(np.concatenate([[0], (~_row_ok(xx)).astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    step_aug = np.diff(tt)
    n_gaps = 0
    for a, b in zip(starts, stops, strict=True):
        if a == 0 or b == tt.size or b - a > max_samples or np.any(step_aug[a - 1:b] > 1.5 * dt):
            continue
        w = ((tt[a:b] - tt[a - 1]) / (tt[b] - tt[a - 1])).reshape((-1,) + (1,) * (xx.ndim - 1))
        xx[a:b] = (1.0 - w) * xx[a - 1] + w * xx[b]
        filled[a:b] = True
        n_gaps += 1
    return Bridge(tt, xx, index, filled, n_gaps)


def bridged_mask(stream: Stream) -> NDArray[np.bool_]:
    """Per sample of a filtered stream: does it rest on bridged input (``meta["filter"]["bridged"]``)?

    Parameters
    ----------
    stream : Stream
        Output of :func:`bandpass` or :func:`lowpass` (any other stream: all False).

    Returns
    -------
    ndarray of bool, shape (len(stream),)
        True where the sample was interpolated or borders an interpolated one.
    """
    mask = np.zeros(len(stream), dtype=bool)
    info = stream.meta.get("filter", {}).get("bridged") if isinstance(stream.meta.get("filter"), dict) else None
    if info:
        mask[np.asarray(info["flagged"], dtype=np.intp)] = True
    return mask


def unsound_share(stream: Stream, columns: list[str] | None = None) -> float:
    """Share of the samples of a stream that rest on bridged or missing input (0 for an empty stream).

    On the uniform grid the stream spans (its median step): a sample counts
    when :func:`bridged_mask` flags it, when it is listed in
    ``meta["bridged_samples"]`` (the deck-motion streams,
    :func:`trialproc.imu.deck.deck_motion`), when one of ``columns`` (default
    all) is NaN there, or when it is missing altogether (a jump in time of
    more than 1.5 steps: what a consumer interpolating onto the grid invents).
    """
    n = len(stream)
    if n == 0:
        return 0.0
    mask = bridged_mask(stream)
    idx = stream.meta.get("bridged_samples") or []
    if len(idx):
        mask[np.asarray(idx, dtype=np.intp)] = True
    cols = list(stream.data.columns) if columns is None else columns
    mask |= ~np.isfinite(stream.data[cols].to_numpy(dtype=np.float64)).all(axis=1)
    lost = 0
    if n > 2:
        d = np.diff(stream.t)
        step = float(np.median(d))
        big = d > 1.5 * step
        lost = int(np.sum(np.rint(d[big] / step) - 1)) if step > 0 else 0
    return float((mask.sum() + lost) / (n + lost))


def ideal_filter(
    x: Any, *, fs_hz: float, low_hz: float, high_hz: float, edge: str = "periodic", taper: float = 0.0
) -> Array:
    """Brick-wall zero-phase filter of one gap-free, uniformly sampled record.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, m)
        Samples (time first), finite.
    fs_hz : float
        Sampling rate, Hz.
    low_hz, high_hz : float
        Pass band ``low_hz < f <= high_hz`` in Hz (MATLAB ``idealfilter``); ``low_hz = 0``
        makes a low-pass (the mean is then kept).
    edge : {"periodic", "reflect"}
        Filter the record as one period (MATLAB ``idealfilter``) or its
        mirror extension of length ``2n``.
    taper : float
        Fraction (0-1) of a Tukey window applied before the FFT.

    Returns
    -------
    ndarray, same shape as ``x``
    """
    a = np.asarray(x, dtype=np.float64)
    one_d = a.ndim == 1
    if one_d:
        a = a[:, None]
    n = a.shape[0]
    # FFTs along contiguous rows: (m, n) is several times faster than strided (n, m)
    y = np.ascontiguousarray(a.T)
    mean = y.mean(axis=1, keepdims=True)
    y = y - mean
    if taper > 0:
        y = y * signal.windows.tukey(n, taper)
    if edge == "reflect":
        y = np.concatenate([y, y[:, ::-1]], axis=1)
    f = np.fft.rfftfreq(y.shape[1], d=1.0 / fs_hz)
    # a bin within the tolerance of an edge counts as on it: dropped at the low edge, kept at the high one
    tol = 1e-9 * fs_hz
    keep = (f > low_hz + tol) & (f <= high_hz + tol)
    Y = np.fft.rfft(y, axis=1)
    Y[:, ~keep] = 0.0
    out_t = np.fft.irfft(Y, n=y.shape[1], axis=1)[:, :n]
    if low_hz <= 0:
        out_t = out_t + mean
    out = out_t.T
    return out[:, 0] if one_d else out


def _design(
    method: str, order: int, low_hz: float, high_hz: float, fs: float, min_samples: int | None
) -> tuple[Array | None, int]:
    """Butterworth sections (None for the ideal filter) and the shortest segment filtered."""
    sos: Array | None = None
    if method == "butterworth":
        if low_hz > 0:
            sos = signal.butter(order, [low_hz, high_hz], btype="bandpass", fs=fs, output="sos")
        else:
            sos = signal.butter(order, high_hz, btype="lowpass", fs=fs, output="sos")
        need = 3 * (2 * len(sos) + 1) + 1  # sosfiltfilt's default pad length, plus one
    else:
        # one period of the lowest pass frequency: the FFT bin spacing fs/n must reach low_hz
        need = math.ceil(fs / low_hz - 1e-6) if low_hz > 0 else 2
    if min_samples is not None:
        need = max(int(min_samples), 2)
    return sos, need


def _count_uneven_steps(t: Array, dmg: DamageCounter) -> None:
    """Count steps 5-50 % off the median: not a gap, but not uniform sampling either."""
    if t.size < 3:
        return
    rel = np.diff(t) / np.median(np.diff(t))
    uneven = (np.abs(rel - 1.0) > 0.05) & (rel <= 1.5)
    if uneven.any():
        dmg.add("uneven_step", int(np.flatnonzero(uneven)[0]) + 1, unit="sample", n=int(uneven.sum()))


def _check_band(low_hz: float, high_hz: float, fs: float) -> None:
    check_positive("low_hz", low_hz, strict=False)
    check_positive("high_hz", high_hz)
    if not low_hz < high_hz:
        raise ParameterError("low_hz", f"must be below high_hz ({high_hz!r} Hz), got {low_hz!r} Hz")
    if high_hz >= fs / 2:
        raise ParameterError("high_hz", f"must be below the Nyquist frequency {fs / 2:g} Hz, got {high_hz!r} Hz")


def _filter_stream(
    stream: Stream,
    *,
    low_hz: float,
    high_hz: float,
    method: str,
    order: int,
    columns: list[str] | None,
    edge: str,
    taper: float,
    min_samples: int | None,
    strict: bool,
    max_gap_samples: int,
) -> Stream:
    check_option("method", method, _METHODS)
    check_option("edge", edge, _EDGES)
    if not (isinstance(order, int) and 1 <= order <= 12):
        raise ParameterError("order", f"must be an integer from 1 to 12, got {order!r}")
    if not 0.0 <= taper <= 1.0:
        raise ParameterError("taper", f"must be within [0, 1], got {taper!r}")
    cols = list(stream.data.columns) if columns is None else list(columns)
    for c in cols:
        stream.column(c)
    fs = sample_rate(stream.t)
    _check_band(low_hz, high_hz, fs)
    sos, need = _design(method, order, low_hz, high_hz, fs, min_samples)
    dmg = DamageCounter(f"filter:{stream.source}")
    df = stream.data.copy()
    t = stream.t
    _count_uneven_steps(t, dmg)
    # columns with the same gaps are filtered together, one 2-D FFT or sosfiltfilt per segment
    groups: dict[tuple[tuple[int, int], ...], list[str]] = {}
    for c in cols:
        runs = tuple(finite_runs(t, np.asarray(stream.data[c], dtype=np.float64)))
        groups.setdefault(runs, []).append(c)
    flagged = np.zeros(len(t), dtype=bool)
    n_bridged = [0, 0]  # gaps, interpolated samples
    half = math.ceil(fs / (2.0 * low_hz) - 1e-6) if (sos is None and low_hz > 0 and min_samples is None) else need
    for runs, names in groups.items():
        x = np.column_stack([np.asarray(stream.data[c], dtype=np.float64) for c in names])
        br = bridge_gaps(t, x, max_samples=max_gap_samples)
        if br.n_gaps:
            xa, seg_runs = br.x, finite_runs(br.t, br.x)
            flagged |= br.flagged()
            n_bridged[0] = max(n_bridged[0], br.n_gaps)
            n_bridged[1] = max(n_bridged[1], int(br.filled.sum()))
        else:
            xa, seg_runs = x, list(runs)
        y = np.full_like(xa, np.nan)
        for i0, i1 in seg_runs:
            seg = xa[i0:i1]
            at = int(np.searchsorted(br.index, i0)) if br.n_gaps else i0
            if seg.shape[0] < half:
                dmg.add("short_segment", at, unit="sample", n=len(names))
                continue
            if sos is not None:
                y[i0:i1] = signal.sosfiltfilt(sos, seg, axis=0)
            elif seg.shape[0] < need:
                # shorter than one period of low_hz: its mirror extension still resolves low_hz
                dmg.add("reflected_segment", at, unit="sample", n=len(names))
                y[i0:i1] = ideal_filter(seg, fs_hz=fs, low_hz=low_hz, high_hz=high_hz, edge="reflect", taper=taper)
            else:
                y[i0:i1] = ideal_filter(seg, fs_hz=fs, low_hz=low_hz, high_hz=high_hz, edge=edge, taper=taper)
            dmg.good += len(names)
        if br.n_gaps:
            y = y[br.index]
        for k, c in enumerate(names):
            df[c] = y[:, k]
    damage = dmg.freeze()
    if damage.count("uneven_step"):
        log.warning("%s: %d time steps differ from the median by more than 5 %%; filtered as if uniform",
                    stream.source, damage.count("uneven_step"))
    if damage.count("short_segment"):
        msg = f"{damage.count('short_segment')} segment(s) shorter than {half} samples left NaN"
        if strict:
            raise InputError(f"{stream.source}: {msg} (first at sample {damage.first_offset('short_segment')})")
        log.warning("%s: %s", stream.source, msg)
    meta = dict(stream.meta)
    meta["filter"] = {
        "method": method,
        "low_hz": float(low_hz),
        "high_hz": float(high_hz),
        "order": order if method == "butterworth" else None,
        "edge": edge if method == "ideal" else "odd-pad",
        "taper": taper,
        "min_samples": need,
        "columns": cols,
        "damage": damage.to_dict(),
    }
    if n_bridged[0]:
        # only when something was bridged: the metadata of a gap-free stream stays what it was
        meta["filter"]["bridged"] = {"max_gap_samples": max_gap_samples, "gaps": n_bridged[0],
                                     "samples": n_bridged[1], "flagged": np.flatnonzero(flagged).tolist()}
        log.info("%s: %d short gap(s), %d sample(s), bridged by interpolation", stream.source, *n_bridged)
    return stream.replace(data=df, meta=meta)


def bandpass(
    stream: Stream,
    /,
    *,
    low_hz: float,
    high_hz: float,
    method: str = "ideal",
    order: int = 4,
    columns: list[str] | None = None,
    edge: str = "periodic",
    taper: float = 0.0,
    min_samples: int | None = None,
    strict: bool = False,
    max_gap_samples: int = DEFAULT_MAX_GAP_SAMPLES,
) -> Stream:
    """Zero-phase band-pass of some or all columns of a stream; ``low_hz = 0`` makes it a low-pass.

    Parameters
    ----------
    stream : Stream
        Uniformly sampled apart from gaps (see module notes).
    low_hz, high_hz : float
        Pass band, Hz; ``0 <= low_hz < high_hz < fs/2``. With ``low_hz = 0``
        the band reaches down to 0 Hz: the result is :func:`lowpass` with
        ``cutoff_hz = high_hz`` (the mean passes; a ``manifest`` band of
        ``[0, high]``).
    method : {"ideal", "butterworth"}
        FFT brick wall (MATLAB ``idealfilter`` semantics, thesis 5.5.3) or
        Butterworth by ``sosfiltfilt`` (gain 1/2 at both cutoffs, at the
        single cutoff ``high_hz`` of a low-pass).
    order : int
        Butterworth order per pass (1-12); ignored by ``"ideal"``.
    columns : list of str, optional
        Columns to filter (default all); the others are copied unchanged.
    edge : {"periodic", "reflect"}
        Edge handling of ``"ideal"``.
    taper : float
        Tukey window fraction for ``"ideal"`` (0 = none).
    min_samples : int, optional
        Shortest segment filtered; shorter ones become NaN and are counted.
    strict : bool
        Raise :class:`~trialproc.errors.InputError` on a too-short segment.
    max_gap_samples : int
        Longest gap (missing samples: NaN rows, or a step of that many sampling
        intervals more) bridged by interpolation before filtering
        (:func:`bridge_gaps`); 0 bridges nothing.

    Returns
    -------
    Stream
        Same index, units and frame; ``meta["filter"]`` records the settings,
        the damage and, when a gap was bridged, ``"bridged"``: the gap and
        sample counts and the ``"flagged"`` samples (:func:`bridged_mask`).

    Raises
    ------
    ParameterError
        Bad band, method, order, or unknown column.
    InputError
        ``strict=True`` and a segment is too short.
    """
    check_positive("low_hz", low_hz, strict=False)
    return _filter_stream(
        stream, low_hz=low_hz, high_hz=high_hz, method=method, order=order, columns=columns,
        edge=edge, taper=taper, min_samples=min_samples, strict=strict,
        max_gap_samples=max_gap_samples,
    )


def lowpass(
    stream: Stream,
    /,
    *,
    cutoff_hz: float,
    method: str = "ideal",
    order: int = 4,
    columns: list[str] | None = None,
    edge: str = "periodic",
    taper: float = 0.0,
    min_samples: int | None = None,
    strict: bool = False,
    max_gap_samples: int = DEFAULT_MAX_GAP_SAMPLES,
) -> Stream:
    """Zero-phase low-pass of some or all columns of a stream.

    Parameters
    ----------
    stream : Stream
        Uniformly sampled apart from gaps.
    cutoff_hz : float
        Cutoff, Hz, below Nyquist. ``"ideal"`` keeps ``[0, cutoff_hz]``
        (mean included); ``"butterworth"`` has gain 1/2 at the cutoff.
    method, order, columns, edge, taper, min_samples, strict, max_gap_samples
        As in :func:`bandpass`.

    Returns
    -------
    Stream
    """
    check_positive("cutoff_hz", cutoff_hz)
    return _filter_stream(
        stream, low_hz=0.0, high_hz=cutoff_hz, method=method, order=order, columns=columns,
        edge=edge, taper=taper, min_samples=min_samples, strict=strict,
        max_gap_samples=max_gap_samples,
    )
