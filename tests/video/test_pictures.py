"""The MCAP's pictures taken during the LED stage's decode are those the export's own readers decode.

The reference is :func:`trialproc.io.mcap_out.read_video_frames` (every frame
decoded, the plain reader) and, for chunks,
:func:`trialproc.export.video_frames.read_chunk_frames`: same camera times and
the same JPEG bytes, since the same decoded frame goes through the same
conversion, scaling and encoding.
"""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from itertools import islice
from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import ManifestError
from trialproc.export.video_frames import kept_presentation_times, read_chunk_frames
from trialproc.io.mcap_out import read_video_frames as read_every_frame
from trialproc.io.pictures import read_pictures
from trialproc.io.video import PTS_WRAP_S, ffmpeg_exe, iter_fields, write_video_h264
from trialproc.runner.stage import parse_params
from trialproc.runner.stages.video_leds import CameraJob, PictureParams, TrackParams, VideoLedsParams, track_camera
from trialproc.testing import write_moving_bar_video
from trialproc.video.pictures import PictureGrid, PictureOptions, PictureSampler

pytestmark = pytest.mark.video


def _sampled(path: Path | list[Path], options: PictureOptions) -> tuple[list[float], list[bytes], int]:
    """The pictures a sampler keeps while every field of ``path`` is read, and how many frames it converted."""
    got: list[tuple[float, bytes]] = []
    converted = [0]

    def offer(chunk: int, t: float, bgr: Callable[[int], np.ndarray]) -> None:
        def counted(width_px: int) -> np.ndarray:
            converted[0] += 1
            return bgr(width_px)

        sampler.offer(chunk, t, counted)

    sampler = PictureSampler(options, lambda t, j: got.append((t, j)))
    n_fields = sum(1 for _ in iter_fields(path, on_frame=offer))
    assert n_fields > 0
    return [t for t, _ in got], [j for _, j in got], converted[0]


@pytest.mark.parametrize(("codec", "options"), [("libx264", {"g": "50", "bf": "2"}), ("mjpeg", {})])
@pytest.mark.parametrize("rate_hz", [0.7, 2.0, 25.0])
def test_pictures_kept_while_decoding_equal_those_of_the_plain_reader(tmp_path: Path, codec: str,
                                                                      options: dict[str, str], rate_hz: float) -> None:
    path = write_moving_bar_video(tmp_path / ("v.mp4" if codec == "libx264" else "v.avi"), codec, options)
    opts = PictureOptions(rate_hz=rate_hz, width_px=100, quality=70)
    t, jpeg, converted = _sampled(path, opts)
    ref = read_every_frame(path, camera="c", rate_hz=rate_hz, width_px=100)
    assert len(ref) == len(t) == converted == round(rate_hz * 90 / 25 + 0.49)  # only the kept frames in colour
    assert t == [f.t for f in ref]
    assert jpeg == [f.jpeg for f in ref]


def test_pictures_of_chunks_with_a_timestamp_wrap_equal_those_read_chunk_by_chunk(tmp_path: Path) -> None:
    exe = ffmpeg_exe()
    assert exe is not None
    src = tmp_path / "src.mkv"
    r = np.random.default_rng(0)
    write_video_h264(src, [np.clip(r.normal(128, 30, (64, 96)), 0, 255).astype(np.uint8) for _ in range(150)],
                     fps=25.0)
    # three 2 s chunks of one MPEG-TS stream whose 33-bit timestamps wrap inside the second one
    subprocess.run([exe, "-y", "-loglevel", "error", "-i", str(src), "-c:v", "libx264", "-g", "25",
                    "-pix_fmt", "yuv420p", "-output_ts_offset", str(PTS_WRAP_S - 63.8), "-f", "segment",
                    "-segment_format", "mpegts", "-segment_time", "2", "-reset_timestamps", "0",
                    str(tmp_path / "%05d.MTS")], check=True)
    chunks = sorted(tmp_path.glob("0*.MTS"))
    assert len(chunks) == 3
    t, jpeg, _ = _sampled(chunks, PictureOptions(rate_hz=3.0, width_px=48))
    ref = read_chunk_frames(chunks, camera="c", rate_hz=3.0, width_px=48)
    assert len(t) == len(ref) >= 18
    np.testing.assert_allclose(t, [f.t for f in ref], rtol=0, atol=1e-9)
    assert jpeg == [f.jpeg for f in ref]
    # one unwrapped clock; each chunk's grid starts at its first frame, so a step at a join may be shorter
    assert np.all(np.diff(t) > 0) and np.all(np.diff(t) < 1 / 3 + 0.04) and t[-1] - t[0] > 149 / 25 - 1 / 3


def test_the_led_stage_writes_the_plain_readers_pictures(make_clip: Callable[..., tuple[Path, np.ndarray]],
                                                         tmp_path: Path) -> None:
    path, _ = make_clip("pictures", n_fields=200)
    job = CameraJob("c1", path, "auto", tmp_path, TrackParams(), PictureParams(rate_hz=2.0, width_px=160))
    res = track_camera(job)
    assert res.pictures == tmp_path / "pictures" / "c1.parquet"
    kept = read_pictures(res.pictures)
    ref = read_chunk_frames([path], camera="c1", rate_hz=2.0, width_px=160)
    assert kept.camera == "c1" and kept.options == PictureOptions(2.0, 160, 70)
    assert len(kept) == len(ref) == 8  # 100 frames at 25 frames/s: 4 s
    assert list(kept.t_s) == [f.t for f in ref] and list(kept.jpeg) == [f.jpeg for f in ref]


def test_no_pictures_at_rate_zero_and_the_grid_as_the_export_defines_it() -> None:
    got: list[float] = []
    sampler = PictureSampler(PictureOptions(rate_hz=0.0), lambda t, j: got.append(t))
    sampler.offer(0, 0.0, lambda w: pytest.fail("a frame converted at rate 0"))
    assert got == [] and sampler.n_kept == 0
    times = [0.04 * i for i in range(100)] + [4.0, 4.0 + 1e-12]
    grid = PictureGrid(3.0)
    assert [t for t in times if grid.keep(t)] == kept_presentation_times(times, 3.0)
    assert kept_presentation_times([0.0, 0.3, 0.5 - 1e-10, 0.6, 1.0], 2.0) == [0.0, 0.5 - 1e-10, 1.0]


def test_picture_parameters_are_checked_where_the_pipeline_gives_them() -> None:
    p = parse_params(VideoLedsParams, {"pictures": {"rate_hz": 5, "width_px": 320}}, prefix="params.video_leds")
    assert p.pictures == PictureParams(5.0, 320, 70)
    with pytest.raises(ManifestError, match=r"params\.video_leds\.pictures.*quality must be 1-100, got 0"):
        parse_params(VideoLedsParams, {"pictures": {"quality": 0}}, prefix="params.video_leds")
    with pytest.raises(ValueError, match="rate_hz must be a finite number >= 0, got -1"):
        PictureOptions(rate_hz=-1.0)


def test_the_one_pass_scaling_matches_opencvs_area_resize_of_the_full_frame() -> None:
    import av
    import cv2

    from trialproc.video.pictures import frame_bgr

    video = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial" / "video" / "cam1.avi"
    with av.open(str(video)) as c:
        for frame in islice(c.decode(video=0), 0, 60, 6):
            small = frame_bgr(frame, 480)
            full = frame.to_ndarray(format="bgr24")
            ref = cv2.resize(full, (480, 270), interpolation=cv2.INTER_AREA)
            d = np.abs(small.astype(int) - ref.astype(int))
            assert small.shape == (270, 480, 3) and d.mean() < 1.0 and d.max() <= 8
            assert np.array_equal(frame_bgr(frame, 640), full)  # never enlarged, never resampled at its own size
