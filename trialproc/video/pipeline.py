"""One camera's video to its LED track: the field order decided, the LED tracked, the order settled.

:func:`track_camera_fields` is what the pipeline's ``video_leds`` stage runs
for each camera (one task each), and what the tests call: the fields come
from :func:`trialproc.io.video.iter_fields`, the result goes to
:func:`trialproc.io.streams.write_stream` through
:meth:`~trialproc.video.led.LedTrack.to_stream`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from itertools import chain, islice

import numpy as np
from numpy.typing import NDArray

from .._check import check_option
from ..errors import ParameterError
from ..progress import ProgressFn
from ..types import Damage
from .fields import Field
from .led import LedTrack, LedTrackOptions, track_leds
from .order import FieldOrder, decide_field_order, fields_in_order, order_from_pictures, swap_field_order

__all__ = ["CameraLeds", "track_camera_fields"]


@dataclass(frozen=True)
class CameraLeds:
    """The LED measured through one camera's video.

    Parameters
    ----------
    track : LedTrack
        Per field, in the decided field order, with the image size when it was given.
    damage : Damage
        What tracking found (``no_led`` dropouts, ``field_order_reversed``).
    field_order : FieldOrder
        The field order of the video and what decided it.
    """

    track: LedTrack
    damage: Damage
    field_order: FieldOrder

    def __post_init__(self) -> None:
        if len(self.track) and int(self.track.parity[0]) != self.field_order.first_parity:
            raise ParameterError("track", f"must start with a field of parity {self.field_order.first_parity} "
                                          f"({self.field_order.order}), got {int(self.track.parity[0])}")


def track_camera_fields(
    fields: Iterable[Field],
    *,
    field_order: str = "auto",
    container_order: str = "unknown",
    options: LedTrackOptions | None = None,
    image_size: tuple[int, int] | None = None,
    detect_frames: int = 12,
    diagnostic: Callable[[str, NDArray[np.uint8]], None] | None = None,
    progress: ProgressFn | None = None,
    total_fields: int = 0,
    source: str = "",
) -> CameraLeds:
    """Track the LED through a camera's fields in their true order.

    The order the fields are tracked in is decided first (the manifest, else
    the file's flags, else the first ``detect_frames`` frames), and settled
    after tracking by the LED's own path
    (:func:`~trialproc.video.order.decide_field_order`); a correction only
    re-stamps the fields (:func:`~trialproc.video.order.swap_field_order`).

    Parameters
    ----------
    fields : iterable of Field
        The video's fields, two per frame, in the file's order
        (:func:`trialproc.io.video.iter_fields`); re-stamped here when the
        decided order is the other one.
    field_order : {"auto", "tff", "bff"}
        The manifest's ``cameras.<id>.field_order``.
    container_order : str
        The file's interlace flags (:attr:`trialproc.io.video.VideoInfo.field_order`).
    options : LedTrackOptions, optional
        Tracking options (defaults when omitted).
    image_size : (width, height), optional
        The camera's full image size, px, recorded in the track.
    detect_frames : int
        Frames looked at to tell the order from the pictures.
    diagnostic, progress, total_fields, source
        As in :func:`~trialproc.video.led.track_leds`.

    Returns
    -------
    CameraLeds

    Raises
    ------
    ParameterError
        A bad ``field_order``, ``image_size`` or ``detect_frames``; first fields
        that do not come two per frame.
    """
    o = options if options is not None else LedTrackOptions()
    check_option("field_order", field_order, ("auto", "tff", "bff"))  # before any decoding
    if detect_frames < 2:
        raise ParameterError("detect_frames", f"must be >= 2 (motion needs two frames), got {detect_frames}")
    if image_size is not None and (len(image_size) != 2 or min(image_size) < 1):
        raise ParameterError("image_size", f"must be (width, height), both >= 1 px, got {image_size}")
    it = iter(fields)
    head: list[Field] = []
    if field_order == "auto" and container_order not in ("tff", "bff"):
        head = [replace(f, data=f.data.copy()) for f in islice(it, 2 * detect_frames)]
    pictures = order_from_pictures(head) if head else None
    read = decide_field_order(field_order, container=container_order, pictures=pictures)
    track, damage = track_leds(
        fields_in_order(chain(head, it), read.order), threshold=o.threshold, search_radius_px=o.search_radius_px,
        exposure_s=o.exposure_s, min_off_fields=o.min_off_fields, half_window_px=o.half_window_px,
        max_area=o.max_area, max_elongation=o.max_elongation, saturation=o.saturation, coarse_step=o.coarse_step,
        diagnostic=diagnostic, progress=progress, total_fields=total_fields, source=source,
    )
    final = decide_field_order(field_order, container=container_order, pictures=pictures, led=track)
    if final.order != read.order:
        track = swap_field_order(track, min_off_fields=o.min_off_fields)
    if image_size is not None:
        track = replace(track, width=int(image_size[0]), height=int(image_size[1]))
    return CameraLeds(track, damage, final)
