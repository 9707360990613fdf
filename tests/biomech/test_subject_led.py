"""The subject's stretch of LED points: the pendulum's, however far it leans; not the wand's nor a fixed LED's."""

from __future__ import annotations

import numpy as np

from trialproc.biomech.subject_led import subject_led_segment
from trialproc.types import Stream

ANKLE = np.array([2.0, -0.1, 0.9])


def _points(t: np.ndarray, xyz: np.ndarray) -> Stream:
    return Stream.from_arrays(t, {a: xyz[:, i] for i, a in enumerate("xyz")}, {a: "m" for a in "xyz"},
                              frame="ship", source="points3d_led")


def test_a_subject_leaning_14_degrees_in_a_rough_sea_keeps_every_point() -> None:
    # the wand waved near the subject (3-15 s), then the LED worn 0.97 m above the ankle (15.5-56 s), leaning
    # +-0.25 rad at the height of the sea: 0.24 m from where it is on average, its distance from the ankle fixed
    t_wand = np.arange(3.0, 15.0, 0.04)
    wand = ANKLE + np.c_[0.4 * np.sin(t_wand), 0.4 * np.cos(0.7 * t_wand), 0.9 + 0.3 * np.sin(1.3 * t_wand)]
    t_sub = np.arange(15.5, 56.0, 0.02)
    gamma = 0.25 * np.sin(2 * np.pi * t_sub / 7.0) * np.clip((t_sub - 15.5) / 20.0, 0.0, 1.0)
    sub = ANKLE + 0.97 * np.c_[np.sin(gamma), np.zeros_like(gamma), np.cos(gamma)]
    t_fixed = np.arange(56.6, 56.9, 0.04)
    fixed = np.tile([1.5, -0.55, 2.1], (t_fixed.size, 1))
    t = np.r_[t_wand, t_sub, t_fixed]
    sel = subject_led_segment(_points(t, np.r_[wand, sub, fixed]), ANKLE)
    assert sel.sum() == t_sub.size and np.array_equal(np.flatnonzero(sel), t_wand.size + np.arange(t_sub.size))
    # a step or bent knees (the LED 0.2 m lower for a moment) is not the standing pendulum
    bent = sub.copy()
    bent[500:520, 2] -= 0.2
    sel = subject_led_segment(_points(t, np.r_[wand, bent, fixed]), ANKLE)
    assert sel.sum() == t_sub.size - 20 and not sel[t_wand.size + 500 : t_wand.size + 520].any()
