"""Stage ``ingest_imu``: read every ``[[imu]]`` log; the damage is counted, never hidden (thesis 5.3.2 (a))."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["ingest_imu", "STAGES"]


def _imu_files(m: Manifest) -> Sequence[Path]:
    return [i.file for i in m.imus]


def ingest_imu(ctx: StageContext) -> StageOutput:
    """Read each ``[[imu]]`` log, keep the named device: ``streams/imu_<id>.parquet`` (the others beside it)."""
    from ...io.imu_log import read_trial_imu
    from ...io.streams import write_stream

    out = StageOutput()
    logs: dict[str, Any] = {}
    streams = ctx.out_dir / "streams"
    for k, imu in enumerate(ctx.manifest.imus):
        rec = read_trial_imu(imu.file, imu_id=imu.id, device=imu.device, rate_hz=imu.rate_hz)
        out.files[f"imu_{imu.id}"] = write_stream(rec.stream, streams / f"imu_{imu.id}.parquet")
        for dev, other in rec.others.items():
            name = f"imu_{imu.id}__{dev}"
            out.files[name] = write_stream(other, streams / f"{name}.parquet")
        logs[imu.id] = rec.summary()
        if ctx.progress:
            ctx.progress(k + 1, len(ctx.manifest.imus), "imu logs")
    out.summary = {"imus": logs}
    return out


STAGES = (Stage("ingest_imu", ingest_imu, inputs=_imu_files),)
