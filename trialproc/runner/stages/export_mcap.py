"""Stage ``export_mcap``: ``out/trial.mcap`` with every stream, the cameras and the 3D trajectories (Foxglove)."""

from __future__ import annotations

from ..stage import Stage, StageContext, StageOutput

__all__ = ["mcap_stage", "STAGES"]


def mcap_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/trial.mcap`` from what ``out/`` holds."""
    from ...io.mcap_out import read_mcap_cameras, t0_unix_from_date, trajectories_from_streams, write_trial_mcap
    from ...io.streams import read_streams

    out = ctx.out_dir
    streams = read_streams(out / "streams")
    trial = ctx.manifest.trial
    summary = write_trial_mcap(out / "trial.mcap", streams=streams, t0_unix_s=t0_unix_from_date(trial.date),
                               cameras=read_mcap_cameras(out / "orientation.json"),
                               trajectories=trajectories_from_streams(streams), metadata={"trial": trial.id})
    return StageOutput({"mcap": summary.path}, {"path": "trial.mcap", "messages": sum(summary.counts.values()),
                                                "channels": len(summary.counts)})


STAGES = (Stage("export_mcap", mcap_stage, needs=("*",)),)
