"""Stage ``mii``: Graham's MII estimators on the deck motion at the subject, the risk level, the personnel
criteria, and the interruptions seen in the measured lean (thesis 2.2, Tables 1.3-1.4);
:func:`trialproc.validation.motion_assessment.assess_motion` does the work."""

from __future__ import annotations

from ..stage import Stage, StageContext, StageOutput
from ._subject import subject_body

__all__ = ["mii_stage", "STAGES"]


def mii_stage(ctx: StageContext) -> StageOutput:
    """MII counts and rates of every estimator, the risk level, the criteria and the model comparison."""
    from ...io.streams import read_stream
    from ...validation.motion_assessment import assess_motion

    m = ctx.manifest
    alpha = read_stream(ctx.file("angles", "alpha_measured")) if ctx.has("angles", "alpha_measured") else None
    res = assess_motion(read_stream(ctx.file("deck_motion", "ship_at_subject")),
                        com_height_m=subject_body(ctx).com_height, facing=m.subject.facing, mu_s=m.mii.mu,
                        b_over_h=m.mii.b_over_h, d_over_h=m.mii.d_over_h, alpha=alpha)
    return StageOutput(summary=res.summary())


STAGES = (Stage("mii", mii_stage, needs=("deck_motion", "angles", "static_com")),)
