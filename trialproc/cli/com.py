"""``trialproc com MARKERS``: body and segment centres of mass from a 21-marker file."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

NAME = "com"
HELP = "body CoM (Winter 14-segment model, thesis eq. 5.1) per frame from a 21-marker CSV or C3D file"


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("markers", metavar="MARKERS", help="marker file: .csv (frame, marker, x, y, z in m) or .c3d")
    p.add_argument("--unit", choices=sorted(_UNITS), default="m",
                   help="unit of the CSV coordinates (default m; a C3D file states its own); the output is in m")
    p.add_argument("--json", action="store_true", help="JSON instead of CSV")
    p.add_argument("--out", metavar="FILE", help="write to FILE (atomically) instead of standard output")
    p.add_argument("--fill-gaps", choices=["linear", "spline"], help="interpolate interior marker gaps")
    p.add_argument("--max-gap", type=int, default=None, help="longest gap to fill, frames")
    p.add_argument("--strict", action="store_true", help="refuse a damaged file instead of recovering")


#: metres per unit of the marker coordinates
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: the extent of a body's marker cloud in one frame, m: a crouching child to a tall adult with arms raised
_BODY_SPAN_M = (0.25, 3.0)


def _check_scale(path: str, markers: Any, unit: str) -> None:
    """Refuse coordinates whose scale is no body's in the stated unit, naming the likely unit."""
    import numpy as np

    from ..errors import FormatError

    finite = np.all(np.isfinite(markers), axis=2)  # (n_frames, 21)
    frames = np.where(finite[..., None], markers, np.nan)[finite.sum(axis=1) >= 2]
    if frames.shape[0] == 0:
        return
    spans = np.max(np.nanmax(frames, axis=1) - np.nanmin(frames, axis=1), axis=1)
    size = float(np.median(spans))
    lo, hi = _BODY_SPAN_M
    if lo <= size <= hi:
        return
    fits = [u for u, f in _UNITS.items() if lo <= size / _UNITS[unit] * f <= hi]
    stated = f"{size:.4g} m" if unit == "m" else f"{size / _UNITS[unit]:.4g} {unit} ({size:.4g} m)"
    what = f"the markers span {stated} per frame (median), but a body spans {lo:g}-{hi:g} m"
    hint = (f"the coordinates look like {fits[0]}: rerun with --unit {fits[0]}" if fits
            else "no unit makes that a body: check the columns are frame, marker, x, y, z")
    raise FormatError(path, None, what, hint)


def _check_out(args: argparse.Namespace) -> None:
    from ..errors import InputError

    if args.out and Path(args.out).resolve() == Path(args.markers).resolve():
        raise InputError(f"--out {args.out}: is the input marker file; inputs are never overwritten, "
                         "name another output file")
    if args.unit != "m" and Path(args.markers).suffix.lower() == ".c3d":
        raise InputError(f"--unit {args.unit}: applies to CSV marker files; {args.markers} is a C3D file, "
                         "which states its own unit (POINT:UNITS)")


def run(args: argparse.Namespace) -> int:
    from ..biomech.com import estimate_com, summarise_static_com
    from ..errors import ProcessingError
    from ..io.atomic import write_json_atomic, write_text_atomic
    from ..io.markers import read_markers

    _check_out(args)
    frames, markers, damage = read_markers(args.markers, strict=args.strict)
    markers = markers * _UNITS[args.unit] if args.unit != "m" else markers
    _check_scale(args.markers, markers, args.unit)
    res = estimate_com(
        markers, fill_gaps=args.fill_gaps is not None, method=args.fill_gaps or "linear", max_gap=args.max_gap
    )
    if not res.valid.any():
        raise ProcessingError(f"{args.markers}: 0 of {res.n_frames} frames with a body CoM ({res.describe_missing()}); "
                              "every frame lacks a marker: --fill-gaps fills interior gaps")
    try:
        static = summarise_static_com(res, markers)
    except ProcessingError:
        static = None
    if args.json:
        doc = res.to_dict(frames) | {"file": str(args.markers), "damage": damage.to_dict()}
        doc["static"] = None if static is None else static.to_dict()
        if args.out:
            write_json_atomic(args.out, doc)
        else:
            sys.stdout.write(json.dumps(doc, indent=1) + "\n")
    elif args.out:
        write_text_atomic(args.out, res.to_csv_text(frames))
    else:
        sys.stdout.write(res.to_csv_text(frames))
    print(f"{int(res.valid.sum())} of {res.n_frames} frames with a body CoM; {damage.summary()}", file=sys.stderr)
    if static is not None:
        print(f"mean CoM height above the ankles {static.height_m:.3f} m (z up)", file=sys.stderr)
    return 0
