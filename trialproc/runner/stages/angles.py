"""Stage ``angles``: gamma (video), alpha (MTx), phi (deck) and the alpha = gamma + phi check (thesis 5.4-5.5).

gamma is the lean from the deck normal of the triangulated LED at CoM height,
alpha the lean from the vertical of the person's MTx, phi the deck's tilt in
the sway plane from the ship IMU (DESIGN.md conventions);
:func:`trialproc.biomech.angles.measure_body_angles` does the work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..stage import Stage, StageContext, StageOutput

__all__ = ["angles_stage", "AnglesParams", "STAGES"]


@dataclass(frozen=True)
class AnglesParams:
    """``[params.angles]``: :func:`trialproc.biomech.angles.check_inverted_pendulum`."""

    #: the CoM may leave the sway plane by this much, deg
    max_out_of_plane_deg: float = 2.0
    #: the LED's height may change by this much, m
    max_height_change_m: float = 0.03


def angles_stage(ctx: StageContext) -> StageOutput:
    """``streams/phi``, and where the trial has them ``alpha_measured``, ``gamma_video``, ``points3d_subject``."""
    from ...biomech.angles import measure_body_angles
    from ...io.streams import read_stream, write_stream

    m = ctx.manifest
    person = next((i for i in m.imus if i.id == "person"), None)
    has_person = person is not None and ctx.has("sync", "imu_person_trial")
    has_led = ctx.has("triangulate", "points3d_led")
    res = measure_body_angles(
        read_stream(ctx.file("deck_motion", "ship_at_subject_unfiltered")), facing=m.subject.facing,
        person_imu=read_stream(ctx.file("sync", "imu_person_trial")) if has_person else None,
        R_body_from_sensor=person.R_ship_from_sensor if person is not None else None,
        led_points=read_stream(ctx.file("triangulate", "points3d_led")) if has_led else None,
        ankle_m=m.subject.ankle_position_m, max_out_of_plane_rad=math.radians(ctx.params.max_out_of_plane_deg),
        max_height_change_m=ctx.params.max_height_change_m)
    streams = m.out_dir / "streams"
    out = StageOutput(summary=res.summary())
    for name, s in (("alpha_measured", res.alpha), ("phi", res.phi), ("gamma_video", res.gamma),
                    ("points3d_subject", res.subject_led)):
        if s is not None:
            out.files[name] = write_stream(s, streams / f"{name}.parquet")
    return out


STAGES = (Stage("angles", angles_stage, params=AnglesParams, needs=("deck_motion", "sync", "triangulate")),)
