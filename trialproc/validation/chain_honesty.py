"""Every estimate of a processed synthetic trial against its truth, in units of the sigma trialproc states.

:func:`judge` reads only files: what ``trialproc process`` wrote (``out/``)
and what the synthetic generator wrote beside the inputs (``truth/``, see
:mod:`trialproc.synth.write`). It returns rows ``(quantity, error, sigma)``
for :func:`~trialproc.validation.posture_honesty.z_table`: an error of None
is an estimate without a value (not identifiable, or its output file not
written: a stage that failed), a sigma of
None an estimate without a stated uncertainty (its error is still counted).

Quantities and the sigma each is judged against:

=========================  ====================================================
clock offset camera        trial time of the record's middle instant, against
                           the map's sigma there (``offset_sigma_s``,
                           ``rate_sigma`` and ``offset_rate_cov``; a map
                           without the covariance: ``offset_sigma_s``, grown
                           by ``rate_sigma`` from its ``t_ref_s`` if stated)
clock offset person        the same for the person's IMU (the ship's is the
                           trial clock)
clock rate                 ``rate`` against ``rate_sigma``
camera position            per ship axis, ``position_sigma_m``
camera rotation            small angles about the ship axes of
                           ``R_est R_true^T``, ``rotation_sigma_rad``
intrinsics fx/fy/cx/cy/k*  the interior calibration's ``sigmas``
LED position 3-D           the switch and sync LEDs (fixed in the ship) and the
                           wand (its path from the truth configuration), per
                           axis against the triangulation's ``sigma_*``
gamma, alpha               the angle streams against the true sway, one row
                           per second, against the stream's ``<angle>_sigma``
                           column where it has one (gamma's, from the
                           triangulated LED's sigmas)
wn, zeta, delay_s, ff_*    the identification's parameters against the
                           subject's true controller
CoM above ankle            the static capture's estimate against the body the
                           sway was simulated with, against
                           ``com_height_above_ankles_sigma_m``
rigid camera flagged       per camera, 1 when the stability check says the
                           (rigid) synthetic rig moved or vibrated, else 0
=========================  ====================================================

A triangulated LED farther than :data:`MATCH_M` from every true LED, and farther
than :data:`GROSS_SIGMAS` of its own sigmas, is a gross error: counted in its own
row (``LED gross``), not in the z figures. (A moving LED whose camera clocks are
tied loosely is centimetres off with a sigma to match: judged, not set aside.) The
subject's LED (``points3d_subject``, at the same instants in
``points3d_led``) is judged through gamma.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..io.streams import read_stream

__all__ = ["judge", "MATCH_M", "GROSS_SIGMAS", "Row"]

Array = NDArray[np.float64]
Row = tuple[str, float | None, float | None]

#: a triangulated LED this far from every true LED is a gross error, m ...
MATCH_M = 0.05
#: ... when it is also this many of its sigmas off
GROSS_SIGMAS = 10.0


def _json(p: Path) -> Any:
    return json.loads(p.read_text(encoding="utf-8"))


def _rotvec(R: Array) -> Array:
    """Axis-angle vector of a rotation matrix (small and large angles)."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    w: Array = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]], dtype=np.float64) / 2.0
    s = float(np.linalg.norm(w))
    ang = float(np.arccos(c))
    return w if s < 1e-12 else w * (ang / s)


def _clock_rows(out: Path, truth: Path, duration_s: float) -> list[Row]:
    if not (out / "sync.json").exists():
        return [("clock offset camera (s)", None, None)]
    est = _json(out / "sync.json")["clocks"]
    true = _json(truth / "clocks.json")["clocks"]
    rows: list[Row] = []
    t_mid = duration_s / 2.0
    for dev, tc in true.items():
        if dev not in est or dev == "ship":
            continue
        ec = est[dev]
        d_mid = (t_mid - tc["offset_s"]) / tc["rate"]
        err = ec["offset_s"] + ec["rate"] * d_mid - t_mid
        sig = float(ec.get("offset_sigma_s", 0.0))
        if "offset_rate_cov" in ec:  # the map's own covariance: the sigma at the instant judged
            sig = float(np.sqrt(max(sig**2 + d_mid**2 * float(ec.get("rate_sigma", 0.0)) ** 2
                                    + 2 * d_mid * float(ec["offset_rate_cov"]), 0.0)))
        elif "t_ref_s" in ec:
            sig = float(np.hypot(sig, float(ec.get("rate_sigma", 0.0)) * (d_mid - float(ec["t_ref_s"]))))
        kind = "person" if dev == "person" else "camera"
        rows.append((f"clock offset {kind} (s)", float(err), sig))
        rows.append(("clock rate (-)", float(ec["rate"] - tc["rate"]), float(ec.get("rate_sigma", 0.0))))
    return rows


def _camera_rows(out: Path, truth: Path) -> list[Row]:
    if not (out / "orientation.json").exists():
        return [("camera position (m)", None, None)]
    est = _json(out / "orientation.json")["cameras"]
    true = _json(truth / "cameras.json")["cameras"]
    rows: list[Row] = []
    for cid, tc in true.items():
        if cid not in est:
            rows.append(("camera position (m)", None, None))
            continue
        ec = est[cid]
        dp = np.asarray(ec["position_m"]) - np.asarray(tc["position_m"])
        dr = _rotvec(np.asarray(ec["R_ship_from_camera"]) @ np.asarray(tc["R_ship_from_camera"]).T)
        for i in range(3):
            rows.append(("camera position (m)", float(dp[i]), float(ec["position_sigma_m"][i])))
            rows.append(("camera rotation (rad)", float(dr[i]), float(ec["rotation_sigma_rad"][i])))
        ei, ti = ec["intrinsics"], tc["intrinsics"]
        for k in ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "p1", "p2"):
            if k not in ti or k not in ei:
                continue
            sig = ei.get("sigmas", {}).get(k)
            if sig is None and float(ei[k]) == 0.0:
                continue  # a term the model left out (fixed at 0): no estimate to judge
            group = "focal length (px)" if k in ("fx", "fy") else "principal point (px)" if k[0] == "c" \
                else f"distortion {k} (-)"
            rows.append((group, float(ei[k]) - float(ti[k]), None if sig is None else float(sig)))
    return rows


def _led_rows(out: Path, truth: Path) -> list[Row]:
    from ..synth.scene import WAND_HALF_EXTENT_M, SynthConfig, timeline, wand_centre, wand_path

    cfg_d = _json(truth / "config.json")
    p = out / "streams" / "points3d_led.parquet"
    if not p.exists():
        return [("LED position 3-D (m)", None, None)]
    s = read_stream(p)
    xyz = np.c_[s.column("x"), s.column("y"), s.column("z")]
    sig = np.c_[s.column("sigma_x"), s.column("sigma_y"), s.column("sigma_z")]
    fixed = np.array([cfg_d["switch_led_m"], cfg_d["sync_led_m"]], dtype=np.float64)
    duration = float(cfg_d["duration_s"])
    cfg = SynthConfig(duration_s=duration, ankle_position_m=tuple(cfg_d["ankle_position_m"]))
    tl = timeline(duration)
    wand = wand_path(np.asarray(s.t, dtype=np.float64), *tl.wand, wand_centre(cfg), WAND_HALF_EXTENT_M)
    in_wand = (s.t >= tl.wand[0]) & (s.t <= tl.wand[1])
    subject = out / "streams" / "points3d_subject.parquet"
    t_subject = read_stream(subject).t if subject.exists() else np.zeros(0)
    rows: list[Row] = []
    for i in range(len(s.t)):
        if t_subject.size and np.min(np.abs(t_subject - s.t[i])) < 1e-6:
            continue  # the subject's LED: judged through gamma

        cands = [fixed[0], fixed[1]] + ([wand[i]] if in_wand[i] else [])
        d = [float(np.linalg.norm(xyz[i] - c)) for c in cands]
        j = int(np.argmin(d))
        if not np.all(np.isfinite(xyz[i])):
            continue
        if d[j] > max(MATCH_M, GROSS_SIGMAS * float(np.linalg.norm(sig[i]))):
            rows.append(("LED gross (m)", d[j], None))
            continue
        name = "LED position 3-D, fixed (m)" if j < 2 else "LED position 3-D, wand (m)"
        for k in range(3):
            rows.append((name, float(xyz[i, k] - cands[j][k]), float(sig[i, k])))
    return rows


def _angle_rows(out: Path, truth: Path) -> list[Row]:
    sway = read_stream(truth / "sway.parquet")
    rows: list[Row] = []
    for stream, col in (("gamma_video", "gamma"), ("alpha_measured", "alpha")):
        p = out / "streams" / f"{stream}.parquet"
        if not p.exists():
            rows.append((f"{col} (rad)", None, None))
            continue
        s = read_stream(p)
        inside = (s.t >= sway.t[0]) & (s.t <= sway.t[-1])
        e = s.column(col)[inside] - np.interp(s.t[inside], sway.t, sway.column(col))
        sig = (s.column(f"{col}_sigma")[inside] if f"{col}_sigma" in s.data.columns
               else np.full(e.shape, np.nan))
        ok = np.isfinite(e)
        e, sig = e[ok], sig[ok]
        # one row per second of record: the samples of a second are not independent
        step = max(1, int(round(1.0 / max(float(np.median(np.diff(s.t))), 1e-6))))
        rows += [(f"{col} (rad)", float(v), float(g) if np.isfinite(g) else None)
                 for v, g in zip(e[::step], sig[::step], strict=True)]
    return rows


def _posture_rows(out: Path, truth: Path) -> list[Row]:
    model = _json(truth / "model.json")
    true = {**model["design"], "delay_s": model["delay_s"]}
    summary = _json(out / "summary.json") if (out / "summary.json").exists() else {}
    ident = summary.get("posture", {}).get("identification", {})
    rows: list[Row] = [] if ident.get("parameters") else [("wn", None, None)]
    for par in ident.get("parameters", []):
        name = par["name"]
        if name not in true:
            continue
        if par.get("value") is None:
            rows.append((name, None, None))
        else:
            rows.append((name, float(par["value"]) - float(true[name]),
                         None if par.get("sigma") is None else float(par["sigma"])))
    static = out / "static_com.json"
    if static.exists():
        doc = _json(static)
        got, sig = doc.get("com_height_above_ankles_m"), doc.get("com_height_above_ankles_sigma_m")
        if got is not None:
            rows.append(("CoM above ankle (m)", float(got) - float(model["body"]["h"]),
                         None if sig is None else float(sig)))
    return rows


def _rig_rows(out: Path) -> list[Row]:
    """One row per camera: 1 when the stability check flagged the (rigid) synthetic rig moved or vibrating."""
    summary = _json(out / "summary.json") if (out / "summary.json").exists() else {}
    stability = summary.get("orientation", {}).get("stability", {})
    return [("rigid camera flagged (1) or not (0)", float(bool(v.get("moved")) or bool(v.get("vibrating"))), None)
            for v in stability.values()]


def judge(trial: str | Path, out: str | Path | None = None) -> list[Row]:
    """Rows ``(quantity, error, sigma)`` of one processed synthetic trial (``out`` defaults to ``trial/out``)."""
    trial = Path(trial)
    o = Path(out) if out is not None else trial / "out"
    t = trial / "truth"
    duration = float(_json(t / "config.json")["duration_s"])
    return (_clock_rows(o, t, duration) + _camera_rows(o, t) + _led_rows(o, t) + _angle_rows(o, t)
            + _posture_rows(o, t) + _rig_rows(o))
