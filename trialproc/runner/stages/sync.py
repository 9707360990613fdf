"""Sync stage: every camera and IMU clock onto the ship IMU's (the trial clock), then streams re-timed.

* Other IMU logs -> ship: cross-correlation of the angular-rate magnitude both
  sense, in two windows (offset and rate). A log with a second MTx fixed to
  the deck uses that one (no sway in its rates); else the named device.
* Cameras -> reference camera (the first): the LED on/off events they all see.
* Reference camera -> the IMU the mechanical switch hits (``person``): LED
  onsets paired with the switch spikes in its accelerations (two or more hits
  also give the rate); composed with that IMU's map onto the ship clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import SyncError
from ...manifest import Manifest
from ...types import ClockMap, Stream
from ..stage import Stage, StageContext, StageOutput

__all__ = ["sync_stage", "track_from_stream", "SyncParams"]


@dataclass(frozen=True)
class SyncParams:
    """``[params.sync]``."""

    #: IMU-to-IMU correlation search, s (default: a sixth of the shorter record, at most 10 s)
    max_lag_s: float | None = None
    #: correlation windows (default: 2 from a 60 s record on, so a rate is fitted; else 1)
    windows: int | None = None
    #: LED positions within this fraction of the image size from the border are not switch events
    border_margin_frac: float = 0.04
    #: LED events of two cameras pair within this, s
    event_tolerance_s: float = 0.06
    #: LED onsets pair with switch spikes within this, s
    switch_tolerance_s: float = 0.1
    #: one switch spike's timing uncertainty, s
    switch_sigma_s: float = 0.003

#: events (or records) must span this long before a clock rate is fitted; shorter, the rate is held at 1
#: (crystal clocks differ by tens of ppm: over a minute that is a few ms, below what such events resolve)
_RATE_SPAN_S = 60.0


def track_from_stream(s: Stream) -> Any:
    """Rebuild a :class:`~trialproc.video.led.LedTrack` from its Parquet stream."""
    from ...video.led import LedTrack

    edge = s.column("edge_intensity") if "edge_intensity" in s.data.columns else None
    return LedTrack(s.t, s.column("parity").astype(np.int8), s.column("x"), s.column("y"), s.column("intensity"),
                    s.column("on") > 0, s.column("flags").astype(np.uint8), tuple(s.meta.get("onsets_s", ())),
                    tuple(s.meta.get("offsets_s", ())), s.source, edge, float(s.meta.get("exposure_s", 0.02)))


def switch_events_only(track: Any, width: int, height: int, margin_px: float) -> Any:
    """Keep the on/off events of a track where the LED really switched, not where it left the picture.

    An LED carried out of the field of view (the wand) or back into it makes
    an "event" too; its first/last position is then near the image border.
    Those are dropped; LED switchings happen well inside the picture.
    """
    from dataclasses import replace

    def inside(t_event: float, after: bool) -> bool:
        on = np.flatnonzero(track.on & np.isfinite(track.x))
        if on.size == 0:
            return False
        k = int(np.searchsorted(track.t_device[on], t_event))
        j = int(on[min(k, on.size - 1)] if after else on[max(k - 1, 0)])
        x, y = track.x[j], track.y[j]
        return bool(margin_px <= x <= width - 1 - margin_px and margin_px <= y <= height - 1 - margin_px)

    return replace(track, onsets=tuple(t for t in track.onsets if inside(t, True)),
                   offsets=tuple(t for t in track.offsets if inside(t, False)))


def _imu_maps(ctx: StageContext, ship: Stream) -> tuple[dict[str, ClockMap], list[dict[str, Any]]]:
    from ...io.streams import read_stream
    from ...sync.clock import fit_clock_by_correlation

    m = ctx.manifest
    maps: dict[str, ClockMap] = {m.sync.reference: ClockMap(0.0, 1.0)}
    notes = []
    for imu in m.imus:
        if imu.id == m.sync.reference:
            continue
        rec = ctx.upstream["ingest_imu"].files
        partners = sorted(k for k in rec if k.startswith(f"imu_{imu.id}__"))
        key = partners[0] if partners else f"imu_{imu.id}"
        s = read_stream(rec[key])
        # the search range must leave most of each window to correlate: at most a sixth of the record
        span = min(ship.t[-1] - ship.t[0], s.t[-1] - s.t[0])
        max_lag = ctx.params.max_lag_s if ctx.params.max_lag_s is not None else min(10.0, span / 6.0)
        # a rate needs a long baseline: crystal clocks differ by tens of ppm, which a short record cannot see
        windows = ctx.params.windows if ctx.params.windows is not None else (2 if span >= _RATE_SPAN_S else 1)
        maps[imu.id] = fit_clock_by_correlation(ship, s, max_lag_s=max_lag, n_windows=windows)
        notes.append({"device": imu.id, "method": "angular-rate correlation", "using": key.removeprefix("imu_")})
    return maps, notes


def _sync_cameras(tracks: dict[str, Any], ref_cam: str, tolerance_s: float) -> dict[str, ClockMap]:
    """Camera -> reference camera from LED on and off events.

    Onsets pair with onsets and offsets with offsets, under one common shift
    (:func:`~trialproc.sync.clock.match_events` on the two kinds tagged apart
    by a large constant), within a tight tolerance: events in a protocol come
    a second or so apart, so a loose one could pair each with its neighbour.
    """
    from ...sync.clock import fit_clock_map, match_events
    from ...video.led import LedTrack

    def tagged(tr: LedTrack) -> tuple[np.ndarray, list[str]]:
        t = np.r_[np.asarray(tr.onsets, float), np.asarray(tr.offsets, float) + 1e6]
        kinds = ["led_on"] * len(tr.onsets) + ["led_off"] * len(tr.offsets)
        o = np.argsort(t)
        return t[o], [kinds[i] for i in o]

    t_ref, _ = tagged(tracks[ref_cam])
    out = {ref_cam: ClockMap(0.0, 1.0)}
    for cam, tr in tracks.items():
        if cam == ref_cam:
            continue
        t_cam, kinds = tagged(tr)
        if t_cam.size == 0 or t_ref.size == 0:
            raise SyncError(f"no LED on/off event in {cam if t_cam.size == 0 else ref_cam}: cannot sync the cameras")
        ia, ib = match_events(t_cam, t_ref, tolerance_s=tolerance_s)
        if ia.size < 2:
            raise SyncError(f"LED events of {cam} pair with those of {ref_cam} only {ia.size} time(s): "
                            "need two or more (check that both cameras see the sync LED)")
        ta, tb = _untag(t_cam[ia]), _untag(t_ref[ib])
        out[cam] = fit_clock_map(ta, tb, kinds=[kinds[i] for i in ia],
                                 fix_rate=None if float(np.ptp(ta)) >= _RATE_SPAN_S else 1.0)
    return out


def _untag(x: np.ndarray) -> np.ndarray:
    """Offsets were tagged by +1e6 s to keep them apart from onsets in one sorted list."""
    return np.where(x > 5e5, x - 1e6, x)


def _camera_maps(ctx: StageContext, maps: dict[str, ClockMap]) -> tuple[dict[str, ClockMap], list[dict[str, Any]]]:
    from ...io.streams import read_stream
    from ...sync.clock import compose_clock_maps, detect_switch_events, fit_clock_map, match_events

    m = ctx.manifest
    rec = ctx.upstream["video_leds"].files
    vids = ctx.upstream["video_leds"].summary["cameras"]
    margin = ctx.params.border_margin_frac
    tracks = {}
    for c in m.cameras:
        w, h = int(vids[c.id]["width"]), int(vids[c.id]["height"])
        tracks[c.id] = switch_events_only(track_from_stream(read_stream(rec[f"led_{c.id}_device"])), w, h,
                                          margin * max(w, h))
    ref_cam = m.cameras[0].id
    cam_maps = _sync_cameras(tracks, ref_cam, ctx.params.event_tolerance_s)
    hit_id = "person" if any(i.id == "person" for i in m.imus) else m.sync.reference
    if m.sync.switch_event == "none":
        raise SyncError("sync.switch_event = \"none\": nothing ties the cameras to the IMU clock; "
                        "give the switch event or record one")
    hit = read_stream(ctx.upstream["ingest_imu"].files[f"imu_{hit_id}"])
    spikes = detect_switch_events(hit)
    onsets = np.asarray(tracks[ref_cam].onsets, dtype=np.float64)
    if spikes.size == 0:
        raise SyncError(f"no switch spike in the {hit_id} IMU: cannot tie the cameras to the IMU clock")
    if onsets.size == 0:
        raise SyncError(f"no LED onset in {ref_cam}: cannot tie the cameras to the IMU clock")
    if spikes.size >= 2:
        ia, ib = match_events(onsets, spikes, tolerance_s=ctx.params.switch_tolerance_s)
    else:  # one hit: by protocol the switch is the first LED event of the recording
        ia, ib = np.array([0]), np.array([0])
    if ia.size == 0:
        raise SyncError(f"the switch spikes of {hit_id} cannot be paired with the LED onsets of {ref_cam}")
    span = float(np.ptp(onsets[ia])) if ia.size > 1 else 0.0
    cam_to_hit = fit_clock_map(onsets[ia], spikes[ib], kinds=["switch"] * int(ia.size),
                               sigma_s=ctx.params.switch_sigma_s,
                               fix_rate=None if span >= _RATE_SPAN_S else 1.0)
    cam_to_ship = compose_clock_maps(cam_to_hit, maps[hit_id])
    out = {cam: compose_clock_maps(cm, cam_to_ship) for cam, cm in cam_maps.items()}
    # every LED event that tied a camera to the reference camera, with its residual in the fit
    led_events = [{"device": cam, "kind": str(e.get("kind", "led")), "t_device": float(e["t_device"]),
                   "t_trial": float(cam_to_ship.to_trial(float(e["t_reference"]))),
                   "residual_s": float(e.get("residual_s", 0.0))}
                  for cam, cm in cam_maps.items() if cam != ref_cam for e in cm.events if "t_reference" in e]
    events = led_events + [{"device": ref_cam, "kind": "switch", "t_device": float(onsets[i]),
               "t_trial": float(cam_to_ship.to_trial(onsets[i])), "imu": hit_id, "imu_t_device": float(spikes[j]),
               "imu_t_trial": float(maps[hit_id].to_trial(spikes[j]))}
              for i, j in zip(ia, ib)]
    return out, events


def sync_stage(ctx: StageContext) -> StageOutput:
    """Fit every clock map, write ``sync.json`` and the streams on the trial clock."""
    from ...io.streams import read_stream, write_stream
    from ...io.sync_json import write_sync_json

    m = ctx.manifest
    ship = read_stream(ctx.upstream["ingest_imu"].files[f"imu_{m.sync.reference}"])
    maps, notes = _imu_maps(ctx, ship)
    events: list[dict[str, Any]] = []
    if m.cameras and "video_leds" in ctx.upstream and ctx.upstream["video_leds"].status != "skipped":
        cmaps, events = _camera_maps(ctx, maps)
        maps.update(cmaps)
    out = StageOutput()
    # with a camera rig the orientation stage refines the camera clocks and writes out/sync.json itself
    name = "sync_initial.json" if _refined_later(m) else "sync.json"
    out.files["sync"] = write_sync_json(m.out_dir / name, maps, reference=m.sync.reference)
    for imu in m.imus:
        s = read_stream(ctx.upstream["ingest_imu"].files[f"imu_{imu.id}"])
        t = maps[imu.id].to_trial(s.t)
        df = s.data.copy()
        df.insert(0, "t_device", s.t)
        df.index = t
        df.index.name = "t"
        units = {"t_device": "s", **s.units}
        out.files[f"imu_{imu.id}_trial"] = write_stream(s.replace(data=df, units=units, meta={**s.meta,
                                                                  "clock": "trial"}),
                                                        m.out_dir / "streams" / f"imu_{imu.id}_trial.parquet")
    for c in m.cameras if "video_leds" in ctx.upstream else ():
        s = read_stream(ctx.upstream["video_leds"].files[f"led_{c.id}_device"])
        df = s.data.copy()
        df.insert(0, "t_device", s.t)
        df.index = maps[c.id].to_trial(s.t)
        df.index.name = "t"
        out.files[f"led_{c.id}"] = write_stream(s.replace(data=df, units={"t_device": "s", **s.units},
                                                          meta={**s.meta, "clock": "trial"}),
                                                m.out_dir / "streams" / f"led_{c.id}.parquet")
    sig = [c.offset_sigma_s for k, c in maps.items() if k != m.sync.reference]
    out.summary = {
        "reference": m.sync.reference,
        "max_offset_sigma_s": float(max(sig)) if sig else 0.0,
        "clocks": {k: {"offset_s": v.offset_s, "rate": v.rate, "offset_sigma_s": v.offset_sigma_s,
                       "rate_sigma": v.rate_sigma} for k, v in maps.items()},
        "events": events,
        "methods": notes,
    }
    return out


def _refined_later(m: Manifest) -> bool:
    """True when the orientation stage will run (and so write the final ``sync.json``)."""
    return len(m.cameras) >= 2 and len(m.reference_points) >= 3


def _no_other_clock(m: Manifest) -> str | None:
    return None if (len(m.imus) > 1 or m.cameras) else "one IMU and no camera: its clock is the trial clock"


STAGES = (Stage("sync", sync_stage, params=SyncParams, needs=("ingest_imu", "video_leds"), skip=_no_other_clock),)
