"""The static capture's centre of mass, from its videos or a marker file (thesis 5.4.3, Table 5.5).

:func:`capture_from_videos` rebuilds whole frames from the fields of every
camera's static video (:func:`weave_frames`), takes the synchronised frames
one instant at a time and reconstructs the 21 markers
(:func:`~trialproc.biomech.static_capture.reconstruct_static_capture`); a
marker file measured elsewhere is wrapped by :func:`capture_from_markers`.
:func:`static_com` turns either into the CoM document the ``static_com``
stage writes (``static_com.json``: the mean CoM, its height above the sole,
the CoM per frame, missing markers by name) and the markers as a stream.
Pure computation: fields, poses and arrays in, arrays out.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .._check import check_positive
from ..errors import ParameterError, ProcessingError
from ..photogrammetry.camera import CameraModel, CameraPose
from ..types import Stream
from .com import estimate_com, summarise_static_com
from .segments import MARKERS, N_MARKERS, mass_fractions, segment_weights
from .static_capture import DetectOptions, MatchOptions, reconstruct_static_capture
from .static_labels import LabelFixes, LabelOptions

__all__ = ["ANKLE_MARKER_FRACTION", "FRAME_INTERVAL_S", "FieldLike", "CaptureOptions", "ComOptions", "StaticCapture",
           "StaticComResult", "weave_frames", "capture_from_videos", "capture_from_markers", "static_com"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: lateral malleolus height above the sole as a fraction of the body height (Winter 2009, Fig. 4.1)
ANKLE_MARKER_FRACTION = 0.039
#: the frame interval given to frames without their own instants (a marker file; 25 frames/s), s
FRAME_INTERVAL_S = 0.04


class FieldLike(Protocol):
    """One field of an interlaced video (:class:`trialproc.video.fields.Field`)."""

    @property
    def data(self) -> NDArray[np.uint8]: ...
    @property
    def t(self) -> float: ...
    @property
    def parity(self) -> int: ...
    @property
    def frame_index(self) -> int: ...


@dataclass(frozen=True)
class CaptureOptions:
    """Options of :func:`capture_from_videos` (the pipeline's defaults are the ``static_com`` stage's parameters)."""

    max_frames: int
    detect: DetectOptions
    match: MatchOptions
    label: LabelOptions

    def __post_init__(self) -> None:
        if self.max_frames < 1:
            raise ParameterError("max_frames", f"must be at least 1, got {self.max_frames}")


@dataclass(frozen=True)
class ComOptions:
    """Gap filling before the CoM (:func:`~trialproc.biomech.com.estimate_com`), and how far each marker may sit
    from its landmark (``placement_sd_m``, m: the CoM heights' sigma, :func:`static_com`)."""

    fill_gaps: bool
    method: str
    max_gap: int | None
    placement_sd_m: float = 0.01

    def __post_init__(self) -> None:
        check_positive("placement_sd_m", self.placement_sd_m, strict=False)


@dataclass(frozen=True)
class StaticCapture:
    """The 21 markers of a static capture, frame by frame.

    Attributes
    ----------
    t : ndarray, shape (n_frames,)
        Instants, s (the capture's own clock, not the trial clock).
    markers : ndarray, shape (n_frames, 21, 3)
        m; NaN where missing.
    in_ship_frame : bool
        True for markers reconstructed by the trial's cameras (ship frame, z
        up); False for a marker file in its own frame.
    source : str
        Where the markers come from (the stream's source).
    info : dict
        What the document records of the reconstruction (``source`` is
        ``"videos"`` or ``"markers"``).
    """

    t: Array
    markers: Array
    in_ship_frame: bool
    source: str
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.markers.ndim != 3 or self.markers.shape[1:] != (N_MARKERS, 3) or self.t.shape != self.markers.shape[:1]:
            raise ParameterError("markers", f"must have shape (n_frames, {N_MARKERS}, 3) with one instant per frame, "
                                 f"got {self.markers.shape} and {self.t.shape} instants")


@dataclass(frozen=True)
class StaticComResult:
    """Outcome of :func:`static_com`: the ``static_com.json`` document, the markers stream and key figures."""

    document: dict[str, Any]
    markers: Stream
    summary: dict[str, Any]


def weave_frames(fields: Iterable[FieldLike]) -> Iterator[tuple[float, NDArray[np.uint8]]]:
    """Whole frames (both fields woven back) with the first field's instant, camera clock.

    A frame whose two fields did not both arrive (a truncated file) is skipped.
    """
    frame = np.zeros((0, 0), np.uint8)
    current, t0, got = -1, 0.0, 0
    for f in fields:
        if f.frame_index != current:
            if got == 2:
                yield t0, frame
            current, t0, got = f.frame_index, f.t, 0
            frame = np.empty((2 * f.data.shape[0], f.data.shape[1]), np.uint8)
        frame[f.parity::2][: f.data.shape[0]] = f.data
        got += 1
    if got == 2:
        yield t0, frame


def _reconstruction_info(res: Any, ids: Sequence[str]) -> dict[str, Any]:
    """What the document records of a reconstruction from videos."""
    return {
        "label_fit_rms_m": res.first.rms_m, "heading_deg": float(np.degrees(res.first.heading_rad)),
        "reprojection_rms_px": float(np.sqrt(np.nanmean(res.reprojection_px**2))),
        "n_views_median": {n: float(np.median(res.n_views[:, k])) for k, n in enumerate(MARKERS)},
        "seen_by_one_camera": {n: ids[c] for n, c in res.single_view.items()},
        "detections_per_camera": {c: int(np.median(res.n_detections[:, i])) for i, c in enumerate(ids)},
        "points_first_frame": [[float(v) for v in p] for p in res.points_first],
        "labels_first_frame": [int(v) for v in res.first.labels],
    }


def capture_from_videos(fields: Mapping[str, Iterable[FieldLike]], models: Sequence[CameraModel],
                        poses: Sequence[CameraPose], *, height_m: float, facing: str, options: CaptureOptions,
                        fixes: LabelFixes | None = None, fixes_name: str | None = None) -> StaticCapture:
    """The 21 markers of the static videos, one synchronised frame of every camera at a time.

    Parameters
    ----------
    fields : mapping camera id -> iterable of fields
        Each camera's static video, field by field (consumed lazily).
    models, poses : sequences, one per camera (order of ``fields``)
        Interior and exterior orientation, ship frame.
    height_m : float
        Subject height (scales the template).
    facing : str
        Where the subject faces.
    options : CaptureOptions
        At most ``max_frames`` instants are used.
    fixes : LabelFixes, optional
        User label fixes for the first frame; ``fixes_name`` names their file in the document.

    Returns
    -------
    StaticCapture
        In the ship frame; instants of the first camera's frames.
    """
    ids = list(fields)
    if len(models) != len(ids) or len(poses) != len(ids):
        raise ParameterError("models, poses", f"need one per camera ({len(ids)}), got {len(models)} and {len(poses)}")
    times: list[float] = []

    def instants() -> Iterator[tuple[NDArray[np.uint8], ...]]:
        streams = [weave_frames(fields[c]) for c in ids]
        for k, group in enumerate(zip(*streams, strict=False)):
            if k >= options.max_frames:
                return
            times.append(group[0][0])
            yield tuple(g[1] for g in group)

    res = reconstruct_static_capture(instants(), models, poses, height_m=height_m, facing=facing, fixes=fixes,
                                     detect=options.detect, match=options.match, label=options.label)
    info = {"source": "videos", "cameras": ids, "label_fixes": fixes_name if fixes is not None else None,
            **_reconstruction_info(res, ids)}
    return StaticCapture(np.asarray(times, dtype=np.float64), res.markers, True, "static videos", info)


def capture_from_markers(frames: Any, markers: Any, *, source: str, info: Mapping[str, Any] | None = None
                         ) -> StaticCapture:
    """A marker file's markers (its own frame) as a capture, frame numbers at :data:`FRAME_INTERVAL_S`."""
    f = np.asarray(frames)
    return StaticCapture(f.astype(np.float64) * FRAME_INTERVAL_S, np.asarray(markers, dtype=np.float64), False,
                         source, {"source": "markers", **(info or {})})


def _markers_stream(capture: StaticCapture) -> Stream:
    """The 21 markers per frame, ``<marker>_<x|y|z>`` in m (frame numbers at 25 /s when the instants are unusable)."""
    m, t = capture.markers, capture.t
    cols = {f"{n}_{a}": m[:, k, i] for k, n in enumerate(MARKERS) for i, a in enumerate("xyz")}
    tt = t if t.size and np.all(np.diff(t) > 0) else np.arange(m.shape[0], dtype=np.float64) * FRAME_INTERVAL_S
    return Stream.from_arrays(tt, cols, {c: "m" for c in cols}, frame="ship", source=capture.source,
                              meta={"clock": "static capture (its own clock, not the trial clock)"})


def static_com(capture: StaticCapture, *, ankle_z_m: float, subject_height_m: float, options: ComOptions
               ) -> StaticComResult:
    """The CoM of a static capture and its height above the sole.

    In the ship frame (z up) the deck under the subject is at the ankle
    point's height ``ankle_z_m``; a marker file in its own frame gives the
    CoM above the ankle markers, plus their height above the sole
    (:data:`ANKLE_MARKER_FRACTION` of ``subject_height_m``). Without a frame
    holding every marker there is no CoM: the heights are None and the
    missing markers are named.
    """
    check_positive("subject_height_m", subject_height_m)
    markers = capture.markers
    res = estimate_com(markers, fill_gaps=options.fill_gaps, method=options.method, max_gap=options.max_gap)
    missing = res.missing_markers()
    try:
        st = summarise_static_com(res, markers, up=(0.0, 0.0, 1.0))
    except ProcessingError as err:
        # no frame with every marker: report which are missing; the model keeps its default CoM height
        log.warning("static capture: no CoM (%s); %s", err, res.describe_missing())
        st = None
    height: float | None = None
    if st is not None and capture.in_ship_frame:
        height = float(st.com_m[2] - ankle_z_m)
    elif st is not None:
        height = st.height_m + ANKLE_MARKER_FRACTION * subject_height_m
    nan3 = [None, None, None]
    sigmas = _height_sigmas(res.body_com, markers, options.placement_sd_m) if st is not None else (None, None)
    # in the ship frame the height is above the surveyed deck, from a marker file above the ankle markers
    sigma_sole = sigmas[0] if capture.in_ship_frame else sigmas[1]
    doc = {"com_height_m": height, "com_height_sigma_m": sigma_sole if height is not None else None,
           "com_height_above_ankles_m": st.height_m if st else None,
           "com_height_above_ankles_sigma_m": sigmas[1],
           "placement_sd_m": options.placement_sd_m,
           "ankle_to_com_m": st.distance_m if st else None,
           "com_m": [float(v) for v in st.com_m] if st else nan3, "sd_m": [float(v) for v in st.sd_m] if st else nan3,
           "n_frames": res.n_frames, "n_valid_frames": st.n_frames if st else 0, "missing_markers": missing,
           "describe_missing": res.describe_missing(), **capture.info, "per_frame": res.to_dict()}
    summary = {"com_height_m": height, "com_height_sigma_m": doc["com_height_sigma_m"],
               "com_height_above_ankles_m": doc["com_height_above_ankles_m"],
               "n_frames": res.n_frames, "missing_markers": missing, "source": doc["source"]}
    if "label_fit_rms_m" in capture.info:
        summary["label_fit_rms_m"] = capture.info["label_fit_rms_m"]
    return StaticComResult(doc, _markers_stream(capture), summary)


def _height_sigmas(body_com: Array, markers: Array, placement_sd_m: float) -> tuple[float, float]:
    """Sigmas of the CoM height above the sole and above the ankle markers, m.

    The body CoM is a fixed linear combination of the markers (``c = mass_fractions @ segment_weights``):
    a marker ``placement_sd_m`` off its landmark in each direction, independently of the others, moves the
    height by ``placement_sd_m * sqrt(sum c_k^2)`` (above the ankles ``c`` less half of each ankle marker,
    which dominate it). The frames' scatter of the height over ``sqrt(n)`` is added for the measurement.
    Winter's segment parameters themselves are taken as the subject's: how far an individual's segments
    differ from his table is in neither term.
    """
    c = mass_fractions() @ segment_weights()
    c_ankles = c.copy()
    c_ankles[:2] -= 0.5
    ankle = 0.5 * (markers[:, 0, 2] + markers[:, 1, 2])
    out = []
    for coef, h in ((c, body_com[:, 2]), (c_ankles, body_com[:, 2] - ankle)):
        ok = np.isfinite(h)
        frames = float(np.std(h[ok]) / np.sqrt(ok.sum())) if ok.sum() > 1 else 0.0
        out.append(float(np.hypot(placement_sd_m * np.sqrt(np.sum(coef**2)), frames)))
    return out[0], out[1]
