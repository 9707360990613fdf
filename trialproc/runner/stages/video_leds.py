"""Video stage: per camera, decode the fields, track the LED, count the damage (one task per camera)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["video_leds_stage", "track_camera", "VideoLedsParams", "TrackParams"]


@dataclass(frozen=True)
class TrackParams:
    """``[params.video_leds.track]``: :func:`trialproc.video.led.track_leds`."""

    threshold: float = 40.0
    search_radius_px: float = 40.0
    exposure_s: float = 0.02
    min_off_fields: int = 3
    half_window_px: int = 7
    max_area: int = 200
    max_elongation: float = 2.5
    saturation: float = 250.0
    coarse_step: tuple[int, int] = (1, 2)


@dataclass(frozen=True)
class VideoLedsParams:
    """``[params.video_leds]``."""

    track: TrackParams = field(default_factory=TrackParams)


def track_camera(job: dict[str, Any]) -> dict[str, Any]:
    """Track the LED through one camera's video (module level: runs in a worker too).

    ``job`` holds ``camera``, ``file``, ``field_order``, ``out_dir`` and tracking
    parameters; writes ``streams/led_<camera>_device.parquet`` (device clock)
    and up to 20 diagnostic crops of fields where the LED was lost.
    """
    from ...io.streams import write_stream
    from ...io.video import iter_fields, png_writer, probe_video
    from ...types import DamageCounter
    from ...video.led import track_leds
    from ...video.order import should_swap, swap_field_order

    cam = job["camera"]
    out = Path(job["out_dir"])
    info = probe_video(job["file"])
    dmg = DamageCounter(Path(job["file"]).name)
    first: list[int] = []

    def fields() -> Any:
        for f in iter_fields(job["file"], field_order=job["field_order"], damage=dmg):
            if not first:
                first.append(f.parity)
            yield f

    track, led_dmg = track_leds(fields(), source=cam, diagnostic=png_writer(out / "diagnostics" / cam),
                                total_fields=2 * (info.n_frames or 0), **job.get("params", {}))
    order = ("tff" if first and first[0] == 0 else "bff") if first else ""
    order_source = "manifest" if job["field_order"] != "auto" else ("container" if info.field_order in ("tff", "bff")
                                                                     else "pictures")
    if job["field_order"] == "auto" and info.field_order not in ("tff", "bff"):
        # no flags: let the LED's own path decide (video/order.py); a swap only re-stamps the two fields
        if should_swap(track):
            track = swap_field_order(track)
            order = "bff" if order == "tff" else "tff"
            order_source = "led path"
    track = replace(track, width=info.width, height=info.height)
    path = write_stream(track.to_stream(camera_id=cam), out / "streams" / f"led_{cam}_device.parquet")
    d = dmg.freeze().to_dict()
    ld = led_dmg.to_dict()
    return {
        "camera": cam,
        "path": str(path),
        "summary": {
            "file": Path(job["file"]).name,
            "width": info.width, "height": info.height, "codec": info.codec,
            "fields": len(track), "led_fields": int(track.on.sum()), "no_led": int(ld["kinds"].get("no_led", {})
                                                                                 .get("count", 0)),
            "dropped_frames": int(d["kinds"].get("dropped_frame", {}).get("count", 0)),
            "field_order": order, "field_order_source": order_source,
            "onsets_s": [float(x) for x in track.onsets], "offsets_s": [float(x) for x in track.offsets],
            "damage": {"video": d, "led": ld},
        },
    }


def video_leds_stage(ctx: StageContext) -> StageOutput:
    """Track the LED in every camera (independent tasks through ``ctx.map``)."""
    m = ctx.manifest
    jobs = [{"camera": c.id, "file": str(c.file), "field_order": c.field_order, "out_dir": str(m.out_dir),
             "params": asdict(ctx.params.track)} for c in m.cameras]
    results = ctx.map(track_camera, jobs)
    out = StageOutput()
    cams: dict[str, Any] = {}
    for r in results:
        out.files[f"led_{r['camera']}_device"] = Path(r["path"])
        cams[r["camera"]] = r["summary"]
    out.summary = {"cameras": cams, "led_fields_total": int(np.sum([c["led_fields"] for c in cams.values()]))}
    return out


def _video_files(m: Manifest) -> list[Path]:
    return [c.file for c in m.cameras]


def _no_cameras(m: Manifest) -> str | None:
    return None if m.cameras else "no cameras in this trial"


STAGES = (Stage("video_leds", video_leds_stage, params=VideoLedsParams, inputs=_video_files, skip=_no_cameras),)
