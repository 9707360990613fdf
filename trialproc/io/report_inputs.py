"""What the report shows, read from a trial's ``out/``: the streams, ``sync.json``, ``orientation.json``,
``static_com.json``, and the provenance of the page (its inputs' hashes, the versions it was made with).

The report itself (:mod:`trialproc.report`) opens no file; the ``report``
stage and ``trialproc report`` hand it a :class:`~trialproc.report._common.ReportInputs`
built here.
"""

from __future__ import annotations

import json
import platform
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..manifest import Manifest
from ..report._common import ReportInputs
from .digest import sha256_file
from .json_file import read_json
from .streams import read_streams

__all__ = ["read_report_inputs", "read_json_document", "page_provenance"]

#: manifest sections that are settings (the others describe the trial: its files, subject, ship)
_SETTINGS = ("processing", "model", "mii", "sync", "orientation", "static", "calibration_target")


def read_json_document(path: str | Path) -> Any:
    """A JSON file of ``out/`` as plain data, or None when it does not exist.

    Raises
    ------
    FormatError
        Not valid JSON (the line is named).
    """
    p = Path(path)
    return read_json(p, hint="rerun 'trialproc process'") if p.is_file() else None


def _versions(version: str) -> dict[str, str]:
    """trialproc, Python, the platform and every package trialproc requires, by name."""
    from importlib import metadata

    out = {"trialproc": version, "python": sys.version.split()[0], "platform": platform.platform(terse=True)}
    try:
        required = metadata.requires("trialproc") or []
    except metadata.PackageNotFoundError:
        required = []
    for req in required:
        if "extra ==" in req:
            continue
        name = re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0]
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def page_provenance(manifest: Manifest, *, version: str) -> dict[str, Any]:
    """What the page rests on: each input file's SHA-256 and size, the versions, the manifest's settings.

    Input files are named relative to the trial folder (absolute when outside it), as ``provenance.json`` names
    them; a missing input is listed with ``sha256`` None.
    """
    inputs: dict[str, Any] = {}
    for p in manifest.input_files():
        name = str(p.relative_to(manifest.root)) if p.is_relative_to(manifest.root) else str(p)
        if p.is_file():  # hashed once per process: the run's cache keys did it already
            inputs[name] = {"sha256": sha256_file(p), "bytes": p.stat().st_size}
        else:
            inputs[name] = {"sha256": None, "bytes": None}
    raw = json.loads(json.dumps(manifest.raw, default=str))
    params = {k: raw[k] for k in _SETTINGS if k in raw}
    params["pipeline"] = (raw.get("trial") or {}).get("pipeline", "onboard_trial")
    return {"inputs": inputs, "versions": _versions(version), "parameters": params}


def read_report_inputs(manifest: Manifest, summary: Mapping[str, Any], *, version: str) -> ReportInputs:
    """The report's inputs: ``summary`` (one object per stage) and what ``manifest.out_dir`` holds."""
    out = manifest.out_dir
    return ReportInputs(
        manifest.trial.id, summary, read_streams(out / "streams"), json.loads(json.dumps(manifest.raw, default=str)),
        read_json_document(out / "sync.json"), read_json_document(out / "orientation.json"), version,
        static_com=read_json_document(out / "static_com.json"), provenance=page_provenance(manifest, version=version),
    )
