"""Grey pictures from calibration media: image files and the frames of videos."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import FormatError, InputError, MissingInputError
from .prefetch import prefetched

__all__ = ["iter_media_frames", "VIDEO_EXTENSIONS", "IMAGE_EXTENSIONS"]

#: file endings read as videos
VIDEO_EXTENSIONS = frozenset({".avi", ".mp4", ".mts", ".m2ts", ".mov", ".mkv", ".ts"})
#: file endings a folder's still images may have
IMAGE_EXTENSIONS = frozenset({".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".pgm"})


def iter_media_frames(paths: Sequence[str | Path], *, every: int = 1, key: str = "MEDIA") -> Iterator[
        tuple[str, NDArray[np.uint8]]]:
    """Yield ``(label, grey image)`` for every image file and every ``every``-th frame of every video.

    A folder stands for the images and videos in it (sorted by name). Video
    frames are decoded with PyAV as stored luma (no colour conversion).
    """
    import cv2

    expanded: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.suffix.lower() in VIDEO_EXTENSIONS | IMAGE_EXTENSIONS)
            if not found:
                raise InputError(f"{key}: the folder {str(p)!r} holds no image or video (endings "
                                 f"{', '.join(sorted(IMAGE_EXTENSIONS | VIDEO_EXTENSIONS))})")
            expanded.extend(found)
        else:
            expanded.append(p)
    for p in expanded:
        if not p.exists():
            raise MissingInputError(p, key)
        if p.suffix.lower() in VIDEO_EXTENSIONS:
            # the next frames decode in a thread while the caller searches this one (both leave the GIL)
            yield from prefetched(_video_frames(p, every))
        else:
            img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise FormatError(p, None, "not an image OpenCV can read", "give JPEG/PNG/TIFF images or a video")
            yield p.name, np.asarray(img, dtype=np.uint8)


def _video_frames(p: Path, every: int) -> Iterator[tuple[str, NDArray[np.uint8]]]:
    import av

    try:
        with av.open(str(p)) as container:
            stream = container.streams.video[0]
            for i, frame in enumerate(container.decode(stream)):
                if i % max(every, 1) == 0:
                    yield f"{p.name}#{i}", np.asarray(frame.to_ndarray(format="gray"))
    except av.error.FFmpegError as err:
        raise FormatError(p, None, f"cannot decode the video ({err})", "re-encode it with ffmpeg") from err
