"""Static capture: accuracy against synthetic truth and speed against OpenCV's SimpleBlobDetector.

Renders a synthetic static capture (three cameras, 21 markers, 18 mm discs on
45 mm patches) at several resolutions (rendering is setup, outside the timing),
then measures

* detection: centre error of trialproc's ``detect_markers`` and of OpenCV's
  ``SimpleBlobDetector`` (dark blobs, the same size range) against the true
  projections, and their time on the same images, alternated;
* the whole chain (detect, match, triangulate, label): 3D marker error and the
  CoM height error against ``estimate_com`` of the true markers.

Run: ``python3 dev.py bench static_capture`` (``--sizes 640x360 960x540 1920x1080 --rounds 3``)
"""

from __future__ import annotations

from typing import Any

import _harness as h
import cv2
import numpy as np

from trialproc.biomech.com import estimate_com, summarise_static_com
from trialproc.biomech.static_capture import detect_markers, reconstruct_static_capture
from trialproc.photogrammetry.camera import project
from trialproc.synth.scene import SynthConfig
from trialproc.synth.static import render_static_capture
from trialproc.synth.trial import generate_trial

N_FRAMES = 5


def _blob_detector(max_d: float) -> cv2.SimpleBlobDetector:
    p = cv2.SimpleBlobDetector_Params()
    p.filterByColor, p.blobColor = True, 0
    p.filterByArea, p.minArea, p.maxArea = True, 2.0, float(np.pi / 4 * max_d**2)
    p.filterByCircularity, p.minCircularity = True, 0.5
    p.filterByInertia, p.minInertiaRatio = True, 0.15
    p.filterByConvexity = False
    p.minThreshold, p.maxThreshold, p.thresholdStep = 10.0, 120.0, 10.0
    p.minDistBetweenBlobs = 2.0
    return cv2.SimpleBlobDetector_create(p)


def _match_error(found: np.ndarray, truth: np.ndarray) -> tuple[float, int]:
    if not len(found):
        return float("nan"), 0
    d = np.linalg.norm(truth[:, None] - found[None], axis=2)
    best = d.min(axis=1)
    ok = best < 1.5
    return float(np.sqrt(np.mean(best[ok] ** 2))) if ok.any() else float("nan"), int(ok.sum())


def _errors(found: list[np.ndarray], truths: list[np.ndarray]) -> tuple[float, float]:
    """Mean centre error (px) and share of the true markers found, over the images."""
    errs, n = [], 0
    for f, t in zip(found, truths, strict=True):
        e, k = _match_error(f.reshape(-1, 2), t)
        errs.append(e)
        n += k
    return float(np.nanmean(errs)), n / sum(len(t) for t in truths)


def run(rep: h.Report, width: int, height: int, a: Any) -> None:
    trial = generate_trial(SynthConfig(seed=3, duration_s=16.0, width=width, height=height))
    cap = render_static_capture(trial, seconds=N_FRAMES * 0.04, seed=5)
    ids = [c.id for c in trial.cameras]
    frames = list(zip(*[list(cap.videos[c]) for c in ids], strict=True))
    images = [img for images in frames for img in images]
    truths = [project(cap.markers[f], cam.model, cam.pose) for f in range(len(frames)) for cam in trial.cameras]
    blob = _blob_detector(24.0)

    def ours() -> list[np.ndarray]:
        return [detect_markers(img) for img in images]

    def opencv() -> list[np.ndarray]:
        return [np.array([k.pt for k in blob.detect(img)]) for img in images]

    def chain() -> Any:
        return reconstruct_static_capture(frames, [c.model for c in trial.cameras], [c.pose for c in trial.cameras],
                                          height_m=trial.config.subject_height_m, facing=trial.config.facing)

    size = f"{width}x{height}"
    rep.add_runs(h.alternate([h.call("trialproc detect_markers", ours), h.call("OpenCV SimpleBlobDetector", opencv),
                              h.call("trialproc whole chain", chain)], rounds=a.rounds, warmup=a.warmup), group=size)
    (e_ours, f_ours), (e_cv, f_cv) = _errors(ours(), truths), _errors(opencv(), truths)
    res = chain()
    err3 = np.linalg.norm(res.markers - cap.markers, axis=2)
    h_est = summarise_static_com(estimate_com(res.markers), res.markers).com_m[2]
    h_true = summarise_static_com(estimate_com(cap.markers), cap.markers).com_m[2]
    rep.extra[size] = {"det_rms_px": e_ours, "det_found": f_ours, "cv_rms_px": e_cv, "cv_found": f_cv,
                       "err3d_rms_mm": 1e3 * float(np.sqrt(np.nanmean(err3**2))),
                       "err3d_max_mm": 1e3 * float(np.nanmax(err3)), "com_height_err_mm": 1e3 * abs(h_est - h_true),
                       "missing": len(res.missing())}
    per = 1e3 / len(images)
    rep.row(f"static-capture marker centres, {size}, {len(images)} images",
            f"{e_ours:.3f} px error, {100 * f_ours:.0f} % found, "
            f"{h.fmt_s(rep.stats(f'{size}: trialproc detect_markers'), scale=per, unit='ms', digits=1)} per image; "
            f"chain 3D error {rep.extra[size]['err3d_rms_mm']:.2f} mm RMS, CoM height "
            f"{rep.extra[size]['com_height_err_mm']:.2f} mm",
            f"OpenCV `SimpleBlobDetector` {e_cv:.3f} px, {100 * f_cv:.0f} % found, "
            f"{h.fmt_s(rep.stats(f'{size}: OpenCV SimpleBlobDetector'), scale=per, unit='ms', digits=1)} per image",
            h.fmt_ratio(rep.ratio(f"{size}: trialproc detect_markers", f"{size}: OpenCV SimpleBlobDetector"),
                        unit="x OpenCV's time"), "python3 dev.py bench static_capture")


def main() -> None:
    ap = h.options(__doc__)
    ap.add_argument("--sizes", nargs="+", default=["640x360", "960x540", "1920x1080"])
    a = ap.parse_args()
    rep = h.Report("static_capture", "static-capture markers against OpenCV's SimpleBlobDetector and the truth")
    for size in a.sizes:
        w, hh = (int(v) for v in size.split("x"))
        run(rep, w, hh, a)
    rep.finish()


if __name__ == "__main__":
    main()
