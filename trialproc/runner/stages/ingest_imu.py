"""Stage ``ingest_imu``: read every ``[[imu]]`` log; the damage is counted, never hidden (thesis 5.3.2 (a))."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...manifest import ImuInfo, Manifest
from ...types import Stream
from ..stage import Stage, StageContext, StageOutput

__all__ = ["ingest_imu", "STAGES"]


def _imu_files(m: Manifest) -> Sequence[Path]:
    return [i.file for i in m.imus]


def _oriented(stream: Stream, imu: ImuInfo) -> Stream:
    """The stream with ``q_*``: the log's own orientation (in ``[[imu]].global_frame`` when given) or one computed."""
    from ...imu.attitude import with_orientation

    if imu.global_frame != "auto":
        stream = stream.replace(meta={**stream.meta, "global_frame": imu.global_frame})
    return with_orientation(stream)


def _orientation_summary(stream: Stream) -> dict[str, Any]:
    """Where the orientation comes from, when not the log's own quaternion (and the filter, when computed)."""
    if "orientation_source" not in stream.meta:
        return {}
    out = {"source": stream.meta["orientation_source"]}
    if "attitude_filter" in stream.meta:
        out |= {"filter": dict(stream.meta["attitude_filter"])}
    return {"orientation": out}


def ingest_imu(ctx: StageContext) -> StageOutput:
    """Read each ``[[imu]]`` log, keep the named device: ``streams/imu_<id>.parquet`` (the others beside it).

    A log without an orientation output gets one (:func:`trialproc.imu.attitude.with_orientation`),
    flagged in the summary as computed by trialproc.
    """
    from ...io.imu_log import read_trial_imu
    from ...io.streams import write_stream

    out = StageOutput()
    logs: dict[str, Any] = {}
    streams = ctx.out_dir / "streams"
    for k, imu in enumerate(ctx.manifest.imus):
        rec = read_trial_imu(imu.file, imu_id=imu.id, device=imu.device, rate_hz=imu.rate_hz)
        stream = _oriented(rec.stream, imu)
        out.files[f"imu_{imu.id}"] = write_stream(stream, streams / f"imu_{imu.id}.parquet")
        for dev, other in rec.others.items():
            name = f"imu_{imu.id}__{dev}"
            out.files[name] = write_stream(other, streams / f"{name}.parquet")
        logs[imu.id] = rec.summary() | {"columns": list(stream.data.columns)} | _orientation_summary(stream)
        if ctx.progress:
            ctx.progress(k + 1, len(ctx.manifest.imus), "imu logs")
    out.summary = {"imus": logs}
    return out


STAGES = (Stage("ingest_imu", ingest_imu, inputs=_imu_files),)
