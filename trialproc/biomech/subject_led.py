"""Which triangulated LED points are the subject's LED (worn at CoM height), not the wand or a fixed LED."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..types import Stream

__all__ = ["subject_led_segment"]

Array = NDArray[np.float64]


def subject_led_segment(points: Stream, ankle_m: Array, *, max_gap_s: float = 0.3,
                        max_spread_m: float = 0.2) -> NDArray[np.bool_]:
    """Which triangulated LED instants are the subject's LED at CoM height.

    The LED is carried by the wand, switched at fixed spots, and worn by the
    subject; the subject's stretch is the longest run (gaps under
    ``max_gap_s``) whose points stay within ``max_spread_m`` of their median,
    0.3-1.5 m above the ankle and within 0.6 m of it horizontally.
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
    for run in np.split(idx, breaks + 1):
        med = np.median(X[run], axis=0)
        run = run[np.linalg.norm(X[run] - med, axis=1) < max_spread_m]
        if run.size > best.sum():
            best[:] = False
            best[run] = True
    return best
