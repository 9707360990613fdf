"""``trialproc calibrate CAMERA_ID MEDIA...``: calibrate a camera into the library, or check an entry.

MEDIA are images (any format OpenCV reads) and/or videos (every ``--every``-th
frame is searched for the target, then a diverse subset is kept:
:func:`trialproc.photogrammetry.calibrate.calibrate_from_frames`, the chain
the ``interior`` stage runs on a trial's ``calibration_media``). The lens
model is chosen by the data unless ``--free``/``--fix`` say otherwise; a
calibration that fails a quality gate (:mod:`trialproc.photogrammetry.calib_gates`)
is refused, one line per gate (exit 2), unless ``--accept-poor``. Writes
``<library>/<CAMERA_ID>/<date>.toml``, a coverage-map PNG beside it, and
prints a short report (text, or JSON with ``--json``) with the model chosen
and why, every gate, and the drift from the camera's earlier entries. The
library is the user's (:func:`trialproc.resources.user_calibration_dir`:
``$TRIALPROC_CALIBRATION``, else ``~/.local/share/trialproc/calibration``)
unless ``--library`` names another folder; trials find entries there.

``--target-field CSV`` calibrates from pictures of a target field (circular
targets identified by their layout, :func:`trialproc.photogrammetry.target_field.calibrate_target_field`)
instead of a board; a board video is used field by field with each field's own geometry
where the board moved between the two fields, whole where it was still
(:func:`trialproc.photogrammetry.field_media.calibrate_interlaced`), as the
``interior`` stage does; ``--fields`` and ``--still-px`` say otherwise.

``--check`` writes nothing: it measures how well the camera's entry valid at
``--date`` (default: the latest) fits MEDIA, with the entry's intrinsics held
and each view's pose solved.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["NAME", "HELP", "register", "run"]

NAME = "calibrate"
HELP = "calibrate a camera (interior orientation + distortion) from target images or video, or check an entry"


def register(parser: argparse.ArgumentParser) -> None:
    """Add the sub-command's arguments."""
    parser.add_argument("camera_id", metavar="CAMERA_ID", help="camera id in the library (e.g. sony-hdr-cx106e-1)")
    parser.add_argument("media", metavar="MEDIA", nargs="+", type=Path,
                        help="images, videos, or folders of them, showing the target")
    parser.add_argument("--check", action="store_true",
                        help="write nothing: measure how well the library entry fits MEDIA (RMS, verdict)")
    parser.add_argument("--pattern", default="chessboard", choices=["chessboard", "circles", "charuco"])
    parser.add_argument("--rows", type=int, default=6, help="inner corners (chessboard) / circle rows / squares")
    parser.add_argument("--cols", type=int, default=9, help="inner corners (chessboard) / circle cols / squares")
    parser.add_argument("--square-m", type=float, default=0.025, help="square size or circle spacing, m")
    parser.add_argument("--library", type=Path, default=None,
                        help="calibration library folder (default: the user's library, $TRIALPROC_CALIBRATION or "
                             "~/.local/share/trialproc/calibration)")
    parser.add_argument("--date", default=None, help="calibration date YYYY-MM-DD (default: today)")
    parser.add_argument("--name", default=None, help="optional label: file <date>-<name>.toml")
    parser.add_argument("--subpix-window", type=int, default=None,
                        help="cornerSubPix half window w (search window 2w+1 px); default 5, lowered where the "
                             "squares are small; a larger one than the squares allow is lowered and fails a gate")
    parser.add_argument("--every", type=int, default=10, help="video: search every N-th frame")
    parser.add_argument("--max-views", type=int, default=25, help="views kept from videos")
    parser.add_argument("--no-reject", action="store_true", help="keep views flagged by the per-view RMS check")
    _register_media(parser)
    _register_model(parser)
    _register_gates(parser)
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def _register_media(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--target-field", type=Path, default=None, metavar="CSV",
                        help="calibrate from a target field given as id,x,y,z[,diameter_m] (m) instead of a board "
                             "(--pattern, --rows, --cols, --square-m are then not used)")
    parser.add_argument("--polarity", default=None, metavar="auto|bright|dark",
                        help="target field: bright discs on a dark ground, dark on bright, or auto (default)")
    parser.add_argument("--fields", default=None, metavar="auto|fields|frames",
                        help="board video of an interlaced camcorder: each field with its own geometry "
                             "(fields), whole frames (frames), or whole only where the board is still between "
                             "the two fields (auto); default: auto for videos, frames for still images")
    parser.add_argument("--still-px", type=float, default=None, metavar="PX",
                        help="with --fields auto: largest RMS board motion between the two fields of a frame "
                             "still taken whole, frame px (default 0.5)")


def _media_options(args: argparse.Namespace) -> tuple[str | None, str, float]:
    """``(fields mode or None, polarity, still_px)``, checked: one line for each misuse."""
    from .._check import check_option, check_positive
    from ..errors import ParameterError

    if args.target_field is not None:
        for opt, val in (("--fields", args.fields), ("--still-px", args.still_px)):
            if val is not None:
                raise ParameterError(opt, "applies to board videos, not to --target-field pictures")
        polarity = "auto" if args.polarity is None else args.polarity
        check_option("--polarity", polarity, ("auto", "bright", "dark"))
        return None, polarity, 0.5
    if args.polarity is not None:
        raise ParameterError("--polarity", "applies to --target-field only (the discs of a target field)")
    mode = args.fields if args.fields is not None or args.still_px is None else "auto"
    if mode is None and any(_is_video(p) for p in args.media):
        mode = "auto"  # a camcorder's video: whole frames only where the board is still, as the interior stage
    if mode is not None:
        check_option("--fields", mode, ("auto", "fields", "frames"))
    still = 0.5 if args.still_px is None else float(args.still_px)
    check_positive("--still-px", still)
    return mode, "auto", still


def _is_video(path: Path) -> bool:
    """A video file, or a folder holding one (the media ``iter_media_frames`` reads as videos)."""
    from ..io.images import VIDEO_EXTENSIONS

    if path.is_dir():
        return any(f.suffix.lower() in VIDEO_EXTENSIONS for f in path.iterdir())
    return path.suffix.lower() in VIDEO_EXTENSIONS


def _register_model(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fix", action="append", default=[], metavar="TERM",
                        help="hold a distortion term at 0 (repeatable): k1 k2 p1 p2 k3, and k4 k5 k6 with --model "
                             "rational (p1, p2 go together; fixing any of k4 k5 k6 holds the three)")
    parser.add_argument("--free", action="store_true",
                        help="adjust every distortion term not --fix'ed instead of choosing them by AIC")
    parser.add_argument("--model", default="standard", choices=["standard", "rational"],
                        help="lens model: standard Brown-Conrady (k1 k2 p1 p2 k3) or OpenCV's rational model, whose "
                             "k4 k5 k6 are kept only when they lower the AIC (all eight with --free)")


def _register_gates(parser: argparse.ArgumentParser) -> None:
    from ..photogrammetry.calib_detect import MAX_COMB_RATIO, MAX_EDGE_PX
    from ..photogrammetry.calib_gates import GateBounds

    b = GateBounds()
    parser.add_argument("--max-rms", type=float, default=b.max_rms_px, help="rms gate: largest RMS, px")
    parser.add_argument("--min-views", type=int, default=b.min_views, help="views gate: fewest views kept")
    parser.add_argument("--min-coverage", type=float, default=b.min_coverage,
                        help="coverage gate: smallest share of the 6x8 image cells holding target points")
    parser.add_argument("--min-tilt-deg", type=float, default=b.min_tilt_deg,
                        help="tilt gate: smallest largest angle between two views' target normals, deg")
    parser.add_argument("--max-loo-shift", type=float, default=b.max_loo_shift,
                        help="stability gate: largest move of a parameter, in sigmas, when one view is left out")
    parser.add_argument("--max-edge-px", type=float, default=MAX_EDGE_PX,
                        help="views whose edges are wider than this (px) are refused as blurred")
    parser.add_argument("--max-comb-ratio", type=float, default=MAX_COMB_RATIO,
                        help="views combed by interlacing beyond this ratio are refused")
    parser.add_argument("--accept-poor", action="store_true",
                        help="write a calibration that fails quality gates (they are recorded in the entry)")


def run(args: argparse.Namespace) -> int:
    """Detect, select, calibrate, gate, write the library entry and report (or check an entry)."""
    from ..io.images import iter_media_frames
    from ..photogrammetry.calib_gates import GateBounds
    from ..photogrammetry.calibrate import CalibrationTarget, calibrate_from_frames
    from ..resources import user_calibration_dir

    library = args.library if args.library is not None else user_calibration_dir()
    spec = CalibrationTarget(args.pattern, args.rows, args.cols, args.square_m, args.subpix_window,
                             args.max_edge_px, args.max_comb_ratio)
    frames = iter_media_frames(list(args.media), every=args.every)
    if args.check:
        return _check(args, library, spec, frames)
    mode, polarity, still_px = _media_options(args)
    bounds = GateBounds(args.max_rms, args.min_views, args.min_coverage, args.min_tilt_deg, args.max_loo_shift)
    adjust = {"terms": "free" if args.free else "auto", "fix": args.fix, "model": args.model, "bounds": bounds,
              "max_views": args.max_views, "reject": not args.no_reject, "refuse_poor": not args.accept_poor}
    hint = "check --pattern, --rows/--cols (inner corners for a chessboard) and that the whole target is in view"
    media: dict[str, Any] = {}
    if args.target_field is not None:
        from ..io.target_field import read_target_field
        from ..photogrammetry.target_field import calibrate_target_field

        tf = read_target_field(args.target_field, key="--target-field")
        res = calibrate_target_field(frames, tf, polarity=polarity, **adjust)
        target: dict[str, Any] = {"pattern": "field", "file": str(args.target_field), "n_targets": len(tf.ids),
                                  "polarity": polarity}
    else:
        target = {"pattern": args.pattern, "rows": args.rows, "cols": args.cols, "square_m": args.square_m,
                  "subpix_window": "auto" if args.subpix_window is None else args.subpix_window}
        if mode is None:
            res = calibrate_from_frames(frames, spec, hint=hint, **adjust)
        else:
            from ..photogrammetry.field_media import calibrate_interlaced

            mc = calibrate_interlaced(frames, spec, mode=mode, still_px=still_px, hint=hint, **adjust)
            res, media = mc.result, {"fields": mode, "still_px": still_px, **mc.summary()}
    report = _write(args, library, res, target, media)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_text(report)
    return 0


def _write(args: argparse.Namespace, library: Path, res: Any, target: dict[str, Any],
           media: dict[str, Any]) -> dict[str, Any]:
    """Write the entry and its coverage PNG; the report."""
    import cv2
    import numpy as np

    from .. import __version__
    from ..io.atomic import write_bytes_atomic
    from ..io.calibration_store import CalibrationEntry, write_calibration
    from ..photogrammetry.calibrate import render_coverage_map

    date = dt.date.fromisoformat(args.date) if args.date else dt.date.today()
    drift = _drift(library, args.camera_id, date, args.name, res.model)
    quality = {**media, "first_rms_px": res.first_rms_px, "n_views": len(res.views), "n_images": res.n_images,
               "n_found": res.n_found, "rejected_views": res.rejected, "view_threshold_px": res.threshold_px,
               "views": [v.label for v in res.views], "refused_views": [f"{k}: {v}" for k, v in res.refused.items()],
               "lens_free": list(res.lens.free), "lens_reason": res.lens.reason,
               **{f"formal_sigma_{k}": v for k, v in res.formal_sigmas.items()},
               **{f"gate_{g.name}": float(g.value) for g in res.gates},
               "failed_gates": res.failed_gates, "drift": [d["text"] for d in drift if d["flagged"]]}
    entry = CalibrationEntry(args.camera_id, date, res.model, res.rms_px, args.name, target, quality,
                             {"trialproc": __version__, "opencv": cv2.__version__})
    path = write_calibration(library, entry)
    ok, png = cv2.imencode(".png", render_coverage_map(res))
    png_path = path.with_suffix(".coverage.png")
    if ok:
        write_bytes_atomic(png_path, png.tobytes())
    gates = [{"gate": g.name, "value": float(g.value), "bound": float(g.bound), "passed": g.passed} for g in res.gates]
    return {"file": str(path), "coverage_png": str(png_path), "rms_px": res.rms_px, **quality,
            "per_view_rms_px": res.per_view_rms_px, "model": {n: float(v) for n, v in zip(
                res.model.names, res.model.params, strict=True)},
            "sigmas": dict(res.model.sigmas), "coverage": np.asarray(res.coverage).tolist(), "gates": gates,
            "drift_all": drift}


def _drift(library: Path, camera_id: str, date: dt.date, name: str | None, model: Any) -> list[dict[str, Any]]:
    """The new model against every earlier entry of the camera (flagged changes beyond 3 combined sigmas)."""
    from ..errors import InputError
    from ..io.calibration_store import list_calibrations, read_calibration
    from ..photogrammetry.calib_record import compare_models, distortion_difference_px

    out = []
    for day, label, path in list_calibrations(library, camera_id):
        if day > date or (day == date and label == name):
            continue
        try:
            old = read_calibration(path)
        except InputError:
            continue
        if old.model.size != model.size:
            continue
        moved = [d for d in compare_models(model, old.model) if d.flagged]
        dpx = distortion_difference_px(model, old.model)
        text = (f"against {path.name}: " + ", ".join(f"{d.name} {d.delta:+.4g} ({d.z:.1f} sigma)" for d in moved)
                + f"; distortion differs by up to {dpx:.2f} px") if moved else ""
        out.append({"entry": path.name, "flagged": bool(moved), "moved": {d.name: round(d.z, 2) for d in moved},
                    "distortion_difference_px": dpx, "text": text})
    return out


def _check(args: argparse.Namespace, library: Path, spec: Any, frames: Any) -> int:
    """``--check``: the entry's fit to new images."""
    from ..errors import CalibrationError
    from ..io.calibration_store import find_calibration
    from ..photogrammetry.calib_record import check_fit
    from ..photogrammetry.calibrate import inspect_image

    day = dt.date.fromisoformat(args.date) if args.date else dt.date.max
    entry = find_calibration([library], args.camera_id, day)
    views, n = [], 0
    for label, img in frames:
        n += 1
        v, why = inspect_image(img, spec, label=label)
        if v is not None and not why:
            views.append(v)
    if not views:
        raise CalibrationError(f"no usable {spec.describe()} in any of {n} image(s); nothing to check the entry on")
    if views[0].image_size != entry.model.size:
        w, h = entry.model.size
        raise CalibrationError(f"{entry.path}: the entry is for {w}x{h} images but the media are "
                               f"{views[0].image_size[0]}x{views[0].image_size[1]}")
    fit = check_fit(entry.model, views, max_rms_px=args.max_rms)
    rep = {"entry": str(entry.path), "rms_px": fit.rms_px, "entry_rms_px": entry.rms_px, "verdict": fit.verdict,
           "bound_px": fit.bound_px, "n_images": n, "n_views": len(views), "per_view_rms_px": fit.per_view_rms_px}
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        sys.stdout.write(f"{entry.path}: RMS {fit.rms_px:.4f} px over {len(views)} views of {n} image(s) with its "
                         f"intrinsics held (its own RMS {entry.rms_px:.4f} px): {fit.verdict} (bound "
                         f"{fit.bound_px:g} px)\n")
        for lab, e in fit.per_view_rms_px.items():
            sys.stdout.write(f"  {lab:30s} {e:7.3f} px\n")
    return 0


def _print_text(r: dict[str, Any]) -> None:
    out = sys.stdout
    out.write(f"calibration written to {r['file']} (coverage map {r['coverage_png']})\n")
    out.write(f"RMS {r['rms_px']:.4f} px over {r['n_views']} views (all views: {r['first_rms_px']:.4f} px); "
              f"target in {r['n_found']} of {r['n_images']} image(s), {len(r['refused_views'])} refused\n")
    for why in r["refused_views"]:
        out.write(f"  refused {why}\n")
    out.write(f"lens model: {' '.join(r['lens_free']) or 'no distortion'} adjusted; {r['lens_reason']}\n")
    for lab, e in r["per_view_rms_px"].items():
        flag = "  <- rejected" if lab in r["rejected_views"] else ""
        out.write(f"  {lab:30s} {e:7.3f} px{flag}\n")
    for n, v in r["model"].items():
        s = r["sigmas"].get(n)
        out.write(f"  {n:3s} = {v: .6g}" + (f" +- {s:.2g}\n" if s is not None else "  (held)\n"))
    for g in r["gates"]:
        verdict = "ok" if g["passed"] else "FAILED"
        out.write(f"gate {g['gate']:13s} {g['value']:9.4g} (bound {g['bound']:g}): {verdict}\n")
    for line in r["failed_gates"]:
        out.write(f"  written with --accept-poor despite {line}\n")
    for d in r["drift_all"]:
        out.write(f"drift {d['text']}\n" if d["flagged"] else f"no drift beyond 3 sigma against {d['entry']}\n")
    out.write("coverage (corners per image cell):\n")
    for row in r["coverage"]:
        out.write("  " + " ".join(f"{c:4d}" for c in row) + "\n")
