"""Output stages: the HTML report and the MCAP file, both from what ``out/`` holds."""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ... import __version__
from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

__all__ = ["write_report", "report_stage", "mcap_stage", "load_streams"]


def load_streams(out_dir: Path) -> dict[str, Any]:
    """Every ``out/streams/*.parquet`` by name."""
    from ...io.streams import read_stream

    return {p.stem: read_stream(p) for p in sorted((out_dir / "streams").glob("*.parquet"))}


def _json(path: Path) -> Any:
    return json.loads(path.read_text()) if path.exists() else None


def write_report(manifest: Manifest, summary: Mapping[str, Any]) -> Path:
    """Build ``out/report.html`` from ``summary`` and the files in ``out/`` (no recomputation)."""
    from ...io.atomic import write_text_atomic
    from ...report.build import ReportInputs, build_report
    from ...report.html import render_html

    out = manifest.out_dir
    inputs = ReportInputs(
        manifest.trial.id, summary, load_streams(out), json.loads(json.dumps(manifest.raw, default=str)),
        _json(out / "sync.json"), _json(out / "orientation.json"), __version__,
    )
    return write_text_atomic(out / "report.html", render_html(build_report(inputs)))


def _upstream_summary(ctx: StageContext) -> dict[str, Any]:
    summ = {k: dict(v.summary) for k, v in ctx.upstream.items() if v.status != "skipped"}
    summ["_run"] = {"stages": {k: ({"status": "skipped", "reason": v.reason} if v.status == "skipped"
                                   else {"status": "done"}) for k, v in ctx.upstream.items()}}
    return summ


def report_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/report.html``."""
    path = write_report(ctx.manifest, _upstream_summary(ctx))
    return StageOutput({"report": path}, {"path": "report.html", "bytes": path.stat().st_size})


def _t0_unix(m: Manifest) -> float:
    d = m.trial.date
    return dt.datetime(d.year, d.month, d.day, tzinfo=dt.UTC).timestamp()


def mcap_stage(ctx: StageContext) -> StageOutput:
    """Write ``out/trial.mcap`` with every stream, the cameras and the 3D trajectories."""
    from ...io.mcap_out import CameraEntry, Trajectory, write_trial_mcap

    out = ctx.out_dir
    streams = load_streams(out)
    cams = []
    orient = _json(out / "orientation.json") or {}
    for cid, c in orient.get("cameras", {}).items():
        intr = c.get("intrinsics")
        if intr:
            K = np.array([[intr["fx"], 0, intr["cx"]], [0, intr["fy"], intr["cy"]], [0, 0, 1.0]])
            dist = np.array([intr.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3")])
            cams.append(CameraEntry(cid, int(intr["width"]), int(intr["height"]), K, dist,
                                    np.array(c["R_ship_from_camera"]), np.array(c["position_m"])))
    trajs = []
    for name, s in streams.items():
        if name.startswith("points3d_") and {"x", "y", "z"} <= set(s.data.columns):
            trajs.append(Trajectory(name.removeprefix("points3d_"), s.t, s.data[["x", "y", "z"]].to_numpy()))
    summary = write_trial_mcap(out / "trial.mcap", streams=streams, t0_unix_s=_t0_unix(ctx.manifest), cameras=cams,
                               trajectories=trajs, metadata={"trial": ctx.manifest.trial.id})
    return StageOutput({"mcap": summary.path}, {"path": "trial.mcap", "messages": sum(summary.counts.values()),
                                                "channels": len(summary.counts)})


STAGES = (
    Stage("export_mcap", mcap_stage, needs=("*",)),
    Stage("report", report_stage, needs=("*",)),
)
