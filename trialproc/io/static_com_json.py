"""``out/static_com.json``: the static capture's centre of mass (stage ``static_com``).

Schema: ``{"com_height_m" (above the sole, or null), "com_height_sigma_m", "com_height_above_ankles_m",
"com_height_above_ankles_sigma_m", "placement_sd_m",
"ankle_to_com_m", "com_m" [x, y, z], "sd_m" [x, y, z], "n_frames",
"n_valid_frames", "missing_markers", "describe_missing", "source", ...,
"per_frame": {...}}``; null where no frame had every marker.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import FormatError
from .atomic import write_json_atomic
from .json_file import read_json

__all__ = ["StaticCom", "write_static_com", "read_static_com"]


@dataclass(frozen=True)
class StaticCom:
    """What later stages use of the static capture."""

    com_height_m: float | None
    n_frames: int
    n_valid_frames: int
    source: str


def write_static_com(path: str | Path, doc: Mapping[str, Any]) -> Path:
    """Write the static capture's document atomically (``com_height_m``, ``n_frames`` required)."""
    for key in ("com_height_m", "n_frames"):
        if key not in doc:
            raise FormatError(path, None, f"missing {key!r}", "the static_com stage writes it")
    return write_json_atomic(path, dict(doc))


def read_static_com(path: str | Path) -> StaticCom:
    """Read ``static_com.json`` back (only the fields later stages use are checked)."""
    p = Path(path)
    doc = read_json(p)
    h = doc.get("com_height_m") if isinstance(doc, dict) else None
    if not isinstance(doc, dict) or not (h is None or (isinstance(h, int | float) and math.isfinite(h))):
        raise FormatError(p, None, f"com_height_m: expected a number or null, got {h!r}")
    return StaticCom(None if h is None else float(h), int(doc.get("n_frames", 0)), int(doc.get("n_valid_frames", 0)),
                     str(doc.get("source", "")))
