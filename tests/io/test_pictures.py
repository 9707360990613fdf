"""A camera's pictures file: written whole or not at all, read back as written, refused when damaged."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from trialproc.errors import FormatError, MissingInputError
from trialproc.io.pictures import picture_writer, read_pictures
from trialproc.video.pictures import PictureOptions

OPTIONS = PictureOptions(rate_hz=2.0, width_px=480, quality=70)


def _jpeg(i: int) -> bytes:
    return b"\xff\xd8" + bytes([i % 251]) * (300 + i) + b"\xff\xd9"


def _write(path: Path, n: int = 150) -> Path:
    with picture_writer(path, camera="cam1", options=OPTIONS) as add:
        for i in range(n):
            add(95400.0 + 0.5 * i, _jpeg(i))
    return path


def test_pictures_read_back_as_written(tmp_path: Path) -> None:
    got = read_pictures(_write(tmp_path / "pictures" / "cam1.parquet"))  # 150: more than one row group
    assert got.camera == "cam1" and got.options == OPTIONS and len(got) == 150
    assert got.t_s == tuple(95400.0 + 0.5 * i for i in range(150))
    assert got.jpeg == tuple(_jpeg(i) for i in range(150))
    assert read_pictures(_write(tmp_path / "none.parquet", 0)).t_s == ()


def test_an_interrupted_write_leaves_no_file(tmp_path: Path) -> None:
    target = tmp_path / "cam1.parquet"
    with pytest.raises(RuntimeError, match="decoder stopped"), picture_writer(target, camera="cam1",
                                                                             options=OPTIONS) as add:
        add(0.0, _jpeg(0))
        raise RuntimeError("decoder stopped")
    assert list(tmp_path.iterdir()) == []


def test_a_truncated_file_is_refused_with_its_name(tmp_path: Path) -> None:
    path = _write(tmp_path / "cam1.parquet")
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(FormatError, match=r"cam1\.parquet.*not a readable pictures file.*--from video_leds"):
        read_pictures(path)


def test_a_flipped_byte_in_a_picture_is_caught_by_its_page_checksum(tmp_path: Path) -> None:
    path = _write(tmp_path / "cam1.parquet")
    data = bytearray(path.read_bytes())
    at = data.index(_jpeg(100))
    data[at + 50] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError, match="not a readable pictures file"):
        read_pictures(path)


def test_a_file_that_is_not_a_pictures_file_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "led.parquet"
    pq.write_table(pa.table({"t_s": [0.0, 1.0], "jpeg": [b"a", b"b"]}), other)
    with pytest.raises(FormatError, match="no valid trialproc.pictures metadata or columns"):
        read_pictures(other)
    with pytest.raises(MissingInputError, match="no such file"):
        read_pictures(tmp_path / "gone.parquet")
