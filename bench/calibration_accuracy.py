"""Calibration accuracy against a known camera: each intrinsic's error in units of its own sigma, seed by seed.

Not a speed benchmark: the question is whether the stated sigmas are honest
(errors within 2 sigma about 95 % of the time, an RMS of error/sigma near 1)
for the calibration media the thesis' camcorders give. For each seed the
pictures are rendered by trialproc.synth.calibration_media through the same
640x360 camera (fx 531.2, fy 529.0, k1 -0.105, k2 0.085, p1 4e-4, p2 -3e-4)
and calibrated by the library path the ``interior`` stage and ``trialproc
calibrate`` call, with the lens model of the truth (k1 k2 p1 p2; the choice
of terms is another question):

* ``interlaced``: a chessboard video, 12 frames, 9 with the board moving 3 px
  between the two fields (the fields used, each with its own geometry), 3
  still (the whole frame used) - :func:`trialproc.photogrammetry.field_media.calibrate_interlaced`;
* ``field3d``: 10 pictures of a 7 x 5 field of circular targets on posts up
  to 10 cm, six of them larger (the references) -
  :func:`trialproc.photogrammetry.target_field.calibrate_target_field`;
* ``planar``: the same field flat.

Run: ``python bench/calibration_accuracy.py`` (``--seeds 10 --cases interlaced field3d planar``);
``--json FILE`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trialproc.photogrammetry.calibrate import CalibrationResult, CalibrationTarget  # noqa: E402
from trialproc.photogrammetry.camera import INTRINSIC_NAMES, CameraModel  # noqa: E402
from trialproc.synth.calibration_media import (  # noqa: E402
    CalibrationRenderer,
    chessboard_outline,
    chessboard_points,
    interlaced_frames,
    make_target_field,
    target_motions,
)

TRUTH = CameraModel(640, 360, 531.2, 529.0, 321.3, 179.0, k1=-0.105, k2=0.085, p1=4e-4, p2=-3e-4)
TERMS = ("k1", "k2", "p1", "p2")
NAMES = [n for n in INTRINSIC_NAMES if n != "k3"]


def _interlaced(r: CalibrationRenderer, seed: int) -> tuple[CalibrationResult, str]:
    from trialproc.photogrammetry.field_media import calibrate_interlaced

    pts = np.vstack([chessboard_points(10, 7, 0.05), chessboard_outline(10, 7, 0.05)])
    motions = target_motions(TRUTH, pts, 12, seed=seed, moving=[i % 4 != 0 for i in range(12)])

    def render(R: np.ndarray, t: np.ndarray) -> np.ndarray:
        return r.chessboard(R, t, n_cols=10, n_rows=7, square_m=0.05)

    res = calibrate_interlaced(interlaced_frames(render, motions, seed=seed),
                               CalibrationTarget("chessboard", 6, 9, 0.05, 5), terms=TERMS)
    return res.result, f"{res.used}: {res.n_field_views} field + {res.n_frame_views} frame views"


def _field(depth_m: float) -> Callable[[CalibrationRenderer, int], tuple[CalibrationResult, str]]:
    def run(r: CalibrationRenderer, seed: int) -> tuple[CalibrationResult, str]:
        from trialproc.photogrammetry.target_field import TargetField, calibrate_target_field

        ids, pts, diam = make_target_field(depth_m=depth_m, seed=seed)
        field = TargetField(tuple(ids), pts, diam, source="synth")
        motions = target_motions(TRUTH, pts, 10, seed=seed, distance_m=(0.9, 1.6))

        def render(R: np.ndarray, t: np.ndarray) -> np.ndarray:
            return r.target_field(R, t, pts, diam)

        res = calibrate_target_field(interlaced_frames(render, motions, seed=seed), field, terms=TERMS)
        return res, f"{len(res.views)} views, {sum(len(v.image_points) for v in res.views)} targets"
    return run


CASES = {"interlaced": _interlaced, "field3d": _field(0.1), "planar": _field(0.0)}


def _rows(case: str, r: CalibrationRenderer, seeds: int) -> Iterator[dict[str, Any]]:
    for seed in range(seeds):
        t0 = time.perf_counter()
        res, what = CASES[case](r, seed)
        z = {n: (getattr(res.model, n) - getattr(TRUTH, n)) / res.model.sigmas[n] for n in NAMES}
        yield {"case": case, "seed": seed, "z": z, "rms_px": res.rms_px, "what": what,
               "s": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--cases", nargs="+", choices=sorted(CASES), default=["interlaced", "field3d", "planar"])
    ap.add_argument("--json", type=Path, help="also write the numbers here")
    args = ap.parse_args(argv)
    r = CalibrationRenderer(TRUTH)
    out: list[dict[str, Any]] = []
    for case in args.cases:
        print(f"\n{case}: error / sigma per intrinsic")
        print("seed " + " ".join(f"{n:>6}" for n in NAMES) + "   rms px  views")
        rows = []
        for row in _rows(case, r, args.seeds):
            rows.append(row)
            print(f"{row['seed']:4d} " + " ".join(f"{row['z'][n]:+6.2f}" for n in NAMES)
                  + f"   {row['rms_px']:.3f}  {row['what']} ({row['s']:.0f} s)", flush=True)
        z = np.array([[row["z"][n] for n in NAMES] for row in rows])
        print("|z|<2 " + " ".join(f"{v:6.0%}" for v in np.mean(np.abs(z) < 2, axis=0)))
        print("rms z " + " ".join(f"{v:6.2f}" for v in np.sqrt(np.mean(z**2, axis=0))))
        print(f"all within 2 sigma: {np.mean(np.abs(z) < 2):.0%} of {z.size} (about 95 % expected)")
        out += rows
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
