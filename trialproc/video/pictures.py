"""A camera's video at a few pictures per second, taken while the video is decoded for its LED.

The MCAP export shows each camera's video at :attr:`PictureOptions.rate_hz`
pictures per second, :attr:`PictureOptions.width_px` wide, as JPEG. Those
pictures are the first frame at or after each ``1 / rate_hz`` step of a fixed
grid that starts at the first frame (:class:`PictureGrid`; in a recording
split in chunks, at the first frame of each chunk, as the export's own reader
:func:`trialproc.export.video_frames.read_chunk_frames` takes them).

:class:`PictureSampler` is handed every decoded frame by the LED stage's
decoder (:func:`trialproc.io.video.iter_fields`, ``on_frame``): it decides
from the frame's time alone whether the frame is kept, and only a kept frame
is converted to colour and scaled in one pass (FFmpeg's swscale with area
averaging, :func:`frame_bgr`: about 1.5 ms for a 1920x1080 frame to 480 px,
where a full-size BGR conversion and OpenCV's ``INTER_AREA`` take 12 ms) and
JPEG-encoded (:func:`encode_jpeg`). The export's own readers take their
pictures through the same two functions, so for the same decoded frame the
bytes are the same.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["PictureOptions", "PictureGrid", "PictureSampler", "scaled_size", "frame_bgr", "image_bgr", "encode_jpeg",
           "EPS_S"]

#: slack of the picture grid, s: a frame this close before a step still counts as at it
EPS_S = 1e-9


@dataclass(frozen=True)
class PictureOptions:
    """Which pictures of a camera's video are kept, and how they are encoded."""

    #: pictures per second kept (0: none)
    rate_hz: float = 2.0
    #: width of the pictures, px (height in proportion; a narrower video is not enlarged)
    width_px: int = 480
    #: JPEG quality, 1-100
    quality: int = 70

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz >= 0):
            raise ValueError(f"rate_hz must be a finite number >= 0, got {self.rate_hz}")
        if self.width_px < 2:
            raise ValueError(f"width_px must be >= 2, got {self.width_px}")
        if not 1 <= self.quality <= 100:
            raise ValueError(f"quality must be 1-100, got {self.quality}")


class PictureGrid:
    """Keeps the first frame at or after each step of a grid of ``1 / rate_hz`` that starts at the first frame.

    Feed the frames' times in presentation order to :meth:`keep`. The grid is
    fixed, so the rate does not drift with the frame period; a frame whose
    time does not advance is never kept twice.
    """

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self._rate_hz = float(rate_hz)
        self._due = -math.inf

    def keep(self, t_s: float) -> bool:
        """Whether the frame at ``t_s`` (s) is kept; a kept frame moves the grid on."""
        if t_s < self._due - EPS_S:
            return False
        self._due = t_s if not math.isfinite(self._due) else self._due
        while self._due <= t_s + EPS_S:
            self._due += 1.0 / self._rate_hz
        return True


def scaled_size(width: int, height: int, width_px: int) -> tuple[int, int] | None:
    """The (width, height) of a picture ``width_px`` wide, height in proportion (at least 2); None: keep the size
    (the image is not wider than ``width_px``: never enlarged)."""
    if width <= width_px:
        return None
    return width_px, max(2, round(height * width_px / width))


def frame_bgr(frame: Any, width_px: int) -> NDArray[np.uint8]:
    """A decoded PyAV video frame in colour (BGR uint8, shape (height, width, 3)), scaled to ``width_px`` wide.

    One swscale pass converts and scales, averaging over each output pixel's
    area (``interpolation="AREA"``); see :func:`scaled_size` for the size.
    """
    size = scaled_size(int(frame.width), int(frame.height), width_px)
    if size is None:
        return np.asarray(frame.to_ndarray(format="bgr24"), dtype=np.uint8)
    small = frame.reformat(width=size[0], height=size[1], format="bgr24", interpolation="AREA")
    return np.asarray(small.to_ndarray(), dtype=np.uint8)


def image_bgr(bgr: NDArray[np.uint8], width_px: int) -> NDArray[np.uint8]:
    """A BGR image (OpenCV's decoder) scaled to ``width_px`` wide with OpenCV's ``INTER_AREA`` (:func:`scaled_size`)."""
    import cv2

    size = scaled_size(int(bgr.shape[1]), int(bgr.shape[0]), width_px)
    if size is None:
        return bgr
    return np.asarray(cv2.resize(bgr, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)


def encode_jpeg(bgr: NDArray[np.uint8], quality: int) -> bytes | None:
    """A BGR image as JPEG bytes of ``quality`` (1-100) through OpenCV; None if OpenCV cannot encode it."""
    import cv2

    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return buf.tobytes() if ok else None


class PictureSampler:
    """Takes the pictures of :class:`PictureOptions` from a video's frames as they are decoded.

    Pass :meth:`offer` as the decoder's ``on_frame`` callback; every kept
    picture goes to ``sink(t_s, jpeg)`` at once (the sampler holds none).

    Parameters
    ----------
    options : PictureOptions
        Rate, width and quality; a rate of 0 keeps nothing.
    sink : callable (t_s, jpeg) -> None
        Receives each kept picture: its camera time, s, and its JPEG bytes.
    """

    def __init__(self, options: PictureOptions, sink: Callable[[float, bytes], None]) -> None:
        self.options = options
        self._sink = sink
        self._chunk: int | None = None
        self._grid: PictureGrid | None = None
        #: pictures handed to the sink
        self.n_kept = 0

    def offer(self, chunk: int, t_s: float, bgr: Callable[[int], NDArray[np.uint8]]) -> None:
        """One decoded frame: its chunk's index, its camera time (s) and ``bgr(width_px)``, the frame in colour
        scaled to at most that width (:func:`frame_bgr`; called only for a kept frame).

        A new chunk starts a new grid (module docstring); a frame without a
        finite time is not kept.
        """
        if self.options.rate_hz <= 0 or not math.isfinite(t_s):
            return
        if chunk != self._chunk or self._grid is None:
            self._chunk, self._grid = chunk, PictureGrid(self.options.rate_hz)
        if not self._grid.keep(t_s):
            return
        jpeg = encode_jpeg(bgr(self.options.width_px), self.options.quality)
        if jpeg is not None:
            self._sink(t_s, jpeg)
            self.n_kept += 1
