"""Which triangulated LED points are the subject's LED (worn at CoM height), not the wand or a fixed LED."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..types import Stream

__all__ = ["subject_led_segment"]

Array = NDArray[np.float64]


def subject_led_segment(points: Stream, ankle_m: Array, *, max_gap_s: float = 0.3,
                        max_length_change_m: float = 0.1) -> NDArray[np.bool_]:
    """Which triangulated LED instants are the subject's LED at CoM height.

    The LED is carried by the wand, switched at fixed spots, and worn by the
    subject; the subject's stretch is the longest run (gaps under
    ``max_gap_s``) of points 0.3-1.5 m above the ankle and within 0.6 m of it
    horizontally whose distance from the ankle stays within
    ``max_length_change_m`` of the run's median: an inverted pendulum keeps
    its length however far it leans (in a rough sea 14 deg, 0.24 m from where
    the LED is on average, which a bound on that spread had cut off).
    """
    t = points.t
    X = np.c_[points.column("x"), points.column("y"), points.column("z")]
    d = X - ankle_m[None]
    plausible = (d[:, 2] > 0.3) & (d[:, 2] < 1.5) & (np.hypot(d[:, 0], d[:, 1]) < 0.6)
    best = np.zeros(t.size, bool)
    if not plausible.any():
        return best
    idx = np.flatnonzero(plausible)
    breaks = np.flatnonzero(np.diff(t[idx]) > max_gap_s)
    length = np.linalg.norm(d, axis=1)
    for run in np.split(idx, breaks + 1):
        run = run[np.abs(length[run] - np.median(length[run])) < max_length_change_m]
        if run.size > best.sum():
            best[:] = False
            best[run] = True
    return best
