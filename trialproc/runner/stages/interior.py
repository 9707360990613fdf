"""The ``interior`` stage: each camera's intrinsics, calibrated from its media or taken from a calibration library.

A camera with ``calibration_media`` (chessboard video or images) is
calibrated from them (:func:`trialproc.photogrammetry.calibrate.calibrate_from_frames`,
the function ``trialproc calibrate`` uses); any other takes the library entry
valid at the trial's date from the first library that holds it: the
trial's ``calibration/`` folder, the user's library, the shipped one
(:func:`trialproc.resources.calibration_libraries`). Either way the entry is
written to ``out/calibration/<camera>/<date>.toml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["InteriorParams", "interior_stage", "STAGES"]


@dataclass(frozen=True)
class InteriorParams:
    """``[params.interior]``: calibration from ``calibration_media``."""

    #: search every n-th frame of a calibration video for the target
    every_nth_frame: int = 3
    #: views kept (the most diverse) for the calibration adjustment
    max_views: int = 25
    #: drop the views whose RMS stands out and adjust again
    reject_views: bool = True


def _calibrate(m: Manifest, cam: Any, params: InteriorParams) -> tuple[Path, dict[str, Any]]:
    from ... import __version__
    from ...io.calibration_store import CalibrationEntry, write_calibration
    from ...io.images import iter_media_frames
    from ...photogrammetry.calibrate import CalibrationTarget, calibrate_from_frames

    t = m.target
    frames = iter_media_frames(cam.calibration_media, every=params.every_nth_frame,
                               key=f"camera {cam.id} calibration_media")
    res = calibrate_from_frames(frames, CalibrationTarget(t.pattern, t.rows, t.cols, t.square_m, t.subpix_window),
                                max_views=params.max_views, reject=params.reject_views, what=f"camera {cam.id}: ",
                                hint="check [calibration_target] (rows and cols count inner corners for a "
                                     "chessboard) and that the whole target is in view")
    entry = CalibrationEntry(cam.calibration or cam.id, m.trial.date, res.model, res.rms_px, None,
                             {"pattern": t.pattern, "rows": t.rows, "cols": t.cols, "square_m": t.square_m},
                             {"n_views": len(res.views), "rejected_views": res.rejected, "n_images": res.n_images},
                             {"trialproc": __version__})
    path = write_calibration(m.out_dir / "calibration", entry)
    return path, {"source": "calibration_media", "path": str(path.relative_to(m.out_dir)), "rms_px": res.rms_px,
                  "n_views": len(res.views), "rejected_views": list(res.rejected)}


def _from_library(m: Manifest, cam: Any) -> tuple[Path, dict[str, Any]]:
    from ...io.calibration_store import find_calibration, write_calibration
    from ...resources import calibration_libraries

    entry = find_calibration(calibration_libraries(m.root), cam.calibration or cam.id, m.trial.date)
    path = write_calibration(m.out_dir / "calibration", entry)
    source = f"library {entry.path.parent.name}/{entry.path.name}" if entry.path else "library"
    return path, {"source": source, "path": str(path.relative_to(m.out_dir)), "rms_px": entry.rms_px}


def interior_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/calibration/<camera>/<date>.toml`` for every camera (calibrated or selected)."""
    m = ctx.manifest
    out = StageOutput()
    cams: dict[str, Any] = {}
    for cam in m.cameras:
        path, cams[cam.id] = _calibrate(m, cam, ctx.params) if cam.calibration_media else _from_library(m, cam)
        out.files[f"calibration_{cam.id}"] = path
    out.summary = {"cameras": cams}
    return out


def _inputs(m: Manifest) -> list[Path]:
    """The calibration media, and the library files a camera without media chooses among."""
    from ...io.calibration_store import library_files
    from ...resources import calibration_libraries

    libraries = calibration_libraries(m.root)
    return [p for c in m.cameras for p in (c.calibration_media or library_files(libraries, c.calibration or c.id))]


def _no_cameras(m: Manifest) -> str | None:
    return None if m.cameras else "no cameras in this trial"


STAGES = (Stage("interior", interior_stage, params=InteriorParams, inputs=_inputs, skip=_no_cameras),)
