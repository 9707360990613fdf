"""Each stage states the share of its output resting on bridged or missing input (issue 17, item 1)."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.biomech.angles import input_share, measure_body_angles
from trialproc.errors import ParameterError
from trialproc.filters import bandpass
from trialproc.types import Stream
from trialproc.video.drops import damaged_at
from trialproc.video.led import FLAG_LOST


def _deck(t: np.ndarray, *, nan: slice | None = None) -> Stream:
    roll = 0.05 * np.sin(2 * np.pi * 0.2 * t)
    if nan is not None:
        roll[nan] = np.nan
    zeros = np.zeros_like(t)
    return Stream.from_arrays(t, {"roll": roll, "pitch": zeros, "yaw": zeros}, {"roll": "rad", "pitch": "rad",
                                                                               "yaw": "rad"}, frame="ship", source="d")


def test_input_share_counts_missing_bridged_and_lacking_samples() -> None:
    t = np.arange(1000) / 100.0
    assert input_share(_deck(t), np.zeros(1000)) == 0.0
    values = np.zeros(1000)
    values[10:20] = np.nan
    assert input_share(_deck(t), values) == pytest.approx(10 / 1000)
    gap = np.delete(t, np.arange(500, 600))  # 1 s lost: 100 samples lacking
    assert input_share(_deck(gap), np.zeros(900)) == pytest.approx(100 / 1000)
    meta = _deck(t).replace(meta={"bridged_samples": [3, 4, 5]})
    assert input_share(meta, np.zeros(1000)) == pytest.approx(3 / 1000)
    with pytest.raises(ParameterError, match=r"values: must have one value per sample of the source \(1000\)"):
        input_share(_deck(t), np.zeros(10))


def test_input_share_reads_what_a_filter_bridged() -> None:
    t = np.delete(np.arange(3000) / 100.0, [700, 701, 1500])  # two short gaps the band-pass bridges
    s = bandpass(_deck(t).select(["roll"]), low_hz=0.05, high_hz=2.0)
    share = input_share(s, s.column("roll"))
    flagged = len(s.meta["filter"]["bridged"]["flagged"])
    assert share == pytest.approx((flagged + 3) / 3000)


def test_body_angles_state_the_share_of_phi_resting_on_missing_deck_samples() -> None:
    t = np.arange(2000) / 100.0
    res = measure_body_angles(_deck(t, nan=slice(100, 140)), facing="port")
    assert res.summary()["bridged_share"] == pytest.approx(40 / 2000)
    assert res.summary()["bridged_share_by_angle"] == {"phi": pytest.approx(40 / 2000)}
    assert "bridged_share" not in measure_body_angles(_deck(t), facing="port").summary()  # nothing to state


def test_damaged_at_names_bridged_dropouts_and_lost_frames() -> None:
    tf = np.delete(np.arange(100) * 0.02, np.arange(40, 50))  # five frames lost
    flags = np.zeros(tf.size, dtype=np.uint8)
    flags[10] = FLAG_LOST
    t = np.array([0.2, 0.201, 0.5, 0.85, 0.9, 1.3, 1.9])
    np.testing.assert_array_equal(damaged_at(tf, flags, t), [True, True, False, True, True, False, False])
