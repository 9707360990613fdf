"""The static capture's CoM document: woven frames, marker files and videos alike, heights against the template."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from trialproc.biomech.segments import MARKERS
from trialproc.biomech.static_capture import DetectOptions, MatchOptions
from trialproc.biomech.static_com import (
    ANKLE_MARKER_FRACTION,
    CaptureOptions,
    ComOptions,
    StaticCapture,
    capture_from_markers,
    static_com,
    weave_frames,
)
from trialproc.biomech.static_labels import LabelOptions, standing_template
from trialproc.errors import FormatError, ParameterError
from trialproc.io.label_fixes import read_label_fixes

H = 1.78
NO_FILL = ComOptions(fill_gaps=False, method="linear", max_gap=None)


@dataclass(frozen=True)
class Fld:
    data: np.ndarray
    t: float
    parity: int
    frame_index: int


def test_weave_frames_puts_both_fields_back() -> None:
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (6, 4), dtype=np.uint8) for _ in range(3)]
    fields = []
    for k, f in enumerate(frames):  # bottom field first, as a bottom-field-first camcorder delivers them
        fields += [Fld(f[1::2], 0.04 * k, 1, k), Fld(f[0::2], 0.04 * k + 0.02, 0, k)]
    fields.append(Fld(frames[0][0::2], 0.12, 0, 3))  # a last frame with one field only: skipped
    out = list(weave_frames(fields))
    assert [t for t, _ in out] == [0.0, 0.04, 0.08]
    for (_, got), want in zip(out, frames, strict=True):
        np.testing.assert_array_equal(got, want)


def _standing(n_frames: int, floor_z: float) -> np.ndarray:
    """The standing template on a floor at ``floor_z`` (the ankle markers 0.039 H above it), a few mm of sway."""
    T = standing_template(H) + [2.0, 1.0, floor_z]
    sway = 0.003 * np.sin(np.arange(n_frames))[:, None, None] * np.array([1.0, 0.0, 0.0])
    return T[None] + sway


def test_marker_file_and_ship_frame_give_the_same_height_above_the_sole() -> None:
    floor = 0.35
    m = _standing(10, floor)
    ship = StaticCapture(np.arange(10) * 0.04, m, True, "static videos", {"source": "videos"})
    a = static_com(ship, ankle_z_m=floor, subject_height_m=H, options=NO_FILL)
    # the same markers as a marker file in its own frame: the height above the ankle markers plus theirs above
    # the sole (0.039 H, the template's own ankle height)
    b = static_com(capture_from_markers(np.arange(10), m, source="markers.csv", info={"file": "markers.csv"}),
                   ankle_z_m=0.0, subject_height_m=H, options=NO_FILL)
    assert a.document["com_height_m"] == pytest.approx(b.document["com_height_m"], abs=1e-12)
    assert 0.53 < a.document["com_height_m"] / H < 0.60  # Winter's CoM of a standing adult
    assert b.document["com_height_above_ankles_m"] == pytest.approx(
        a.document["com_height_m"] - ANKLE_MARKER_FRACTION * H, abs=1e-12)
    assert b.document["source"] == "markers" and b.document["file"] == "markers.csv"
    assert a.document["n_frames"] == a.document["n_valid_frames"] == 10 and a.document["missing_markers"] == {}
    assert a.summary == {"com_height_m": a.document["com_height_m"], "n_frames": 10, "missing_markers": {},
                         "source": "videos", "com_height_above_ankles_m": a.document["com_height_above_ankles_m"],
                         "com_height_sigma_m": a.document["com_height_sigma_m"]}
    # the deck is surveyed, the ankle markers are placed: from a marker file the height above the sole is theirs
    assert b.document["com_height_sigma_m"] == b.document["com_height_above_ankles_sigma_m"]
    assert a.document["com_height_sigma_m"] < a.document["com_height_above_ankles_sigma_m"]
    s = a.markers
    assert s.data.shape == (10, 63) and s.units["c7_z"] == "m" and s.source == "static videos"
    np.testing.assert_array_equal(s.data[f"{MARKERS[20]}_z"], m[:, 20, 2])
    np.testing.assert_allclose(b.markers.t, np.arange(10) * 0.04)


def test_the_com_heights_sigmas_cover_markers_placed_off_their_landmarks() -> None:
    rng = np.random.default_rng(8)
    placement = 0.008
    opts = ComOptions(fill_gaps=False, method="linear", max_gap=None, placement_sd_m=placement)
    true = static_com(StaticCapture(np.arange(3) * 0.04, _standing(3, 0.0), True, "v", {"source": "videos"}),
                      ankle_z_m=0.0, subject_height_m=H, options=opts).document
    z_sole, z_ankles = [], []
    for _ in range(400):  # the same subject, the markers placed anew each time
        m = _standing(3, 0.0) + rng.normal(scale=placement, size=(1, 21, 3))
        doc = static_com(StaticCapture(np.arange(3) * 0.04, m, True, "v", {"source": "videos"}), ankle_z_m=0.0,
                         subject_height_m=H, options=opts).document
        z_sole.append((doc["com_height_m"] - true["com_height_m"]) / doc["com_height_sigma_m"])
        z_ankles.append((doc["com_height_above_ankles_m"] - true["com_height_above_ankles_m"])
                        / doc["com_height_above_ankles_sigma_m"])
    for z in (z_sole, z_ankles):
        assert 0.9 < float(np.sqrt(np.mean(np.square(z)))) < 1.1
    assert doc["com_height_above_ankles_sigma_m"] == pytest.approx(0.70 * placement, rel=0.01)
    assert doc["com_height_sigma_m"] == pytest.approx(0.24 * placement, rel=0.01)
    with pytest.raises(ParameterError, match="placement_sd_m: must be finite and >= 0"):
        ComOptions(fill_gaps=False, method="linear", max_gap=None, placement_sd_m=-0.01)


def test_a_marker_missing_everywhere_leaves_no_com() -> None:
    m = _standing(4, 0.0)
    m[:, 13] = np.nan  # l_ear
    res = static_com(StaticCapture(np.zeros(4), m, True, "static videos", {"source": "videos",
                                                                            "label_fit_rms_m": 0.004}),
                     ankle_z_m=0.0, subject_height_m=H, options=NO_FILL)
    doc = res.document
    assert doc["com_height_m"] is None and doc["com_m"] == [None, None, None] and doc["n_valid_frames"] == 0
    assert doc["missing_markers"] == {"l_ear": 4} and "14 (l_ear)" in doc["describe_missing"]
    assert res.summary["label_fit_rms_m"] == 0.004
    # instants that do not increase (all zero here) give the stream frame numbers at 25 /s
    np.testing.assert_allclose(res.markers.t, np.arange(4) * 0.04)


def test_bad_captures_and_options_are_refused() -> None:
    with pytest.raises(ParameterError, match=r"markers: must have shape \(n_frames, 21, 3\) with one instant per"):
        StaticCapture(np.zeros(3), np.zeros((3, 20, 3)), True, "x")
    with pytest.raises(ParameterError, match="max_frames: must be at least 1, got 0"):
        CaptureOptions(0, DetectOptions(2.0, 24.0, 40.0, 2.5, 1), MatchOptions(3.0, 3.0, 0.5),
                       LabelOptions(0.06, 15.0, 100.0, 12, 0.05))
    with pytest.raises(ParameterError, match="subject_height_m: must be finite and > 0"):
        static_com(StaticCapture(np.zeros(1), _standing(1, 0.0), True, "x"), ankle_z_m=0.0, subject_height_m=0.0,
                   options=NO_FILL)


def test_label_fixes_file(tmp_path: Path) -> None:
    assert read_label_fixes(tmp_path / "label_fixes.csv") is None
    p = tmp_path / "label_fixes.csv"
    p.write_text("\ufeffmarker,point\nr_knee,4\nl_ear,-\n", encoding="utf-8")
    fixes = read_label_fixes(p)
    assert fixes is not None and fixes.by_point == {3: 4, 14: None}
    p.write_bytes(b"marker,point\nr_knee,\xff\n")
    with pytest.raises(FormatError, match="label_fixes.csv at byte 20: not UTF-8 text"):
        read_label_fixes(p)
    p.write_text("a,b\n1,2\n")
    with pytest.raises(ParameterError, match="label_fixes.csv: line 1: header must be"):
        read_label_fixes(p)
