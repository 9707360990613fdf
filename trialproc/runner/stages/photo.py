"""Photogrammetry stages: interior orientation, exterior orientation by bundle adjustment, triangulation.

* ``interior``: each camera's intrinsics, calibrated from its ``calibration_media``
  (chessboard video/images) or taken from the calibration library (the entry
  valid at the trial's date: ``<trial>/calibration/`` first, then the repository's).
* ``orientation``: LED image tracks on the trial clock are brought to common
  instants (the reference camera's fields; the other cameras interpolated in
  time), the manifest's reference points are found where their LED is lit and
  still, an initial relative orientation is scaled by the known distances and
  moved onto the ship frame by the reference points, then all poses and points
  are bundle-adjusted with the known distances and reference points as
  weighted observations. Camera stability is tested on the residuals.
* ``triangulate``: every LED observation seen by two or more cameras, in 3D.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...errors import CalibrationError
from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["interior_stage", "orientation_stage", "triangulate_stage", "common_instants", "load_models"]

Array = NDArray[np.float64]
_REPO_CALIBRATION = Path(__file__).resolve().parents[3] / "calibration"


@dataclass(frozen=True)
class OrientationParams:
    """``[params.orientation]``."""

    #: bundle adjustment and clock refinement rounds at most
    clock_iterations: int = 4
    #: tie points at most (spread over the reference camera's picture)
    max_points: int = 1500
    #: a priori image measurement sigma, px
    sigma_px: float = 0.5
    #: a camera is flagged as moved from this image shift on, px
    min_shift_px: float = 0.25
    #: the lean tie needs the subject's LED at this many instants
    lean_min_samples: int = 100
    #: the lean tie's search range, s
    lean_max_lag_s: float = 0.04
    #: the lean tie is used only when its sigma is at most this, s
    lean_max_sigma_s: float = 0.002


def _calibrate_from_media(m: Manifest, cam: Any, out: Path) -> dict[str, Any]:
    from ... import __version__
    from ...io.calibration_store import CalibrationEntry, write_calibration
    from ...io.images import iter_media_frames
    from ...photogrammetry.calibrate import calibrate_camera, detect_target, select_views

    t = m.target
    views = []
    n = 0
    for label, img in iter_media_frames(cam.calibration_media, every=3, key=f"camera {cam.id} calibration_media"):
        n += 1
        v = detect_target(img, pattern=t.pattern, rows=t.rows, cols=t.cols, square_m=t.square_m,
                          subpix_window=t.subpix_window, label=label)
        if v is not None:
            views.append(v)
    if not views:
        raise CalibrationError(f"camera {cam.id}: no {t.pattern} of {t.cols}x{t.rows} inner corners in any of {n} "
                               "frames of its calibration_media; check [calibration_target]")
    res = calibrate_camera(select_views(views, max_views=25))
    entry = CalibrationEntry(cam.calibration or cam.id, m.trial.date, res.model, res.rms_px, None,
                             {"pattern": t.pattern, "rows": t.rows, "cols": t.cols, "square_m": t.square_m},
                             {"n_views": len(res.views), "rejected_views": res.rejected, "n_images": n},
                             {"trialproc": __version__})
    path = write_calibration(out / "calibration", entry)
    return {"source": "calibration_media", "path": str(path.relative_to(out)), "rms_px": res.rms_px,
            "n_views": len(res.views),
            "rejected_views": list(res.rejected)}


def interior_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/calibration/<camera>/<date>.toml`` for every camera (calibrated or selected)."""
    from ...io.calibration_store import select_calibration, write_calibration

    m = ctx.manifest
    out = StageOutput()
    cams: dict[str, Any] = {}
    for cam in m.cameras:
        if cam.calibration_media:
            info = _calibrate_from_media(m, cam, m.out_dir)
        else:
            entry = None
            for root in (m.root / "calibration", _REPO_CALIBRATION):
                if (root / (cam.calibration or cam.id)).is_dir():
                    entry = select_calibration(root, cam.calibration or cam.id, m.trial.date)
                    break
            if entry is None:
                raise CalibrationError(f"camera {cam.id}: no calibration_media and no library entry "
                                       f"{cam.calibration or cam.id!r} in {m.root / 'calibration'} or the "
                                       "repository's calibration/; run 'trialproc calibrate' first")
            path = write_calibration(m.out_dir / "calibration", entry)
            info = {"source": f"library {entry.path.parent.name}/{entry.path.name}" if entry.path else "library",
                    "path": str(path.relative_to(m.out_dir)), "rms_px": entry.rms_px}
        out.files[f"calibration_{cam.id}"] = m.out_dir / info["path"]
        cams[cam.id] = info
    out.summary = {"cameras": cams}
    return out


def load_models(ctx: StageContext) -> dict[str, Any]:
    """Camera models from the interior stage, by camera id."""
    from ...io.calibration_store import read_calibration

    return {c.id: read_calibration(ctx.upstream["interior"].files[f"calibration_{c.id}"]).model
            for c in ctx.manifest.cameras}


#: a clock correction: (offset s, rate, reference time s): t_corrected = t + offset + rate (t - reference)
Shift = tuple[float, float, float]


def _corrected(t: Array, shift: Shift | float) -> Array:
    if isinstance(shift, (int, float)):
        return t + shift
    d0, d1, tm = shift
    return t + d0 + d1 * (t - tm)


def _sample(s: Any, t: Array, shift_s: Shift | float, max_gap_s: float) -> Array:
    """A camera's LED track at trial times ``t`` (its own clock corrected by ``shift_s``), linear between fields."""
    x, y, tc = s.column("x"), s.column("y"), _corrected(s.t, shift_s)
    k = np.clip(np.searchsorted(tc, t), 1, tc.size - 1)
    t0, t1 = tc[k - 1], tc[k]
    ok = (t - t0 <= max_gap_s) & (t1 - t <= max_gap_s) & np.isfinite(x[k - 1]) & np.isfinite(x[k])
    w = np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
    return np.stack([np.where(ok, x[k - 1] + w * (x[k] - x[k - 1]), np.nan),
                     np.where(ok, y[k - 1] + w * (y[k] - y[k - 1]), np.nan)], axis=1)


def common_instants(tracks: dict[str, Any], ref: str, *, shifts_s: dict[str, Shift] | None = None,
                    max_gap_s: float = 0.025) -> tuple[Array, Array]:
    """LED image positions of every camera at the reference camera's field instants (trial clock).

    Each other camera's track is interpolated linearly between its two fields
    around the instant, only when both are seen and at most ``max_gap_s`` away.
    ``shifts_s`` corrects each camera's trial times (clock refinement).

    Returns
    -------
    t : ndarray, shape (n,)
    uv : ndarray, shape (n_cams, n, 2), NaN where not seen
    """
    shifts_s = shifts_s or {}
    s_ref = tracks[ref]
    seen_ref = np.isfinite(s_ref.column("x"))
    t = _corrected(s_ref.t[seen_ref], shifts_s.get(ref, 0.0))
    uv = np.full((len(tracks), t.size, 2), np.nan)
    for c, (cid, s) in enumerate(tracks.items()):
        if cid == ref:
            uv[c, :, 0], uv[c, :, 1] = s.column("x")[seen_ref], s.column("y")[seen_ref]
        else:
            uv[c] = _sample(s, t, shifts_s.get(cid, 0.0), max_gap_s)
    return t, uv


def refine_time_offsets(tracks: dict[str, Any], ids: list[str], t: Array, residuals: Array,
                        shifts_s: dict[str, Shift], *, h: float = 0.01) -> dict[str, Shift]:
    """Clock corrections (offset and rate) from the bundle residuals of a moving LED, one per camera.

    A camera whose fields are really at ``t + d(t)`` sees the LED where it is
    then, so its residuals (observed - projected) are ``v d(t)`` with ``v``
    the LED's image velocity. With ``d(t) = d0 + d1 (t - t_m)`` this is a
    linear least-squares problem over all moving observations. Corrections
    are relative to the first camera, whose tie to the IMU clock (the
    switch) is kept; the returned shifts are the updated totals.
    """
    tm = float(np.median(t)) if t.size else 0.0
    est: dict[str, Array] = {}
    for c, cid in enumerate(ids):
        sh = shifts_s.get(cid, (0.0, 0.0, tm))
        v = (_sample(tracks[cid], t + h, sh, 0.025) - _sample(tracks[cid], t - h, sh, 0.025)) / (2 * h)
        r = residuals[c]
        ok = np.isfinite(v).all(1) & np.isfinite(r).all(1) & (np.hypot(v[:, 0], v[:, 1]) > 5.0)
        if ok.sum() < 20:
            est[cid] = np.zeros(2)
            continue
        if float(np.ptp(t[ok])) >= 30.0:  # offset and rate
            A = np.stack([v[ok].ravel(), (v[ok] * (t[ok] - tm)[:, None]).ravel()], axis=1)
            est[cid] = np.linalg.lstsq(A, r[ok].ravel(), rcond=None)[0]
        else:  # too short a moving stretch to see a rate: offset only
            est[cid] = np.array([float((v[ok] * r[ok]).sum() / (v[ok] ** 2).sum()), 0.0])
    base = est[ids[0]]
    out: dict[str, Shift] = {}
    for cid in ids:
        d0, d1, _ = shifts_s.get(cid, (0.0, 0.0, tm))
        # re-express the old correction about the new reference time, then add the step
        step = est[cid] - base
        d0_old_at_tm = d0 + d1 * (tm - shifts_s.get(cid, (0.0, 0.0, tm))[2])
        out[cid] = (d0_old_at_tm + float(step[0]), d1 + float(step[1]), tm)
    return out


def _named_points(m: Manifest, t: Array, uv: Array, half_s: float = 0.12) -> tuple[Array, list[str],
                                                                                NDArray[np.bool_]]:
    """One observation per reference point: the median image position while its LED is lit and still."""
    obs, names, used = [], [], np.zeros(t.size, bool)
    for rp in m.reference_points:
        sel = np.abs(t - rp.t_s) <= half_s
        if sel.sum() < 3:
            raise CalibrationError(f"reference point {rp.name!r}: no LED seen within {half_s} s of t_s = {rp.t_s} s "
                                   "in the reference camera; check [orientation].reference_points t_s")
        obs.append(np.nanmedian(uv[:, sel, :], axis=1))
        names.append(rp.name)
        used |= np.abs(t - rp.t_s) <= 0.6
    return np.stack(obs, axis=1) if obs else np.zeros((uv.shape[0], 0, 2)), names, used


def _spread_points(uv_ref: Array, candidates: NDArray[np.intp], n_max: int, width: int, height: int,
                   grid: tuple[int, int] = (16, 9)) -> NDArray[np.intp]:
    """At most ``n_max`` tie points, spread over the reference image (an even share per occupied cell).

    A long trial holds minutes of the subject's LED swaying on a small arc
    and seconds of the wand sweeping the volume; taking every k-th instant
    would orient the cameras on a nearly flat cluster. Capping each cell of
    a grid over the picture keeps the geometry the wand gives.
    """
    if candidates.size <= n_max:
        return candidates
    cx = np.clip((uv_ref[candidates, 0] / width * grid[0]).astype(int), 0, grid[0] - 1)
    cy = np.clip((uv_ref[candidates, 1] / height * grid[1]).astype(int), 0, grid[1] - 1)
    cell = np.where(np.isfinite(uv_ref[candidates, 0]), cy * grid[0] + cx, -1)
    cells, counts = np.unique(cell, return_counts=True)
    # the largest per-cell quota that keeps the total within n_max
    quota = 1
    while quota < counts.max() and np.minimum(counts, quota + 1).sum() <= n_max:
        quota += 1
    keep = []
    for c, n in zip(cells, counts, strict=True):
        members = candidates[cell == c]
        keep.append(members[np.linspace(0, n - 1, min(n, quota)).astype(int)])
    return np.sort(np.concatenate(keep))


def _similarity(src: Array, dst: Array) -> tuple[float, Array, Array]:
    """Scale s, rotation R, translation c with dst ~ s R src + c (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / (a**2).sum(1).mean())
    return s, R, mu_d - s * R @ mu_s


def orientation_stage(ctx: StageContext) -> StageOutput:
    """Bundle-adjusted camera poses in the ship frame, with precision and stability."""
    from ...io.orientation_json import orientation_from_bundle, write_orientation
    from ...io.streams import read_stream, write_stream
    from ...photogrammetry.bundle import KnownDistance, bundle_adjust
    from ...photogrammetry.camera import CameraPose
    from ...photogrammetry.relative import initial_orientation
    from ...photogrammetry.stability import detect_camera_motion
    from ...photogrammetry.triangulate import triangulate
    from ...types import Stream

    m = ctx.manifest
    if len(m.reference_points) < 3:
        raise CalibrationError("[orientation].reference_points: need three or more fixed LEDs measured in the ship "
                               f"frame (the datum); got {len(m.reference_points)}")
    models = load_models(ctx)
    ids = [c.id for c in m.cameras]
    tracks = {c: read_stream(ctx.upstream["sync"].files[f"led_{c}"]) for c in ids}
    shifts: dict[str, Shift] = {c: (0.0, 0.0, 0.0) for c in ids}
    mlist = [models[c] for c in ids]
    ref_xyz = np.array([rp.position_m for rp in m.reference_points])
    history = []
    res: Any = None
    for it in range(ctx.params.clock_iterations):
        t, uv = common_instants(tracks, ids[0], shifts_s=shifts)
        named, names, near_named = _named_points(m, t, uv)
        seen = np.isfinite(uv[..., 0]).sum(0) >= 2
        tie = _spread_points(uv[0], np.flatnonzero(seen & ~near_named), ctx.params.max_points,
                             models[ids[0]].width, models[ids[0]].height)
        pts = np.concatenate([named, uv[:, tie, :]], axis=1)
        index = {n: i for i, n in enumerate(names)}
        dists = [KnownDistance(index[d.between[0]], index[d.between[1]], d.m, d.sigma_m) for d in m.known_distances
                 if d.between[0] in index and d.between[1] in index]
        if it == 0:
            poses0, X0 = initial_orientation(pts, mlist, CameraPose(np.eye(3), np.zeros(3)), known_distances=dists)
            s_, R, c0 = _similarity(X0[: len(names)], ref_xyz)
            poses0 = [CameraPose(R @ p.R_ship_from_camera, s_ * R @ p.position_m + c0) for p in poses0]
            X0 = np.where(np.isfinite(X0), (s_ * (R @ X0.T)).T + c0, 0.0)
        else:
            poses0 = res.poses
            from ...photogrammetry.triangulate import triangulate as _tri

            X0 = np.nan_to_num(_tri(pts, mlist, poses0).points)
        refs = {i: (np.asarray(rp.position_m), rp.sigma_m) for i, rp in enumerate(m.reference_points)}
        res = bundle_adjust(pts, mlist, poses0, X0, known_distances=dists, reference_points=refs, fix_camera=None,
                            sigma_px=ctx.params.sigma_px)
        new = refine_time_offsets(tracks, ids, t[tie], res.residuals_px[:, len(names):, :], shifts)
        moved = max(abs(_corrected(np.array([new[k][2]]), new[k])[0] - _corrected(np.array([new[k][2]]), shifts[k])[0])
                    for k in ids)
        history.append({"iteration": it, "rms_px": float(res.reprojection_rms_px), "n_outliers": int(res.n_outliers),
                        "step_ms": 1e3 * moved})
        shifts = new
        if moved < 1e-4:
            break
    shifts, tie_info = _switch_tie_all_cameras(ctx, tracks, shifts)
    shifts, lean_info = _lean_tie(ctx, tracks, shifts, res, tie_info)
    # LED tracks are correlated in time, so a step of a few hundredths of a pixel over thousands of points
    # is "significant"; a camera is flagged as moved from min_shift_px (effect size) on
    min_shift = ctx.params.min_shift_px
    stab = detect_camera_motion(uv[:, tie, :], res.models, res.poses, t[tie], camera_ids=ids, min_shift_px=min_shift)
    orient = orientation_from_bundle(res, ids)
    path = write_orientation(m.out_dir / "orientation.json", orient)
    doc = json.loads(path.read_text())
    from ...photogrammetry.camera import describe_model

    for cid, mod in zip(ids, res.models, strict=True):
        doc["cameras"][cid]["intrinsics"] = describe_model(mod)
    from ...io.atomic import write_json_atomic

    write_json_atomic(path, doc)
    out = StageOutput({"orientation": path})
    for c, cid in enumerate(ids):
        r = res.residuals_px[c, len(names):, :]
        out.files[f"residuals_{cid}"] = write_stream(
            Stream.from_arrays(t[tie], {"dx": r[:, 0], "dy": r[:, 1]}, {"dx": "px", "dy": "px"},
                               frame=f"image:{cid}", source="orientation"),
            m.out_dir / "streams" / f"residuals_{cid}.parquet")
    tri = triangulate(uv[:, tie, :], res.models, res.poses)
    stability = {st.camera: {"moved": bool(st.moved), "min_shift_px": min_shift,
                             "vibrating": bool(st.vibrating),
                             "change_s": float(st.change_time_s), "shift_px": [float(v) for v in st.shift_px],
                             "statistic": float(st.statistic), "threshold": float(st.threshold)} for st in stab}
    out.files["sync"] = _write_refined_sync(ctx, shifts)
    out.summary = {
        "switch_tie": tie_info,
        "lean_tie": lean_info,
        "clock_refinement": {"shifts": {k: {"offset_ms": 1e3 * v[0], "rate_ppm": 1e6 * v[1], "t_ref_s": v[2]}
                                        for k, v in shifts.items()}, "iterations": history},
        "sigma0_px": float(res.sigma0), "reprojection_rms_px": float(res.reprojection_rms_px),
        "n_points": int(pts.shape[1]), "n_outliers": int(res.n_outliers), "n_iter": int(res.n_iter),
        "reference_points": {n: {"residual_m": float(np.linalg.norm(res.points[i] - ref_xyz[i]))}
                             for i, n in enumerate(names)},
        "median_point_sigma_m": float(np.nanmedian(np.linalg.norm(tri.sigmas, axis=1))) if hasattr(tri, "sigmas")
        else float("nan"),
        "any_camera_moved": any(v["moved"] for v in stability.values()), "stability": stability,
        "intrinsics": {cid: describe_model(mod) for cid, mod in zip(ids, res.models, strict=True)},
    }
    return out


def _switch_tie_all_cameras(ctx: StageContext, tracks: dict[str, Any], shifts: dict[str, Shift]) -> tuple[
        dict[str, Shift], dict[str, Any]]:
    """Tie the (now mutually consistent) cameras to the IMU clock with every camera's view of the switch LED.

    The sync stage tied the reference camera alone to the switch hits; once
    the cameras agree with each other, each one's own LED onset at each hit
    is another measurement of the same instant, and their mean difference to
    the IMU's hit times corrects all cameras together.
    """
    events = [e for e in ctx.upstream["sync"].summary.get("events", []) if e.get("kind") == "switch"]
    diffs = []
    for cid, s in tracks.items():
        onsets = np.asarray(s.meta.get("onsets_s", ()), dtype=np.float64)
        if onsets.size == 0:
            continue
        # device onsets -> trial clock: the stream's own device->trial map, then the refinement
        t_dev, t_tr = s.column("t_device"), s.t
        on_trial = _corrected(np.interp(onsets, t_dev, t_tr), shifts[cid])
        for e in events:
            k = int(np.argmin(np.abs(on_trial - e["imu_t_trial"])))
            if abs(on_trial[k] - e["imu_t_trial"]) < 0.1:
                diffs.append(float(on_trial[k] - e["imu_t_trial"]))
    if not diffs:
        return shifts, {"n": 0}
    delta = float(np.mean(diffs))
    spread = float(np.std(diffs, ddof=1) / np.sqrt(len(diffs))) if len(diffs) > 1 else float("nan")
    new = {k: (v[0] - delta, v[1], v[2]) for k, v in shifts.items()}
    return new, {"n": len(diffs), "correction_ms": -1e3 * delta, "sigma_ms": 1e3 * spread,
                 "differences_ms": [1e3 * d for d in diffs]}


def _lean_tie(ctx: StageContext, tracks: dict[str, Any], shifts: dict[str, Shift], res: Any,
              switch: dict[str, Any]) -> tuple[dict[str, Shift], dict[str, Any]]:
    """Fine camera-to-IMU offset from the subject's lean, seen by the cameras and by the MTx.

    The switch knocks tie the cameras to the person IMU's clock only to its
    sample interval (+-5 ms at 100 Hz). Where the subject wears the LED, the
    cameras measure gamma, and so does the Xbus: the person's MTx relative to
    a second MTx fixed to the deck on the same Xbus Master
    (:func:`~trialproc.biomech.angles.lean_from_deck_sensor`, one clock, the
    one the switch hits). The least-squares delay between the two
    (:func:`~trialproc.sync.clock.refine_lag`, within ``+-lean_max_lag_s``) is
    combined with the switch tie by inverse variance and moves all cameras
    together (they already agree with each other). Without a deck MTx the
    switch tie stands: alpha - phi (ship IMU) would bring in the
    person-to-ship error, amplified, since gamma is the small difference of
    two large angles.
    """
    from ...biomech import gamma_from_led, lean_from_deck_sensor
    from ...errors import ParameterError, SyncError
    from ...io.streams import read_stream
    from ...photogrammetry.triangulate import triangulate
    from ...sync.clock import refine_lag
    from ...types import Stream
    from ...biomech.subject_led import subject_led_segment

    m = ctx.manifest
    if not any(i.id == "person" for i in m.imus):
        return shifts, {"used": False, "why": "no person IMU"}
    ingest = ctx.upstream["ingest_imu"].files if "ingest_imu" in ctx.upstream else {}
    partners = sorted(k for k in ingest if k.startswith("imu_person__"))
    if not partners:
        return shifts, {"used": False, "why": "no second (deck) MTx in the person IMU's log"}
    c = ctx.upstream["sync"].summary["clocks"]["person"]
    lean_dev = lean_from_deck_sensor(read_stream(ingest["imu_person"]), read_stream(ingest[partners[0]]))
    lean_t, lean = c["offset_s"] + c["rate"] * lean_dev.t, lean_dev.column("lean")
    source = f"person MTx relative to deck MTx {partners[0].removeprefix('imu_person__')}"
    ids = list(tracks)
    t, uv = common_instants(tracks, ids[0], shifts_s=shifts)
    keep = np.isfinite(uv[..., 0]).sum(0) >= 2
    X = triangulate(uv[:, keep, :], res.models, res.poses).points
    pts = Stream.from_arrays(t[keep], {"x": X[:, 0], "y": X[:, 1], "z": X[:, 2]}, {k: "m" for k in "xyz"},
                             frame="ship", source="orientation")
    ankle = np.asarray(m.subject.ankle_position_m)
    sel = subject_led_segment(pts, ankle)
    min_n = ctx.params.lean_min_samples
    if sel.sum() < min_n:
        return shifts, {"used": False, "why": f"the subject's LED seen at {int(sel.sum())} instants (< {min_n})"}
    gamma = gamma_from_led(pts.replace(data=pts.data[sel]), tuple(float(v) for v in ankle), facing=m.subject.facing)
    g = gamma.column("gamma")
    gok = np.isfinite(g)
    ok = np.isfinite(lean)
    # the relative lean's sign is arbitrary: make it gamma's
    if np.corrcoef(np.interp(gamma.t[gok], lean_t[ok], lean[ok]), g[gok])[0, 1] < 0:
        lean = -lean
    max_lag = ctx.params.lean_max_lag_s
    try:
        r = refine_lag(lean_t[ok], lean[ok], gamma.t[gok], g[gok], max_lag_s=max_lag)
    except (SyncError, ParameterError) as exc:  # too little overlap: keep the switch tie, say why
        return shifts, {"used": False, "why": str(exc), "source": source}
    info: dict[str, Any] = {"source": source, "lag_ms": 1e3 * r.lag_s, "sigma_ms": 1e3 * r.sigma_s,
                            "correlation": r.correlation, "n": r.n_samples}
    max_sigma = ctx.params.lean_max_sigma_s
    if not (r.sigma_s <= max_sigma and abs(r.lag_s) < max_lag and r.correlation > 0.9):
        return shifts, {**info, "used": False,
                        "why": f"too uncertain (sigma {1e3 * r.sigma_s:.2f} ms, correlation {r.correlation:.2f})"}
    # the switch tie: each knock timed to the IMU sample interval (uniform: dt / sqrt(12)), cameras' spread
    dt = float(np.median(np.diff(lean_t)))
    n_hits = max(int(switch.get("n", 0)) // max(len(ids), 1), 1)
    var_switch = dt**2 / 12.0 / n_hits + (1e-3 * float(switch.get("sigma_ms", 0.0) or 0.0)) ** 2
    w = var_switch / (var_switch + r.sigma_s**2)
    step = -w * r.lag_s  # gamma(t) ~ lean(t - lag): the cameras' fields are really at t - lag
    new = {k: (v[0] + step, v[1], v[2]) for k, v in shifts.items()}
    return new, {**info, "used": True, "weight": w, "correction_ms": 1e3 * step,
                 "switch_sigma_ms": 1e3 * float(np.sqrt(var_switch))}


def _write_refined_sync(ctx: StageContext, shifts: dict[str, Shift]) -> Path:
    """``out/sync.json``: the sync stage's clocks with each camera corrected by its refinement."""
    from ...io.sync_json import write_sync_json
    from ...types import ClockMap

    m = ctx.manifest
    clocks = {}
    for dev, c in ctx.upstream["sync"].summary["clocks"].items():
        cm = ClockMap(c["offset_s"], c["rate"], c["offset_sigma_s"], c["rate_sigma"])
        if dev in shifts:
            # t' = t + d0 + d1 (t - tm) with t = offset + rate * device
            d0, d1, tm = shifts[dev]
            cm = ClockMap(cm.offset_s * (1 + d1) + d0 - d1 * tm, cm.rate * (1 + d1), cm.offset_sigma_s, cm.rate_sigma,
                          ({"kind": "bundle_refinement", "offset_s": d0, "rate": d1, "t_ref_s": tm},))
        clocks[dev] = cm
    return write_sync_json(m.out_dir / "sync.json", clocks, reference=m.sync.reference)


def triangulate_stage(ctx: StageContext) -> StageOutput:
    """Every LED instant seen by two or more cameras, in the ship frame (``streams/points3d_led``)."""
    from ...io.orientation_json import read_orientation
    from ...io.streams import read_stream, write_stream
    from ...photogrammetry.triangulate import triangulate
    from ...types import Stream

    m = ctx.manifest
    ids = [c.id for c in m.cameras]
    models = load_models(ctx)
    orient = read_orientation(ctx.upstream["orientation"].files["orientation"])
    tracks = {c: read_stream(ctx.upstream["sync"].files[f"led_{c}"]) for c in ids}
    shifts = {k: (1e-3 * v["offset_ms"], 1e-6 * v["rate_ppm"], v["t_ref_s"])
              for k, v in ctx.upstream["orientation"].summary["clock_refinement"]["shifts"].items()}
    t, uv = common_instants(tracks, ids[0], shifts_s=shifts)
    keep = np.isfinite(uv[..., 0]).sum(0) >= 2
    tri = triangulate(uv[:, keep, :], [models[c] for c in ids], [orient.poses[c] for c in ids],
                      sigma_px=float(ctx.upstream["orientation"].summary.get("sigma0_px", 0.5)))
    X = tri.points
    sig = getattr(tri, "sigmas", np.full_like(X, np.nan))
    cols = {"x": X[:, 0], "y": X[:, 1], "z": X[:, 2], "sigma_x": sig[:, 0], "sigma_y": sig[:, 1],
            "sigma_z": sig[:, 2], "n_cameras": np.isfinite(uv[:, keep, 0]).sum(0).astype(float)}
    units = {k: "m" for k in cols} | {"n_cameras": "count"}
    s = Stream.from_arrays(t[keep], cols, units, frame="ship", source="triangulate")
    path = write_stream(s, m.out_dir / "streams" / "points3d_led.parquet")
    return StageOutput({"points3d_led": path}, {"n_points": int(keep.sum()),
                                                 "median_sigma_m": float(np.nanmedian(np.linalg.norm(sig, axis=1)))})


def _cams(m: Manifest) -> str | None:
    return None if len(m.cameras) >= 2 else "fewer than two cameras: no photogrammetry"


def _calib_files(m: Manifest) -> list[Path]:
    return [p for c in m.cameras for p in c.calibration_media]


def _no_cameras(m: Manifest) -> str | None:
    return None if m.cameras else "no cameras in this trial"


STAGES = (
    Stage("interior", interior_stage, inputs=_calib_files, skip=_no_cameras),
    Stage("orientation", orientation_stage, params=OrientationParams, needs=("interior", "sync", "ingest_imu"),
          skip=_cams),
    Stage("triangulate", triangulate_stage, needs=("interior", "sync", "orientation"), skip=_cams),
)
