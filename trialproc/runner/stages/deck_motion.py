"""Stage ``deck_motion``: the ship's motion at its IMU and at the subject's ankle, band-passed (thesis 5.5.3)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...types import Stream
from ..stage import Stage, StageContext, StageOutput

__all__ = ["deck_motion_stage", "STAGES"]

#: units of the RMS figures in the summary
_RMS_UNITS = {"roll": "rad", "pitch": "rad", "acc": "m/s^2"}


def deck_motion_stage(ctx: StageContext) -> StageOutput:
    """``streams/ship_at_sensor``, ``ship_at_subject`` (band-passed as ``[processing]`` says) and
    ``ship_at_subject_unfiltered``."""
    from ...imu.deck import deck_motion_record
    from ...io.streams import read_stream, write_stream

    m = ctx.manifest
    ref = m.imu(m.sync.reference)
    pr = m.processing
    ship = read_stream(ctx.file("ingest_imu", f"imu_{ref.id}"))
    _check_band(ship, pr.band_hz, m.path)
    # ingest_imu wrote [[imu]].global_frame into the stream, unless its orientation is estimated (then ENU)
    rec = deck_motion_record(
        ship, position_sensor_m=ref.position_m, R_ship_from_sensor=ref.R_ship_from_sensor, global_frame="auto",
        points={"subject": m.subject.ankle_position_m}, band_hz=pr.band_hz, filter=pr.filter,
        filter_order=pr.filter_order)
    _check_filtered(rec.streams["sensor"], ship, pr.band_hz)
    out = StageOutput()
    summary: dict[str, Any] = {"band_hz": list(pr.band_hz), "filter": pr.filter, "filter_order": pr.filter_order}
    for name, s in rec.streams.items():
        key = f"ship_at_{name}"
        out.files[key] = write_stream(s.replace(source=key), m.out_dir / "streams" / f"{key}.parquet")
    summary |= {f"ship_at_{name}": rms for name, rms in rec.rms().items()}
    out.summary = summary | {"rms_units": _RMS_UNITS, "bridged_share": rec.bridged_share()}
    return out


def _check_band(ship: Stream, band_hz: tuple[float, float] | None, manifest_path: Path) -> None:
    """Refuse a band whose upper edge is at or above the ship log's Nyquist frequency, naming the key."""
    import numpy as np

    from ...errors import ManifestError
    from ...manifest import key_line

    if band_hz is None or len(ship) < 2:
        return
    fs = 1.0 / float(np.median(np.diff(ship.t)))
    if band_hz[1] >= fs / 2:
        key = "processing.band_hz"
        raise ManifestError(key, f"an upper edge below the ship log's Nyquist frequency {fs / 2:g} Hz (it is "
                                 f"sampled at {fs:g} Hz)", list(band_hz), manifest_path,
                            key_line(manifest_path.read_text(encoding="utf-8"), key))


def _check_filtered(sensor: Stream, ship: Stream, band_hz: tuple[float, float] | None) -> None:
    """Refuse a ship log too short for the band (every band-passed sample NaN), naming the key to set."""
    import numpy as np

    from ...errors import InputError

    if band_hz is None or len(sensor) == 0 or np.isfinite(sensor.column("roll")).any():
        return
    span = float(ship.t[-1] - ship.t[0])
    low = float(band_hz[0])
    need = f"; a band from {low:g} Hz needs about {0.5 / low:.3g} s of gap-free log" if low > 0 else ""
    raise InputError(f"deck_motion: the ship log {ship.meta.get('file', ship.source)!r} spans {span:.3g} s, too short "
                     f"to band-pass at [processing].band_hz = {list(band_hz)}{need}; set a band its span can hold")


STAGES = (Stage("deck_motion", deck_motion_stage, needs=("ingest_imu",)),)
