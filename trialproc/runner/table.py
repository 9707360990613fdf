"""The table of every stage a pipeline may name (explicit: nothing registers itself at import)."""

from __future__ import annotations

from .stage import Stage
from .stages import (
    angles,
    deck_motion,
    export_mcap,
    ingest_imu,
    interior,
    mii,
    orientation,
    posture,
    report,
    static_com,
    sync,
    triangulate,
    video_leds,
)

__all__ = ["STAGES"]

#: every stage by name, in the order of the onboard pipeline
STAGES: dict[str, Stage] = {
    s.name: s
    for module in (ingest_imu, deck_motion, video_leds, sync, interior, orientation, triangulate, static_com, angles,
                   posture, mii, export_mcap, report)
    for s in module.STAGES
}
