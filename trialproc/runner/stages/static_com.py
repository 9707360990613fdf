"""The ``static_com`` stage: the subject's 21 markers and CoM height (thesis 5.4.3, Table 5.5).

Reads the manifest's ``[static]`` section:

* ``videos = {cam1 = "static/cam1.avi", ...}``: the subject standing still
  filmed by the trial's cameras. The markers are reconstructed with the
  poses and intrinsics of ``out/orientation.json`` (stage ``orientation``,
  :func:`trialproc.biomech.static_com.capture_from_videos`); an optional
  ``static/label_fixes.csv`` beside the videos fixes labels (``marker,point``
  with the point numbers listed in ``static_com.json`` under
  ``points_first_frame``, or ``x,y,z,marker``).
* ``file = "static/markers.csv"`` (or ``.c3d``): marker positions measured
  elsewhere, read with :func:`trialproc.io.markers.read_markers`.

Writes ``out/static_com.json`` (:func:`trialproc.io.static_com_json.write_static_com`:
the mean CoM, its height above the deck, the CoM per frame, missing markers
by name) and ``out/streams/static_markers.parquet`` (the 21 markers per
frame, m). ``com_height_m`` is the CoM height above the sole, the value the
model stages use when the manifest has no ``subject.com_height_m``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from contextlib import ExitStack, closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ...errors import FormatError, ProcessingError
from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

if TYPE_CHECKING:
    from ...biomech.static_capture import DetectOptions, MatchOptions
    from ...biomech.static_com import CaptureOptions, ComOptions, StaticCapture
    from ...biomech.static_labels import LabelOptions
    from ...photogrammetry.camera import CameraModel, CameraPose

__all__ = ["StaticComParams", "DetectParams", "MatchParams", "LabelParams", "static_com_stage", "LABEL_FIXES_FILE",
           "STAGES"]

#: the label-fix CSV looked for in the trial folder
LABEL_FIXES_FILE = "static/label_fixes.csv"


@dataclass(frozen=True)
class DetectParams:
    """``[params.static_com.detect]``: :func:`trialproc.biomech.static_capture.detect_markers`."""

    #: smallest dark disc in the image, px
    min_diameter_px: float = 2.0
    #: largest dark disc in the image, px
    max_diameter_px: float = 24.0
    #: darkness below the surrounding patch a disc must reach, code values
    min_contrast: float = 40.0
    #: largest ratio of a disc's principal axes
    max_elongation: float = 2.5
    #: fewest markers an image must show
    min_count: int = 1

    def options(self) -> DetectOptions:
        from ...biomech.static_capture import DetectOptions

        return DetectOptions(**dataclasses.asdict(self))


@dataclass(frozen=True)
class MatchParams:
    """``[params.static_com.match]``: :func:`trialproc.biomech.static_capture.match_markers`."""

    #: largest symmetric epipolar distance of a matched pair, px
    max_epipolar_px: float = 3.0
    #: largest reprojection RMS of a three-view match, px
    max_reprojection_px: float = 3.0
    #: every camera with detections must have at least this fraction of them matched
    min_matched_fraction: float = 0.5

    def options(self) -> MatchOptions:
        from ...biomech.static_capture import MatchOptions

        return MatchOptions(**dataclasses.asdict(self))


@dataclass(frozen=True)
class LabelParams:
    """``[params.static_com.label]``: :func:`trialproc.biomech.static_labels.label_markers`."""

    #: largest distance of a point from its template marker, m
    gate_m: float = 0.06
    #: step of the heading search, degrees
    heading_step_deg: float = 15.0
    #: the heading search covers the expected facing +- this, degrees
    heading_range_deg: float = 100.0
    #: assignment / similarity rounds per heading
    n_iter: int = 12
    #: largest acceptable RMS distance to the fitted template, m
    max_rms_m: float = 0.05

    def options(self) -> LabelOptions:
        from ...biomech.static_labels import LabelOptions

        return LabelOptions(**dataclasses.asdict(self))


@dataclass(frozen=True)
class StaticComParams:
    """``[params.static_com]``."""

    #: frames of the static videos used at most
    max_frames: int = 50
    #: fill marker gaps before the CoM (:func:`trialproc.biomech.com.estimate_com`)
    fill_gaps: bool = False
    #: how gaps are filled
    method: str = "linear"
    #: longest gap filled, frames (None: any)
    max_gap: int | None = None
    #: how far a marker may sit from its landmark, m, each direction (the CoM heights' sigma): palpated
    #: landmarks vary by up to 15-20 mm for the iliac spines and the greater trochanter, the worst of them
    #: (Della Croce et al. 2005, a review), a few mm for bony prominences such as the malleoli
    placement_sd_m: float = 0.01
    detect: DetectParams = field(default_factory=DetectParams)
    match: MatchParams = field(default_factory=MatchParams)
    label: LabelParams = field(default_factory=LabelParams)

    def capture_options(self) -> CaptureOptions:
        from ...biomech.static_com import CaptureOptions

        return CaptureOptions(self.max_frames, self.detect.options(), self.match.options(), self.label.options())

    def com_options(self) -> ComOptions:
        from ...biomech.static_com import ComOptions

        return ComOptions(self.fill_gaps, self.method, self.max_gap, self.placement_sd_m)


def _cameras(ctx: StageContext, ids: Sequence[str]) -> tuple[list[CameraModel], list[CameraPose]]:
    """The static cameras' intrinsics and poses from ``orientation.json``."""
    from ...io.orientation_json import read_orientation

    path = ctx.file("orientation", "orientation") if ctx.has("orientation", "orientation") else \
        ctx.out_dir / "orientation.json"
    if not path.is_file():
        raise ProcessingError(f"static_com needs the camera poses of {path.name} (stage orientation); run it first")
    orient = read_orientation(path)
    for cid in ids:
        if cid not in orient.poses:
            raise ProcessingError(f"[static].videos.{cid}: camera {cid!r} has no pose in {path.name} (cameras: "
                                  f"{', '.join(orient.poses)})")
        if cid not in orient.models:
            raise FormatError(path, None, f"cameras.{cid}.intrinsics: missing or incomplete",
                              "the orientation stage writes fx, fy, cx, cy, k1, k2, p1, p2, k3, width, height")
    return [orient.models[c] for c in ids], [orient.poses[c] for c in ids]


def _from_videos(ctx: StageContext) -> StaticCapture:
    from ...biomech.static_com import capture_from_videos
    from ...io.label_fixes import read_label_fixes
    from ...io.prefetch import prefetched
    from ...io.video import iter_fields

    m = ctx.manifest
    ids = list(m.static_videos)
    models, poses = _cameras(ctx, ids)
    order = {c.id: c.field_order for c in m.cameras}
    fix_path = m.root / LABEL_FIXES_FILE
    with ExitStack() as stack:
        # each camera's fields decode in a thread of their own while the markers of the last frame are searched;
        # closed (their threads joined) when the capture has taken the frames it uses
        fields = {c: stack.enter_context(closing(prefetched(iter_fields(m.static_videos[c],
                                                                         field_order=order.get(c, "auto")), depth=4)))
                  for c in ids}
        return capture_from_videos(fields, models, poses, height_m=m.subject.height_m, facing=m.subject.facing,
                                   options=ctx.params.capture_options(), fixes=read_label_fixes(fix_path),
                                   fixes_name=fix_path.name)


def _from_file(path: Path) -> StaticCapture:
    from ...biomech.static_com import capture_from_markers
    from ...io.markers import read_markers

    frames, markers, dmg = read_markers(path)
    return capture_from_markers(frames, markers, source=path.name, info={"file": path.name, "damage": dmg.to_dict()})


def static_com_stage(ctx: StageContext) -> StageOutput:
    """Markers and CoM of the static capture: ``out/static_com.json`` and ``streams/static_markers.parquet``."""
    from ...biomech.static_com import static_com
    from ...io.static_com_json import write_static_com
    from ...io.streams import write_stream

    m = ctx.manifest
    if m.static_videos:
        capture = _from_videos(ctx)
    elif m.static_file is not None:
        capture = _from_file(m.static_file)
    else:
        raise ProcessingError("static_com: trial.toml has no [static] videos or file")
    res = static_com(capture, ankle_z_m=m.subject.ankle_position_m[2], subject_height_m=m.subject.height_m,
                     options=ctx.params.com_options())
    return StageOutput({"static_com": write_static_com(m.out_dir / "static_com.json", res.document),
                        "static_markers": write_stream(res.markers, m.out_dir / "streams" / "static_markers.parquet")},
                       res.summary)


def _inputs(m: Manifest) -> list[Path]:
    files = list(m.static_videos.values()) + ([m.static_file] if m.static_file is not None else [])
    fix = m.root / LABEL_FIXES_FILE
    return files + ([fix] if fix.is_file() else [])


def _skip(m: Manifest) -> str | None:
    return None if (m.static_videos or m.static_file is not None) else "no [static] section in trial.toml"


STAGES = (Stage("static_com", static_com_stage, params=StaticComParams, needs=("orientation",), inputs=_inputs,
                skip=_skip),)
