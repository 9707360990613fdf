"""Report sections on the cameras: interior and exterior orientation, stability, and the IMU against video.

Each builder takes :class:`~trialproc.report._common.ReportInputs` and returns a
:class:`~trialproc.report.html.Section`, or ``None`` when the trial has nothing
for it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

from ._common import (
    DEG,
    ReportInputs,
    bridged_check,
    bridged_checks,
    camera_streams,
    format_value,
    grade,
    ordered,
    resample_onto,
    worst_status,
)
from .figures import Line, Panel, panels_svg
from .html import Figure, Section, Table

__all__ = ["build_orientation_section", "build_imu_video_section", "running_median"]

_DIST = ("k1", "k2", "p1", "p2", "k3")
#: the figures of alpha - (gamma + phi), in page order (:meth:`trialproc.biomech.angles.AngleResidual.to_dict`)
_RESIDUAL_ORDER = ("rms_rad", "mean_rad", "max_abs_rad", "n")
#: MTx dynamic accuracy, rad RMS (thesis Table 5.4, from the Xsens MTx data sheet)
MTX_DYNAMIC_ACCURACY_RAD = 2.0 / DEG


def running_median(t: NDArray[np.float64], y: NDArray[np.float64], *, window_s: float) -> NDArray[np.float64]:
    """Median of ``y`` over a centred window of about ``window_s`` seconds (NaN samples left out).

    Parameters
    ----------
    t, y : ndarray, shape (n,)
        Sample times (s, increasing) and values.
    window_s : float
        Window length, s; the number of samples comes from the median step.

    Returns
    -------
    ndarray, shape (n_finite,)
        The running median at the finite samples of ``y``.
    """
    ok = np.isfinite(y)
    yy = y[ok]
    if len(yy) < 3:
        return yy
    step = float(np.median(np.diff(t[ok])))
    size = min(max(3, int(round(window_s / step))), len(yy))
    return np.asarray(median_filter(yy, size=size, mode="reflect"), dtype=np.float64)


def _with_sigma(c: Mapping[str, Any], k: str, nd: int) -> str:
    sig = (c.get("sigmas") or {}).get(k)
    v = format_value(c.get(k), nd)
    return f"{v} \u00b1 {format_value(sig, 2)}" if sig is not None and v != "n/a" else v


def _interior_table(intr: Mapping[str, Any], calib: Mapping[str, Any]) -> Table:
    rows = []
    for cid, c in intr.items():
        cal = calib.get(cid) or {}
        views = f"{cal['n_views']} ({len(cal.get('rejected_views') or [])} rejected)" if "n_views" in cal else "n/a"
        rows.append([cid, *(_with_sigma(c, k, 6) for k in ("fx", "fy", "cx", "cy")),
                     *(format_value(c.get(k), 3) for k in _DIST), format_value(c.get("rms_px", cal.get("rms_px")), 3),
                     views, str(c.get("source", cal.get("source", "")))])
    return Table(["camera", "fx [px]", "fy [px]", "cx [px]", "cy [px]", *_DIST, "calib. RMS [px]", "views", "source"],
                 rows, "Interior orientation with 1-sigma from the calibration, and lens distortion (Brown model); "
                       "a calibration RMS well under 1 px and small sigmas mean a sound camera model.")


def _exterior_table(cams: Mapping[str, Any]) -> Table:
    rows = []
    for cid, c in cams.items():
        pos = c.get("position_m") or [float("nan")] * 3
        rows.append([cid, *(format_value(float(v), 4) for v in pos),
                     format_value(1e3 * float(np.max(c.get("position_sigma_m", [float("nan")]))), 3),
                     format_value(DEG * float(np.max(c.get("rotation_sigma_rad", [float("nan")]))), 3)])
    return Table(["camera", "x [m]", "y [m]", "z [m]", "position sigma [mm]", "rotation sigma [deg]"], rows,
                 "Camera centres in the ship frame with the largest 1-sigma of position and rotation from the "
                 "bundle adjustment's covariance.")


def _shift(v: Any) -> float | None:
    """An image shift as one number, px: a (dx, dy) pair becomes its length."""
    if v is None:
        return None
    a = np.atleast_1d(np.asarray(v, dtype=float))
    return float(np.hypot(*a[:2])) if a.size >= 2 else float(a[0])


def _stability_table(stab: Mapping[str, Any]) -> Table:
    rows = [[cid, "MOVED" if v.get("moved") else "stable", "yes" if v.get("vibrating") else "no",
             format_value(v.get("change_s"), 4), format_value(_shift(v.get("shift_px")), 3)]
            for cid, v in stab.items()]
    return Table(["camera", "over the trial", "vibrating", "change at [s]", "image shift [px]"], rows,
                 "A camera knocked during the trial shows as a step in its residuals.")


def _residual_figure(r: ReportInputs, stab: Mapping[str, Any]) -> Figure | None:
    panels = []
    for cid, s in camera_streams(r, "residuals_").items():
        if not {"dx", "dy"} <= set(s.data.columns) or len(s) == 0:
            continue
        t, dx, dy = s.t, s.column("dx"), s.column("dy")
        ok = np.isfinite(dx) & np.isfinite(dy)
        if ok.sum() < 3:
            continue
        tt = t[ok]
        lines = [Line(tt, running_median(tt, dx[ok], window_s=2.0), "dx median"),
                 Line(tt, running_median(tt, dy[ok], window_s=2.0), "dy median"),
                 Line(tt, np.sqrt(running_median(tt, dx[ok] ** 2 + dy[ok] ** 2, window_s=2.0)), "|d| median", "--")]
        change = (stab.get(cid) or {}).get("change_s")
        vl = ((float(change), "moved"),) if (stab.get(cid) or {}).get("moved") and change is not None else ()
        panels.append(Panel(lines, "trial time [s]", "residual [px]", title=f"camera {cid}", vlines=vl))
    if not panels:
        return None
    return Figure(panels_svg(panels, columns=1, panel_height_in=2.2),
                  "Image residuals of the LED against the adjusted cameras over time (running medians over 2 s): "
                  "dx and dy should stay near zero and |d| flat; a step or drift means the camera moved.",
                  "fig-residuals")


def build_orientation_section(r: ReportInputs) -> Section | None:
    """Interior and exterior orientation: calibration, poses with precision, residuals, camera stability.

    Uses ``out/orientation.json``, ``summary["orientation"]`` (``stability``,
    ``intrinsics``, ``datum``) and the streams ``residuals_<camera>``. The verdict fails if
    a camera moved, else grades the reprojection RMS (ok up to 1 px, warn up to 2 px); a datum whose weakest
    rotation is known to worse than its warning bound (0.2 deg) warns.
    """
    o = dict(r.orientation or {})
    so = r.summary.get("orientation") or {}
    if not o and not so:
        return None
    def pick(k: str) -> Any:
        return o.get(k, so.get(k))

    paras = [f"sigma0 {format_value(pick('sigma0_px'))} px, reprojection RMS "
             f"{format_value(pick('reprojection_rms_px'))} px over {format_value(pick('n_points'))} points, "
             f"{format_value(pick('n_outliers'))} outliers rejected."]
    stab = so.get("stability") or {}
    moved = [k for k, v in stab.items() if v.get("moved")]
    if moved or so.get("any_camera_moved"):
        paras.append("CAMERA MOVED during the trial: " + (", ".join(moved) or "see table") + ". Its measurements "
                     "after the change are not trustworthy.")
    datum = so.get("datum") or {}
    weak = bool(datum) and float(datum.get("rotation_sigma_deg", 0.0)) > float(datum.get("warn_deg", np.inf))
    if datum:
        axis = ", ".join(f"{float(v):+.2f}" for v in datum.get("weak_axis", []))
        paras.append(("WEAK DATUM: t" if weak else "T") + "he reference points fix the ship frame's rotation about "
                     f"its weakest axis ({axis}) to {format_value(datum.get('rotation_sigma_deg'))} deg (their "
                     f"stated sigmas over a lever of {format_value(datum.get('lever_m'))} m)"
                     + ("; every pose and lean angle may be turned that much: measure a fixed LED farther from "
                        "that axis." if weak else "."))
    tables = []
    if so.get("intrinsics"):
        tables.append(_interior_table(so["intrinsics"], (r.summary.get("interior") or {}).get("cameras") or {}))
    if o.get("cameras"):
        tables.append(_exterior_table(o["cameras"]))
    if stab:
        tables.append(_stability_table(stab))
    fig = _residual_figure(r, stab)
    status = "fail" if moved or so.get("any_camera_moved") else grade(pick("reprojection_rms_px"), 1.0, 2.0)
    bridged, notes = bridged_checks(r, ("orientation", "triangulate"))
    return Section("Camera orientation", [*paras, *notes], tables, [fig] if fig else [],
                   status=worst_status([status, *bridged, "warn" if weak else "ok"]))


def _alpha_gamma_figure(r: ReportInputs) -> Figure | None:
    a, g, p = r.streams.get("alpha_measured"), r.streams.get("gamma_video"), r.streams.get("phi")
    if a is None or g is None or "alpha" not in a.data or "gamma" not in g.data:
        return None
    t = a.t
    alpha = a.column("alpha")
    gamma = resample_onto(t, g, "gamma")
    phi = resample_onto(t, p, "phi") if p is not None and "phi" in p.data else np.zeros_like(t)
    video = gamma + phi
    panels = [Panel([Line(t, alpha * DEG, "alpha, MTx"), Line(t, video * DEG, "gamma + phi, video + deck", "--")],
                    "trial time [s]", "lean from the vertical [deg]"),
              Panel([Line(t, (alpha - video) * DEG, "alpha - (gamma + phi)")], "trial time [s]", "difference [deg]",
                    hlines=((2.0, "MTx 2 deg RMS"), (-2.0, "")))]
    return Figure(panels_svg(panels, panel_height_in=2.4),
                  "Lean of the subject from the IMU and from the video (cf. thesis Figure 5.17): the curves should "
                  "overlap; the difference should stay within the MTx accuracy without a trend.", "fig-alpha-gamma")


def _com_path_figure(r: ReportInputs) -> Figure | None:
    """The CoM point's path in the sway plane and across it (thesis Figures 5.16, 5.18), from ``gamma_video``."""
    g = r.streams.get("gamma_video")
    if g is None or not {"inplane_m", "oop_m"} <= set(g.data.columns):
        return None
    ap, ml = g.column("inplane_m"), g.column("oop_m")
    ok = np.isfinite(ap) & np.isfinite(ml)
    if ok.sum() < 3:
        return None
    ap_mm, ml_mm = 1e3 * (ap - np.mean(ap[ok])), 1e3 * (ml - np.mean(ml[ok]))
    panels = [Panel([Line(ml_mm[ok], ap_mm[ok], "CoM path")], "across the sway plane [mm]",
                    "in the sway plane, along the lean [mm]", title="2-D path (cf. Figure 5.16)", equal_aspect=True),
              Panel([Line(g.t, ml_mm, "out-of-plane component")], "trial time [s]",
                    "out of the sway plane [mm]", title="out-of-plane component (cf. Figure 5.18)",
                    hlines=((0.0, ""),))]
    pend = (r.summary.get("angles") or {}).get("pendulum") or {}
    extent = float(np.ptp(ml[ok]))
    return Figure(panels_svg(panels, columns=2, panel_height_in=3.0),
                  "The subject LED at CoM height, ankle to LED resolved along the lean direction and the sway axis "
                  "(stream gamma_video, inplane_m and oop_m), from the ankles the manifest gives: left its 2-D path "
                  "about its mean, mm; right the component out of the sway plane over time about its mean "
                  f"({format_value(1e3 * float(np.mean(ml[ok])), 3)} mm, the LED's offset from the ankles), mm "
                  "(peak to peak "
                  f"{format_value(1e3 * extent, 3)} mm; largest out-of-plane lean "
                  f"{format_value(DEG * float(pend.get('max_out_of_plane_rad', float('nan'))), 3)} deg). A growing "
                  "out-of-plane component means the planar inverted pendulum stops holding.", "fig-com-path")


def _plate_figures(s: Any) -> list[Figure]:
    t = s.t
    acc = [Panel([Line(t, s.column(f"acc_{a}_video"), "video"), Line(t, s.column(f"acc_{a}_imu"), "IMU")],
                 "trial time [s]", f"acc_{a} [m/s^2]") for a in "xyz" if f"acc_{a}_imu" in s.data]
    eul = [Panel([Line(t, DEG * s.column(f"{n}_video"), "video"), Line(t, DEG * s.column(f"{n}_imu"), "IMU")],
                 "trial time [s]", f"{n} [deg]") for n in ("roll", "pitch", "yaw") if f"{n}_imu" in s.data]
    figs = []
    if acc:
        figs.append(Figure(panels_svg(acc, columns=3, panel_height_in=2.4),
                           "Specific force in the sensor frame from the IMU and from the video targets (differentiated "
                           "twice, gravity added; cf. thesis Figure 5.11): the video is noisier but should follow.",
                           "fig-imu-video-acc"))
    if eul:
        figs.append(Figure(panels_svg(eul, columns=3, panel_height_in=2.4),
                           "Euler angles from the IMU and from the video (cf. thesis Figure 5.12): roll and pitch "
                           "should agree within the IMU's accuracy; yaw may carry a constant heading offset.",
                           "fig-imu-video-euler"))
    return figs


def _plate_table(channels: Mapping[str, Any]) -> Table:
    rows = []
    for name, c in channels.items():
        if not isinstance(c, Mapping):
            continue
        k = DEG if c.get("unit") == "rad" else 1.0
        unit = "deg" if c.get("unit") == "rad" else str(c.get("unit", ""))
        rows.append([name, format_value(k * c["bias"]) if c.get("bias") is not None else "n/a",
                     format_value(k * c["rms"]) if c.get("rms") is not None else "n/a",
                     format_value(c.get("corr"), 3), unit, str(c.get("n", ""))])
    return Table(["channel", "bias IMU - video", "RMS difference", "correlation", "unit", "samples"], rows)


def build_imu_video_section(r: ReportInputs) -> Section | None:
    """The IMU against the video: alpha against gamma + phi (Figure 5.17), plate test (Figures 5.11, 5.12).

    Uses ``summary["angles"]`` (``alpha_gamma_phi``, ``pendulum``), the streams
    ``alpha_measured``, ``gamma_video``, ``phi`` and, for a plate test, ``imu_video``
    (:meth:`trialproc.validation.imu_video.ImuVideoResult.to_stream`). The verdict grades the RMS of
    alpha - (gamma + phi) against the MTx dynamic accuracy (2 deg RMS, thesis Table 5.4).
    """
    ang = r.summary.get("angles") or {}
    iv = ang.get("alpha_gamma_phi") or {}
    plate = r.streams.get("imu_video")
    figs = [f for f in (_alpha_gamma_figure(r), _com_path_figure(r)) if f is not None]
    if not iv and not figs and plate is None:
        return None
    paras = ["alpha (MTx, lean from the vertical) = gamma (video, lean from the deck normal) + phi (deck roll in "
             "the sway plane), thesis eq. 4.13: the residual should be small."]
    tables = []
    statuses = []
    if iv:
        rows = [[k.removesuffix("_rad"), format_value(v * DEG if k.endswith("_rad") else v),
                 "deg" if k.endswith("_rad") else "-"] for k, v in ordered(iv, _RESIDUAL_ORDER)]
        tables.append(Table(["alpha - (gamma + phi)", "value", "unit"], rows))
        statuses.append(grade(iv.get("rms_rad"), MTX_DYNAMIC_ACCURACY_RAD, 2 * MTX_DYNAMIC_ACCURACY_RAD))
    pend = ang.get("pendulum") or {}
    if pend:
        paras.append(f"Out-of-plane lean up to {format_value(DEG * pend.get('max_out_of_plane_rad', float('nan')), 3)}"
                     " deg" + (": FLAGGED, the planar pendulum does not hold here." if pend.get("flagged") else "."))
        statuses.append("warn" if pend.get("flagged") else "ok")
    if (bridged := bridged_check(r, "angles")) is not None:
        statuses.append(bridged[0])
        paras.append(bridged[1])
    if plate is not None:
        figs += _plate_figures(plate)
        channels = r.summary.get("imu_video") or dict(plate.meta).get("summary") or {}
        if channels:
            tables.append(_plate_table(channels))
    return Section("IMU against video", paras, tables, figs, status=worst_status(statuses))
