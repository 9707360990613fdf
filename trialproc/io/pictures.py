"""A camera's pictures file: the JPEG pictures the LED stage kept, with their camera times.

``out/pictures/<camera>.parquet`` is a Parquet table of two columns, ``t_s``
(float64, the camera's joined device time of each picture, s: the clock of
the ``led_<camera>_device`` stream) and ``jpeg`` (binary), in time order. Its
key-value metadata ``trialproc.pictures`` holds, as JSON, the camera and the
options the pictures were taken with (``rate_hz``, ``width_px``, ``quality``)
so a reader can tell whether they are the pictures it wants. Pages carry
CRC checksums, verified on reading: a damaged file is a :class:`FormatError`,
never wrong pictures.

The file is written as the video is decoded (:func:`picture_writer`, a few
dozen pictures per row group, never the whole video in memory) and appears
whole or not at all (:func:`trialproc.io.atomic.atomic_path`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import FormatError, MissingInputError
from ..video.pictures import PictureOptions
from .atomic import atomic_path

__all__ = ["CameraPictures", "picture_writer", "read_pictures", "METADATA_KEY"]

#: the key of the Parquet metadata that describes the pictures
METADATA_KEY = b"trialproc.pictures"
#: pictures per row group
_GROUP = 64
_HINT = "run the video_leds stage again ('trialproc process TRIAL --from video_leds')"


@dataclass(frozen=True)
class CameraPictures:
    """The pictures of one camera: ``t_s[i]`` (camera time, s) and ``jpeg[i]``, taken with ``options``."""

    camera: str
    options: PictureOptions
    t_s: tuple[float, ...]
    jpeg: tuple[bytes, ...]

    def __post_init__(self) -> None:
        if len(self.t_s) != len(self.jpeg):
            raise ValueError(f"{len(self.t_s)} times for {len(self.jpeg)} pictures")

    def __len__(self) -> int:
        return len(self.t_s)


def _schema(camera: str, options: PictureOptions) -> Any:
    import pyarrow as pa

    meta = {"camera": camera, "rate_hz": options.rate_hz, "width_px": options.width_px, "quality": options.quality}
    return pa.schema([("t_s", pa.float64()), ("jpeg", pa.binary())],
                     metadata={METADATA_KEY: json.dumps(meta, sort_keys=True).encode()})


@contextmanager
def picture_writer(path: str | Path, *, camera: str, options: PictureOptions
                   ) -> Iterator[Callable[[float, bytes], None]]:
    """Yield ``add(t_s, jpeg)``; the pictures added go to ``path``, which appears when the block ends without error.

    Parameters
    ----------
    path : path-like
        The target, ``out/pictures/<camera>.parquet``.
    camera : str
        The camera's id (recorded in the file).
    options : PictureOptions
        What the pictures were taken with (recorded in the file).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema(camera, options)
    with atomic_path(path, suffix=".parquet") as tmp:
        times: list[float] = []
        jpegs: list[bytes] = []
        with pq.ParquetWriter(str(tmp), schema, compression="none", write_page_checksum=True) as writer:

            def flush() -> None:
                if times:
                    writer.write_table(pa.table({"t_s": times, "jpeg": jpegs}, schema=schema))
                    times.clear()
                    jpegs.clear()

            def add(t_s: float, jpeg: bytes) -> None:
                times.append(float(t_s))
                jpegs.append(bytes(jpeg))
                if len(times) >= _GROUP:
                    flush()

            yield add
            flush()


def read_pictures(path: str | Path) -> CameraPictures:
    """The pictures of a pictures file (module docstring).

    Raises
    ------
    MissingInputError
        There is no such file.
    FormatError
        The file is not a whole pictures file (truncated, a checksum that does
        not match, no ``trialproc.pictures`` metadata, times out of order);
        the message names the file and says to run the LED stage again.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    try:
        table = pq.read_table(str(p), page_checksum_verification=True)
    except (pa.ArrowException, OSError) as err:
        raise FormatError(p, None, f"not a readable pictures file ({err})", _HINT) from err
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    try:
        meta: Any = json.loads(raw) if raw is not None else None
        options = PictureOptions(float(meta["rate_hz"]), int(meta["width_px"]), int(meta["quality"]))
        camera = str(meta["camera"])
        t_s = tuple(float(t) for t in table.column("t_s").to_pylist())
        jpeg = tuple(bytes(b) for b in table.column("jpeg").to_pylist())
    except (TypeError, KeyError, ValueError, json.JSONDecodeError) as err:
        raise FormatError(p, None, f"no valid {METADATA_KEY.decode()} metadata or columns ({err})", _HINT) from err
    if any(not b > a for a, b in zip(t_s, t_s[1:], strict=False)):
        raise FormatError(p, None, "picture times do not increase", _HINT)
    return CameraPictures(camera, options, t_s, jpeg)
