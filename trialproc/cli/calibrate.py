"""``trialproc calibrate CAMERA_ID MEDIA...``: calibrate a camera into the library.

MEDIA are images (any format OpenCV reads) and/or videos (every ``--every``-th
frame is searched for the target, then a diverse subset is kept:
:func:`trialproc.photogrammetry.calibrate.calibrate_from_frames`, the chain
the ``interior`` stage runs on a trial's ``calibration_media``). Writes
``<library>/<CAMERA_ID>/<date>.toml``, a coverage-map PNG beside it, and
prints a short report (text, or JSON with ``--json``). The library is the
user's (:func:`trialproc.resources.user_calibration_dir`:
``$TRIALPROC_CALIBRATION``, else ``~/.local/share/trialproc/calibration``)
unless ``--library`` names another folder; trials find entries there.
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
HELP = "calibrate a camera (interior orientation + distortion) from target images or video"


def register(parser: argparse.ArgumentParser) -> None:
    """Add the sub-command's arguments."""
    parser.add_argument("camera_id", metavar="CAMERA_ID", help="camera id in the library (e.g. sony-hdr-cx106e-1)")
    parser.add_argument("media", metavar="MEDIA", nargs="+", type=Path,
                        help="images, videos, or folders of them, showing the target")
    parser.add_argument("--pattern", default="chessboard", choices=["chessboard", "circles", "charuco"])
    parser.add_argument("--rows", type=int, default=6, help="inner corners (chessboard) / circle rows / squares")
    parser.add_argument("--cols", type=int, default=9, help="inner corners (chessboard) / circle cols / squares")
    parser.add_argument("--square-m", type=float, default=0.025, help="square size or circle spacing, m")
    parser.add_argument("--library", type=Path, default=None,
                        help="calibration library folder (default: the user's library, $TRIALPROC_CALIBRATION or "
                             "~/.local/share/trialproc/calibration)")
    parser.add_argument("--date", default=None, help="calibration date YYYY-MM-DD (default: today)")
    parser.add_argument("--name", default=None, help="optional label: file <date>-<name>.toml")
    parser.add_argument("--subpix-window", type=int, default=11,
                        help="cornerSubPix half window w (search window 2w+1 px); below half a square's size")
    parser.add_argument("--every", type=int, default=10, help="video: search every N-th frame")
    parser.add_argument("--max-views", type=int, default=25, help="views kept from videos")
    parser.add_argument("--no-reject", action="store_true", help="keep views flagged by the per-view RMS check")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    """Detect, select, calibrate, write the library entry and report."""
    import cv2
    import numpy as np

    from .. import __version__
    from ..io.atomic import write_bytes_atomic
    from ..io.calibration_store import CalibrationEntry, write_calibration
    from ..io.images import iter_media_frames
    from ..photogrammetry.calibrate import CalibrationTarget, calibrate_from_frames, render_coverage_map
    from ..resources import user_calibration_dir

    date = dt.date.fromisoformat(args.date) if args.date else dt.date.today()
    spec = CalibrationTarget(args.pattern, args.rows, args.cols, args.square_m, args.subpix_window)
    res = calibrate_from_frames(iter_media_frames(list(args.media), every=args.every), spec,
                                max_views=args.max_views, reject=not args.no_reject,
                                hint="check --pattern, --rows/--cols (inner corners for a chessboard) and that the "
                                     "whole target is in view")
    target = {"pattern": args.pattern, "rows": args.rows, "cols": args.cols, "square_m": args.square_m,
              "subpix_window": args.subpix_window}
    quality = {"first_rms_px": res.first_rms_px, "n_views": len(res.views), "n_images": res.n_images,
               "rejected_views": res.rejected, "view_threshold_px": res.threshold_px,
               "views": [v.label for v in res.views]}
    entry = CalibrationEntry(args.camera_id, date, res.model, res.rms_px, args.name, target, quality,
                             {"trialproc": __version__, "opencv": cv2.__version__})
    path = write_calibration(args.library if args.library is not None else user_calibration_dir(), entry)
    ok, png = cv2.imencode(".png", render_coverage_map(res))
    png_path = path.with_suffix(".coverage.png")
    if ok:
        write_bytes_atomic(png_path, png.tobytes())
    report = {"file": str(path), "coverage_png": str(png_path), "rms_px": res.rms_px, **quality,
              "per_view_rms_px": res.per_view_rms_px, "model": {n: float(v) for n, v in zip(
                  ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"), res.model.params, strict=True)},
              "sigmas": dict(res.model.sigmas), "coverage": np.asarray(res.coverage).tolist()}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_text(report)
    return 0


def _print_text(r: dict[str, Any]) -> None:
    out = sys.stdout
    out.write(f"calibration written to {r['file']} (coverage map {r['coverage_png']})\n")
    out.write(f"RMS {r['rms_px']:.4f} px over {r['n_views']} views (all views: {r['first_rms_px']:.4f} px)\n")
    for lab, e in r["per_view_rms_px"].items():
        flag = "  <- rejected" if lab in r["rejected_views"] else ""
        out.write(f"  {lab:30s} {e:7.3f} px{flag}\n")
    for n, v in r["model"].items():
        s = r["sigmas"].get(n)
        out.write(f"  {n:3s} = {v: .6g}" + (f" +- {s:.2g}\n" if s is not None else "\n"))
    out.write("coverage (corners per image cell):\n")
    for row in r["coverage"]:
        out.write("  " + " ".join(f"{c:4d}" for c in row) + "\n")
