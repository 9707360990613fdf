"""The camera-to-IMU tie by the subject's lean, seen by the cameras and by the MTx (thesis 5.3.2 b, 5.4).

The switch knocks tie the cameras to the person IMU's clock only to its
sample interval (+-5 ms at 100 Hz). Where the subject wears the LED, the
cameras measure gamma (:func:`~trialproc.biomech.angles.gamma_from_led` of
the subject's stretch of the triangulated LED,
:func:`~trialproc.biomech.subject_led.subject_led_segment`), and so does the
Xbus: the person's MTx relative to a second MTx fixed to the deck on the same
Xbus Master (:func:`~trialproc.biomech.angles.lean_from_deck_sensor`, one
clock, the one the switch hits). The least-squares delay between the two
(:func:`~trialproc.sync.clock.fit_lag_drift`, whose covariance counts the
residual's correlation in time: the MTx orientations' error wanders slowly,
and on synthetic trials the independent-residual sigma was 4-65 times too
small, the delay 6-13 ms off against 1-2 ms stated) is combined with the
switch tie by inverse variance and moves all cameras together (they already
agree with each other). Without a deck MTx the switch tie stands: alpha - phi (ship
IMU) would bring in the person-to-ship error, amplified, since gamma is the
small difference of two large angles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_positive
from ..errors import ParameterError, SyncError
from ..photogrammetry.exterior import ExteriorResult, led_points
from ..photogrammetry.timing import ClockShift, offset_all
from ..sync.clock import fit_lag_drift
from ..types import ClockMap, Stream
from .angles import gamma_from_led, lean_from_deck_sensor
from .subject_led import subject_led_segment

__all__ = ["LeanTieOptions", "LeanTie", "tie_by_lean"]

Array = NDArray[np.float64]

#: the lean seen by video and by the MTx must correlate at least this well to be trusted
MIN_CORRELATION = 0.9


@dataclass(frozen=True)
class LeanTieOptions:
    """Options of :func:`tie_by_lean` (the pipeline's defaults are the ``orientation`` stage's parameters).

    Attributes
    ----------
    min_samples : int
        The subject's LED must be triangulated at this many instants.
    max_lag_s : float
        The search range of the delay, s.
    max_sigma_s : float
        The tie is used only when the delay's sigma is at most this, s.
    """

    min_samples: int
    max_lag_s: float
    max_sigma_s: float

    def __post_init__(self) -> None:
        if self.min_samples < 2:
            raise ParameterError("lean_min_samples", f"must be at least 2, got {self.min_samples}")
        check_positive("lean_max_lag_s", self.max_lag_s)
        check_positive("lean_max_sigma_s", self.max_sigma_s)


@dataclass(frozen=True)
class LeanTie:
    """Outcome of :func:`tie_by_lean`.

    Attributes
    ----------
    shifts : dict camera id -> ClockShift
        The clock corrections with the tie applied (unchanged when it is not used).
    used : bool
    why : str
        Why it is not used.
    source : str
        Which sensors gave the IMU's lean.
    lag_s, sigma_s, correlation : float
        :func:`~trialproc.sync.clock.fit_lag_drift` of the video's gamma behind the MTx's lean.
    n_samples : int
    weight : float
        Weight of the lean against the switch tie.
    step_s : float
        The offset added to every camera, s.
    switch_sigma_s : float
        The switch tie's sigma, s.
    """

    shifts: dict[str, ClockShift] = field(default_factory=dict)
    used: bool = False
    why: str = ""
    source: str = ""
    lag_s: float = float("nan")
    sigma_s: float = float("nan")
    correlation: float = float("nan")
    n_samples: int = 0
    weight: float = 0.0
    step_s: float = 0.0
    switch_sigma_s: float = float("nan")

    def summary(self) -> dict[str, Any]:
        """Key figures for people (ms)."""
        out: dict[str, Any] = {"used": self.used}
        if self.why:
            out["why"] = self.why
        if self.source:
            out["source"] = self.source
        if self.n_samples:
            out |= {"lag_ms": 1e3 * self.lag_s, "sigma_ms": 1e3 * self.sigma_s, "correlation": self.correlation,
                    "n": self.n_samples}
        if self.used:
            out |= {"weight": self.weight, "correction_ms": 1e3 * self.step_s,
                    "switch_sigma_ms": 1e3 * self.switch_sigma_s}
        return out


def _imu_lean(person: Stream, deck: Stream, clock: ClockMap) -> tuple[Array, Array, float]:
    """The person's lean relative to the deck MTx on the trial clock: (t, lean) of the finite samples, and the
    median sample interval, s."""
    lean_dev = lean_from_deck_sensor(person, deck)
    t, lean = clock.offset_s + clock.rate * lean_dev.t, lean_dev.column("lean")
    ok = np.isfinite(lean)
    return t[ok], lean[ok], float(np.median(np.diff(t)))


def _switch_variance(switch_n: int, switch_sigma_s: float, n_cameras: int, dt_s: float) -> float:
    """The switch tie's variance: each knock timed to the IMU sample interval (uniform: dt / sqrt(12)), plus the
    cameras' spread about their mean (0 when it is undetermined)."""
    n_hits = max(switch_n // max(n_cameras, 1), 1)
    spread = switch_sigma_s if np.isfinite(switch_sigma_s) else 0.0
    return dt_s**2 / 12.0 / n_hits + spread**2


def tie_by_lean(exterior: ExteriorResult, tracks: Mapping[str, Stream], person: Stream | None, deck: Stream | None,
                person_clock: ClockMap | None, *, ankle_m: Sequence[float], facing: str, options: LeanTieOptions,
                deck_id: str = "") -> LeanTie:
    """Fine camera-to-IMU offset from the subject's lean, seen by the cameras and by the MTx.

    Parameters
    ----------
    exterior : ExteriorResult
        The oriented cameras and their clock corrections (after the switch tie).
    tracks : mapping camera id -> Stream
        The LED tracks the orientation used.
    person, deck : Stream or None
        The person's MTx and the MTx fixed to the deck on the same Xbus
        Master, device clock (None when the trial has none).
    person_clock : ClockMap or None
        The person IMU's clock map onto the trial clock.
    ankle_m : sequence of 3 floats
        The subject's ankle, ship frame, m.
    facing : str
        Where the subject faces (:func:`~trialproc.biomech.angles.gamma_from_led`).
    options : LeanTieOptions
    deck_id : str
        The deck MTx's id (for :attr:`LeanTie.source`).

    Returns
    -------
    LeanTie
        Not used (and why) when a sensor is missing, the subject's LED is
        seen too little, the two leans overlap too little, or the delay is too
        uncertain; then the shifts are the exterior orientation's.
    """
    shifts = dict(exterior.shifts)
    if person is None or person_clock is None:
        return LeanTie(shifts, why="no person IMU")
    if deck is None:
        return LeanTie(shifts, why="no second (deck) MTx in the person IMU's log")
    lean_t, lean, dt = _imu_lean(person, deck, person_clock)
    source = f"person MTx relative to deck MTx {deck_id}".rstrip()
    pts = led_points(tracks, exterior.models, exterior.poses, shifts, source="orientation").stream
    ankle = np.asarray(ankle_m, dtype=np.float64)
    sel = subject_led_segment(pts, ankle)
    if sel.sum() < options.min_samples:
        return LeanTie(shifts, why=f"the subject's LED seen at {int(sel.sum())} instants (< {options.min_samples})",
                       source=source)
    gamma = gamma_from_led(pts.replace(data=pts.data[sel]), tuple(float(v) for v in ankle), facing=facing)
    g = gamma.column("gamma")
    gok = np.isfinite(g)
    # the relative lean's sign is arbitrary: make it gamma's
    if np.corrcoef(np.interp(gamma.t[gok], lean_t, lean), g[gok])[0, 1] < 0:
        lean = -lean
    try:  # the MTx orientations' error wanders slowly: the residual is correlated, and the fit counts it
        r = fit_lag_drift(lean_t, lean[:, None], gamma.t[gok], g[gok][:, None], around_s=0.0, fit_drift=False,
                          search_s=options.max_lag_s)
    except (SyncError, ParameterError) as exc:  # too little overlap or signal: keep the switch tie, say why
        return LeanTie(shifts, why=str(exc), source=source)
    found = LeanTie(shifts, source=source, lag_s=r.lag_s, sigma_s=r.lag_sigma_s, correlation=r.correlation,
                    n_samples=r.n_samples)
    if not (r.lag_sigma_s <= options.max_sigma_s and abs(r.lag_s) < options.max_lag_s
            and r.correlation > MIN_CORRELATION):
        return replace(found, why=f"too uncertain (sigma {1e3 * r.lag_sigma_s:.2f} ms, correlation "
                                  f"{r.correlation:.2f})")
    var_switch = _switch_variance(exterior.switch.n, exterior.switch.sigma_s, len(exterior.camera_ids), dt)
    w = var_switch / (var_switch + r.lag_sigma_s**2)
    step = -w * r.lag_s  # gamma(t) ~ lean(t - lag): the cameras' fields are really at t - lag
    return replace(found, shifts=offset_all(shifts, step), used=True, weight=w, step_s=step,
                   switch_sigma_s=float(np.sqrt(var_switch)))
