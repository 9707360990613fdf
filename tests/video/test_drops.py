"""Frames lost without a gap in the timestamps, found from the LED's switch instants and motion (issue 17)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.video.drops import find_frame_drops, frame_period, input_share, repair_frame_drops
from trialproc.video.led import FLAG_LOST, LedTrack

FPS = 25.0
TF = 1.0 / FPS
#: LED switch instants of the trial (true time, s): on, off
ONSETS = (1.13, 1.92, 3.32, 11.03, 20.92, 22.33)
OFFSETS = (1.42, 2.43, 10.53, 20.52, 21.22, 22.82)


def _track(offset_s: float, *, lost: tuple[float, int] | None = None, moving: bool = True,
           duration_s: float = 24.0, jitter_s: float = 0.002, seed: int = 0) -> LedTrack:
    """A camera whose clock reads true time + offset; ``lost = (t, k)``: k frames lost at true time t."""
    rng = np.random.default_rng(seed)
    t_true = np.arange(int(duration_s * 2 * FPS)) / (2 * FPS)
    on = np.zeros(t_true.size, dtype=bool)
    for a in ONSETS:  # lit from each onset to the next offset
        on |= (t_true >= a) & (t_true < min([b for b in OFFSETS if b > a], default=99.0))
    x = np.where(on, 300 + (40 * np.sin(0.7 * t_true) if moving else 0.0), np.nan)
    y = np.where(on, 200 + (10 * np.cos(0.5 * t_true) if moving else 0.0), np.nan)
    onsets = np.array(ONSETS) + rng.normal(0, jitter_s, len(ONSETS))
    offsets = np.array(OFFSETS) + rng.normal(0, jitter_s, len(OFFSETS))
    t = t_true + offset_s
    keep = np.ones(t.size, dtype=bool)
    if lost is not None:
        at, k = lost
        keep = (t_true < at) | (t_true >= at + k * TF)
        t = np.where(t_true >= at, t - k * TF, t)  # a constant-rate file: later frames k periods early
        onsets = np.where(onsets >= at, onsets - k * TF, onsets)
        offsets = np.where(offsets >= at, offsets - k * TF, offsets)
    n = int(keep.sum())
    return LedTrack(t[keep], (np.arange(t.size) % 2).astype(np.int8)[keep], x[keep], y[keep],
                    np.where(on, 1000.0, np.nan)[keep], on[keep], np.zeros(n, dtype=np.uint8),
                    tuple(onsets + offset_s), tuple(offsets + offset_s), "cam")


def test_no_drop_no_repair() -> None:
    tracks = {"cam1": _track(-0.3, seed=1), "cam2": _track(0.6, seed=2), "cam3": _track(12.8, seed=3)}
    rep = repair_frame_drops(tracks)
    assert rep.drops == {} and all(rep.tracks[c] is tracks[c] for c in tracks)


@pytest.mark.parametrize("cams", [("cam1", "cam2", "cam3"), ("cam1", "cam2"), ("cam2", "cam3")])
def test_ten_lost_frames_are_found_placed_and_repaired(cams: tuple[str, ...]) -> None:
    offsets = {"cam1": -0.3, "cam2": 0.6, "cam3": 1.8}
    truth = _track(offsets["cam2"], seed=2)
    tracks = {c: _track(offsets[c], seed=i, lost=(12.0, 10) if c == "cam2" else None) for i, c in enumerate(cams)}
    tracks["cam2"] = _track(offsets["cam2"], seed=2, lost=(12.0, 10))
    rep = repair_frame_drops(tracks)
    assert list(rep.drops) == ["cam2"] and rep.dropped_frames("cam2") == 10
    (drop,) = rep.drops["cam2"]
    assert drop.located_by == "led_motion"
    assert drop.after_s == pytest.approx(12.0 - 1 / (2 * FPS) + offsets["cam2"])  # the last field before the loss
    fixed = rep.tracks["cam2"]
    # every kept field back at its true instant, and the switch instants with them
    assert set(np.round(fixed.t_device, 6)) <= set(np.round(truth.t_device, 6))
    assert len(fixed) == len(truth) - 20
    np.testing.assert_allclose(fixed.onsets, truth.onsets, atol=1e-9)
    np.testing.assert_allclose(fixed.offsets, truth.offsets, atol=1e-9)
    assert rep.uncertain_share("cam2") == 0.0
    assert input_share(fixed, missing_frames=10) == pytest.approx(20 / len(truth))


def test_a_drop_without_motion_is_placed_in_its_window_and_counted_uncertain() -> None:
    tracks = {"cam1": _track(-0.3, moving=False, seed=1), "cam2": _track(0.6, moving=False, seed=2, lost=(15.0, 4)),
              "cam3": _track(1.8, moving=False, seed=3)}
    rep = repair_frame_drops(tracks)
    (drop,) = rep.drops["cam2"]
    assert (drop.frames, drop.located_by) == (4, "window")
    lo, hi = drop.window_s
    assert lo == pytest.approx(11.03 + 0.6, abs=0.01) and hi == pytest.approx(20.52 + 0.6 - 4 * TF, abs=0.01)
    np.testing.assert_allclose(rep.tracks["cam2"].onsets, _track(0.6, seed=2).onsets, atol=1e-9)
    assert 0.3 < rep.uncertain_share("cam2") < 0.45  # the 9.5 s window of a 24 s record


def test_two_drops_in_two_cameras() -> None:
    tracks = {"cam1": _track(-0.3, seed=1, lost=(21.6, 3)), "cam2": _track(0.6, seed=2, lost=(5.0, 7)),
              "cam3": _track(1.8, seed=3)}
    rep = repair_frame_drops(tracks)
    assert (rep.dropped_frames("cam1"), rep.dropped_frames("cam2"), rep.dropped_frames("cam3")) == (3, 7, 0)
    for c, off, seed in (("cam1", -0.3, 1), ("cam2", 0.6, 2)):
        np.testing.assert_allclose(rep.tracks[c].onsets, _track(off, seed=seed).onsets, atol=1e-9)


def test_a_shift_that_is_no_whole_frame_is_no_drop() -> None:
    bad = _track(0.6, seed=2, lost=(12.0, 10))
    half = LedTrack(bad.t_device, bad.parity, bad.x, bad.y, bad.intensity, bad.on, bad.flags,
                    tuple(v + 0.5 * TF if v > 12 else v for v in bad.onsets),
                    tuple(v + 0.5 * TF if v > 12 else v for v in bad.offsets), "cam2")
    assert find_frame_drops({"cam1": _track(-0.3, seed=1), "cam2": half}) == []


def test_bridged_led_dropouts_count_in_the_input_share() -> None:
    t = _track(0.0)
    flags = t.flags.copy()
    flags[100:110] = FLAG_LOST
    lost = LedTrack(t.t_device, t.parity, t.x, t.y, t.intensity, t.on, flags, t.onsets, t.offsets, "c")
    assert input_share(lost) == pytest.approx(10 / len(t))
    assert input_share(lost, missing_frames=5) == pytest.approx(20 / (len(t) + 10))


def test_frame_period_needs_three_fields() -> None:
    t = _track(0.0)
    short = LedTrack(t.t_device[:2], t.parity[:2], t.x[:2], t.y[:2], t.intensity[:2], t.on[:2], t.flags[:2])
    with pytest.raises(ParameterError, match="track: needs at least 3 fields to tell its frame rate, got 2"):
        frame_period(short)


def _drop_frames(src: Path, dst: Path, first: int, n: int) -> None:
    """Remux ``src`` without frames first .. first + n - 1, every later frame stamped one slot on: constant rate."""
    import av

    with av.open(str(src)) as ic, av.open(str(dst), "w", format="avi") as oc:
        ist = ic.streams.video[0]
        ost = oc.add_stream_from_template(ist)
        j = 0
        for i, pkt in enumerate(p for p in ic.demux(ist) if p.size):
            if first <= i < first + n:
                continue
            pkt.stream, pkt.pts, pkt.dts = ost, j, j
            oc.mux(pkt)
            j += 1


@pytest.mark.slow
def test_the_sample_trial_with_ten_frames_lost_in_a_constant_rate_avi(tmp_path: Path) -> None:
    import json
    import shutil

    from trialproc.cli import main

    sample = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial"
    trial = tmp_path / "trial"
    shutil.copytree(sample, trial, ignore=shutil.ignore_patterns("out"))
    _drop_frames(sample / "video" / "cam2.avi", trial / "video" / "cam2.avi", 300, 10)
    assert main(["process", str(trial), "--quiet"]) == 0
    s = json.loads((trial / "out" / "summary.json").read_text())
    cam2 = s["video_leds"]["cameras"]["cam2"]
    assert cam2["dropped_frames"] == 10 and cam2["damage"]["video"]["kinds"]["dropped_frame"]["count"] == 10
    (drop,) = cam2["frame_drops"]
    assert drop["located_by"] == "led_motion" and drop["after_s"] == pytest.approx(11.98)  # frame 299's 2nd field
    truth = json.loads((sample / "truth" / "clocks.json").read_text())["clocks"]
    t = np.linspace(1.0, 22.0, 8)

    def error(cam: str) -> np.ndarray:
        est = s["sync"]["clocks"][cam]
        return est["offset_s"] + est["rate"] * (t - truth[cam]["offset_s"]) / truth[cam]["rate"] - t

    # camera to camera within 2 ms, as undamaged (the lost 0.4 s would be 400 ms)
    assert np.abs(error("cam2") - error("cam1")).max() < 0.002
    assert s["orientation"]["any_camera_moved"] is False
