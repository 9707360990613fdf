"""Assemble :class:`ReportData` from a trial's outputs (already loaded; no file access here).

One builder per section, in page order (:data:`SECTION_BUILDERS`); a builder
returns ``None`` when the trial has nothing for it (an IMU-only trial has no
sync or orientation section), so one report serves every kind of trial. The
first section answers "is this trial sound?" at a glance: one verdict per
check, each with the figure it rests on.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from ..progress import ProgressFn
from ..progress import report as report_progress
from ._common import DEG, ReportInputs, format_value, grade, worst_status
from .cameras import MTX_DYNAMIC_ACCURACY_RAD, build_imu_video_section, build_orientation_section
from .html import Cell, Link, ReportData, Section, Table, render_html
from .motion import (
    MII_FAIL_PER_MIN,
    MII_OK_PER_MIN,
    build_alpha_section,
    build_mii_section,
    build_ship_section,
    mii_verdict,
)
from .provenance import build_provenance_section
from .quality import FIELD_S, build_quality_section, build_sync_section
from .setup import build_setup_section
from .sway import FIT_OK_PERCENT, fit_verdict

__all__ = ["ReportInputs", "build_report", "render_report", "build_summary_section", "assess_trial",
           "SECTION_BUILDERS"]


def _damage_check(r: ReportInputs) -> list[str] | None:
    imus = r.summary.get("ingest_imu", {}).get("imus") or {}
    if not imus:
        return None
    good = sum(int(i.get("damage", {}).get("good", 0) or 0) for i in imus.values())
    bad = sum(int(i.get("damage", {}).get("damaged", 0) or 0) for i in imus.values())
    share = bad / (good + bad) if good + bad else 0.0
    # any damage warns (it is recovered, but the log is not clean), more than 5 % fails (docs/report.md)
    return ["IMU data damaged", f"{bad} of {good + bad} units ({format_value(100 * share, 3)} %)", "ok" if bad == 0
            else grade(share, 0.0, 0.05), "Data quality",
            "ok if none, fail above 5 % (project: recovered, but a bad log)"]


def _sync_check(r: ReportInputs) -> list[str] | None:
    sig = (r.summary.get("sync") or {}).get("max_offset_sigma_s")
    clocks = (r.sync or {}).get("clocks") or {}
    if sig is None and clocks:
        sig = max(float(c.get("offset_sigma_s", float("nan"))) for c in clocks.values())
    if sig is None:
        return None
    return ["clock offsets known to", f"{format_value(1e3 * float(sig), 3)} ms (1 field = 20 ms)",
            grade(sig, 0.005, FIELD_S), "Synchronisation",
            "ok up to 5 ms, fail above 20 ms (project: one video field at 50 fields/s)"]


def _calibration_check(r: ReportInputs) -> list[str] | None:
    o = r.orientation or r.summary.get("orientation") or {}
    rms = o.get("reprojection_rms_px")
    if rms is None:
        return None
    return ["reprojection RMS", f"{format_value(rms, 3)} px, sigma0 {format_value(o.get('sigma0_px'), 3)}",
            grade(rms, 1.0, 2.0), "Camera orientation", "ok up to 1 px, fail above 2 px (project: sub-pixel LED "
            "centroids)"]


def _stability_check(r: ReportInputs) -> list[str] | None:
    so = r.summary.get("orientation") or {}
    stab = so.get("stability")
    if not stab and "any_camera_moved" not in so:
        return None
    moved = [k for k, v in (stab or {}).items() if v.get("moved")]
    bad = bool(moved) or bool(so.get("any_camera_moved"))
    return ["cameras stable", ("moved: " + ", ".join(moved)) if bad else f"all {len(stab or {})} stable",
            "fail" if bad else "ok", "Camera orientation",
            "fail if one moved (its poses after the change are not valid)"]


def _imu_video_check(r: ReportInputs) -> list[str] | None:
    iv = (r.summary.get("angles") or {}).get("alpha_gamma_phi") or {}
    if iv.get("rms_rad") is None:
        return None
    return ["IMU against video, alpha - (gamma + phi)", f"{format_value(DEG * iv['rms_rad'], 3)} deg RMS (MTx: 2)",
            grade(iv["rms_rad"], MTX_DYNAMIC_ACCURACY_RAD, 2 * MTX_DYNAMIC_ACCURACY_RAD), "IMU against video",
            "ok up to 2 deg RMS, fail above 4 deg (MTx dynamic accuracy, thesis Table 5.4)"]


def _model_check(r: ReportInputs) -> list[str] | None:
    a = (r.summary.get("posture") or {}).get("agreement") or {}
    if a.get("fit_percent") is None:
        return None
    return ["simulated against measured sway", f"fit {format_value(a['fit_percent'], 3)} %, r "
            f"{format_value(a.get('correlation'), 3)}, lag {format_value(a.get('lag_s'), 3)} s", fit_verdict(a)[0],
            "Measured against simulated sway", f"ok from {format_value(FIT_OK_PERCENT)} % (project), fail below 0 % "
            "(no better than the mean, MATLAB compare)"]


def _mii_check(r: ReportInputs) -> list[str] | None:
    mii = r.summary.get("mii") or {}
    if not mii.get("table") or mii.get("graham_per_minute") is None:
        return None
    status, _ = mii_verdict(mii)
    risk = str(mii.get("graham_risk") or "") or "not rated"
    return ["MII rate (Graham)", f"{format_value(float(mii['graham_per_minute']), 3)} MII/min, risk level {risk}",
            status, "Motion Induced Interruptions", f"ok up to {format_value(MII_OK_PER_MIN)}/min (NATO STANAG "
            f"4154, thesis Table 1.4), fail from {format_value(MII_FAIL_PER_MIN)}/min (Graham 1990 severe, thesis "
            "Table 2.7)"]


_CHECKS = (_damage_check, _sync_check, _calibration_check, _stability_check, _imu_video_check, _mii_check,
           _model_check)


def assess_trial(r: ReportInputs) -> list[list[str]]:
    """The at-a-glance checks: rows ``[check, value, verdict, section, threshold]`` for what the trial has.

    Verdicts: damaged IMU units (ok if none, warn up to 5 %), clock offset
    uncertainty (ok up to 5 ms, warn up to one field, 20 ms), reprojection RMS
    (ok up to 1 px, warn up to 2 px), camera stability (fail if one moved), IMU
    against video (ok up to the MTx dynamic accuracy, 2 deg RMS, thesis Table
    5.4, warn up to twice that), the MII rate (:func:`trialproc.report.motion.mii_verdict`:
    ok up to STANAG 4154's 1/min, fail from Graham's severe level, 3/min), the
    designed model's normalised fit (:func:`trialproc.report.sway.fit_verdict`: ok
    from 50 %, fail below 0 %). The fourth cell of a row is the title of the
    section that shows the check, the last its thresholds with their source.
    """
    return [row for check in _CHECKS if (row := check(r)) is not None]


def _verdict_paragraph(status: str, sections: Sequence[Section]) -> list[Cell]:
    """``Verdict: warn, the worst of the sections, set by <Data quality> and <Ship motion>.`` with links."""
    if status == "info":
        return ["Verdict: info, no section has anything to judge."]
    worst = [s for s in sections if s.status == status]
    parts: list[Cell] = [f"Verdict: {status}, the worst of the sections' verdicts, set by "]
    for k, s in enumerate(worst):
        if k:
            parts.append(" and " if k == len(worst) - 1 else ", ")
        parts.append(Link(s.title, s.title))
    parts.append(". Each section states its thresholds and their sources.")
    return parts


def build_summary_section(r: ReportInputs, sections: Sequence[Section] | None = None) -> Section:
    """Trial summary: the verdict, the at-a-glance checks, the trial, subject and ship, and which stages ran.

    Parameters
    ----------
    r : ReportInputs
        What ``out/`` holds.
    sections : sequence of Section, optional
        The other sections of the page, already built (:func:`build_report` passes
        them); built here from :data:`SECTION_BUILDERS` when not given.

    Returns
    -------
    Section
        Its badge is the worst verdict of every section and every check; its first
        paragraph names the sections that set it, each a link to it.
    """
    if sections is None:
        sections = [s for b in SECTION_BUILDERS[1:] if (s := b(r)) is not None]
    m = r.manifest
    subj, ship, trial = m.get("subject", {}), m.get("ship", {}), m.get("trial", {})
    checks = assess_trial(r)
    rows = [
        ["trial", r.trial_id],
        ["date", str(trial.get("date", ""))],
        ["ship", f"{ship.get('name', '')} ({format_value(ship.get('length_m'))} m)"],
        ["subject", f"{format_value(subj.get('mass_kg'))} kg, {format_value(subj.get('height_m'))} m, facing "
                    f"{subj.get('facing', 'port')}"],
        ["IMUs", ", ".join(str(i.get("id", "?")) for i in m.get("imu", [])) or "none"],
        ["cameras", ", ".join(str(c.get("id", "?")) for c in m.get("camera", [])) or "none"],
    ]
    stages: dict[str, Any] = r.summary.get("_run", {}).get("stages", {})
    # by name: the same page whether the stages' summaries come from the run or from summary.json
    st_rows = [[k, v.get("status", ""), v.get("reason", "") or ""] for k, v in sorted(stages.items())]
    titles = {s.title for s in sections}
    tables = []
    if checks:
        check_rows: list[list[Cell]] = [[*c[:3], c[4], Link(c[3], c[3]) if c[3] in titles else c[3]]
                                        for c in checks]
        tables.append(Table(["check", "value", "verdict", "threshold (source)", "details in"], check_rows,
                            "ok / warn / fail as the thresholds in each section say; a missing row is a check the "
                            "trial has no data for."))
    tables.append(Table(["item", "value"], rows))
    if st_rows:
        tables.append(Table(["stage", "status", "note"], st_rows, "what ran; a skipped stage leaves its section out"))
    # the worst of the sections (each grades its own checks) and of the checks (a check may rest on a summary
    # whose section the trial lacks)
    status = worst_status([*(s.status for s in sections), *(c[2] for c in checks)])
    paras: list[str | Sequence[Cell]] = [_verdict_paragraph(status, sections)]
    if trial.get("notes"):
        paras.append(str(trial["notes"]))
    return Section("Trial summary", paras, tables, status=status)


#: section builders in page order
SECTION_BUILDERS: tuple[Callable[[ReportInputs], Section | None], ...] = (
    build_summary_section, build_setup_section, build_quality_section, build_sync_section, build_orientation_section,
    build_imu_video_section, build_ship_section, build_alpha_section, build_mii_section, build_provenance_section,
)


def build_report(r: ReportInputs, progress: ProgressFn | None = None) -> ReportData:
    """The validation report of one trial.

    Parameters
    ----------
    r : ReportInputs
        What ``out/`` holds, already loaded.
    progress : callable, optional
        ``progress(done, total, "report sections")`` after each section is built.

    Returns
    -------
    ReportData
        The sections that have data, in :data:`SECTION_BUILDERS` order (the summary,
        first, is built last: its verdict is the worst of the others); render with
        :func:`trialproc.report.html.render_html`.
    """
    others: list[Section] = []
    n = len(SECTION_BUILDERS)
    for i, builder in enumerate(SECTION_BUILDERS[1:], start=1):
        if (sec := builder(r)) is not None:
            others.append(sec)
        report_progress(progress, i, n, "report sections")
    sections = [build_summary_section(r, others), *others]
    report_progress(progress, n, n, "report sections")
    return ReportData(f"trialproc validation report: {r.trial_id}", "sea-trial motion, synchronisation, "
                      "orientation and the postural model against the measured crew member", sections,
                      f"trialproc {r.version}")


def render_report(r: ReportInputs, progress: ProgressFn | None = None) -> str:
    """The self-contained HTML page of :func:`build_report` (:func:`trialproc.report.html.render_html`)."""
    return render_html(build_report(r, progress))
