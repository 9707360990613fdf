"""LED detection and tracking on rendered fields and encoded clips."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import FormatError, ParameterError
from trialproc.io.streams import read_stream, write_stream
from trialproc.io.video import iter_fields, png_writer
from trialproc.synth.render import Background, Blob, FieldRenderer, Streak, lit_fraction
from trialproc.testing import check_stream_contract
from trialproc.video.fields import Field
from trialproc.video.led import (
    FLAG_AMBIGUOUS,
    FLAG_LOST,
    FLAG_PARTIAL,
    FLAG_SATURATED,
    LedTrack,
    check_led_field_order,
    detect_led,
    track_leds,
)


def _fields(r: FieldRenderer, blob_at, n: int, *, parity0: int = 0):
    """Fields of parity 0, 1, 0 ... at 20 ms steps with blob_at(t) -> tuple of blobs."""
    for k in range(n):
        t, p = 0.02 * k, (parity0 + k) % 2
        yield Field(r.render_field(blob_at(t), p), t, p, k, k // 2, p, 0)


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def test_centroid_is_sub_pixel_on_well_exposed_fields(rng) -> None:
    r = FieldRenderer(240, 320, Background(level=40, gradient=(0.08, -0.05)), noise_sigma=1.5, seed=11)
    pos = rng.uniform([40, 40], [280, 200], size=(60, 2))
    ex, ey = [], []
    for k, (x, y) in enumerate(pos):
        p = k % 2
        d = detect_led(Field(r.render_field([Blob(x, y, 4.0, 180)], p), 0.02 * k, p, k, k // 2, p, 0))
        assert d is not None and not d.saturated
        ex.append(d.x - x)
        ey.append(d.y - y)
    assert _rms(np.array(ex)) < 0.1 and _rms(np.array(ey)) < 0.1


@pytest.mark.video
@pytest.mark.parametrize(("order", "ext"), [("tff", ".mp4"), ("bff", ".avi"), ("bff", ".mts")])
def test_moving_led_through_encoded_video(make_clip, order, ext) -> None:
    path, truth = make_clip("led", order, ext)
    track, dmg = track_leds(iter_fields(path, field_order=order), source="cam1")
    full = truth[:, 2] >= 1.0
    assert np.array_equal(track.on, truth[:, 2] > 0)  # every lit field found, none invented
    ok = full & track.on
    assert _rms(track.x[ok] - truth[ok, 0]) <= 0.1
    assert _rms(track.y[ok] - truth[ok, 1]) <= 0.1
    assert dmg.count("no_led") == 0 and dmg.good == int((truth[:, 2] > 0).sum())
    assert len(track.onsets) == 1 and len(track.offsets) == 1
    t0 = track.t_device[0]  # MPEG-TS starts its clock at 1.48 s: device time is kept as it is
    assert t0 == pytest.approx(1.48 if ext == ".mts" else 0.0)
    assert track.onsets[0] - t0 == pytest.approx(0.31, abs=1e-3)
    assert track.offsets[0] - t0 == pytest.approx(1.4671, abs=1e-3)
    assert track.flags[np.flatnonzero(track.on)[0]] & FLAG_PARTIAL
    s = track.to_stream(camera_id="cam1")
    check_stream_contract(s)
    assert s.frame == "image:cam1" and s.meta["onsets_s"] == list(track.onsets)


@pytest.mark.parametrize("phase", [0.05, 0.3, 0.5, 0.77, 0.97])
def test_sub_field_onset_and_offset_from_partial_exposure(phase: float) -> None:
    r = FieldRenderer(120, 160, Background(level=30), noise_sigma=1.5, seed=12)
    t_on, t_off = 0.2 + phase * 0.02, 0.61 + (1 - phase) * 0.02

    def blobs(t: float) -> tuple[Blob, ...]:
        f = lit_fraction(t, [(t_on, t_off)])
        return (Blob(80.2, 60.7, 4.0, 170, exposure=f),) if f > 0 else ()

    track, _ = track_leds(_fields(r, blobs, 50))
    assert track.onsets[0] == pytest.approx(t_on, abs=1e-3)
    assert track.offsets[0] == pytest.approx(t_off, abs=1e-3)


def test_saturated_led_keeps_its_centroid_and_is_flagged() -> None:
    r = FieldRenderer(120, 160, Background(level=40), noise_sigma=1.5, seed=13)
    d = detect_led(Field(r.render_field([Blob(70.3, 51.4, 6.0, 900)], 1), 0.0, 1, 0, 0, 1, 0))
    assert d is not None and d.saturated
    assert abs(d.x - 70.3) < 0.1 and abs(d.y - 51.4) < 0.1
    track, _ = track_leds(_fields(r, lambda t: (Blob(70.3, 51.4, 6.0, 900),), 6))
    assert np.all(track.flags & FLAG_SATURATED)


def test_deck_lights_and_reflections_are_not_taken_for_the_led() -> None:
    bg = Background(level=35, lights=(Blob(40, 40, 24, 200),), reflections=(Streak(250, 180, 18, 1.5, 0.4, 150),))
    r = FieldRenderer(240, 320, bg, noise_sigma=1.5, seed=14)
    d = detect_led(Field(r.render_field([Blob(200.4, 80.6, 4.0, 150)], 0), 0.0, 0, 0, 0, 0, 0))
    assert d is not None and abs(d.x - 200.4) < 0.15 and abs(d.y - 80.6) < 0.15
    assert detect_led(Field(r.render_field([], 0), 0.0, 0, 0, 0, 0, 0)) is None  # lights alone are no LED


def test_two_led_like_blobs_track_continuity_decides() -> None:
    r = FieldRenderer(240, 320, Background(level=35), noise_sigma=1.5, seed=15)

    def blobs(t: float) -> tuple[Blob, ...]:
        return (Blob(100 + 200 * t, 120, 4.0, 150, vx=200), Blob(260, 60, 4.0, 200))  # a brighter static lamp

    fields = list(_fields(r, blobs, 20))
    d0 = detect_led(fields[0])
    assert d0 is not None and d0.n_candidates == 2 and d0.x == pytest.approx(260, abs=0.2)  # alone: the brightest
    d = detect_led(fields[5], predicted=(120.0, 120.0), search_radius_px=300)
    assert d is not None and d.x == pytest.approx(120, abs=0.2)
    track, _ = track_leds(fields[:1] + fields[1:], roi=(60, 90, 150, 60))
    assert np.all(np.abs(track.x - (100 + 200 * track.t_device)) < 0.2)
    assert not np.any(track.flags & FLAG_AMBIGUOUS)  # the ROI keeps the lamp out


def test_dropout_inside_an_on_period_is_counted_and_saved(tmp_path: Path) -> None:
    r = FieldRenderer(120, 160, Background(level=30), noise_sigma=1.5, seed=16)

    def blobs(t: float) -> tuple[Blob, ...]:
        lit = 0.1 < t < 0.9 and not (0.39 < t < 0.43)  # occluded for two fields
        return (Blob(80, 60, 4.0, 160),) if lit else ()

    track, dmg = track_leds(_fields(r, blobs, 50), diagnostic=png_writer(tmp_path, prefix="cam2_"), source="cam2")
    assert dmg.count("no_led") == 2 and dmg.first_offset("no_led") == 20
    assert track.on[20] and track.on[21] and np.isnan(track.x[20])
    assert track.flags[20] & FLAG_LOST
    assert len(track.onsets) == 1 and len(track.offsets) == 1  # a dropout is not an event
    assert (tmp_path / "cam2_no_led_field000020.png").exists()
    with pytest.raises(FormatError, match="no LED in field 20 inside an on period"):
        track_leds(_fields(r, blobs, 50), strict=True, source="cam2")


def test_led_never_lit_gives_an_empty_track() -> None:
    r = FieldRenderer(120, 160, Background(level=30), noise_sigma=1.5, seed=17)
    track, dmg = track_leds(_fields(r, lambda t: (), 10))
    assert not track.on.any() and track.onsets == () and dmg.good == 0
    assert np.all(np.isnan(track.x))


def test_led_bad_parameters() -> None:
    with pytest.raises(ParameterError, match="exposure_s: must be finite and > 0"):
        track_leds([], exposure_s=0)
    with pytest.raises(ParameterError, match="min_off_fields: must be >= 1"):
        track_leds([], min_off_fields=0)
    with pytest.raises(ParameterError, match="threshold: must be finite and > 0"):
        detect_led(Field(np.zeros((4, 4), np.uint8), 0.0, 0, 0, 0), threshold=-1)


def test_textured_background_is_removed_with_a_scene_image(rng) -> None:
    bg = Background(level=60, texture=6.0, texture_scale_px=2.0, seed=18)
    r = FieldRenderer(240, 320, bg, noise_sigma=1.5, seed=18)
    scene = r.background_image
    pos = rng.uniform([40, 40], [280, 200], size=(40, 2))
    err_plain, err_scene = [], []
    for k, (x, y) in enumerate(pos):
        f = Field(r.render_field([Blob(x, y, 4.0, 120)], k % 2), 0.0, k % 2, k, k // 2, k % 2, 0)
        d0, d1 = detect_led(f), detect_led(f, background=scene)
        assert d0 is not None and d1 is not None
        err_plain.append(np.hypot(d0.x - x, d0.y - y))
        err_scene.append(np.hypot(d1.x - x, d1.y - y))
    assert _rms(np.array(err_scene)) < 0.1 < _rms(np.array(err_plain))
    with pytest.raises(ParameterError, match="background: must cover the field's frame region"):
        detect_led(f, background=scene[:100])


@pytest.mark.video
def test_a_wrong_field_order_flag_shows_in_the_led_path(make_clip) -> None:
    path, _ = make_clip("led", "bff", ".avi")
    good, dmg_good = track_leds(iter_fields(path, field_order="bff"))
    bad, dmg_bad = track_leds(iter_fields(path, field_order="tff"))  # as if the file were flagged tff
    assert check_led_field_order(good)[0] < 1.0 < 4.0 < check_led_field_order(bad)[0]
    assert dmg_good.count("field_order_reversed") == 0 and dmg_bad.count("field_order_reversed") == 1
    with pytest.raises(FormatError, match="the LED zig-zags.*read it with the other field_order"):
        track_leds(iter_fields(path, field_order="tff"), strict=True)


@pytest.mark.parametrize("phase", [0.15, 0.5, 0.85])
def test_switch_instants_of_a_bright_and_a_dim_led_on_a_textured_wall(phase: float) -> None:
    """One camera sees the sync LED bright and the switch LED dim, in front of a textured wall.

    Each event's full level comes from its own on period and the wall under
    the window is measured in the dark fields: with one level for the whole
    track the dim LED's instants would be off by most of a field.
    """
    r = FieldRenderer(120, 160, Background(level=50, texture=3.0, texture_scale_px=2.0, seed=4), noise_sigma=1.5,
                      seed=12)
    bright = (0.2 + phase * 0.02, 0.61 + (1 - phase) * 0.02)
    dim = (1.0 + (1 - phase) * 0.02, 1.43 + phase * 0.02)

    def blobs(t: float) -> tuple[Blob, ...]:
        out = []
        for (x, y, peak), span in (((50.3, 40.6, 170.0), bright), ((110.6, 80.2, 50.0), dim)):
            if (f := lit_fraction(t, [span])) > 0:
                out.append(Blob(x, y, 4.0, peak, exposure=f))
        return tuple(out)

    track, _ = track_leds(_fields(r, blobs, 100))
    assert len(track.onsets) == len(track.offsets) == 2
    # the bright LED to a twentieth of a field; the dim one (a fifth as bright) to a quarter
    assert track.onsets[0] == pytest.approx(bright[0], abs=1e-3)
    assert track.offsets[0] == pytest.approx(bright[1], abs=1e-3)
    assert track.onsets[1] == pytest.approx(dim[0], abs=5e-3)
    assert track.offsets[1] == pytest.approx(dim[1], abs=5e-3)


def _assert_same_track(a: LedTrack, b: LedTrack) -> None:
    for name in ("t_device", "parity", "x", "y", "intensity", "on", "flags", "edge_intensity"):
        va, vb = getattr(a, name), getattr(b, name)
        assert va.dtype == vb.dtype, name
        assert np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"), name
    for name in ("onsets", "offsets", "source", "exposure_s", "width", "height"):
        assert getattr(a, name) == getattr(b, name), name


def test_track_survives_its_parquet_stream(tmp_path: Path) -> None:
    r = FieldRenderer(120, 160, Background(level=30), noise_sigma=1.5, seed=19)
    t_on, t_off = 0.2137, 0.6071

    def blobs(t: float) -> tuple[Blob, ...]:
        f = lit_fraction(t, [(t_on, t_off)])
        return (Blob(60 + 40 * t, 50.0, 4.0, 170, exposure=f),) if f > 0 else ()

    track, _ = track_leds(_fields(r, blobs, 50), source="cam3", exposure_s=0.018)
    track = replace(track, width=160, height=120)
    assert track.edge_intensity is not None and np.isfinite(track.edge_intensity).sum() >= 2  # a real edge column
    s = track.to_stream()
    assert (s.meta["width"], s.meta["height"]) == (160, 120)
    back = LedTrack.from_stream(read_stream(write_stream(s, tmp_path / "led_cam3_device.parquet")))
    _assert_same_track(track, back)
    # a track of unknown image size writes none and reads back without one
    unsized = LedTrack.from_stream(replace(track, width=None, height=None).to_stream())
    assert unsized.width is None and unsized.height is None
    assert "width" not in replace(track, width=None, height=None).to_stream().meta


def test_track_from_a_stream_that_is_not_one() -> None:
    track, _ = track_leds(_fields(FieldRenderer(60, 80, Background(level=30), seed=20), lambda t: (), 4),
                          source="cam1")
    s = track.to_stream()
    with pytest.raises(ParameterError, match="stream: must be an LED track on a camera's device clock.*'ship'"):
        LedTrack.from_stream(s.replace(frame="ship"))
    with pytest.raises(ParameterError, match="clock 'trial'"):
        LedTrack.from_stream(s.replace(meta={**s.meta, "clock": "trial"}))
    with pytest.raises(ParameterError, match=r"LED track 'cam1' lacks \['flags'\]|LED track 'cam1' lacks flags"):
        LedTrack.from_stream(s.select(["x", "y", "intensity", "on", "parity"]))
    meta = {k: v for k, v in s.meta.items() if k != "exposure_s"}
    with pytest.raises(ParameterError, match="LED track 'cam1' lacks meta exposure_s"):
        LedTrack.from_stream(s.replace(meta=meta))
