"""The table of every stage a pipeline may name (explicit: nothing registers itself at import)."""

from __future__ import annotations

from .stage import Stage
from .stages import body, imu, outputs, photo, static, sync, video_leds

__all__ = ["STAGES"]

#: every stage by name, in the order of the onboard pipeline
STAGES: dict[str, Stage] = {
    s.name: s
    for module in (imu, video_leds, sync, photo, static, body, outputs)
    for s in module.STAGES
}
