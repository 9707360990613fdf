"""The subject's body parameters, shared by the ``posture`` and ``mii`` stages."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..stage import StageContext

if TYPE_CHECKING:
    from ...posture.anthropometry import BodyParams

__all__ = ["subject_body"]


def subject_body(ctx: StageContext) -> BodyParams:
    """Anthropometry of ``[subject]``; the CoM height from ``[subject].com_height_m`` (above the ankle joint,
    docs/manifest.md), else from the static capture's ``static_com.json`` when the ``static_com`` stage found one
    (its ``com_height_m`` is above the sole: the deck under the subject), else the regression's.

    The model's pendulum length is ``BodyParams.h`` (CoM above the ankle); the MII thresholds use
    ``BodyParams.com_height`` (CoM above the deck).
    """
    from ...io.static_com_json import read_static_com
    from ...posture.anthropometry import anthropometry

    s = ctx.manifest.subject
    if s.com_height_m is not None:
        return anthropometry(s.mass_kg, s.height_m, com_above_ankle_m=s.com_height_m)
    com = None
    if ctx.has("static_com", "static_com"):
        com = read_static_com(ctx.file("static_com", "static_com")).com_height_m
    return anthropometry(s.mass_kg, s.height_m, com_height_m=com)
