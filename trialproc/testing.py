"""Checks shared by the test suite (and by anyone writing a new reader)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .types import Stream

__all__ = ["check_stream_contract", "write_moving_bar_video", "SI_UNITS"]

#: units a Stream column may carry
SI_UNITS = frozenset({
    "s", "m", "m/s", "m/s^2", "rad", "rad/s", "rad/s^2", "1", "T", "Pa", "K", "px", "N", "N m", "kg",
    "degC", "a.u.", "count", "bool", "m^2", "kg m^2", "m^2/s^3", "m/s^1.5",
})


def check_stream_contract(stream: Stream) -> None:
    """Raise AssertionError unless ``stream`` meets the Stream contract of DESIGN.md."""
    if not isinstance(stream, Stream):
        raise AssertionError(f"not a Stream: {type(stream).__name__}")
    t = stream.t
    if t.dtype != np.float64:
        raise AssertionError("time is not float64")
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        raise AssertionError("time not strictly increasing")
    if set(stream.units) != set(stream.data.columns):
        raise AssertionError("units do not match columns")
    for name, unit in stream.units.items():
        if unit not in SI_UNITS:
            raise AssertionError(f"column {name!r} has non-SI unit {unit!r}")
        if stream.data[name].dtype != np.float64:
            raise AssertionError(f"column {name!r} is not float64")
    if not stream.frame or not stream.source:
        raise AssertionError("stream has no frame or source")


def write_moving_bar_video(path: str | Path, codec: str, options: dict[str, str], n: int = 90) -> Path:
    """A 160x96 video of ``n`` frames at 25 frames/s, a bar growing in colour (every frame differs), encoded
    with ``codec`` (a PyAV/FFmpeg encoder name, ``options`` its settings): a small video whose every frame is
    told apart, for checking which frames a reader gives."""
    import av

    path = Path(path)
    with av.open(str(path), "w") as c:
        s: Any = c.add_stream(codec, rate=25)
        s.width, s.height, s.pix_fmt = 160, 96, "yuvj420p" if codec == "mjpeg" else "yuv420p"
        s.options = options
        for i in range(n):
            img = np.zeros((96, 160, 3), np.uint8)
            img[:, : (3 * i) % 160 + 2] = 255
            img[(5 * i) % 96, :, 1] = 200
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    return path
