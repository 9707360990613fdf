"""What the report shows, read from a trial's ``out/``: the streams, ``sync.json``, ``orientation.json``.

The report itself (:mod:`trialproc.report`) opens no file; the ``report``
stage and ``trialproc report`` hand it a :class:`~trialproc.report._common.ReportInputs`
built here.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..manifest import Manifest
from ..report._common import ReportInputs
from .json_file import read_json
from .streams import read_streams

__all__ = ["read_report_inputs", "read_json_document"]


def read_json_document(path: str | Path) -> Any:
    """A JSON file of ``out/`` as plain data, or None when it does not exist.

    Raises
    ------
    FormatError
        Not valid JSON (the line is named).
    """
    p = Path(path)
    return read_json(p, hint="rerun 'trialproc process'") if p.is_file() else None


def read_report_inputs(manifest: Manifest, summary: Mapping[str, Any], *, version: str) -> ReportInputs:
    """The report's inputs: ``summary`` (one object per stage) and what ``manifest.out_dir`` holds."""
    out = manifest.out_dir
    return ReportInputs(
        manifest.trial.id, summary, read_streams(out / "streams"), json.loads(json.dumps(manifest.raw, default=str)),
        read_json_document(out / "sync.json"), read_json_document(out / "orientation.json"), version,
    )
