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
is converted to colour, scaled (OpenCV ``INTER_AREA``) and JPEG-encoded
(:func:`encode_picture`, the same steps as the export's reader, so the two
give the same bytes for the same decoded frame).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["PictureOptions", "PictureGrid", "PictureSampler", "encode_picture", "EPS_S"]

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


def encode_picture(bgr: NDArray[np.uint8], *, width_px: int, quality: int) -> bytes | None:
    """A BGR image scaled to ``width_px`` wide (``INTER_AREA``, never enlarged) as JPEG bytes (None if OpenCV fails).

    Parameters
    ----------
    bgr : ndarray of uint8, shape (height, width, 3)
        The decoded frame in colour.
    width_px : int
        Width of the picture, px; the height follows in proportion (at least 2).
    quality : int
        JPEG quality, 1-100.
    """
    import cv2

    img: Any = bgr
    h, w = img.shape[:2]
    if w > width_px:
        img = cv2.resize(img, (width_px, max(2, round(h * width_px / w))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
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

    def offer(self, chunk: int, t_s: float, bgr: Callable[[], NDArray[np.uint8]]) -> None:
        """One decoded frame: its chunk's index, its camera time (s) and how to get it in colour (called if kept).

        A new chunk starts a new grid (module docstring); a frame without a
        finite time is not kept.
        """
        if self.options.rate_hz <= 0 or not math.isfinite(t_s):
            return
        if chunk != self._chunk or self._grid is None:
            self._chunk, self._grid = chunk, PictureGrid(self.options.rate_hz)
        if not self._grid.keep(t_s):
            return
        jpeg = encode_picture(bgr(), width_px=self.options.width_px, quality=self.options.quality)
        if jpeg is not None:
            self._sink(t_s, jpeg)
            self.n_kept += 1
