"""Report section on provenance: the inputs the page rests on with their hashes, the versions, the parameters.

Folded when the page opens: it is there to be looked up, not read.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from ._common import ReportInputs
from .html import Section, Table

__all__ = ["build_provenance_section", "flatten_settings"]


def flatten_settings(settings: Mapping[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    """``(section.key, value as JSON)`` for every setting, nested tables flattened with dots, in the given order."""
    rows: list[tuple[str, str]] = []
    for k, v in settings.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            rows += flatten_settings(v, f"{name}.")
        else:
            rows.append((name, json.dumps(v, sort_keys=True, default=str)))
    return rows


def build_provenance_section(r: ReportInputs) -> Section | None:
    """Provenance: each input file (SHA-256, bytes), trialproc's and its packages' versions, the settings.

    Uses ``ReportInputs.provenance`` (:func:`trialproc.io.report_inputs.page_provenance`); ``None`` without it.
    """
    prov = r.provenance or {}
    if not prov:
        return None
    inputs = prov.get("inputs") or {}
    tables = [Table(["input file", "bytes", "SHA-256"],
                    [[k, str(v.get("bytes") if v.get("bytes") is not None else "missing"), str(v.get("sha256") or "")]
                     for k, v in inputs.items()],
                    "Every file the manifest names, relative to the trial folder, hashed when the page was built; "
                    "the same hashes as provenance.json holds for the run.")] if inputs else []
    versions = prov.get("versions") or {}
    if versions:
        tables.append(Table(["software", "version"], [[k, str(v)] for k, v in versions.items()],
                            "trialproc, Python, the platform and the packages trialproc requires."))
    params = flatten_settings(prov.get("parameters") or {})
    if params:
        tables.append(Table(["setting", "value"], [list(p) for p in params],
                            "The manifest's settings the stages ran with (trial.toml; a stage's own defaults are "
                            "in provenance.json under pipeline.params)."))
    return Section("Provenance", [f"Trial {r.trial_id}: what this page was built from."], tables, folded=True)
