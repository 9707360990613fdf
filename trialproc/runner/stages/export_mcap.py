"""Stage ``export_mcap``: ``out/trial.mcap`` for Foxglove and ROS users.

Every stream (each on its own clock's topic), the cameras (``_optical``
frames), the 3D trajectories, the moving frames (ship in the world, the
person's pendulum), the GPS track and each camera's video as JPEG pictures
(:mod:`trialproc.io.mcap_out`).

The pictures are those the ``video_leds`` stage kept while it decoded the
video for the LED (``[params.video_leds.pictures]``, ``out/pictures/<camera>.parquet``,
:mod:`trialproc.io.pictures`): this stage maps their camera times to the
trial clock and decodes nothing. Only when it is asked for other pictures
(:class:`McapOptions` set to another rate or width than the LED stage kept),
or a camera's pictures file is missing or damaged, does it decode that
camera's video again (:func:`trialproc.export.video_frames.mcap_pictures`,
the same pictures as the LED stage would keep) and say so in the log.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

if TYPE_CHECKING:
    from ...io.pictures import CameraPictures

__all__ = ["mcap_stage", "McapOptions", "STAGES"]


@dataclass(frozen=True)
class McapOptions:
    """``[params.export_mcap]``: what the MCAP carries beside the streams.

    Unset, the pictures are those the ``video_leds`` stage kept
    (``[params.video_leds.pictures]``); set to other values, each camera's
    video is decoded again for them.
    """

    #: pictures per second of each camera's video (0: no video; unset: the LED stage's)
    video_rate_hz: float | None = None
    #: width of those pictures, px, height in proportion (unset: the LED stage's)
    video_width_px: int | None = None


def mcap_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/trial.mcap`` from what ``out/`` holds (and the cameras' videos)."""
    from ...export.foxglove import camera_clock, gps_track, trial_transforms
    from ...export.video_frames import mcap_pictures
    from ...io.mcap_out import (
        read_mcap_cameras,
        t0_unix_from_streams,
        trajectories_from_streams,
        write_trial_mcap,
    )
    from ...io.streams import read_streams

    out, m, o = ctx.out_dir, ctx.manifest, ctx.params
    streams = read_streams(out / "streams")
    t0, time_base = t0_unix_from_streams(streams, m.trial.date)
    ship = next((i for i in m.imus if i.id == "ship"), None)
    transforms = trial_transforms(streams, facing=m.subject.facing, ankle_m=m.subject.ankle_position_m,
                                  sensor_position_m=ship.position_m if ship is not None else (0.0, 0.0, 0.0))
    clocks = {c.id: camera_clock(streams.get(f"led_{c.id}")) for c in m.cameras}
    images = [f for c in m.cameras if (k := clocks[c.id]) is not None
              for f in mcap_pictures(*_kept_pictures(ctx, c.id), c.files, camera=c.id, rate_hz=o.video_rate_hz,
                                     width_px=o.video_width_px, to_trial=k)]
    summary = write_trial_mcap(out / "trial.mcap", streams=streams, t0_unix_s=t0,
                               cameras=read_mcap_cameras(out / "orientation.json"),
                               trajectories=trajectories_from_streams(streams), images=images, transforms=transforms,
                               gps=gps_track(streams.get("imu_ship_trial")),
                               metadata={"trial": m.trial.id, "time_base": time_base})
    return StageOutput({"mcap": summary.path}, {"path": "trial.mcap", "messages": sum(summary.counts.values()),
                                                "channels": len(summary.counts), "time_base": time_base})


def _kept_pictures(ctx: StageContext, camera: str) -> tuple[CameraPictures | None, str]:
    """The camera's pictures file from ``video_leds``, or None and why it cannot be used."""
    from ...errors import FormatError
    from ...io.pictures import read_pictures

    if not ctx.has("video_leds", f"pictures_{camera}"):
        return None, "the video_leds stage left no pictures file"
    try:
        return read_pictures(ctx.file("video_leds", f"pictures_{camera}")), ""
    except (FormatError, FileNotFoundError) as err:
        return None, f"its pictures file cannot be used: {err}"


def _video_files(m: Manifest) -> list[Path]:
    return [p for c in m.cameras for p in c.files]


STAGES = (Stage("export_mcap", mcap_stage, params=McapOptions, needs=("*",), inputs=_video_files),)
