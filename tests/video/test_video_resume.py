"""A corrupt stretch in the middle of a video costs only the frames it destroys (issue 17, item 2)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import FormatError
from trialproc.io.video import ffmpeg_exe, iter_fields
from trialproc.types import DamageCounter

SAMPLE_CAM2 = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial" / "video" / "cam2.avi"


def _damage_copy(src: Path, dst: Path, *, seed: int = 3) -> None:
    """Copy src to dst with 3 x 4 kB of random bytes at 40, 50 and 60 % of its length."""
    data = bytearray(src.read_bytes())
    rng = np.random.default_rng(seed)
    for frac in (0.4, 0.5, 0.6):
        o = int(len(data) * frac)
        data[o : o + 4096] = rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()
    dst.write_bytes(bytes(data))


def _ffmpeg_frames(path: Path) -> int:
    """How many frames the ffmpeg tool itself decodes from the file."""
    exe = ffmpeg_exe()
    assert exe is not None
    out = subprocess.run(
        [exe, "-v", "quiet", "-i", str(path), "-f", "null", "-", "-progress", "pipe:1"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout
    counts = re.findall(r"^frame=(\d+)$", out, flags=re.M)
    assert counts, out
    return int(counts[-1])


def _frames(path: Path, damage: DamageCounter | None = None) -> dict[float, np.ndarray]:
    """First field of every frame by its instant (rounded to 0.1 ms)."""
    out: dict[float, np.ndarray] = {}
    for f in iter_fields(path, damage=damage):
        if f.index % 2 == 0:
            out[round(f.t, 4)] = f.data.copy()
    return out


def test_mjpeg_resumes_after_three_corrupt_stretches(tmp_path: Path) -> None:
    bad = tmp_path / "cam2.avi"
    _damage_copy(SAMPLE_CAM2, bad)
    before = SAMPLE_CAM2.read_bytes()
    dmg = DamageCounter(str(bad))
    got = _frames(bad, dmg)
    ref = _frames(SAMPLE_CAM2)
    n_ffmpeg = _ffmpeg_frames(bad)
    assert SAMPLE_CAM2.read_bytes() == before  # inputs never modified
    assert n_ffmpeg >= 600  # ffmpeg decodes 625 of 629 frames of this copy
    assert len(got) >= 0.95 * n_ffmpeg
    d = dmg.freeze()
    assert d.count("truncated_tail") == 0
    assert d.count("dropped_frame") == 0
    # four frames destroyed: three chunk headers overwritten, one frame the decoder refuses
    assert d.count("corrupt_packets") == len(ref) - len(got) == 4
    assert d.kinds["corrupt_packets"].unit == "frame"
    assert d.kinds["corrupt_packets"].first_offset == 252  # the frame under the first stretch, at 40 %
    # the survivors keep their true instants: each is the original frame of that instant
    assert set(got) <= set(ref)
    differ = [t for t, img in got.items() if np.abs(img.astype(int) - ref[t]).mean() > 0.5]
    assert len(differ) <= 3  # at most one garbled-but-decodable frame per stretch
    assert max(got) == max(ref)


def test_h264_resumes_after_three_corrupt_stretches(make_clip, tmp_path: Path) -> None:
    # MPEG-TS as the camcorders write it (AVCHD .MTS); the decoder conceals damaged H.264 frames, the
    # demuxer loses the packet whose TS headers were overwritten
    src, _ = make_clip("resume", "tff", ".mts", n_fields=300)
    bad = tmp_path / "resume.mts"
    _damage_copy(src, bad)
    dmg = DamageCounter(str(bad))
    got = _frames(bad, dmg)
    ref = _frames(src)
    n_ffmpeg = _ffmpeg_frames(bad)
    assert 0.9 * len(ref) <= n_ffmpeg < len(ref)  # the damage costs ffmpeg itself a frame
    assert len(got) >= 0.95 * n_ffmpeg
    assert set(got) <= set(ref)  # survivors keep their own instants
    d = dmg.freeze()
    assert d.count("truncated_tail") == 0
    assert len(got) + d.count("corrupt_packets") + d.count("dropped_frame") == len(ref)


def test_corrupt_packet_is_an_error_when_strict(tmp_path: Path) -> None:
    bad = tmp_path / "cam2.avi"
    _damage_copy(SAMPLE_CAM2, bad)
    with pytest.raises(FormatError, match=r"corrupt packets at frame 252: packet at byte \d+ not decodable"):
        for _ in iter_fields(bad, strict=True):
            pass


def test_undamaged_copy_counts_no_damage(tmp_path: Path) -> None:
    good = tmp_path / "cam2.avi"
    shutil.copyfile(SAMPLE_CAM2, good)
    dmg = DamageCounter(str(good))
    got = _frames(good, dmg)
    assert len(got) == _ffmpeg_frames(good) == 629
    assert dmg.freeze().kinds == {}
