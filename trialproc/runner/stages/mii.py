"""Stage ``mii``: Graham's MII estimators on the deck motion at the subject, the risk level, the personnel
criteria, and the interruptions seen in the measured lean (thesis 2.2, Tables 1.3-1.4);
:func:`trialproc.validation.motion_assessment.assess_motion` does the work.

The band-passed deck motion has lost its mean: the steady heel and trim of the unfiltered record
(``ship_at_subject_unfiltered``) are put back before counting (thesis 2.13-2.14). ``bridged_share``: the share
of the deck samples the counts rest on that are bridged over lost input (issue 17), as ``deck_motion`` flags them.
"""

from __future__ import annotations

from ..stage import Stage, StageContext, StageOutput
from ._subject import subject_body

__all__ = ["mii_stage", "STAGES"]

_DECK_COLUMNS = ["roll", "pitch", "roll_acc", "pitch_acc", "acc_x", "acc_y", "acc_z"]


def mii_stage(ctx: StageContext) -> StageOutput:
    """MII counts and rates of every estimator, the risk level, the criteria and the model comparison."""
    from ...filters import unsound_share
    from ...io.streams import read_stream
    from ...validation.motion_assessment import assess_motion

    m = ctx.manifest
    alpha = read_stream(ctx.file("angles", "alpha_measured")) if ctx.has("angles", "alpha_measured") else None
    raw = (read_stream(ctx.file("deck_motion", "ship_at_subject_unfiltered"))
           if ctx.has("deck_motion", "ship_at_subject_unfiltered") else None)
    deck = read_stream(ctx.file("deck_motion", "ship_at_subject"))
    res = assess_motion(deck, com_height_m=subject_body(ctx).com_height, facing=m.subject.facing, mu_s=m.mii.mu,
                        b_over_h=m.mii.b_over_h, d_over_h=m.mii.d_over_h, alpha=alpha, unfiltered=raw)
    return StageOutput(summary=res.summary() | {"bridged_share": unsound_share(deck, _DECK_COLUMNS)})


STAGES = (Stage("mii", mii_stage, needs=("deck_motion", "angles", "static_com")),)
