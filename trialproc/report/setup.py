"""Report section on the set-up: a plan of the deck in the ship frame, the static capture and the anthropometry.

The plan draws what the manifest and ``orientation.json`` place in the ship
frame (x forward, y to port, z up; DESIGN.md): the IMUs, the cameras with the
footprint of their field of view, the subject's ankle and CoM, the fixed
reference LEDs, and the volume the triangulated LED points span.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._common import ReportInputs, camera_ids, format_value
from .figures import Line, Panel, panels_svg
from .html import Figure, Section, Table

__all__ = ["build_setup_section", "fov_outline", "marker_positions", "STICK_FIGURE"]

#: camera colours of the plan (one per camera, in manifest order)
_CAM_COLORS = ("#0f5c99", "#d1495b", "#2e933c", "#66418f", "#00798c", "#edae49")
#: the plan's views: (title, first axis, second axis), ship-frame axes 0 = x, 1 = y, 2 = z
_VIEWS = (("plan, seen from above", 0, 1), ("elevation, seen from starboard", 0, 2))
_AXIS = ("x forward [m]", "y to port [m]", "z up [m]")
#: how far the field-of-view footprint reaches: this many times the camera's distance to the subject
FOV_REACH = 1.3
#: markers joined in the static-capture drawing (a stick figure; a pair lacking a marker is left out)
STICK_FIGURE = tuple(
    pair for side in ("l", "r") for pair in (
        (f"{side}_ankle", f"{side}_knee"), (f"{side}_knee", f"{side}_hip"), (f"{side}_hip", f"{side}_shoulder"),
        (f"{side}_shoulder", f"{side}_elbow"), (f"{side}_elbow", f"{side}_wrist"), (f"{side}_shoulder", "c7"),
        (f"{side}_ear", "c7"))
) + (("l_hip", "r_hip"), ("l_iliac_crest", "r_iliac_crest"))


def _hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Convex hull of 2-D points, closed (first point repeated), counter-clockwise (monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.asarray(pts + pts[:1], dtype=float)

    def half(seq: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    ring = lower[:-1] + upper[:-1]
    return np.asarray(ring + ring[:1], dtype=float)


def fov_outline(cam: Mapping[str, Any], reach_m: float, axes: tuple[int, int]) -> NDArray[np.float64] | None:
    """The footprint of a camera's field of view on two ship axes: the hull of its centre and its image's four
    corner rays out to ``reach_m`` (pinhole model from ``intrinsics``, distortion neglected), shape (k, 2).

    ``cam`` is one camera of ``orientation.json`` (``position_m``, ``R_ship_from_camera``, ``intrinsics`` with
    ``fx, fy, cx, cy, width, height``); None when any of them is missing.
    """
    intr = cam.get("intrinsics") or {}
    if cam.get("position_m") is None or cam.get("R_ship_from_camera") is None or \
            not {"fx", "fy", "cx", "cy", "width", "height"} <= set(intr):
        return None
    c = np.asarray(cam["position_m"], dtype=float)
    rot = np.asarray(cam["R_ship_from_camera"], dtype=float)
    w, h = float(intr["width"]), float(intr["height"])
    tips = [c]
    for u, v in ((0.0, 0.0), (w, 0.0), (w, h), (0.0, h)):
        d = rot @ np.array([(u - float(intr["cx"])) / float(intr["fx"]), (v - float(intr["cy"])) / float(intr["fy"]),
                            1.0])
        tips.append(c + reach_m * d / np.linalg.norm(d))
    return _hull(np.asarray(tips)[:, list(axes)])


def _subject_point(r: ReportInputs) -> NDArray[np.float64] | None:
    com = (r.static_com or {}).get("com_m")
    ankle = (r.manifest.get("subject") or {}).get("ankle_position_m")
    for p in (com, ankle):
        if p is not None and np.all(np.isfinite(np.asarray(p, dtype=float))):
            return np.asarray(p, dtype=float)
    return None


def _volume(r: ReportInputs) -> NDArray[np.float64] | None:
    """Corners (min, max) of the box the triangulated LED points span, shape (2, 3)."""
    pts = [np.column_stack([s.column(a) for a in "xyz"]) for k in ("points3d_led", "points3d_subject")
           if (s := r.streams.get(k)) is not None and {"x", "y", "z"} <= set(s.data.columns)]
    if not pts:
        return None
    xyz = np.vstack(pts)
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    return np.vstack([xyz.min(axis=0), xyz.max(axis=0)]) if len(xyz) else None


def _point(p: Any, axes: tuple[int, int], label: str, style: str, color: str) -> Line:
    q = np.asarray(p, dtype=float)
    return Line(np.array([q[axes[0]]]), np.array([q[axes[1]]]), label, style, color)


def _view_lines(r: ReportInputs, axes: tuple[int, int]) -> list[Line]:
    lines: list[Line] = []
    cams = (r.orientation or {}).get("cameras") or {}
    subject = _subject_point(r)
    for k, cid in enumerate(c for c in camera_ids(r) if c in cams):
        cam, color = cams[cid], _CAM_COLORS[k % len(_CAM_COLORS)]
        c = np.asarray(cam.get("position_m"), dtype=float)
        reach = FOV_REACH * (float(np.linalg.norm(subject - c)) if subject is not None else 5.0)
        if (fov := fov_outline(cam, reach, axes)) is not None:
            lines.append(Line(fov[:, 0], fov[:, 1], "", "--", color))
        lines.append(_point(c, axes, f"camera {cid}", "s", color))
    if (box := _volume(r)) is not None:
        (a0, a1), (b0, b1) = box[:, axes[0]], box[:, axes[1]]
        lines.append(Line(np.array([a0, a1, a1, a0, a0]), np.array([b0, b0, b1, b1, b0]),
                          "measurement volume", "-", "#555555"))
    for imu in r.manifest.get("imu", []):
        if imu.get("position_m") is not None:
            lines.append(_point(imu["position_m"], axes, f"IMU {imu.get('id', '?')}", "^", "#edae49"))
    ankle = (r.manifest.get("subject") or {}).get("ankle_position_m")
    if ankle is not None:
        lines.append(_point(ankle, axes, "subject's ankles", "o", "#8c564b"))
    if (com := (r.static_com or {}).get("com_m")) is not None and None not in com:
        lines.append(_point(com, axes, "subject's CoM (static capture)", "*", "#d1495b"))
    refs = ((r.manifest.get("orientation") or {}).get("reference_points") or [])
    for p in refs:
        if p.get("position_m") is not None:
            lines.append(_point(p["position_m"], axes, "reference LEDs" if p is refs[0] else "", "x", "#00798c"))
    return lines


def _plan_figure(r: ReportInputs) -> Figure | None:
    if not (r.orientation or {}).get("cameras") and _volume(r) is None:
        return None  # without cameras the plan would hold an IMU and the ankles: the manifest's table says as much
    panels = [Panel(_view_lines(r, (a, b)), _AXIS[a], _AXIS[b], title=title, equal_aspect=True, legend_outside=True)
              for title, a, b in _VIEWS]
    return Figure(panels_svg(panels, columns=1, panel_height_in=3.4),
                  "The deck in the ship frame (x forward, y to port, z up, m): cameras at their adjusted centres "
                  "(orientation.json) with the footprint of their field of view dashed (the hull of the centre and "
                  f"the image's four corner rays, pinhole model, out to {format_value(FOV_REACH)} x the distance to "
                  "the subject), the IMUs and the subject's ankles where the manifest places them, the CoM of the "
                  "static capture, the fixed reference LEDs, and the measurement volume: the box spanned by every "
                  "triangulated LED point.", "fig-deck-plan")


def marker_positions(r: ReportInputs) -> dict[str, NDArray[np.float64]]:
    """Median position of each marker over the static capture's frames, ship frame, m (stream ``static_markers``,
    columns ``<marker>_x/_y/_z``); markers never seen are left out."""
    s = r.streams.get("static_markers")
    if s is None:
        return {}
    names = sorted({c[:-2] for c in s.data.columns if c.endswith("_x")})
    out = {}
    for n in names:
        if not {f"{n}_y", f"{n}_z"} <= set(s.data.columns):
            continue
        xyz = np.column_stack([s.column(f"{n}_{a}") for a in "xyz"])
        ok = np.isfinite(xyz).all(axis=1)
        if ok.any():
            out[n] = np.median(xyz[ok], axis=0)
    return out


def _static_figure(r: ReportInputs, markers: Mapping[str, NDArray[np.float64]]) -> Figure | None:
    if not markers:
        return None
    com = (r.static_com or {}).get("com_m")
    panels = []
    for title, a, b in (("seen from starboard", 0, 2), ("seen from astern", 1, 2)):
        sticks = [Line(np.array([markers[p][a], markers[q][a]]), np.array([markers[p][b], markers[q][b]]),
                       "segments" if k == 0 else "", "-", "#888888")
                  for k, (p, q) in enumerate(pq for pq in STICK_FIGURE if pq[0] in markers and pq[1] in markers)]
        pts = np.asarray(list(markers.values()))
        lines = [*sticks, Line(pts[:, a], pts[:, b], f"markers ({len(markers)}, median)", "o", "#0f5c99")]
        if com is not None and None not in com:
            lines.append(_point(com, (a, b), "body CoM", "*", "#d1495b"))
        panels.append(Panel(lines, _AXIS[a], _AXIS[b], title=title, equal_aspect=True))
    n = (r.static_com or {}).get("n_valid_frames", "?")
    return Figure(panels_svg(panels, columns=2, panel_height_in=3.6),
                  f"Static capture in the ship frame, m: each marker's median position over the {n} frames with a "
                  "body CoM, joined into segments, and the whole-body CoM of the static_com stage (segment CoMs "
                  "weighted by their mass fractions).", "fig-static")


_BODY_ROWS = (("m", "mass", "kg"), ("height", "stature", "m"), ("com_height", "CoM above the deck", "m"),
              ("ankle_height", "ankle above the deck", "m"), ("h", "ankle to CoM, h", "m"),
              ("J_COM", "inertia about the CoM, J_COM", "kg m^2"), ("J_A", "inertia about the ankle, J_A", "kg m^2"),
              ("h_ot", "otoliths above the ankle", "m"))


def _anthropometry_table(r: ReportInputs) -> Table | None:
    body = (r.summary.get("posture") or {}).get("body") or {}
    sc = r.static_com or r.summary.get("static_com") or {}
    rows = [[name, format_value(body[k]), unit] for k, name, unit in _BODY_ROWS if k in body]
    if sc.get("com_height_m") is not None:
        rows.append(["CoM above the deck, static capture", format_value(sc["com_height_m"]), "m"])
    if sc.get("label_fit_rms_m") is not None:
        rows.append(["marker label fit RMS", format_value(1e3 * float(sc["label_fit_rms_m"]), 3), "mm"])
    missing = sc.get("missing_markers") or {}
    if sc.get("n_frames") is not None:
        gone = ", ".join(f"{k} x{v}" for k, v in missing.items()) or "none"
        rows.append(["frames (missing markers)", f"{sc['n_frames']} ({gone})", "-"])
    if not rows:
        return None
    return Table(["quantity", "value", "unit"], rows,
                 "Body parameters the postural model used (posture stage: J_COM after Matsuo et al. 1995, thesis "
                 "(4.24); J_A = J_COM + m h^2, (4.25); h_ot after Drillis & Contini 1966) and the static capture "
                 "they rest on (static_com stage).")


def build_setup_section(r: ReportInputs) -> Section | None:
    """Set-up: the plan of the deck, the static capture and the anthropometry table.

    Uses the manifest (``imu.position_m``, ``subject.ankle_position_m``,
    ``orientation.reference_points``), ``orientation.json`` (camera poses and
    intrinsics), the streams ``points3d_led``, ``points3d_subject`` and
    ``static_markers``, ``static_com.json`` and ``summary["posture"]["body"]``.
    Nothing is judged here (``info``). The plan needs the cameras' poses or the triangulated points (without
    them it would hold an IMU and the ankles alone). ``None`` when none of it is there.
    """
    figs = [f for f in (_plan_figure(r), _static_figure(r, marker_positions(r))) if f is not None]
    table = _anthropometry_table(r)
    if not figs and table is None:
        return None
    return Section("Set-up and subject", [], [table] if table else [], figs)
