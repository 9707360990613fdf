"""Field order settled from the LED's own path; the swap only re-stamps the two fields of each frame."""

import numpy as np
import pytest

from trialproc.video.led import LedTrack
from trialproc.video.order import should_swap, swap_field_order


def _track(n=400):
    t = np.arange(n) * 0.02
    x = 100 + 80 * np.sin(2 * np.pi * 0.7 * t)  # a smooth LED path, px
    y = 60 + 30 * np.cos(2 * np.pi * 0.4 * t)
    par = (np.arange(n) % 2).astype(np.int8)
    return LedTrack(t, par, x, y, np.full(n, 100.0), np.ones(n, bool), np.zeros(n, np.uint8), (0.5,), (6.0,), "c")


def test_right_order_is_kept_and_wrong_order_is_swapped_back():
    good = _track()
    assert not should_swap(good)
    # measured with the wrong order: each frame's two fields carry each other's stamps
    n = len(good)
    t_wrong = good.t_device.reshape(-1, 2)[:, ::-1].ravel()
    o = np.argsort(t_wrong)
    bad = LedTrack(good.t_device, good.parity[o], good.x[o], good.y[o], good.intensity, good.on, good.flags,
                   good.onsets, good.offsets, "c")
    assert n == len(bad) and should_swap(bad)
    fixed = swap_field_order(bad)
    assert not should_swap(fixed)
    assert np.allclose(fixed.x, good.x) and np.allclose(fixed.y, good.y)
    assert np.all(np.diff(fixed.t_device) > 0)


def test_swap_recomputes_the_switch_instants_from_the_fields():
    """An LED lit from 1.003 s to 2.011 s, measured in the wrong field order, then corrected."""
    from trialproc.video.led import switch_times

    n, T = 200, 0.02
    t = np.arange(n) * T
    t_on, t_off, full = 1.003, 2.011, 400.0
    lit = np.clip((np.minimum(t + T / 2, t_off) - np.maximum(t - T / 2, t_on)) / T, 0, 1)
    seen = lit > 0.3  # dimmer fields are not detected; they are measured where the LED is (edge)
    inten = np.where(seen, full * lit, np.nan)
    edge = np.where(~seen & (lit < 1), full * lit, np.nan)
    par = (np.arange(n) % 2).astype(np.int8)
    x = np.where(seen, 50.0, np.nan)
    good = switch_times(LedTrack(t, par, x, x.copy(), inten, seen.copy(), np.zeros(n, np.uint8), (), (), "c",
                                 edge, T))
    assert good.onsets == pytest.approx((t_on,), abs=1e-9) and good.offsets == pytest.approx((t_off,), abs=1e-9)
    o = t.reshape(-1, 2)[:, ::-1].ravel().argsort()  # as read with the other order
    bad = switch_times(LedTrack(t, par[o], x[o], x[o], inten[o], seen[o], np.zeros(n, np.uint8), (), (), "c",
                                edge[o], T))
    assert bad.onsets != pytest.approx((t_on,), abs=1e-3)
    fixed = swap_field_order(bad)
    assert fixed.onsets == pytest.approx((t_on,), abs=1e-9) and fixed.offsets == pytest.approx((t_off,), abs=1e-9)
