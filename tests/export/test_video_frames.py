"""The MCAP's camera pictures decoded from only the frames they need: the same pictures as decoding every frame."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from trialproc.export import video_frames as vf
from trialproc.io.mcap_out import read_video_frames as read_every_frame
from trialproc.testing import write_moving_bar_video

SAMPLE_VIDEO = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial" / "video" / "cam1.avi"
RATES = (0.5, 2.0, 3.0, 7.0, 30.0)


def _decoded(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Counts of the fast path's outcomes: 'skipped' packets left undecoded, 'fallbacks' to the plain reader."""
    seen = {"skipped": 0, "fallbacks": 0}
    decode_kept, groups = vf._decode_kept, vf.groups_to_decode

    def counting_groups(packets: vf.VideoPackets, kept: set[int]) -> list[bool]:
        out = groups(packets, kept)
        seen["skipped"] += out.count(False)
        return out

    def counting_kept(*a: object) -> object:
        got = decode_kept(*a)  # type: ignore[arg-type]
        seen["fallbacks"] += got is None
        return got

    monkeypatch.setattr(vf, "groups_to_decode", counting_groups)
    monkeypatch.setattr(vf, "_decode_kept", counting_kept)
    return seen


@pytest.mark.video
def test_sample_camera_pictures_equal_those_of_every_frame_decoded(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _decoded(monkeypatch)
    for rate in RATES:
        plain = read_every_frame(SAMPLE_VIDEO, camera="cam1", rate_hz=rate, width_px=320, to_trial=(0.25, 1.00002))
        fast = vf.read_video_frames(SAMPLE_VIDEO, camera="cam1", rate_hz=rate, width_px=320, to_trial=(0.25, 1.00002))
        assert fast == plain and len(plain) > 0
    assert seen["fallbacks"] == 0 and seen["skipped"] > 0  # Motion-JPEG: the frames between the pictures undecoded


@pytest.mark.video
@pytest.mark.parametrize(("name", "codec", "options"), [
    ("closed.mkv", "libx264", {"x264-params": "keyint=15:min-keyint=15:bframes=2:scenecut=0"}),
    ("open.mp4", "libx264", {"x264-params": "keyint=12:min-keyint=12:bframes=3:open-gop=1:scenecut=0"}),
    # MPEG-4 part 2 with B-frames: the frames shown before a keyframe refer to the group before it
    ("mpeg4.avi", "mpeg4", {"g": "10", "bf": "2"}),
])
def test_inter_coded_pictures_equal_those_of_every_frame_decoded(tmp_path: Path, name: str, codec: str,
                                                                 options: dict[str, str]) -> None:
    video = write_moving_bar_video(tmp_path / name, codec, options)
    packets = vf._packets(video)
    assert packets is not None and sum(packets.key) > 2
    for rate in RATES:
        plain = read_every_frame(video, camera="c", rate_hz=rate, width_px=80)
        assert vf.read_video_frames(video, camera="c", rate_hz=rate, width_px=80) == plain


def test_kept_times_follow_a_fixed_grid_from_the_first_frame() -> None:
    # 25 fps from 0.1 s, 2 pictures a second: the first frame at or after 0.1, 0.6, 1.1, 1.6 s
    times = [0.1 + k / 25 for k in range(40)]
    assert vf.kept_presentation_times(times, 2.0) == pytest.approx([0.1, 0.62, 1.1, 1.62])
    # a frame missing: the next one is kept, and the grid does not move with it
    gappy = [t for t in times if abs(t - 0.62) > 1e-9]
    assert vf.kept_presentation_times(gappy, 2.0) == pytest.approx([0.1, 0.66, 1.1, 1.62])


def test_groups_decoded_hold_the_kept_frames_and_the_group_a_leading_frame_refers_to() -> None:
    # decode order: I0 P3 B1 B2 | I6 B4 B5 P9 B7 B8 (B4, B5 are shown before their keyframe I6)
    pk = vf.VideoPackets((0, 3, 1, 2, 6, 4, 5, 9, 7, 8), (True, False, False, False, True, False, False, False,
                                                         False, False), vf.Fraction(1, 25))
    assert vf.groups_to_decode(pk, {8}) == [False] * 4 + [True] * 6
    assert vf.groups_to_decode(pk, {5}) == [True] * 10
    assert vf.groups_to_decode(pk, {2}) == [True] * 4 + [False] * 6


def _damaged_copy(tmp_path: Path, seed: int) -> Path:
    """The sample camera with three stretches of 2000 random bytes (at 30, 50 and 70 % of the file)."""
    video = tmp_path / f"cam1-{seed}.avi"
    shutil.copy(SAMPLE_VIDEO, video)
    data = bytearray(video.read_bytes())
    rng = np.random.default_rng(seed)
    for share in (0.3, 0.5, 0.7):
        at = int(len(data) * share)
        data[at:at + 2000] = rng.integers(0, 256, 2000, dtype=np.uint8).tobytes()
    video.write_bytes(data)
    return video


@pytest.mark.video
def test_damaged_video_gives_the_pictures_of_every_frame_decoded(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """A damaged Motion-JPEG frame is concealed from the decoder's last picture: the fast path must notice."""
    video = _damaged_copy(tmp_path, 1)
    seen = _decoded(monkeypatch)
    for rate in (2.0, 7.0):
        plain = read_every_frame(video, camera="cam1", rate_hz=rate, width_px=320)
        assert vf.read_video_frames(video, camera="cam1", rate_hz=rate, width_px=320) == plain
    assert seen["fallbacks"] > 0


@pytest.mark.video
def test_a_refused_packet_between_the_pictures_does_not_stop_them(tmp_path: Path) -> None:
    """This damage makes the decoder refuse a packet that no picture needs: decoding every frame stops there
    (InvalidDataError); the pictures here are read on, one per step of the same grid, and those before the first
    damaged stretch are the intact video's."""
    import av

    def refused(seed: int) -> Path | None:
        video = _damaged_copy(tmp_path, seed)
        try:
            read_every_frame(video, camera="cam1", rate_hz=2.0, width_px=320)
        except av.error.InvalidDataError:
            return video
        return None

    # the first of the seeded damages that the decoder refuses outright (which one depends on the sample's bytes)
    video = next((v for v in map(refused, range(40)) if v is not None), None)
    assert video is not None, "no seeded damage of the sample video makes the decoder refuse a packet"
    intact = read_every_frame(SAMPLE_VIDEO, camera="cam1", rate_hz=2.0, width_px=320)
    got = vf.read_video_frames(video, camera="cam1", rate_hz=2.0, width_px=320)
    assert [f.t for f in got] == [f.t for f in intact]
    before = [k for k, f in enumerate(intact) if f.t < 0.3 * intact[-1].t]
    assert len(before) > 5 and all(got[k] == intact[k] for k in before)
