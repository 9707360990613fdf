"""Pipeline definitions (``pipelines/*.toml``): a stage list and default parameters, as data."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ManifestError, MissingInputError

__all__ = ["Pipeline", "load_pipeline", "PIPELINE_DIR"]

#: the repository's pipelines/ folder
PIPELINE_DIR = Path(__file__).resolve().parents[2] / "pipelines"


@dataclass(frozen=True)
class Pipeline:
    """An ordered list of stage names with default parameters per stage."""

    name: str
    stages: tuple[str, ...]
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    description: str = ""
    path: Path | None = None

    def stage_params(self, stage: str) -> dict[str, Any]:
        """Default parameters of one stage (a copy)."""
        return dict(self.params.get(stage, {}))


def load_pipeline(name_or_path: str | Path) -> Pipeline:
    """Load ``pipelines/<name>.toml`` (or a path to a pipeline file)."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = PIPELINE_DIR / f"{name_or_path}.toml"
    if not p.exists():
        known = sorted(x.stem for x in PIPELINE_DIR.glob("*.toml"))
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
