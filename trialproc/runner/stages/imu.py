"""IMU stages: ingest every Xsens log, then deck motion at the sensor and at the subject."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["ingest_imu", "deck_motion_stage"]


def _imu_files(m: Manifest) -> list[Any]:
    return [i.file for i in m.imus]


def ingest_imu(ctx: StageContext) -> StageOutput:
    """Read each ``[[imu]]`` log, keep the named device, write ``streams/imu_<id>.parquet``."""
    from ...io.imu_log import read_imu_log
    from ...io.streams import write_stream

    out = StageOutput()
    logs: dict[str, Any] = {}
    for k, imu in enumerate(ctx.manifest.imus):
        log, damage = read_imu_log(imu.file)  # every device: a second, deck-fixed one helps sync
        key = imu.device.upper() if imu.device else max(log.devices, key=lambda k: len(log.devices[k]))
        stream = log.device(key)
        stream = stream.replace(source=imu.id, meta={**stream.meta, "file": imu.file.name, "format": log.format,
                                                     "device_id": key})
        path = write_stream(stream, ctx.out_dir / "streams" / f"imu_{imu.id}.parquet")
        out.files[f"imu_{imu.id}"] = path
        for dev, other in log.devices.items():  # the log's other devices (a deck-fixed MTx helps sync)
            if dev != key and len(other) and "/" not in dev:
                name = f"imu_{imu.id}__{dev}"
                out.files[name] = write_stream(other.replace(source=f"{imu.id}/{dev}"),
                                               ctx.out_dir / "streams" / f"{name}.parquet")
        t = stream.t
        rate = float(1.0 / np.median(np.diff(t))) if len(t) > 1 else float("nan")
        logs[imu.id] = {
            "file": imu.file.name,
            "format": log.format,
            "devices": sorted(log.devices),
            "samples": len(stream),
            "rate_hz": round(rate, 6),
            "t_first_s": float(t[0]) if len(t) else None,
            "t_last_s": float(t[-1]) if len(t) else None,
            "columns": list(stream.data.columns),
            "damage": damage.to_dict(),
        }
        if ctx.progress:
            ctx.progress(k + 1, len(ctx.manifest.imus), "imu logs")
    out.summary = {"imus": logs}
    return out


def deck_motion_stage(ctx: StageContext) -> StageOutput:
    """Deck motion at the ship IMU and at the subject's ankle, band-passed as the manifest says."""
    from ...imu.deck import deck_motion
    from ...io.streams import read_stream, write_stream

    m = ctx.manifest
    ref = m.imu(m.sync.reference)
    raw = read_stream(ctx.file("ingest_imu", f"imu_{ref.id}"))
    gframe = ref.global_frame if ref.global_frame != "auto" else str(raw.meta.get("global_frame", "ENU"))
    common: dict[str, Any] = dict(
        position_sensor_m=np.asarray(ref.position_m),
        R_ship_from_sensor=np.asarray(ref.R_ship_from_sensor),
        global_frame=gframe,
        points={"subject": np.asarray(m.subject.ankle_position_m)},
    )
    streams = deck_motion(raw, band_hz=m.processing.band_hz, filter=m.processing.filter, **common)
    # the same motion before the band-pass, for the report's before/after figures
    streams["subject_unfiltered"] = deck_motion(raw, band_hz=None, **common)["subject"]
    out = StageOutput()
    summary: dict[str, Any] = {"band_hz": list(m.processing.band_hz), "filter": m.processing.filter}
    for name, s in streams.items():
        key = f"ship_at_{name}"
        out.files[key] = write_stream(s.replace(source=key), m.out_dir / "streams" / f"{key}.parquet")
        summary[key] = {c: _rms(s.column(c)) for c in ("roll", "pitch", "acc_x", "acc_y", "acc_z") if c in s.data}
    out.summary = summary | {"rms_units": {"roll": "rad", "pitch": "rad", "acc": "m/s^2"}}
    return out


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")


STAGES = (
    Stage("ingest_imu", ingest_imu, inputs=_imu_files),
    Stage("deck_motion", deck_motion_stage, needs=("ingest_imu",)),
)
