"""A camera's video at a few pictures per second for the MCAP, decoding only the frames it keeps.

:func:`mcap_pictures` is what the ``export_mcap`` stage calls per camera: it
takes the pictures the ``video_leds`` stage kept while it decoded the video
(:mod:`trialproc.video.pictures`), and decodes the video again here only when
other pictures are asked for or there are none to take.

:func:`read_video_frames` gives the same pictures as
:func:`trialproc.io.mcap_out.read_video_frames` (the first frame at or after each
``1/rate_hz`` step of the video's time, scaled and JPEG-encoded alike), but it
decodes only what those pictures need. The video's packets are read first
without decoding (their presentation times say which frames the pictures are);
then only the groups of pictures (a keyframe and the packets up to the next
one, in decode order) that hold a kept frame are decoded, each from its
keyframe. A kept frame shown before its group's keyframe (a leading picture of
an open group, which refers to the group before) has that earlier group decoded
too. For Motion-JPEG every frame is a keyframe and one frame in
``fps / rate_hz`` is decoded; for H.264 one group in a few.

Whenever the packets alone cannot settle the choice (a packet without a
presentation time), or a kept frame does not come out of the decoder as
expected, or the decoder reports an error on the way (a damaged packet is
concealed from whatever picture the decoder held last, which differs when
frames are skipped; a restart at an open group's keyframe may report one too),
the whole video is decoded the plain way instead, so the pictures are always
those of the plain reader. One difference remains: a packet the decoder refuses
outright (``InvalidDataError``) stops the plain reader, while here it costs
nothing when no picture needs it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..io.mcap_out import ImageFrame
from ..io.pictures import CameraPictures
from ..video.pictures import PictureGrid, encode_jpeg, frame_bgr

__all__ = ["mcap_pictures", "read_video_frames", "read_chunk_frames", "kept_presentation_times", "groups_to_decode",
           "VideoPackets"]

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class VideoPackets:
    """What the packets of a video stream say without decoding, in decode order.

    ``pts`` are presentation times in ``time_base`` units, ``key`` whether a
    packet is a keyframe.
    """

    pts: tuple[int, ...]
    key: tuple[bool, ...]
    time_base: Fraction


def kept_presentation_times(times_s: list[float], rate_hz: float) -> list[float]:
    """The frames a picture stream at ``rate_hz`` keeps: the first at or after each step of a fixed grid.

    Parameters
    ----------
    times_s : list of float
        The frames' presentation times, s, in presentation (increasing) order.
    rate_hz : float
        Pictures per second; the grid starts at the first frame.

    Returns
    -------
    list of float
        The kept frames' times, in order.
    """
    grid = PictureGrid(rate_hz)
    return [t for t in times_s if grid.keep(t)]


def groups_to_decode(packets: VideoPackets, kept_pts: set[int]) -> list[bool]:
    """Per packet (decode order): whether it is decoded, so that every frame of ``kept_pts`` comes out.

    A group is a keyframe and the packets after it up to the next keyframe
    (packets before the first keyframe form a group of their own). A group
    is decoded when it holds a kept frame, and so is the group before it when
    that kept frame is shown before the group's keyframe (open groups' leading
    pictures refer to the previous group).
    """
    group: list[int] = []
    g = 0
    for i, k in enumerate(packets.key):
        if k and i > 0:
            g += 1
        group.append(g)
    n_groups = g + 1
    key_pts: list[int | None] = [None] * n_groups
    for i, k in enumerate(packets.key):
        if k and key_pts[group[i]] is None:
            key_pts[group[i]] = packets.pts[i]
    need = [False] * n_groups
    for i, p in enumerate(packets.pts):
        if p in kept_pts:
            gi = group[i]
            need[gi] = True
            kp = key_pts[gi]
            if gi > 0 and (kp is None or p < kp):
                need[gi - 1] = True
    return [need[group[i]] for i in range(len(packets.pts))]


def _packets(path: Path) -> VideoPackets | None:
    """The video stream's packets (None when one has no presentation time or the stream has no time base)."""
    import av

    with av.open(str(path)) as container:
        vs = container.streams.video[0]
        if not vs.time_base:
            return None
        pts: list[int] = []
        key: list[bool] = []
        for pkt in container.demux(vs):
            if pkt.size == 0:  # the demuxer's end-of-stream packet, or a frame the container marks dropped
                continue
            if pkt.pts is None:
                return None
            pts.append(int(pkt.pts))
            key.append(bool(pkt.is_keyframe))
        return VideoPackets(tuple(pts), tuple(key), Fraction(vs.time_base))


def _picture(frame: Any, camera: str, t_trial: float, width_px: int, quality: int) -> ImageFrame | None:
    jpeg = encode_jpeg(frame_bgr(frame, width_px), quality)
    return ImageFrame(camera, t_trial, jpeg) if jpeg is not None else None


def read_video_frames(path: str | Path, *, camera: str, rate_hz: float, width_px: int,
                      to_trial: tuple[float, float] = (0.0, 1.0), quality: int = 70) -> list[ImageFrame]:
    """Frames of a camera's video at about ``rate_hz``, scaled to ``width_px`` wide, as JPEG on the trial clock.

    The same pictures as :func:`trialproc.io.mcap_out.read_video_frames` (same
    parameters), decoding only the groups of pictures that hold them (module
    docstring).
    """
    from ..io.mcap_out import read_video_frames as read_every_frame

    path = Path(path)
    packets = _packets(path)
    if packets is None or not packets.pts:
        return read_every_frame(path, camera=camera, rate_hz=rate_hz, width_px=width_px, to_trial=to_trial,
                                quality=quality)
    tb = packets.time_base
    order = sorted(set(packets.pts))
    times = [float(p * tb) for p in order]
    kept_t = set(kept_presentation_times(times, rate_hz))
    kept = {p for p, t in zip(order, times, strict=True) if t in kept_t}
    frames = _decode_kept(path, packets, kept)
    if frames is None:  # a kept frame did not come out as its packet said: the plain way settles it
        return read_every_frame(path, camera=camera, rate_hz=rate_hz, width_px=width_px, to_trial=to_trial,
                                quality=quality)
    offset, rate = to_trial
    out: list[ImageFrame] = []
    for p in sorted(kept):
        pic = _picture(frames[p], camera, offset + rate * float(p * tb), width_px, quality)
        if pic is not None:
            out.append(pic)
    return out


def _decode_kept(path: Path, packets: VideoPackets, kept: set[int]) -> dict[int, Any] | None:
    """The decoded frames of ``kept`` by presentation time, or None if one is missing or repeated, or the decoder
    reported an error on the way (a damaged packet is concealed from whatever the decoder last held, which differs
    when frames are skipped)."""
    import av
    import av.logging

    level, skip = av.logging.get_level(), av.logging.get_skip_repeated()
    av.logging.set_level(av.logging.ERROR)
    av.logging.set_skip_repeated(False)  # an error the same as the last one logged elsewhere counts too
    try:
        with av.logging.Capture() as logs:
            got = _decode_groups(path, packets, kept)
    finally:
        av.logging.set_level(level)
        av.logging.set_skip_repeated(skip)
    return None if logs else got


def _decode_groups(path: Path, packets: VideoPackets, kept: set[int]) -> dict[int, Any] | None:
    import av

    decode = groups_to_decode(packets, kept)
    got: dict[int, Any] = {}
    seen: set[int] = set()

    def take(frames: Any) -> bool:
        for f in frames:
            if f.pts is None:
                return False
            p = int(f.pts)
            if p in kept:
                if p in seen:
                    return False
                seen.add(p)
                got[p] = f
        return True

    with av.open(str(path)) as container:
        vs = container.streams.video[0]
        ctx = vs.codec_context
        i = 0
        skipped = False
        for pkt in container.demux(vs):
            if pkt.size == 0:
                continue
            if i >= len(decode):
                return None  # more packets than the first reading found
            if decode[i]:
                if skipped:  # a new start at a keyframe: nothing of the skipped packets may linger
                    take(ctx.decode(None))
                    ctx.flush_buffers()
                    skipped = False
                try:
                    if not take(ctx.decode(pkt)):
                        return None
                except av.error.InvalidDataError:
                    return None
            else:
                skipped = True
            i += 1
        if not take(ctx.decode(None)):
            return None
    return got if seen == kept else None


def read_chunk_frames(paths: list[Path] | tuple[Path, ...], *, camera: str, rate_hz: float, width_px: int,
                      to_trial: tuple[float, float] = (0.0, 1.0), quality: int = 70) -> list[ImageFrame]:
    """The pictures of a camera recorded in chunks, each chunk's as :func:`read_video_frames`, on the joined clock.

    The chunks' timestamps continue one another, as the video stage joins them
    (:mod:`trialproc.io.video`): an MPEG-TS timestamp that wrapped between two
    chunks (33 bits of 90 kHz, :data:`~trialproc.io.video.PTS_WRAP_S`) is
    unwrapped the same way before ``to_trial`` maps it. One path is one video.
    """
    from ..io.video import PTS_WRAP_S

    offset, rate = to_trial
    shift, prev_end = 0.0, None
    out: list[ImageFrame] = []
    for q in map(Path, paths):
        raw = read_video_frames(q, camera=camera, rate_hz=rate_hz, width_px=width_px, quality=quality)
        if not raw:
            continue
        if prev_end is not None and q.suffix.lower() in (".mts", ".m2ts", ".ts"):
            while raw[0].t + shift - prev_end < -0.5 * PTS_WRAP_S:
                shift += PTS_WRAP_S
        out += [ImageFrame(f.camera, offset + rate * (f.t + shift), f.jpeg) for f in raw]
        prev_end = raw[-1].t + shift
    return out


def mcap_pictures(kept: CameraPictures | None, why: str, files: list[Path] | tuple[Path, ...], *, camera: str,
                  rate_hz: float | None, width_px: int | None, to_trial: tuple[float, float]) -> list[ImageFrame]:
    """A camera's MCAP pictures on the trial clock: those the LED stage kept when they are the ones asked for, else
    decoded again from its video.

    Parameters
    ----------
    kept : CameraPictures or None
        The camera's pictures file (:func:`trialproc.io.pictures.read_pictures`), None when there is none to use.
    why : str
        Why ``kept`` is None (for the log).
    files : sequence of Path
        The camera's video (its chunks in order), decoded when ``kept`` will not do.
    camera : str
        The camera's id.
    rate_hz, width_px : float or None, int or None
        The pictures asked for; None: those of ``kept`` (the defaults of
        :class:`trialproc.video.pictures.PictureOptions` without it). A rate of 0: no pictures.
    to_trial : (offset_s, rate)
        The camera's clock map: trial time = offset + rate x camera time.

    Returns
    -------
    list of ImageFrame
        In time order. Decoding again is logged: at INFO when other pictures
        were asked for than were kept, at WARNING when ``kept`` is None.
    """
    from ..video.pictures import PictureOptions

    base = kept.options if kept is not None else PictureOptions()
    rate = base.rate_hz if rate_hz is None else rate_hz
    width = base.width_px if width_px is None else width_px
    if rate <= 0:
        return []
    offset, scale = to_trial
    if kept is not None and (kept.options.rate_hz, kept.options.width_px) == (rate, width):
        return [ImageFrame(camera, offset + scale * t, j) for t, j in zip(kept.t_s, kept.jpeg, strict=True)]
    if kept is not None:
        log.info("%s: decoding the video again for the MCAP's pictures: %g pictures/s %d px wide asked, the "
                 "video_leds stage kept %g/s %d px wide ([params.video_leds.pictures])", camera, rate, width,
                 kept.options.rate_hz, kept.options.width_px)
    else:
        log.warning("%s: decoding the video again for the MCAP's pictures: %s", camera, why)
    return read_chunk_frames(files, camera=camera, rate_hz=rate, width_px=width, to_trial=to_trial,
                             quality=base.quality)
