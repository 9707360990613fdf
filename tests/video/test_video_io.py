"""Video probe, field iterator and writers, on clips rendered and encoded here."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from trialproc.errors import FormatError, MissingInputError, ParameterError
from trialproc.io.video import iter_fields, png_writer, probe_video, write_png, write_video_h264, write_video_mjpeg
from trialproc.synth.render import Background, FieldRenderer
from trialproc.types import DamageCounter

pytestmark = pytest.mark.video


@pytest.mark.parametrize(("order", "ext"), [("tff", ".mp4"), ("bff", ".mp4"), ("tff", ".mts"), ("bff", ".mts")])
def test_probe_reports_what_the_h264_container_says(make_clip, order, ext) -> None:
    path, _ = make_clip("probe", order, ext)
    info = probe_video(path)
    assert (info.width, info.height, info.codec, info.frame_rate) == (320, 240, "h264", 25.0)
    assert info.field_order == order
    assert info.field_period_s == pytest.approx(0.02)
    assert info.sample_aspect_ratio == 1.0


def test_probe_sample_aspect_ratio_of_anamorphic_video(tmp_path: Path) -> None:
    frames = [np.full((120, 144), 100, np.uint8)] * 25  # 1440x1080 scaled down: 4:3 pixels
    p = tmp_path / "avchd.mts"
    write_video_h264(p, frames, field_order="tff", sample_aspect_ratio=Fraction(4, 3))
    info = probe_video(p)
    assert info.sample_aspect_ratio == pytest.approx(4 / 3)
    assert info.display_width == 192


@pytest.mark.parametrize(("order", "ext", "setting", "first"), [
    ("tff", ".mp4", "auto", 0), ("bff", ".mp4", "auto", 1),  # auto: as the file flags it
    ("bff", ".avi", "auto", 0),  # no flags (Motion-JPEG): top first; the order is decided in video/order.py
    ("bff", ".avi", "bff", 1), ("tff", ".mp4", "bff", 1),  # told: as told, whatever the flags say
])  # fmt: skip
def test_fields_carry_their_own_instants_parity_and_stored_luma(make_clip, order, ext, setting, first) -> None:
    path, _ = make_clip("io", order, ext, n_fields=20)
    fields = [(f.t, f.parity, f.data.copy(), f.row0, f.index, f.frame_index)
              for f in iter_fields(path, field_order=setting)]
    assert len(fields) == 20
    t = np.array([f[0] for f in fields]) - fields[0][0]
    np.testing.assert_allclose(t, 0.02 * np.arange(20), atol=1e-9)  # second field 20 ms after the first
    assert [f[1] for f in fields[:4]] == [first, 1 - first, first, 1 - first]
    assert [f[3] for f in fields[:2]] == [first, 1 - first]
    assert [f[4] for f in fields] == list(range(20)) and [f[5] for f in fields] == [k // 2 for k in range(20)]
    # luma as stored: the background level 40 stays 40 (no 16-235 stretch)
    assert np.median(fields[0][2]) == pytest.approx(40, abs=2)


def test_rendered_frames_survive_the_round_trip(tmp_path: Path) -> None:
    r = FieldRenderer(240, 320, Background(level=60, texture=20, seed=3), noise_sigma=0.0)
    frames = [r.render_frame([], [], field_order="tff") for _ in range(3)]
    for name, writer in (("a.avi", write_video_mjpeg), ("a.mp4", write_video_h264)):
        p = tmp_path / name
        assert writer(p, frames) == 3
        got = [f.data.astype(float) for f in iter_fields(p, field_order="tff")]
        err = np.abs(got[0] - frames[0][0::2]).mean()
        assert err < 1.5, name


def test_roi_keeps_frame_coordinates(make_clip) -> None:
    path, _ = make_clip("io", "tff", ".mp4", n_fields=20)
    full = [f.data.copy() for f in iter_fields(path, field_order="tff")]
    roi = [f for f in iter_fields(path, field_order="tff", roi=(10, 5, 100, 50))]
    top, bottom = roi[0], roi[1]
    assert (top.row0, bottom.row0, top.col0) == (6, 5, 10)
    assert top.data.shape == (25, 100)
    np.testing.assert_array_equal(top.data, full[0][3:28, 10:110])  # field row 3 = frame row 6
    np.testing.assert_array_equal(bottom.data, full[1][2:27, 10:110])  # field row 2 = frame row 5
    with pytest.raises(ParameterError, match="roi: must be"):
        next(iter_fields(path, roi=(300, 0, 100, 10)))


def test_opencv_fallback_reads_the_same_fields(make_clip) -> None:
    path, _ = make_clip("io", "bff", ".avi", n_fields=20)
    a = [f.data.astype(float) for f in iter_fields(path, field_order="bff", backend="pyav")]
    b = [f.data.astype(float) for f in iter_fields(path, field_order="bff", backend="opencv")]
    assert len(a) == len(b)
    assert np.abs(a[3] - b[3]).mean() < 1.5


def _remux(src: Path, dst: Path, plan: dict[int, list[int]]) -> None:
    """Copy MJPEG packets into Matroska, re-timed: plan[i] = list of new frame numbers for packet i."""
    with av.open(str(src)) as ic, av.open(str(dst), "w", format="matroska") as oc:
        ins = ic.streams.video[0]
        outs = oc.add_stream_from_template(ins)
        for i, pkt in enumerate(ic.demux(ins)):
            if pkt.size == 0:
                continue
            for k in plan.get(i, [i]):
                pkt.pts = pkt.dts = k
                pkt.time_base = ins.time_base
                pkt.stream = outs
                oc.mux(pkt)


def test_dropped_and_duplicated_frames_are_counted_from_timestamps(make_clip, tmp_path: Path) -> None:
    src, _ = make_clip("io", "tff", ".avi", n_fields=60)
    dst = tmp_path / "damaged.mkv"
    _remux(src, dst, {10: [], 11: [], 20: [20, 20]})
    dmg = DamageCounter("damaged")
    fields = list(iter_fields(dst, damage=dmg))
    d = dmg.freeze()
    assert d.count("dropped_frame") == 2 and d.first_offset("dropped_frame") == 10
    assert d.count("duplicated_frame") == 1
    assert len(fields) == 2 * 28
    t = np.array([f.t for f in fields])
    assert np.all(np.diff(t) > 0)
    assert t[20] - t[19] == pytest.approx(0.02 * 5)  # the gap stays a gap in time
    with pytest.raises(FormatError, match="dropped frame at frame 10"):
        list(iter_fields(dst, strict=True))


def test_truncated_file_and_short_video(make_clip, tmp_path: Path) -> None:
    src, _ = make_clip("io", "tff", ".avi", n_fields=60)
    cut = tmp_path / "cut.avi"
    data = src.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    dmg = DamageCounter("cut")
    n = sum(1 for _ in iter_fields(cut, field_order="tff", damage=dmg))
    assert 0 < n < 60
    assert dmg.freeze().count("truncated_tail") >= 1
    dmg2 = DamageCounter("short")
    list(iter_fields(src, field_order="tff", damage=dmg2, expected_duration_s=5.0))
    assert dmg2.freeze().count("truncated_tail") == int(round((5.0 - 1.2) * 25))
    with pytest.raises(FormatError, match="video lasts 1.200 s, expected at least 5.000 s"):
        list(iter_fields(src, field_order="tff", expected_duration_s=5.0, strict=True))


def test_unreadable_and_missing_files(tmp_path: Path) -> None:
    junk = tmp_path / "cam1.MTS"
    junk.write_bytes(b"\x00\x17not a video" * 100)
    with pytest.raises(FormatError, match=r"cam1.MTS: cannot open video.*remux it with"):
        probe_video(junk)
    with pytest.raises(FormatError, match="cannot open video"):
        next(iter_fields(junk))
    with pytest.raises(MissingInputError, match="no such file"):
        probe_video(tmp_path / "none.mp4")
    with pytest.raises(ParameterError, match="field_order: must be one of"):
        next(iter_fields(junk, field_order="top"))


def test_writer_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="frames: frame 0 must be a 2-D uint8"):
        write_video_mjpeg(tmp_path / "a.avi", [np.zeros((4, 4), np.float32)])
    with pytest.raises(ParameterError, match="frames: frame 1 has shape"):
        write_video_h264(tmp_path / "a.mp4", [np.zeros((8, 8), np.uint8), np.zeros((8, 10), np.uint8)])
    with pytest.raises(ParameterError, match="must be even"):
        write_video_h264(tmp_path / "a.mp4", [np.zeros((7, 8), np.uint8)])
    with pytest.raises(ParameterError, match="path: extension must be one of"):
        write_video_h264(tmp_path / "a.webm", [np.zeros((8, 8), np.uint8)])
    with pytest.raises(ParameterError, match="frames: no frame to write"):
        write_video_mjpeg(tmp_path / "b.avi", [])
    assert not (tmp_path / "a.mp4").exists() and not (tmp_path / "b.avi").exists()  # atomic: nothing half-written


def test_png_writer_limits_diagnostics(tmp_path: Path) -> None:
    w = png_writer(tmp_path / "diag", prefix="cam1_", limit=2)
    for k in range(4):
        w(f"f{k}", np.full((8, 8), k * 40, np.uint8))
    assert sorted(p.name for p in (tmp_path / "diag").iterdir()) == ["cam1_f0.png", "cam1_f1.png"]
    import cv2

    assert cv2.imread(str(tmp_path / "diag" / "cam1_f1.png"), cv2.IMREAD_GRAYSCALE)[0, 0] == 40
    with pytest.raises(ParameterError, match="image: cannot be encoded as PNG"):
        write_png(tmp_path / "x.png", np.zeros((0, 0), np.uint8))


def test_progress_is_reported_without_printing(make_clip, capsys) -> None:
    path, _ = make_clip("io", "tff", ".mp4", n_fields=60)
    calls: list[tuple[int, int, str]] = []
    n = sum(1 for _ in iter_fields(path, progress=lambda d, t, label: calls.append((d, t, label))))
    assert n == 60
    assert calls[-1] == (30, 30, f"decode {path.name}")
    assert capsys.readouterr().out == ""
