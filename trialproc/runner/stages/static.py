"""Static capture stage: the subject's 21 markers and CoM height (thesis 5.4.3, Table 5.5).

``static_com`` reads the manifest's ``[static]`` section:

* ``videos = {cam1 = "static/cam1.avi", ...}``: the subject standing still
  filmed by the trial's cameras. Frames are rebuilt from their two fields,
  the markers detected, matched across the cameras with the poses and
  intrinsics of ``out/orientation.json`` (stage ``orientation``), triangulated
  and labelled (:mod:`trialproc.biomech.static_capture`); an optional
  ``static/label_fixes.csv`` beside the videos fixes labels (``marker,point``
  with the point numbers listed in ``static_com.json`` under
  ``points_first_frame``, or ``x,y,z,marker``).
* ``file = "static/markers.csv"`` (or ``.c3d``): marker positions measured
  elsewhere, read with :func:`trialproc.io.markers.read_markers`.

Writes ``out/static_com.json`` (the mean CoM, its height above the deck,
the CoM per frame, missing markers by name) and
``out/streams/static_markers.parquet`` (the 21 markers per frame, m).
The summary's ``com_height_m`` is the CoM height above the sole, the value
the model stages use when the manifest has no ``subject.com_height_m``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...errors import FormatError, ProcessingError
from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["static_com_stage", "LABEL_FIXES_FILE", "ANKLE_MARKER_FRACTION", "StaticComParams"]


@dataclass(frozen=True)
class DetectParams:
    """``[params.static_com.detect]``: :func:`trialproc.biomech.static_capture.detect_markers`."""

    min_diameter_px: float = 2.0
    max_diameter_px: float = 24.0
    min_contrast: float = 40.0
    max_elongation: float = 2.5
    min_count: int = 1


@dataclass(frozen=True)
class MatchParams:
    """``[params.static_com.match]``: :func:`trialproc.biomech.static_capture.match_markers`."""

    max_epipolar_px: float = 3.0
    max_reprojection_px: float = 3.0
    min_matched_fraction: float = 0.5


@dataclass(frozen=True)
class LabelParams:
    """``[params.static_com.label]``: :func:`trialproc.biomech.static_labels.label_markers`."""

    gate_m: float = 0.06
    heading_step_deg: float = 15.0
    heading_range_deg: float = 100.0
    n_iter: int = 12
    max_rms_m: float = 0.05


@dataclass(frozen=True)
class StaticComParams:
    """``[params.static_com]``."""

    #: frames of the static videos used at most
    max_frames: int = 50
    #: fill marker gaps before the CoM (:func:`trialproc.biomech.com.estimate_com`)
    fill_gaps: bool = False
    method: str = "linear"
    max_gap: int | None = None
    detect: DetectParams = field(default_factory=DetectParams)
    match: MatchParams = field(default_factory=MatchParams)
    label: LabelParams = field(default_factory=LabelParams)

#: the label-fix CSV looked for in the trial folder
LABEL_FIXES_FILE = "static/label_fixes.csv"
#: lateral malleolus height above the sole as a fraction of the body height (Winter 2009, Fig. 4.1)
ANKLE_MARKER_FRACTION = 0.039
log = logging.getLogger(__name__)


def _orientation_doc(ctx: StageContext) -> tuple[Path, dict[str, Any]]:
    rec = ctx.upstream.get("orientation")
    path = rec.files["orientation"] if rec is not None and "orientation" in rec.files else \
        ctx.out_dir / "orientation.json"
    if not path.is_file():
        raise ProcessingError(f"static_com needs the camera poses of {path.name} (stage orientation); run it first")
    try:
        return path, json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise FormatError(path, err.lineno, f"not valid JSON: {err.msg}", unit="line") from err


def _cameras(ctx: StageContext, ids: Sequence[str]) -> tuple[list[Any], list[Any]]:
    from ...io.orientation_json import read_orientation
    from ...photogrammetry.camera import INTRINSIC_NAMES, CameraModel

    path, doc = _orientation_doc(ctx)
    orient = read_orientation(path)
    models, poses = [], []
    for cid in ids:
        cam = doc.get("cameras", {}).get(cid)
        if cid not in orient.poses or not isinstance(cam, dict):
            raise ProcessingError(f"[static].videos.{cid}: camera {cid!r} has no pose in {path.name} (cameras: "
                                  f"{', '.join(orient.poses)})")
        intr = cam.get("intrinsics")
        if not isinstance(intr, dict) or any(k not in intr for k in (*INTRINSIC_NAMES, "width", "height")):
            raise FormatError(path, None, f"cameras.{cid}.intrinsics: missing or incomplete",
                              "the orientation stage writes fx, fy, cx, cy, k1, k2, p1, p2, k3, width, height")
        base = CameraModel(int(intr["width"]), int(intr["height"]), 1.0, 1.0, 0.0, 0.0)
        models.append(base.with_params([float(intr[k]) for k in INTRINSIC_NAMES]))
        poses.append(orient.poses[cid])
    return models, poses


def _frames(path: Path, field_order: str) -> Iterator[tuple[float, NDArray[np.uint8]]]:
    """Whole frames (both fields woven back) with the first field's instant, camera clock."""
    from ...io.video import iter_fields

    frame = np.zeros((0, 0), np.uint8)
    current, t0, got = -1, 0.0, 0
    for f in iter_fields(path, field_order=field_order):
        if f.frame_index != current:
            if got == 2:
                yield t0, frame
            current, t0, got = f.frame_index, f.t, 0
            frame = np.empty((2 * f.data.shape[0], f.data.shape[1]), np.uint8)
        frame[f.parity::2][: f.data.shape[0]] = f.data
        got += 1
    if got == 2:
        yield t0, frame


def _from_videos(ctx: StageContext) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, Any]]:
    from ...biomech.static_capture import parse_label_fixes, reconstruct_static_capture

    m = ctx.manifest
    ids = list(m.static_videos)
    models, poses = _cameras(ctx, ids)
    order = {c.id: c.field_order for c in m.cameras}
    fix_path = m.root / LABEL_FIXES_FILE
    fixes = parse_label_fixes(fix_path.read_text(encoding="utf-8-sig"), source=fix_path.name) \
        if fix_path.is_file() else None
    max_frames = ctx.params.max_frames
    times: list[float] = []

    def instants() -> Iterator[tuple[NDArray[np.uint8], ...]]:
        streams = [_frames(m.static_videos[c], order.get(c, "auto")) for c in ids]
        for k, group in enumerate(zip(*streams, strict=False)):
            if k >= max_frames:
                return
            times.append(group[0][0])
            yield tuple(g[1] for g in group)

    res = reconstruct_static_capture(
        instants(), models, poses, height_m=m.subject.height_m, facing=m.subject.facing, fixes=fixes,
        detect=asdict(ctx.params.detect), match=asdict(ctx.params.match),
        label=asdict(ctx.params.label))
    info = {
        "source": "videos", "cameras": ids, "label_fixes": fix_path.name if fixes is not None else None,
        "label_fit_rms_m": res.first.rms_m, "heading_deg": float(np.degrees(res.first.heading_rad)),
        "reprojection_rms_px": float(np.sqrt(np.nanmean(res.reprojection_px**2))),
        "n_views_median": {n: float(np.median(res.n_views[:, k])) for k, n in enumerate(_names())},
        "seen_by_one_camera": {n: ids[c] for n, c in res.single_view.items()},
        "detections_per_camera": {c: int(np.median(res.n_detections[:, i])) for i, c in enumerate(ids)},
        "points_first_frame": [[float(v) for v in p] for p in res.points_first],
        "labels_first_frame": [int(v) for v in res.first.labels],
    }
    return np.asarray(times, dtype=np.float64), res.markers, info


def _names() -> tuple[str, ...]:
    from ...biomech.segments import MARKERS

    return MARKERS


def _markers_stream(t: NDArray[np.float64], markers: NDArray[np.float64], source: str) -> Any:
    from ...types import Stream

    cols = {f"{n}_{a}": markers[:, k, i] for k, n in enumerate(_names()) for i, a in enumerate("xyz")}
    tt = t if t.size and np.all(np.diff(t) > 0) else np.arange(markers.shape[0], dtype=np.float64) * 0.04
    return Stream.from_arrays(tt, cols, {c: "m" for c in cols}, frame="ship", source=source,
                              meta={"clock": "static capture (its own clock, not the trial clock)"})


def static_com_stage(ctx: StageContext) -> StageOutput:
    """Markers and CoM of the static capture: ``out/static_com.json`` and ``streams/static_markers.parquet``."""
    from ...biomech.com import estimate_com, summarise_static_com
    from ...io.atomic import write_json_atomic
    from ...io.markers import read_markers
    from ...io.streams import write_stream

    m = ctx.manifest
    if m.static_videos:
        t, markers, info = _from_videos(ctx)
        source = "static videos"
    elif m.static_file is not None:
        frames, markers, dmg = read_markers(m.static_file)
        t = frames.astype(np.float64) * 0.04
        info = {"source": "markers", "file": m.static_file.name, "damage": dmg.to_dict()}
        source = m.static_file.name
    else:
        raise ProcessingError("static_com: trial.toml has no [static] videos or file")
    res = estimate_com(markers, fill_gaps=ctx.params.fill_gaps,
                       method=ctx.params.method, max_gap=ctx.params.max_gap)
    missing = res.missing_markers()
    try:
        st = summarise_static_com(res, markers, up=(0.0, 0.0, 1.0))
    except ProcessingError as err:
        # no frame with every marker: report which are missing; the model keeps its default CoM height
        log.warning("static capture: no CoM (%s); %s", err, res.describe_missing())
        st = None
    height: float | None = None
    if st is not None and info["source"] == "videos":
        # ship frame, z up: the deck under the subject is at the ankle point's height
        height = float(st.com_m[2] - m.subject.ankle_position_m[2])
    elif st is not None:
        # a marker file in its own frame: the CoM above the ankle markers plus their height above the sole
        height = st.height_m + ANKLE_MARKER_FRACTION * m.subject.height_m
    nan3 = [None, None, None]
    doc = {"com_height_m": height, "com_height_above_ankles_m": st.height_m if st else None,
           "ankle_to_com_m": st.distance_m if st else None,
           "com_m": [float(v) for v in st.com_m] if st else nan3, "sd_m": [float(v) for v in st.sd_m] if st else nan3,
           "n_frames": res.n_frames, "n_valid_frames": st.n_frames if st else 0, "missing_markers": missing,
           "describe_missing": res.describe_missing(), **info, "per_frame": res.to_dict()}
    out = StageOutput()
    out.files["static_com"] = write_json_atomic(m.out_dir / "static_com.json", doc)
    out.files["static_markers"] = write_stream(_markers_stream(t, markers, source),
                                               m.out_dir / "streams" / "static_markers.parquet")
    out.summary = {"com_height_m": height, "com_height_above_ankles_m": doc["com_height_above_ankles_m"],
                   "n_frames": res.n_frames,
                   "missing_markers": missing, "source": info["source"]}
    if "label_fit_rms_m" in info:
        out.summary["label_fit_rms_m"] = info["label_fit_rms_m"]
    return out


def _inputs(m: Manifest) -> list[Path]:
    files = list(m.static_videos.values()) + ([m.static_file] if m.static_file is not None else [])
    fix = m.root / LABEL_FIXES_FILE
    return files + ([fix] if fix.is_file() else [])


def _skip(m: Manifest) -> str | None:
    return None if (m.static_videos or m.static_file is not None) else "no [static] section in trial.toml"


STAGES = (Stage("static_com", static_com_stage, params=StaticComParams, needs=("orientation",), inputs=_inputs,
                 skip=_skip),)
