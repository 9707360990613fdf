"""The deck motion of one trial against the crew: MII counts and risk, the personnel criteria, the model comparison.

* Graham's rigid-body estimators (:func:`trialproc.validation.mii.count_mii`)
  on the deck motion at the subject, their rates and Graham's (1990) risk
  level (:func:`trialproc.validation.criteria.mii_risk_level`, thesis 2.2);
* the RMS personnel criteria of the same record: NATO STANAG 4154 (thesis
  Table 1.4, :func:`~trialproc.validation.criteria.check_record`) and the
  NORDFORSK (1987) limits of one type of work (Table 1.3,
  :func:`~trialproc.validation.criteria.check_nordforsk_task`);
* with a measured lean, the interruptions seen in it against those predicted
  (:func:`trialproc.validation.mii_compare.compare_mii`).

Steady heel and trim: the deck motion of the ``deck_motion`` stage is
band-passed, which removes the mean roll and pitch; but a steady heel moves
every tipping and sliding threshold (thesis 2.13-2.14: ``mu_s g +- phi_m g``).
Given the motion before the band-pass (``unfiltered``), the mean roll and pitch
the band-pass took away are put back before anything is counted, so 3 deg of
heel with 12 deg of roll tips the subject as often as on the raw record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._check import check_option
from ..errors import ParameterError
from ..types import Stream
from .criteria import CriterionCheck, check_nordforsk_task, check_record, mii_risk_level, motion_statistics
from .mii import FACING_RAD, MIICount, MIIParameters, count_mii
from .mii_compare import MIIComparison, compare_mii

__all__ = ["MotionAssessment", "assess_motion"]


def _per_minute(n: int, duration_s: float) -> float:
    return float(n / (duration_s / 60.0)) if duration_s > 0 else 0.0


@dataclass(frozen=True)
class MotionAssessment:
    """Result of :func:`assess_motion`.

    Attributes
    ----------
    counts : MIICount
        Events of every estimator.
    params : MIIParameters
        The subject and deck the estimators used.
    criteria : tuple of CriterionCheck
        STANAG 4154, then NORDFORSK for ``nordforsk_task``.
    comparison : MIIComparison or None
        Predicted against observed interruptions (needs the measured lean).
    steady_rad : (float, float) or None
        The mean heel and trim put back (rad), None when none was.
    """

    counts: MIICount
    params: MIIParameters
    criteria: tuple[CriterionCheck, ...]
    comparison: MIIComparison | None = None
    steady_rad: tuple[float, float] | None = None

    def table(self) -> list[dict[str, Any]]:
        """One row per estimator: ``model, estimator, count, per_minute, risk`` (risk empty for an empty record)."""
        rows = []
        for name, e in self.counts.estimators.items():
            rate = _per_minute(len(e.times), e.duration_s)
            rows.append({"model": "Graham", "estimator": name, "count": len(e.times), "per_minute": rate,
                         "risk": mii_risk_level(rate).name if e.duration_s else ""})
        return rows

    def summary(self) -> dict[str, Any]:
        """Key figures for ``summary.json``: the table, Graham's merged rate and risk, notes, criteria, comparison."""
        p = self.params
        n = len(self.counts.merged())
        dur = self.counts.duration_s
        out: dict[str, Any] = {
            "table": self.table(),
            "graham_per_minute": _per_minute(n, dur),
            "graham_risk": mii_risk_level(_per_minute(n, dur)).name if dur / 60.0 else "",
            "notes": [f"subject CoM height {p.height_m:.3f} m; mu {p.mu_s}, b/h {p.b_over_h}, d/h {p.d_over_h}"]
            + ([] if self.steady_rad is None else [
                f"steady heel {math.degrees(self.steady_rad[0]):.2f} deg and trim "
                f"{math.degrees(self.steady_rad[1]):.2f} deg of the unfiltered record restored"]),
            "criteria": [c.to_dict() for c in self.criteria],
        }
        if self.comparison is not None:
            out["comparison"] = self.comparison.to_dict()
            out["observed"] = int(len(self.comparison.observed_times))
        return out


def assess_motion(
    deck: Stream,
    /,
    *,
    com_height_m: float,
    facing: str,
    mu_s: float = 0.7,
    b_over_h: float = 0.25,
    d_over_h: float = 0.17,
    alpha: Stream | None = None,
    nordforsk_task: str = "heavy_manual",
    unfiltered: Stream | None = None,
) -> MotionAssessment:
    """MIIs, risk level and personnel criteria of a deck-motion record, and the comparison with a measured lean.

    Parameters
    ----------
    deck : Stream
        Deck motion at the subject (:mod:`trialproc.validation.mii`): ``roll``,
        ``pitch`` [rad], ``acc_x``, ``acc_y``, ``acc_z`` [m/s^2] and the angular
        accelerations.
    com_height_m : float
        The subject's CoM height above the deck, m.
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces.
    mu_s, b_over_h, d_over_h : float
        Friction coefficient, half stance width and half foot length over the
        CoM height (thesis 2.2.1).
    alpha : Stream, optional
        The measured lean from the vertical (``alpha``, rad): interruptions
        seen in it are compared with the predicted ones.
    nordforsk_task : str
        Type of work of the NORDFORSK limits
        (:data:`~trialproc.validation.criteria.NORDFORSK_TASK_LIMITS`; heavy
        manual work on a fishing vessel by default).
    unfiltered : Stream, optional
        The same motion before its band-pass (``roll``, ``pitch``): the mean
        heel and trim the band-pass removed are restored (module notes).

    Returns
    -------
    MotionAssessment

    Raises
    ------
    ParameterError
        Bad thresholds or facing, missing columns, a record with no valid samples.
    """
    check_option("facing", facing, FACING_RAD)
    params = MIIParameters(height_m=com_height_m, mu_s=mu_s, b_over_h=b_over_h, d_over_h=d_over_h,
                           facing_rad=FACING_RAD[facing])
    steady = None
    counted = deck  # the criteria are RMS figures of the motion about its mean: the band-passed record
    if unfiltered is not None:
        counted, steady = _with_steady_heel(deck, unfiltered)
    counts = count_mii(counted, params=params)
    st = motion_statistics(deck)
    criteria = tuple(check_record(deck, standard="stanag4154")) + tuple(check_nordforsk_task(
        nordforsk_task, vertical_acc_rms=st["vertical_acc_rms"], lateral_acc_rms=st["lateral_acc_rms"],
        roll_rms_rad=st["roll_rms_rad"]))
    comparison = None if alpha is None else compare_mii(counted, params=params, alpha=alpha)
    return MotionAssessment(counts, params, criteria, comparison, steady)


def _with_steady_heel(deck: Stream, unfiltered: Stream) -> tuple[Stream, tuple[float, float]]:
    """``deck`` with the mean roll and pitch of ``unfiltered`` that its band-pass removed put back."""
    shift = []
    for c in ("roll", "pitch"):
        raw, now = unfiltered.column(c), deck.column(c)
        if not np.isfinite(raw).any() or not np.isfinite(now).any():
            raise ParameterError("unfiltered", f"has no finite {c} to take the steady heel and trim from")
        shift.append(float(np.nanmean(raw) - np.nanmean(now)))
    cols = {"roll": deck.column("roll") + shift[0], "pitch": deck.column("pitch") + shift[1]}
    return deck.with_columns(cols, {"roll": "rad", "pitch": "rad"}), (shift[0], shift[1])
