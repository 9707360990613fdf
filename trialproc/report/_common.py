"""What every section builder shares: the inputs, number formatting, verdicts, stream look-ups.

Nothing here opens a file: :class:`ReportInputs` holds what the report stage
(or ``trialproc report``) loaded from ``out/``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..types import Stream

__all__ = [
    "DEG",
    "STATUS_ORDER",
    "ReportInputs",
    "format_value",
    "worst_status",
    "grade",
    "streams_with_prefix",
    "camera_ids",
    "camera_streams",
    "sample_step",
    "resample_onto",
    "ordered",
    "BRIDGED_WARN_SHARE",
    "bridged_check",
    "bridged_checks",
]

#: rad -> deg, for the page only (inside everything is SI)
DEG = 180.0 / math.pi
#: verdicts from best to worst; ``info`` means "nothing to judge"
STATUS_ORDER = ("info", "ok", "warn", "fail")


@dataclass(frozen=True)
class ReportInputs:
    """What the report may show, already loaded.

    Parameters
    ----------
    trial_id : str
        ``[trial].id`` of the manifest.
    summary : Mapping
        ``out/summary.json``: one object per stage plus ``_run``.
    streams : Mapping[str, Stream]
        ``out/streams/*.parquet`` by file stem (``ship_at_subject``, ``led_cam1``, ``simulation`` ...).
    manifest : Mapping
        The manifest as plain data (``trial``, ``subject``, ``ship``, ``imu``, ``camera`` ...).
    sync : Mapping, optional
        ``out/sync.json`` (DESIGN.md schema).
    orientation : Mapping, optional
        ``out/orientation.json`` (DESIGN.md schema).
    version : str
        trialproc version for the footer.
    static_com : Mapping, optional
        ``out/static_com.json`` (the static capture: markers, CoM).
    provenance : Mapping, optional
        What the page rests on: ``inputs`` (trial path -> ``sha256``, ``bytes``), ``versions`` (package ->
        version), ``parameters`` (the manifest's settings by section); made by
        :func:`trialproc.io.report_inputs.read_report_inputs`.
    """

    trial_id: str
    summary: Mapping[str, Any]
    streams: Mapping[str, Stream] = field(default_factory=dict)
    manifest: Mapping[str, Any] = field(default_factory=dict)
    sync: Mapping[str, Any] | None = None
    orientation: Mapping[str, Any] | None = None
    version: str = ""
    static_com: Mapping[str, Any] | None = None
    provenance: Mapping[str, Any] | None = None


def format_value(v: Any, nd: int = 4) -> str:
    """A cell: floats with ``nd`` significant digits, non-finite or missing as ``n/a``."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        f = float(v)
        return f"{f:.{nd}g}" if math.isfinite(f) else "n/a"
    return str(v)


def worst_status(statuses: Iterable[str]) -> str:
    """The worst of some verdicts (``info`` if none)."""
    worst = "info"
    for s in statuses:
        if STATUS_ORDER.index(s) > STATUS_ORDER.index(worst):
            worst = s
    return worst


def grade(value: float | None, ok_below: float, warn_below: float) -> str:
    """``ok`` if ``value <= ok_below``, ``warn`` up to ``warn_below``, else ``fail``; ``info`` if unknown."""
    if value is None or not math.isfinite(float(value)):
        return "info"
    v = float(value)
    return "ok" if v <= ok_below else ("warn" if v <= warn_below else "fail")


def streams_with_prefix(streams: Mapping[str, Stream], prefix: str) -> dict[str, Stream]:
    """``{suffix: stream}`` for every stream named ``<prefix><suffix>`` (``led_`` -> ``{"cam1": ...}``)."""
    return {k[len(prefix):]: s for k, s in sorted(streams.items()) if k.startswith(prefix) and len(k) > len(prefix)}


def ordered(items: Mapping[str, Any], first: Iterable[str]) -> list[tuple[str, Any]]:
    """``items`` with the keys of ``first`` first, in that order (the manifest's), then the others as given.

    A page lists the trial's IMUs and cameras in the order ``trial.toml`` names
    them, whatever order a summary was stored in.
    """
    keys = [k for k in dict.fromkeys(first) if k in items]
    return [(k, items[k]) for k in keys] + [(k, v) for k, v in items.items() if k not in keys]


def camera_ids(r: ReportInputs) -> list[str]:
    """Camera ids the trial knows: the manifest's ``[[camera]]``, then the video and orientation summaries."""
    ids = [str(c.get("id")) for c in r.manifest.get("camera", []) if c.get("id")]
    for extra in ((r.summary.get("video_leds") or {}).get("cameras") or {},
                  (r.orientation or {}).get("cameras") or {}):
        ids += [k for k in extra if k not in ids]
    return ids


def camera_streams(r: ReportInputs, prefix: str) -> dict[str, Stream]:
    """``{camera: stream}`` for the streams ``<prefix><camera>`` of the trial's cameras.

    Only known camera ids count (``led_cam1_device`` is not a camera ``cam1_device``);
    with no camera known, every ``<prefix>*`` stream counts.
    """
    ids = camera_ids(r)
    if not ids:
        return streams_with_prefix(r.streams, prefix)
    return {c: r.streams[f"{prefix}{c}"] for c in ids if f"{prefix}{c}" in r.streams}


def sample_step(t: NDArray[np.float64]) -> float:
    """Median time step of a record, s (NaN for fewer than two samples)."""
    return float(np.median(np.diff(t))) if len(t) > 1 else float("nan")


def resample_onto(t: NDArray[np.float64], s: Stream, column: str) -> NDArray[np.float64]:
    """``s[column]`` at the instants ``t`` (linear inside the stream's span, NaN outside and across NaN)."""
    y = s.column(column)
    ok = np.isfinite(y)
    if ok.sum() < 2:
        return np.full(len(t), np.nan)
    return np.asarray(np.interp(t, s.t[ok], y[ok], left=np.nan, right=np.nan), dtype=np.float64)


#: share of a stage's output resting on bridged or missing input above which its section warns (1 %: a
#: project threshold; a gap of a few samples bridged linearly changes a sway record of minutes by less)
BRIDGED_WARN_SHARE = 0.01


def bridged_check(r: ReportInputs, stage: str) -> tuple[str, str] | None:
    """The verdict on ``summary[stage]["bridged_share"]`` and the sentence that states it, or None if not given.

    ``ok`` up to :data:`BRIDGED_WARN_SHARE`, ``warn`` above it.
    """
    share = (r.summary.get(stage) or {}).get("bridged_share")
    if share is None or not math.isfinite(float(share)):
        return None
    status = "warn" if float(share) > BRIDGED_WARN_SHARE else "ok"
    return status, (f"{format_value(100 * float(share), 3)} % of the {stage} stage's output rests on bridged or "
                    f"missing input (warn above {format_value(100 * BRIDGED_WARN_SHARE)} %).")


def bridged_checks(r: ReportInputs, stages: Iterable[str]) -> tuple[list[str], list[str]]:
    """:func:`bridged_check` of each stage that states a ``bridged_share``: (verdicts, sentences)."""
    found = [c for st in stages if (c := bridged_check(r, st)) is not None]
    return [c[0] for c in found], [c[1] for c in found]
