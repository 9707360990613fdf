"""Benchmark of the biomech area: C3D reading against the ``c3d`` package, CoM throughput.

Run: ``python3 dev.py bench biomech`` (``--rounds N``; the ``c3d`` package is a
benchmark peer of the bench extra; without it only trialproc's figures are
given). Cases, alternated with their peers:

* reading a 21-marker C3D file (90 s at 50 frames/s, the length of a thesis
  quiet-standing or plate test, float and int16; and a 20 min record, ours
  only) with :func:`trialproc.io.markers.read_c3d` and with ``c3d.Reader``
  (pure-Python peer), and the largest coordinate difference between the two
  readers (an independent check of the reader and of the writer);
* :func:`trialproc.biomech.com.estimate_com` against eq. (5.1) evaluated
  segment by segment in plain Python (the reference), 4500 frames;
* :func:`trialproc.validation.imu_video.compare_imu_video` frames per second,
  and its error against the truth (zero) for a still plate with 0.5 mm
  target noise: twice-differentiated positions are noisy (thesis Figure 5.11).
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path
from typing import Any

import _harness as h
import numpy as np

from trialproc.biomech.com import estimate_com
from trialproc.biomech.segments import SEGMENTS
from trialproc.io.markers import read_c3d, write_c3d
from trialproc.types import Stream
from trialproc.validation.imu_video import compare_imu_video


def peer_read(path: Path) -> np.ndarray:
    import warnings

    import c3d

    with warnings.catch_warnings(), open(path, "rb") as fh:
        warnings.simplefilter("ignore")
        r = c3d.Reader(fh)
        pts = np.array([p[:, :4] for _, p, _ in r.read_frames()])
    xyz = pts[:, :, :3] / 1000.0
    xyz[pts[:, :, 3] < 0] = np.nan
    return xyz


def com_reference(markers: np.ndarray) -> np.ndarray:
    out = np.zeros((markers.shape[0], 3))
    for i in range(markers.shape[0]):
        for seg in SEGMENTS:
            c = sum(w * markers[i, m - 1] for m, w in seg.weights.items())
            out[i] += seg.mass_fraction * c
    return out


def _c3d_cases(rep: h.Report, tmp: Path, rng: np.random.Generator, a: Any, have_peer: bool) -> None:
    for label, n, scale in (("90 s float", 4500, None), ("90 s int16", 4500, 0.1), ("20 min float", 60000, None)):
        m = rng.uniform(-1.0, 1.0, (n, 21, 3))
        m[rng.random((n, 21)) < 0.01] = np.nan
        p = write_c3d(tmp / f"b{n}_{scale}.c3d", m, rate_hz=50.0, integer_scale_mm=scale)
        cases = [h.call("trialproc read_c3d", lambda p=p: read_c3d(p))]
        peer = have_peer and n <= 4500
        if peer:
            cases.append(h.call("c3d.Reader", lambda p=p: peer_read(p)))
        rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup), group=f"C3D {label}")
        ours = rep.stats(f"C3D {label}: trialproc read_c3d")
        if peer:
            _, got, _ = read_c3d(p)
            theirs = peer_read(p)
            diff = float(np.nanmax(np.abs(got - theirs)))
            same_nan = bool((np.isnan(got) == np.isnan(theirs)).all())
            theirs_s = rep.stats(f"C3D {label}: c3d.Reader")
            rep.row(f"C3D reading, 21 markers, {label}", f"{n / ours.median:,.0f} frames/s ({h.fmt_s(ours, digits=3)})",
                    f"`c3d` package {n / theirs_s.median:,.0f} frames/s; max difference {diff:.1e} m, "
                    f"NaN agree {same_nan}",
                    h.fmt_ratio(rep.ratio(f"C3D {label}: c3d.Reader", f"C3D {label}: trialproc read_c3d"),
                                unit="x faster"), "python3 dev.py bench biomech")
        else:
            rep.row(f"C3D reading, 21 markers, {label}", f"{n / ours.median:,.0f} frames/s ({h.fmt_s(ours, digits=3)})",
                    "-", "-", "python3 dev.py bench biomech")


def _com_case(rep: h.Report, rng: np.random.Generator, a: Any) -> None:
    n = 4500
    m = rng.uniform(-1.0, 1.0, (n, 21, 3))
    diff = float(np.abs(estimate_com(m).body_com - com_reference(m)).max())
    rep.add_runs(h.alternate([h.call("trialproc estimate_com", lambda: estimate_com(m)),
                              h.call("per-frame Python loop", lambda: com_reference(m))],
                             rounds=a.rounds, warmup=a.warmup), group="CoM 4500 frames")
    ours = rep.stats("CoM 4500 frames: trialproc estimate_com")
    rep.row("body CoM (eq. 5.1), 4500 frames", f"{n / ours.median:,.0f} frames/s",
            f"segment-by-segment Python loop; max difference {diff:.1e} m",
            h.fmt_ratio(rep.ratio("CoM 4500 frames: per-frame Python loop", "CoM 4500 frames: trialproc estimate_com"),
                        unit="x faster"), "python3 dev.py bench biomech")


def _imu_video_case(rep: h.Report, rng: np.random.Generator, a: Any) -> None:
    t = np.arange(9000) / 100.0
    zero = np.zeros_like(t)
    cols = {"acc_x": zero, "acc_y": zero, "acc_z": np.full_like(t, 9.81), "roll": zero, "pitch": zero, "yaw": zero}
    units = {"acc_x": "m/s^2", "acc_y": "m/s^2", "acc_z": "m/s^2", "roll": "rad", "pitch": "rad", "yaw": "rad"}
    imu = Stream.from_arrays(t, cols, units, frame="sensor:x", source="bench")
    plate = np.array([[0.1, 0.08, 0.0], [-0.1, 0.08, 0.0], [-0.1, -0.08, 0.0], [0.1, -0.08, 0.0]])
    tv = t[::2][1:-1]
    targets = np.broadcast_to(plate, (tv.shape[0], 4, 3)) + rng.normal(0, 5e-4, (tv.shape[0], 4, 3))
    filt = compare_imu_video(targets, tv, imu, targets_plate=plate, lowpass_hz=3.0)
    raw = compare_imu_video(targets, tv, imu, targets_plate=plate)
    rep.add_runs(h.alternate([h.call("trialproc compare_imu_video", lambda: compare_imu_video(
        targets, tv, imu, targets_plate=plate, lowpass_hz=3.0))], rounds=a.rounds, warmup=a.warmup),
        group="IMU against video 90 s")
    acc_raw = np.sqrt(np.mean([raw.channels[f"acc_{x}"].rms ** 2 for x in "xyz"]))
    acc_f = np.sqrt(np.mean([filt.channels[f"acc_{x}"].rms ** 2 for x in "xyz"]))
    rp = np.rad2deg(max(raw.channels["roll"].rms, raw.channels["pitch"].rms))
    ours = rep.stats("IMU against video 90 s: trialproc compare_imu_video")
    rep.row("IMU against video, 90 s still plate, 0.5 mm target noise",
            f"{tv.shape[0] / ours.median:,.0f} frames/s; acc RMS {acc_raw:.2f} m/s^2 raw, {acc_f:.3f} with a 3 Hz "
            f"low-pass; roll/pitch RMS {rp:.2f} deg", "truth: zero difference", "(accuracy)",
            "python3 dev.py bench biomech")


def main() -> None:
    a = h.options(__doc__).parse_args()
    logging.getLogger("trialproc").setLevel(logging.ERROR)
    rng = np.random.default_rng(1)
    try:
        import c3d  # noqa: F401

        have_peer = True
    except ImportError:
        have_peer = False
    rep = h.Report("biomech", "C3D reading against the c3d package, CoM and IMU-video comparison throughput")
    with tempfile.TemporaryDirectory() as tmp:
        _c3d_cases(rep, Path(tmp), rng, a, have_peer)
    _com_case(rep, rng, a)
    _imu_video_case(rep, rng, a)
    rep.finish()


if __name__ == "__main__":
    main()
