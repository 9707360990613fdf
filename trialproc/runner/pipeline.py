"""Pipeline definitions (``pipelines/*.toml``): a stage list and default parameters, as data."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ManifestError, MissingInputError
from ..resources import pipeline_dir

__all__ = ["Pipeline", "load_pipeline"]


@dataclass(frozen=True)
class Pipeline:
    """An ordered list of stage names with default parameters per stage."""

    name: str
    stages: tuple[str, ...]
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    description: str = ""
    path: Path | None = None


def load_pipeline(name_or_path: str | Path) -> Pipeline:
    """Load a shipped pipeline by name (:func:`trialproc.resources.pipeline_dir`), or a pipeline file by path."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = pipeline_dir() / f"{name_or_path}.toml"
    if not p.exists():
        known = sorted(x.stem for x in pipeline_dir().glob("*.toml"))
        raise MissingInputError(p, f"trial.pipeline (known pipelines: {', '.join(known)})")
    doc = tomllib.loads(p.read_text(encoding="utf-8"))
    head = doc.get("pipeline", {})
    stages = head.get("stages")
    if not isinstance(stages, list) or not all(isinstance(s, str) for s in stages) or not stages:
        raise ManifestError("pipeline.stages", "a non-empty list of stage names", stages, p)
    params = doc.get("params", {})
    if not isinstance(params, dict):
        raise ManifestError("params", "a table of stage tables", params, p)
    return Pipeline(str(head.get("name", p.stem)), tuple(stages), params, str(head.get("description", "")), p)
