"""The ``interior`` stage: each camera's intrinsics, calibrated from its media or taken from a calibration library.

A camera with ``calibration_media`` (a target's video or images) is
calibrated from them: a board (chessboard, circle grid, ChArUco) with
:func:`trialproc.photogrammetry.field_media.calibrate_interlaced` (a video's
frames whole when the board is still between their two fields, else field by
field with each field's own geometry; the model is always the frame camera),
a target field (``[calibration_target] pattern = "field"``) with
:func:`trialproc.photogrammetry.target_field.calibrate_target_field`. The
summary says which media were used (``media_used``: frames, fields, or fields
and frames) and how many views of each. Any other camera takes the library entry
valid at the trial's date from the first library that holds it: the
trial's ``calibration/`` folder, the user's library, the shipped one
(:func:`trialproc.resources.calibration_libraries`). Either way the entry is
written to ``out/calibration/<camera>/<date>.toml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["InteriorParams", "MediaJob", "calibrate_media", "interior_stage", "STAGES"]


@dataclass(frozen=True)
class InteriorParams:
    """``[params.interior]``: calibration from ``calibration_media``."""

    #: search every n-th frame of a calibration video for the target
    every_nth_frame: int = 3
    #: views kept (the most diverse) for the calibration adjustment
    max_views: int = 25
    #: drop the views whose RMS stands out and adjust again
    reject_views: bool = True
    #: a board video's frames: "auto" (whole when the board is still between the fields, else each field),
    #: "fields" (always each field) or "frames" (progressive media); still images are always whole
    calibration_fields: Literal["auto", "fields", "frames"] = "auto"
    #: largest RMS motion of the board between the two fields of a frame still called still, frame pixels
    still_px: float = 0.5


def _media_mode(cam: Any, params: InteriorParams) -> str:
    from ...io.images import VIDEO_EXTENSIONS

    videos = any(p.is_dir() or p.suffix.lower() in VIDEO_EXTENSIONS for p in cam.calibration_media)
    return params.calibration_fields if videos else "frames"


@dataclass(frozen=True)
class MediaJob:
    """One camera calibrated from its media: a piece of the stage (picklable, for ``ctx.map``)."""

    camera: Any  # the manifest's camera entry
    target: Any  # the manifest's [calibration_target]
    date: Any  # the trial's date (the calibration entry's)
    out_dir: Path
    params: InteriorParams


def calibrate_media(job: MediaJob) -> tuple[Path, dict[str, Any]]:
    """Calibrate one camera from its ``calibration_media`` and write its entry under ``out/calibration/``."""
    from ... import __version__
    from ...io.calibration_store import CalibrationEntry, write_calibration
    from ...io.images import iter_media_frames

    cam, t, params = job.camera, job.target, job.params
    frames = iter_media_frames(cam.calibration_media, every=params.every_nth_frame,
                               key=f"camera {cam.id} calibration_media")
    what = f"camera {cam.id}: "
    if t.pattern == "field":
        from ...io.target_field import read_target_field
        from ...photogrammetry.target_field import calibrate_target_field

        tf = read_target_field(t.file or "", key="calibration_target.file")
        res = calibrate_target_field(frames, tf, polarity=t.polarity, max_views=params.max_views,
                                     reject=params.reject_views, what=what)
        target: dict[str, Any] = {"pattern": "field", "file": tf.source, "n_targets": len(tf.ids)}
        media = {"media_used": "frames", "n_frame_views": len(res.views), "n_field_views": 0}
    else:
        res, target, media = _calibrate_board(t, cam, params, frames, what)
    quality = {"n_views": len(res.views), "rejected_views": res.rejected, "n_images": res.n_images, **media}
    entry = CalibrationEntry(cam.calibration or cam.id, job.date, res.model, res.rms_px, None, target, quality,
                             {"trialproc": __version__})
    path = write_calibration(job.out_dir / "calibration", entry)
    return path, {"source": "calibration_media", "path": str(path.relative_to(job.out_dir)), "rms_px": res.rms_px,
                  "n_views": len(res.views), "rejected_views": list(res.rejected), **media}


def _calibrate_board(t: Any, cam: Any, params: InteriorParams, frames: Any,
                     what: str) -> tuple[Any, dict[str, Any], dict[str, Any]]:
    from ...photogrammetry.calibrate import CalibrationTarget
    from ...photogrammetry.field_media import calibrate_interlaced

    res = calibrate_interlaced(frames, CalibrationTarget(t.pattern, t.rows, t.cols, t.square_m, t.subpix_window),
                               mode=_media_mode(cam, params), still_px=params.still_px, max_views=params.max_views,
                               reject=params.reject_views, what=what,
                               hint="check [calibration_target] (rows and cols count inner corners for a "
                                    "chessboard) and that the whole target is in view")
    target = {"pattern": t.pattern, "rows": t.rows, "cols": t.cols, "square_m": t.square_m,
              "subpix_window": "auto" if t.subpix_window is None else t.subpix_window}
    return res.result, target, res.summary()


def _from_library(m: Manifest, cam: Any) -> tuple[Path, dict[str, Any]]:
    from ...io.calibration_store import find_calibration, write_calibration
    from ...resources import calibration_libraries

    entry = find_calibration(calibration_libraries(m.root), cam.calibration or cam.id, m.trial.date)
    if entry.model.rational:
        from ...errors import InputError

        raise InputError(f"camera {cam.id}: {entry.path}: the entry uses the rational lens model (k4-k6), which "
                         "the camera orientation (bundle) does not take yet; calibrate the camera with "
                         "--model standard")
    path = write_calibration(m.out_dir / "calibration", entry)
    source = f"library {entry.path.parent.name}/{entry.path.name}" if entry.path else "library"
    return path, {"source": source, "path": str(path.relative_to(m.out_dir)), "rms_px": entry.rms_px}


def interior_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/calibration/<camera>/<date>.toml`` for every camera (calibrated or selected)."""
    m = ctx.manifest
    # the cameras with media are independent pieces (seconds of decoding and board search each); the
    # manifest's fields are read here, where the stage's cache key records them
    jobs = [MediaJob(c, m.target, m.trial.date, m.out_dir, ctx.params) for c in m.cameras if c.calibration_media]
    done = dict(zip((j.camera.id for j in jobs), ctx.map(calibrate_media, jobs), strict=True))
    out = StageOutput()
    cams: dict[str, Any] = {}
    for cam in m.cameras:
        path, cams[cam.id] = done[cam.id] if cam.id in done else _from_library(m, cam)
        out.files[f"calibration_{cam.id}"] = path
    out.summary = {"cameras": cams}
    return out


def _inputs(m: Manifest) -> list[Path]:
    """The calibration media, and the library files a camera without media chooses among."""
    from ...io.calibration_store import library_files
    from ...resources import calibration_libraries

    libraries = calibration_libraries(m.root)
    files = [p for c in m.cameras for p in (c.calibration_media or library_files(libraries, c.calibration or c.id))]
    if m.target.file is not None and m.target.file.is_file() and any(c.calibration_media for c in m.cameras):
        files.append(m.target.file)
    return [f for p in files for f in (_media_in(p) if p.is_dir() else [p])]


def _media_in(folder: Path) -> list[Path]:
    """The images and videos a calibration media folder stands for (those ``iter_media_frames`` reads)."""
    from ...io.images import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS

    return sorted(f for f in folder.iterdir() if f.suffix.lower() in VIDEO_EXTENSIONS | IMAGE_EXTENSIONS)


def _no_cameras(m: Manifest) -> str | None:
    return None if m.cameras else "no cameras in this trial"


STAGES = (Stage("interior", interior_stage, params=InteriorParams, inputs=_inputs, skip=_no_cameras),)
