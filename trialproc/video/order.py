"""Correct the field order of a tracked LED after the fact.

When a video carries no interlace flags and its first frames show nothing
moving, the field order cannot be read from the pictures up front. A moving
LED settles it afterwards (:func:`trialproc.video.led.check_led_field_order`:
with the wrong order its path zig-zags). The rows each field came from do not
depend on the order, so correcting it only swaps the two time stamps of each
frame; nothing is decoded again.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from .led import LedTrack, check_led_field_order, switch_times

__all__ = ["should_swap", "swap_field_order"]


def should_swap(track: LedTrack, *, min_ratio: float = 2.0, min_used: int = 20) -> bool:
    """True when the path is clearly smoother with the fields of each frame swapped."""
    ratio, n_used = check_led_field_order(track)
    return bool(n_used >= min_used and ratio > min_ratio)


def _swapped_times(t: NDArray[np.float64]) -> NDArray[np.float64]:
    s = t.copy()
    m = (t.size // 2) * 2
    s[0:m:2], s[1:m:2] = t[1:m:2], t[0:m:2]
    return s


def swap_field_order(track: LedTrack) -> LedTrack:
    """The same measurements with the two fields of every frame in the other temporal order.

    The on/off instants are computed again (:func:`~trialproc.video.led.switch_times`):
    which field precedes the first lit one changes with the order.
    """
    t = _swapped_times(np.asarray(track.t_device, dtype=np.float64))
    o = np.argsort(t, kind="stable")
    edge = None if track.edge_intensity is None else track.edge_intensity[o]
    return switch_times(replace(track, t_device=t[o], parity=track.parity[o], x=track.x[o], y=track.y[o],
                                intensity=track.intensity[o], on=track.on[o], flags=track.flags[o],
                                edge_intensity=edge))
