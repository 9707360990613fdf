"""The ``video_leds`` stage: per camera, the LED through the video's fields (one task per camera).

Reads each camera's video through :mod:`trialproc.io.video`, runs
:func:`trialproc.video.pipeline.track_camera_fields` and writes
``streams/led_<camera>_device.parquet`` (device clock; the image size in its
meta), ``pictures/<camera>.parquet`` (the MCAP's pictures of the camera's
video, taken from the same decode: :class:`PictureParams`,
:mod:`trialproc.io.pictures`) and up to 20 diagnostic crops of fields where
the LED was lost. Frames a
camera lost without a gap in its timestamps are then found from the LED's
switch instants against the other cameras and its motion, and the camera's
track re-stamped (:func:`trialproc.video.drops.repair_frame_drops`); each
camera's summary states them and its ``bridged_share``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ...manifest import Manifest
from ...progress import ProgressFn
from ...video.drops import DropRepair
from ...video.led import LedTrackOptions
from ...video.pictures import PictureOptions
from ..stage import Stage, StageContext, StageOutput, serial_map

if TYPE_CHECKING:
    from ...io.video import VideoInfo
    from ...types import DamageCounter
    from ...video.pipeline import CameraLeds

__all__ = ["video_leds_stage", "track_camera", "camera_summary", "CameraJob", "CameraResult", "VideoLedsParams",
           "TrackParams", "PictureParams"]


class TrackParams(LedTrackOptions):
    """``[params.video_leds.track]``: the LED tracking options, each documented at
    :class:`trialproc.video.led.LedTrackOptions` (where their defaults are)."""


class PictureParams(PictureOptions):
    """``[params.video_leds.pictures]``: the pictures of each camera's video kept for the MCAP while the LED is
    tracked, each option documented at :class:`trialproc.video.pictures.PictureOptions` (where their defaults are).

    Changing them runs this stage again (the pictures come from its decode);
    the LED tracks it writes are the same, so only the stages that read the
    pictures files change their keys (``sync`` reads this stage's files, so
    it is redone, to the same result, and the stages after it are not).
    """


@dataclass(frozen=True)
class VideoLedsParams:
    """``[params.video_leds]``."""

    #: how the LED is found and tracked (:func:`trialproc.video.led.track_leds`)
    track: TrackParams = field(default_factory=TrackParams)
    #: the pictures kept for the MCAP (:class:`trialproc.video.pictures.PictureSampler`)
    pictures: PictureParams = field(default_factory=PictureParams)


@dataclass(frozen=True)
class CameraJob:
    """One camera's task (plain data: it may run in another process).

    ``file`` is the camera's video, or the chunks of its recording in order
    (:attr:`files` either way), ``field_order`` the manifest's setting for
    the camera, ``out_dir`` the trial's ``out/``, ``track`` the stage's
    tracking options, ``pictures`` which pictures to keep for the MCAP.
    """

    camera: str
    file: Path | tuple[Path, ...]
    field_order: str
    out_dir: Path
    track: LedTrackOptions
    pictures: PictureOptions = field(default_factory=PictureOptions)

    @property
    def files(self) -> tuple[Path, ...]:
        """The video's files in recording order (one for a single file)."""
        return (self.file,) if isinstance(self.file, Path) else tuple(self.file)


@dataclass(frozen=True)
class CameraResult:
    """What one camera's task wrote (the LED stream's ``path``, the ``pictures`` file) and its key figures
    (``summary``, for people)."""

    camera: str
    path: Path
    summary: dict[str, Any]
    pictures: Path | None = None


def track_camera(job: CameraJob, progress: ProgressFn | None = None) -> CameraResult:
    """Track the LED through one camera's video (module level: runs in a worker too).

    ``progress(done, total, "led <camera>")`` is called every 50 fields when
    given (only in this process: a callback does not cross to a worker).
    """
    from ...io.pictures import picture_writer
    from ...io.streams import write_stream
    from ...io.video import iter_fields, png_writer, probe_chunks
    from ...types import DamageCounter
    from ...video.pictures import PictureSampler
    from ...video.pipeline import track_camera_fields

    files = job.files
    info = probe_chunks(files)
    video_damage = DamageCounter(files[0].name)
    per_chunk = [DamageCounter(f.name) for f in files]
    pictures = job.out_dir / "pictures" / f"{job.camera}.parquet"
    with picture_writer(pictures, camera=job.camera, options=job.pictures) as add:
        sampler = PictureSampler(job.pictures, add)
        fields = iter_fields(list(files), field_order=job.field_order, damage=video_damage, chunk_damage=per_chunk,
                             on_frame=sampler.offer)
        leds = track_camera_fields(
            fields, field_order=job.field_order, container_order=info.field_order, options=job.track,
            image_size=(info.width, info.height),
            diagnostic=png_writer(job.out_dir / "diagnostics" / job.camera), total_fields=2 * (info.n_frames or 0),
            source=job.camera, progress=progress,
        )
    path = write_stream(leds.track.to_stream(camera_id=job.camera),
                        job.out_dir / "streams" / f"led_{job.camera}_device.parquet")
    return CameraResult(job.camera, path, _track_summary(files, info, leds, video_damage, per_chunk), pictures)


def _track_summary(files: tuple[Path, ...], info: VideoInfo, leds: CameraLeds, video_damage: DamageCounter,
                   per_chunk: list[DamageCounter]) -> dict[str, Any]:
    """One camera's key figures as tracked (before the frame-drop repair: :func:`camera_summary`)."""
    video = video_damage.freeze()
    summary = {
        "file": files[0].name, "width": info.width, "height": info.height, "codec": info.codec,
        "fields": len(leds.track), "led_fields": leds.track.n_on, "no_led": leds.damage.count("no_led"),
        "dropped_frames": video.count("dropped_frame"),
        "field_order": leds.field_order.order, "field_order_source": leds.field_order.source,
        "onsets_s": list(leds.track.onsets), "offsets_s": list(leds.track.offsets),
        "damage": {"video": video.to_dict(), "led": leds.damage.to_dict()},
    }
    if len(files) > 1:  # a recording in chunks: each chunk's own damage
        summary["chunks"] = [{"file": f.name, "damage": d.freeze().to_dict()}
                             for f, d in zip(files, per_chunk, strict=True)]
    return summary


def video_leds_stage(ctx: StageContext) -> StageOutput:
    """Track the LED in every camera (independent tasks through ``ctx.map``), then repair the frames lost
    without a timestamp gap (:func:`trialproc.video.drops.repair_frame_drops`)."""
    from ...io.streams import read_stream, write_stream
    from ...video.drops import repair_frame_drops
    from ...video.led import LedTrack

    p: VideoLedsParams = ctx.params
    m = ctx.manifest
    jobs = [CameraJob(c.id, c.files if len(c.files) > 1 else c.files[0], c.field_order, m.out_dir, p.track,
                      p.pictures) for c in m.cameras]
    # field-by-field progress in this process; a callback does not cross to worker processes
    task = partial(track_camera, progress=ctx.progress) if ctx.map is serial_map else track_camera
    results: list[CameraResult] = ctx.map(task, jobs)
    repair = repair_frame_drops({r.camera: LedTrack.from_stream(read_stream(r.path)) for r in results})
    for r in results:
        if r.camera in repair.drops:
            write_stream(repair.tracks[r.camera].to_stream(camera_id=r.camera), r.path)
    cams = {r.camera: camera_summary(r.summary, repair, r.camera) for r in results}
    pictures = {f"pictures_{r.camera}": r.pictures for r in results if r.pictures is not None}
    return StageOutput(files={f"led_{r.camera}_device": r.path for r in results} | pictures,
                       summary={"cameras": cams, "led_fields_total": sum(c["led_fields"] for c in cams.values()),
                                "bridged_share": max((c["bridged_share"] for c in cams.values()), default=0.0)})


def camera_summary(summary: dict[str, Any], repair: DropRepair, camera: str) -> dict[str, Any]:
    """One camera's summary entry with the frames it lost without a timestamp gap and its ``bridged_share``."""
    from ...video.drops import frame_period, input_share

    out = dict(summary)
    track, drops = repair.tracks[camera], repair.drops.get(camera, ())
    video = dict(out["damage"]["video"])
    kinds = {k: dict(v) for k, v in video["kinds"].items()}
    if drops:
        lost = repair.dropped_frames(camera)
        first = int(round((drops[0].after_s - float(track.t_device[0])) / frame_period(track))) + 1
        entry = kinds.setdefault("dropped_frame", {"count": 0, "first_offset": first, "unit": "frame"})
        entry["count"] += lost
        video |= {"kinds": dict(sorted(kinds.items())), "damaged": video["damaged"] + lost}
        out |= {"dropped_frames": out["dropped_frames"] + lost, "frame_drops": [d.to_dict() for d in drops],
                "onsets_s": list(track.onsets), "offsets_s": list(track.offsets),
                "damage": {**out["damage"], "video": video}}
    missing = sum(kinds.get(k, {}).get("count", 0) for k in ("dropped_frame", "corrupt_packets", "truncated_tail"))
    out["bridged_share"] = input_share(track, missing_frames=missing, uncertain_share=repair.uncertain_share(camera))
    return out


def _video_files(m: Manifest) -> list[Path]:
    return [f for c in m.cameras for f in c.files]


def _no_cameras(m: Manifest) -> str | None:
    return None if m.cameras else "no cameras in this trial"


STAGES = (Stage("video_leds", video_leds_stage, params=VideoLedsParams, inputs=_video_files, skip=_no_cameras),)
