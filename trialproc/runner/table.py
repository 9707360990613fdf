"""The table of every stage a pipeline may name (explicit: nothing registers itself at import)."""

from __future__ import annotations

from .stage import Stage
from .stages import body, imu, interior, orientation, outputs, static_com, sync, triangulate, video_leds

__all__ = ["STAGES"]

#: every stage by name, in the order of the onboard pipeline
STAGES: dict[str, Stage] = {
    s.name: s
    for module in (imu, video_leds, sync, interior, orientation, triangulate, static_com, body, outputs)
    for s in module.STAGES
}
