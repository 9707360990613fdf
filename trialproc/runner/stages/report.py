"""Stage ``report``: ``out/report.html`` from the stages' summaries and the files in ``out/`` (no recomputation).

:func:`write_report` is also what ``trialproc report`` runs on a processed trial.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...manifest import Manifest
from ...progress import ProgressFn
from ..stage import Stage, StageContext, StageOutput

__all__ = ["report_stage", "write_report", "report_summary", "STAGES"]


def write_report(manifest: Manifest, summary: Mapping[str, Any], progress: ProgressFn | None = None) -> Path:
    """Build ``out/report.html`` from ``summary`` (one object per stage, and ``_run``) and the files in ``out/``
    (``progress`` as :func:`trialproc.report.build.build_report` calls it)."""
    from ... import __version__
    from ...io.atomic import write_text_atomic
    from ...io.report_inputs import read_report_inputs
    from ...report.build import render_report

    inputs = read_report_inputs(manifest, summary, version=__version__)
    return write_text_atomic(manifest.out_dir / "report.html", render_report(inputs, progress))


def _upstream_summary(ctx: StageContext) -> dict[str, Any]:
    """The summaries of the stages that ran before (the report is the one stage that reads them)."""
    summ: dict[str, Any] = {k: dict(v.summary) for k, v in ctx.upstream.items() if v.status != "skipped"}
    summ["_run"] = {"stages": {k: ({"status": "skipped", "reason": v.reason} if v.status == "skipped"
                                   else {"status": "done"}) for k, v in ctx.upstream.items()}}
    return summ


def report_summary(summaries: Mapping[str, Any]) -> dict[str, Any]:
    """What the page is built from: every stage's summary but the report's own, and ``_run.stages``.

    The same for the ``report`` stage (its upstream stages) and for ``trialproc report`` (``out/summary.json``),
    keys in sorted order as ``summary.json`` holds them, so both build the same page from the same outputs.
    """
    summ = {k: v for k, v in summaries.items() if k not in ("report", "_run")}
    stages = {k: v for k, v in ((summaries.get("_run") or {}).get("stages") or {}).items() if k != "report"}
    summ["_run"] = {"stages": stages}
    plain: dict[str, Any] = json.loads(json.dumps(summ, sort_keys=True, default=str))
    return plain


def report_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/report.html``."""
    path = write_report(ctx.manifest, report_summary(_upstream_summary(ctx)), ctx.progress)
    return StageOutput({"report": path}, {"path": "report.html", "bytes": path.stat().st_size})


STAGES = (Stage("report", report_stage, needs=("*",)),)
