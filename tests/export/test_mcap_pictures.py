"""The MCAP's pictures come from the LED stage's pictures file, and from a second decode only when they must."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from trialproc.export import video_frames as vf
from trialproc.io.mcap_out import ImageFrame
from trialproc.io.pictures import CameraPictures, picture_writer
from trialproc.runner.stage import StageContext, StageRecord
from trialproc.runner.stages.export_mcap import _kept_pictures
from trialproc.video.pictures import PictureOptions

SAMPLE_VIDEO = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial" / "video" / "cam1.avi"
CLOCK = (0.25, 1.00002)


def _kept(options: PictureOptions | None = None) -> CameraPictures:
    return CameraPictures("cam1", options or PictureOptions(), (10.0, 10.5), (b"a", b"b"))


def _no_decode(*args: object, **kwargs: object) -> list[ImageFrame]:
    raise AssertionError("the video was decoded again")


def test_the_kept_pictures_go_to_the_trial_clock_without_a_decode(monkeypatch: pytest.MonkeyPatch,
                                                                  caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(vf, "read_chunk_frames", _no_decode)
    with caplog.at_level(logging.INFO, logger="trialproc"):
        for rate, width in ((None, None), (2.0, 480), (None, 480)):
            got = vf.mcap_pictures(_kept(), "", [SAMPLE_VIDEO], camera="cam1", rate_hz=rate, width_px=width,
                                   to_trial=CLOCK)
            assert got == [ImageFrame("cam1", 0.25 + 1.00002 * 10.0, b"a"),
                           ImageFrame("cam1", 0.25 + 1.00002 * 10.5, b"b")]
        assert vf.mcap_pictures(_kept(), "", [SAMPLE_VIDEO], camera="cam1", rate_hz=0.0, width_px=None,
                                to_trial=CLOCK) == []
        assert vf.mcap_pictures(_kept(PictureOptions(rate_hz=0.0)), "", [SAMPLE_VIDEO], camera="cam1",
                                rate_hz=None, width_px=None, to_trial=CLOCK) == []
    assert caplog.records == []


@pytest.mark.video
def test_other_pictures_asked_for_are_decoded_again_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="trialproc"):
        got = vf.mcap_pictures(_kept(), "", [SAMPLE_VIDEO], camera="cam1", rate_hz=3.0, width_px=None,
                               to_trial=CLOCK)
    assert got == vf.read_chunk_frames([SAMPLE_VIDEO], camera="cam1", rate_hz=3.0, width_px=480, to_trial=CLOCK)
    assert len(got) > 2
    assert [(r.levelname, r.getMessage()) for r in caplog.records] == [
        ("INFO", "cam1: decoding the video again for the MCAP's pictures: 3 pictures/s 480 px wide asked, the "
                 "video_leds stage kept 2/s 480 px wide ([params.video_leds.pictures])")]


def _context(tmp_path: Path, files: dict[str, Path]) -> StageContext:
    record = StageRecord("video_leds", "k", files, {}, "ran")
    return StageContext(manifest=None, params=None, upstream={"video_leds": record})  # type: ignore[arg-type]


@pytest.mark.video
def test_a_damaged_pictures_file_is_decoded_around_and_said(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "pictures" / "cam1.parquet"
    with picture_writer(path, camera="cam1", options=PictureOptions()) as add:
        add(0.0, b"\xff\xd8\xff\xd9")
    path.write_bytes(path.read_bytes()[:40])
    kept, why = _kept_pictures(_context(tmp_path, {"pictures_cam1": path}), "cam1")
    assert kept is None and why.startswith("its pictures file cannot be used: ") and "cam1.parquet" in why
    assert _kept_pictures(_context(tmp_path, {}), "cam1") == (None, "the video_leds stage left no pictures file")
    calls: list[tuple[float, int]] = []
    monkeypatch.setattr(vf, "read_chunk_frames", lambda files, **kw: calls.append((kw["rate_hz"], kw["width_px"])))
    with caplog.at_level(logging.INFO, logger="trialproc"):
        vf.mcap_pictures(kept, why, [SAMPLE_VIDEO], camera="cam1", rate_hz=None, width_px=None, to_trial=CLOCK)
    assert calls == [(2.0, 480)]  # the defaults of the LED stage's pictures
    [rec] = caplog.records
    assert rec.levelname == "WARNING"
    assert rec.getMessage().startswith("cam1: decoding the video again for the MCAP's pictures: its pictures file "
                                       "cannot be used: ")
    assert "not a readable pictures file" in rec.getMessage()
