"""Predicted against observed Motion Induced Interruptions for one trial.

Three predictions from the same deck motion at the subject:

* ``graham``: the rigid-body estimators (thesis 2.2.1, :mod:`.mii`): an MII
  is any event of the sliding or tipping estimators chosen (by default the
  facing-relative tipping ones and the port/starboard sliding ones).
* ``boccadamo``: the same estimators with the tipping ones corrected by the
  subject's transverse lean gamma (eqs 2.46-2.47 in their direction form,
  :func:`.mii.boccadamo_correction`), from the measured gamma or the
  postural model's.
* ``model``: the active postural model's ankle forces and moment through
  Langlois' composite index C_C > 1 (eq. 2.48).

Observed interruptions come either from a list of times (an observer's notes,
video annotation) or from the measured lean alpha of the subject (from the
vertical, what the MTx on the trunk sees) by this rule (:func:`detect_interruptions`):
an interruption starts where ``|alpha|`` rises above ``alpha_limit_rad``
(default 10 deg), or where ``alpha`` changes by more than ``step_rad``
(default 5 deg) within ``step_window_s`` (default 0.5 s), i.e. a sudden
corrective step or stagger; starts closer than ``min_separation_s``
(default 2 s) to the previous one belong to the same interruption.

A predicted event matches an observed one when they are at most
``match_window_s`` apart (each observed event is matched once).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_finite, check_increasing, check_positive, check_shape
from ..errors import ParameterError
from ..types import Stream
from .mii import (
    GRAHAM_SET,
    EventRate,
    G,
    MIIParameters,
    boccadamo_correction,
    compute_estimators,
    count_crossings,
    langlois_indices,
    merge_events,
)

__all__ = [
    "GRAHAM_DEFAULT",
    "detect_interruptions",
    "model_forces_from_posture",
    "PredictedEvents",
    "MIIComparison",
    "compare_mii",
]

#: estimators whose events make up a Graham MII by default
GRAHAM_DEFAULT = GRAHAM_SET


def detect_interruptions(
    t: Any,
    alpha_rad: Any,
    *,
    alpha_limit_rad: float = math.radians(10.0),
    step_rad: float | None = math.radians(5.0),
    step_window_s: float = 0.5,
    min_separation_s: float = 2.0,
) -> NDArray[np.float64]:
    """Times of observed interruptions from the measured lean alpha (module docstring rule).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time, s, increasing.
    alpha_rad : array_like, shape (n,)
        Lean of the subject from the vertical in one plane, rad; NaN samples
        are gaps (no event is detected across them).
    alpha_limit_rad : float
        Level of ``|alpha|`` whose up-crossing is an interruption.
    step_rad : float or None
        Change of alpha within ``step_window_s`` that is an interruption
        (None: no step rule).
    step_window_s : float
        Window of the step rule, s.
    min_separation_s : float
        Events closer than this to the previous one are merged.

    Returns
    -------
    ndarray
        Start times, s.
    """
    t = check_increasing("t", t)
    a = check_shape("alpha_rad", alpha_rad, (len(t),))  # NaN = no measurement: nothing detected across it
    lim = check_positive("alpha_limit_rad", alpha_limit_rad)
    events = [count_crossings(t, np.abs(a), lim)]
    if step_rad is not None:
        st = check_positive("step_rad", step_rad)
        w = check_positive("step_window_s", step_window_s)
        j = np.searchsorted(t, t - w)  # first sample within the window before each sample
        change = np.abs(a - a[j])
        events.append(count_crossings(t, change, st))
    return merge_events(events, check_positive("min_separation_s", min_separation_s, strict=False))


def model_forces_from_posture(
    outputs: Stream, inputs: Stream, /, *, mass_kg: float, com_height_m: float, g: float = G
) -> Stream:
    """Ankle interface loads of the inverted-pendulum model, for Langlois' indices.

    Parameters
    ----------
    outputs : Stream
        Model outputs (``SimulationResult.to_stream()`` of
        :mod:`trialproc.posture.simulate`): ``alpha`` [rad], lean from the
        vertical in the sway plane, and ``torque`` [N m], the ankle torque.
    inputs : Stream
        The sway inputs: ``a_lat`` [m/s^2], deck acceleration along the facing
        direction, optional ``a_vert`` [m/s^2].
    mass_kg : float
        Body mass m (above the ankles), kg.
    com_height_m : float
        CoM height h above the ankle, m.
    g : float
        Gravity, m/s^2.

    Returns
    -------
    Stream
        ``F_y = m (a_lat - h alpha'')`` [N], the deck's force on the feet along
        the facing direction (the CoM's horizontal acceleration times m);
        ``F_z = m (g + a_vert)`` [N]; ``M_x = -torque`` [N m]. In the model a
        positive torque and a positive ``a_lat`` both lean the body backward,
        so the torque that resists a forward push of the deck is negative;
        the sign flip makes F_y and M_x push the same way, as
        :func:`.mii.langlois_indices` needs.
    """
    m = check_positive("mass_kg", mass_kg)
    h = check_positive("com_height_m", com_height_m)
    t = outputs.t
    alpha = outputs.column("alpha")
    torque = outputs.column("torque")
    cols = set(inputs.data.columns)
    (a_lat,) = _on_grid("inputs", inputs, ["a_lat"], t)
    a_vert = _on_grid("inputs", inputs, ["a_vert"], t)[0] if "a_vert" in cols else np.zeros_like(t)
    if len(t) < 3:
        raise ParameterError("outputs", f"needs at least 3 samples, got {len(t)}")
    alpha_dd = np.gradient(np.gradient(alpha, t, edge_order=2), t, edge_order=2)
    return Stream.from_arrays(
        t,
        {"F_y": m * (a_lat - h * alpha_dd), "F_z": m * (g + a_vert), "M_x": -torque},
        {"F_y": "N", "F_z": "N", "M_x": "N m"},
        frame=outputs.frame,
        source=f"ankle_loads({outputs.source})",
    )


@dataclass(frozen=True)
class PredictedEvents(EventRate):
    """The events one method predicts and how they match the observed ones.

    Parameters
    ----------
    method : str
        ``graham``, ``boccadamo`` or ``model``.
    times : ndarray, shape (k,)
        Predicted event times, s.
    hits, false_alarms, misses : int
        Matched predictions, unmatched predictions, unmatched observations.
    duration_s : float
        Record length, s.
    """

    method: str
    times: NDArray[np.float64]
    hits: int
    false_alarms: int
    misses: int
    duration_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "method": self.method,
            "count": self.count,
            "rate_per_min": self.rate_per_min,
            "hits": self.hits,
            "false_alarms": self.false_alarms,
            "misses": self.misses,
            "times_s": [float(v) for v in self.times],
        }


@dataclass(frozen=True)
class MIIComparison:
    """Observed against predicted MIIs of one trial.

    Parameters
    ----------
    duration_s : float
        Record length, s.
    observed_times : ndarray, shape (k,)
        Observed interruption times, s.
    observed_source : str
        ``list`` (given times) or ``alpha`` (:func:`detect_interruptions`).
    predicted : Mapping[str, PredictedEvents]
        Per method.
    match_window_s : float
        Largest time difference of a hit, s.
    meta : Mapping[str, Any]
        Anything else (the estimators making up a Graham MII).
    observed_duration_s : float, optional
        How long the subject was observed inside the record, s (the measured
        lean's span within the motion's); default ``duration_s``.
    """

    duration_s: float
    observed_times: NDArray[np.float64]
    observed_source: str
    predicted: Mapping[str, PredictedEvents]
    match_window_s: float
    meta: Mapping[str, Any] = field(default_factory=dict)
    observed_duration_s: float | None = None

    @property
    def observed_rate_per_min(self) -> float:
        """Observed interruptions per minute of observation (0 without any)."""
        d = self.duration_s if self.observed_duration_s is None else self.observed_duration_s
        return 60.0 * len(self.observed_times) / d if d > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form for ``summary.json`` and the report."""
        return {
            "duration_s": self.duration_s,
            "observed": {
                "source": self.observed_source,
                "count": int(len(self.observed_times)),
                "rate_per_min": self.observed_rate_per_min,
                "duration_s": self.duration_s if self.observed_duration_s is None else self.observed_duration_s,
                "times_s": [float(v) for v in self.observed_times],
            },
            "match_window_s": self.match_window_s,
            "predicted": {k: v.to_dict() for k, v in self.predicted.items()},
            "meta": dict(self.meta),
        }


def _match(pred: NDArray[np.float64], obs: NDArray[np.float64], window: float) -> tuple[int, int, int]:
    """Greedy one-to-one matching in time order: (hits, false alarms, misses)."""
    used = np.zeros(len(obs), dtype=bool)
    hits = 0
    for tp in pred:
        if len(obs) == 0:
            break
        d = np.abs(obs - tp)
        d[used] = np.inf
        k = int(np.argmin(d))
        if d[k] <= window:
            used[k] = True
            hits += 1
    return hits, len(pred) - hits, len(obs) - hits


def _on_grid(name: str, stream: Stream, columns: Sequence[str], t: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """Columns of ``stream`` interpolated onto ``t`` (the motion's clock)."""
    ts = stream.t
    if ts[0] > t[0] + 1e-9 or ts[-1] < t[-1] - 1e-9:
        raise ParameterError(name, f"covers {ts[0]:.3f}-{ts[-1]:.3f} s, the motion {t[0]:.3f}-{t[-1]:.3f} s")
    return [np.interp(t, ts, stream.column(c)) for c in columns]


def compare_mii(
    motion: Stream,
    /,
    *,
    params: MIIParameters,
    observed_times: Sequence[float] | None = None,
    alpha: Stream | None = None,
    gamma: Stream | None = None,
    model_forces: Stream | None = None,
    ankle_to_toe_m: float | None = None,
    graham_estimators: Sequence[str] = GRAHAM_DEFAULT,
    min_separation_s: float = 2.0,
    match_window_s: float = 2.0,
) -> MIIComparison:
    """Compare Graham, Boccadamo and active-model MII predictions with the observed interruptions.

    Parameters
    ----------
    motion : Stream
        Deck motion at the subject (:mod:`.mii`).
    params : MIIParameters
        Subject and deck.
    observed_times : sequence of float, optional
        Observed interruption times, s, trial clock. Either this or ``alpha``;
        times outside the motion's record are left out.
    alpha : Stream, optional
        Measured lean from the vertical, column ``alpha`` [rad]
        (:func:`detect_interruptions` with its defaults), on the trial clock:
        only its samples inside the motion's record count, and the observed
        rate divides by the span they cover (the person's time in the trial,
        not the deck's).
    gamma : Stream, optional
        Lean from the deck normal in the transverse plane, column ``gamma``
        [rad] (roll sense), for the Boccadamo prediction.
    model_forces : Stream, optional
        The postural model's ankle interface loads, columns ``F_y`` [N],
        ``F_z`` [N], ``M_x`` [N m] (:func:`.mii.langlois_indices` signs).
    ankle_to_toe_m : float, optional
        d of eq. 2.48; default ``params.d_over_h * params.height_m``.
    graham_estimators : sequence of str
        Estimators making up a Graham MII.
    min_separation_s : float
        Predicted events closer than this merge into one.
    match_window_s : float
        Largest time difference of a hit, s.

    Returns
    -------
    MIIComparison
    """
    if (observed_times is None) == (alpha is None):
        raise ParameterError("observed", "give exactly one of observed_times or alpha")
    check_positive("match_window_s", match_window_s)
    sep = check_positive("min_separation_s", min_separation_s, strict=False)
    t = motion.t
    duration = float(t[-1] - t[0])
    if alpha is not None:
        obs, observed_s = _observed_in(alpha, t, sep)
        source = "alpha"
    else:
        obs = np.sort(check_finite("observed_times", np.asarray(observed_times, dtype=np.float64).reshape(-1)))
        obs = obs[(obs >= t[0]) & (obs <= t[-1])]
        observed_s = duration
        source = "list"
    est = compute_estimators(motion, params=params, names=tuple(graham_estimators))
    thr = est.meta["thresholds"]
    pred: dict[str, NDArray[np.float64]] = {}
    pred["graham"] = merge_events([count_crossings(t, est.column(n), thr[n]) for n in graham_estimators], sep)
    if gamma is not None:
        (gam,) = _on_grid("gamma", gamma, ["gamma"], t)
        series = []
        for n in graham_estimators:
            x = est.column(n)
            if n.startswith("tipping"):
                x = boccadamo_correction(x, gam, direction_rad=params.direction_rad(n), g=params.g)
            series.append(count_crossings(t, x, thr[n]))
        pred["boccadamo"] = merge_events(series, sep)
    if model_forces is not None:
        fy, fz, mx = _on_grid("model_forces", model_forces, ["F_y", "F_z", "M_x"], t)
        d = ankle_to_toe_m if ankle_to_toe_m is not None else params.d_over_h * params.height_m
        cc = langlois_indices(fy, fz, mx, mu_s=params.mu_s, d_m=d)["C_C"]
        pred["model"] = merge_events([count_crossings(t, np.minimum(cc, 1e6), 1.0)], sep)
    out = {}
    for method, times in pred.items():
        h, fa, mi = _match(times, obs, match_window_s)
        out[method] = PredictedEvents(method, times, h, fa, mi, duration)
    return MIIComparison(duration, obs, source, out, match_window_s, {"graham_estimators": list(graham_estimators)},
                         observed_s)


def _observed_in(alpha: Stream, t: NDArray[np.float64], sep: float) -> tuple[NDArray[np.float64], float]:
    """Interruptions seen in the lean within the motion's record ``t``, and the span of the lean there, s."""
    inside = (alpha.t >= t[0]) & (alpha.t <= t[-1])
    ta, a = alpha.t[inside], alpha.column("alpha")[inside]
    fin = np.flatnonzero(np.isfinite(a))
    if fin.size < 2:
        return np.zeros(0), 0.0
    return detect_interruptions(ta, a, min_separation_s=sep), float(ta[fin[-1]] - ta[fin[0]])
