"""Section builders against hand-made inputs: what each section shows, and that it is left out without data."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.report import cameras, motion, quality
from trialproc.report._common import DEG, ReportInputs, format_value, grade, worst_status
from trialproc.report.build import SECTION_BUILDERS, assess_trial, build_report, build_summary_section
from trialproc.report.figures import Line, Panel, panels_svg
from trialproc.report.html import render_html

EXPECTED_FIGURES = {
    "fig-imu-steps", "fig-led", "fig-sync-timeline", "fig-residuals", "fig-alpha-gamma", "fig-imu-video-acc",
    "fig-imu-video-euler", "fig-ship-ts", "fig-ship-psd", "fig-alpha", "fig-alpha-xcorr", "fig-alpha-freq", "fig-mii",
    "fig-deck-plan", "fig-static", "fig-com-path", "fig-mii-lean",
}
EXPECTED_SECTIONS = ["Trial summary", "Set-up and subject", "Data quality", "Synchronisation", "Camera orientation",
                     "IMU against video", "Ship motion", "Measured against simulated sway",
                     "Motion Induced Interruptions", "Provenance"]


def _table(section, first_col: str):
    """The table of a section whose first column is ``first_col``, as {first cell: row}."""
    for t in section.tables:
        if t.columns[0] == first_col:
            return {r[0]: r for r in t.rows}
    raise AssertionError(f"no table starting with {first_col!r} in {section.title}")


def _section(report, title: str):
    return next(s for s in report.sections if s.title == title)


def _svg_texts(svg: str) -> list[str]:
    return re.findall(r"<text[^>]*>([^<]*)</text>", svg)


def test_full_report_has_every_section_and_every_figure_labelled(full_report):
    rep = full_report
    assert [s.title for s in rep.sections] == EXPECTED_SECTIONS
    figs = [f for s in rep.sections for f in s.figures]
    assert {f.id for f in figs} == EXPECTED_FIGURES and len(figs) == len(EXPECTED_FIGURES)
    for f in figs:
        texts = _svg_texts(f.svg)
        # every axis label carries a unit in brackets (the MII bars' x axis is categorical), and the caption
        # says what to look for
        assert sum("[" in t and "]" in t for t in texts) >= (1 if f.id == "fig-mii" else 2), (f.id, texts[:10])
        assert len(f.caption) > 40 and f.caption.count(".") >= 1
    doc = render_html(rep)
    assert doc.count("<figure") == len(EXPECTED_FIGURES)
    assert "<script" not in doc and "https://" not in doc and "@import" not in doc and "url(http" not in doc
    assert "http://" not in doc.replace("http://www.w3.org/", "")


def test_each_builder_leaves_its_section_out_without_data():
    empty = ReportInputs("t0", {})
    for b in SECTION_BUILDERS[1:]:
        assert b(empty) is None, b.__name__
    rep = build_report(empty)
    assert [s.title for s in rep.sections] == ["Trial summary"] and rep.sections[0].status == "info"


def test_building_the_report_reports_progress_per_section():
    calls: list[tuple[int, int, str]] = []
    build_report(ReportInputs("t0", {}), progress=lambda d, n, label: calls.append((d, n, label)))
    n = len(SECTION_BUILDERS)
    assert calls == [(i, n, "report sections") for i in range(1, n)] + [(n, n, "report sections")]


def test_imu_only_trial_has_quality_and_ship_but_no_camera_sections(full_inputs):
    keep = {"ingest_imu", "deck_motion", "_run"}
    streams = {k: v for k, v in full_inputs.streams.items() if k.startswith(("imu_", "ship_"))
               and k != "imu_video"}
    r = ReportInputs("imu-only", {k: v for k, v in full_inputs.summary.items() if k in keep}, streams,
                     full_inputs.manifest)
    titles = [s.title for s in build_report(r).sections]
    assert titles == ["Trial summary", "Data quality", "Ship motion"]


def test_alpha_section_shows_the_posture_stage_figures_and_draws_its_stream(full_inputs, full_report):
    sec = _section(full_report, "Measured against simulated sway")
    rows = _table(sec, "statistic")
    a = full_inputs.summary["posture"]["agreement"]
    # the stage's numbers, as it computed them (nothing recomputed here)
    assert rows["RMSE"][1] == format_value(a["rmse"] * DEG) and rows["samples"][1] == str(a["n"])
    assert rows["normalised fit"][1] == format_value(a["fit_percent"], 3)
    assert rows["lag (model behind)"][1] == format_value(a["lag_s"], 3)
    assert a["lag_s"] == pytest.approx(0.25, abs=0.01)  # the simulated sway lags by SIM_DELAY_S = 0.25 s
    assert "band-passed [0.05, 2.0] Hz (ideal)" in sec.paragraphs[0]
    assert "within +-2 s" in sec.tables[0].caption
    ident = _table(sec, "parameter")
    assert ident["wn"][2] == "0.11" and ident["delay_s"][4] == "NO" and ident["zeta"][3] == format_value(
        100 * 0.2 / 1.06, 3)
    assert {f.id for f in sec.figures} == {"fig-alpha", "fig-alpha-xcorr", "fig-alpha-freq"}
    assert "0.25 s" in sec.figures[1].svg  # the stage's lag is marked on the cross-correlation


def test_alpha_section_numbers_do_not_depend_on_the_streams(full_inputs):
    # the report draws the stream; a stream that would give other statistics changes no number on the page
    comp = full_inputs.streams["alpha_compared"]
    noisy = comp.with_columns({"alpha_measured": comp.column("alpha_measured") + 0.01}, {"alpha_measured": "rad"})
    r = dataclasses.replace(full_inputs, streams={**full_inputs.streams, "alpha_compared": noisy})
    a, b = motion.build_alpha_section(full_inputs), motion.build_alpha_section(r)
    assert _table(a, "statistic") == _table(b, "statistic")


def test_alpha_section_of_a_lean_compared_as_recorded_or_low_passed(full_inputs):
    posture = {**full_inputs.summary["posture"], "comparison": {"band_hz": None, "filter": "ideal", "max_lag_s": 2.0}}
    r = dataclasses.replace(full_inputs, summary={**full_inputs.summary, "posture": posture})
    sec = motion.build_alpha_section(r)
    assert "compared as recorded" in sec.paragraphs[0]
    low = {**posture, "comparison": {"band_hz": [0.0, 2.0], "filter": "butterworth", "filter_order": 2,
                                      "max_lag_s": 2.0}}
    sec = motion.build_alpha_section(dataclasses.replace(full_inputs, summary={**full_inputs.summary,
                                                                                "posture": low}))
    assert "low-passed 2.0 Hz (butterworth, order 2)" in sec.paragraphs[0]


def test_alpha_section_without_streams_shows_the_stage_figures(full_inputs):
    r = dataclasses.replace(full_inputs, streams={})
    sec = motion.build_alpha_section(r)
    rows = _table(sec, "statistic")
    a = full_inputs.summary["posture"]["agreement"]
    assert rows["lag (model behind)"][1] == format_value(a["lag_s"], 3)
    assert rows["RMSE"][1] == format_value(a["rmse"] * DEG) and not sec.figures


@pytest.mark.parametrize(("sigma_s", "verdict"), [(0.003, "ok"), (0.012, "warn"), (0.035, "fail")])
def test_sync_verdict_grades_the_offset_uncertainty_against_one_field(make_inputs, sigma_s, verdict):
    r = make_inputs(sync_sigma_s=sigma_s)
    sec = quality.build_sync_section(r)
    assert sec.status == verdict
    assert f"{format_value(1e3 * sigma_s, 3)} ms" in sec.paragraphs[0]
    events = _table(sec, "device")  # the clocks table comes first
    assert set(events) == {"ship", "person", "cam1", "cam2", "cam3"}
    assert [f.id for f in sec.figures] == ["fig-sync-timeline"]
    checks = {c[0]: c for c in assess_trial(r)}
    assert checks["clock offsets known to"][2] == verdict


def test_moved_camera_fails_orientation_and_is_marked_on_its_residuals(make_inputs):
    r = make_inputs(moved=True)
    sec = cameras.build_orientation_section(r)
    assert sec.status == "fail" and "CAMERA MOVED" in sec.paragraphs[1] and "cam2" in sec.paragraphs[1]
    stab = _table(sec, "camera")  # interior orientation table first
    assert stab["cam1"][1] == "1650"
    moved_rows = [t for t in sec.tables if t.columns[1] == "over the trial"][0].rows
    assert [r_[1] for r_ in moved_rows] == ["stable", "MOVED", "stable"]
    assert "moved" in _svg_texts(sec.figures[0].svg)
    assert build_summary_section(r).status == "fail"
    still = cameras.build_orientation_section(make_inputs(moved=False))
    assert still.status == "ok" and len(still.paragraphs) == 1


def test_quality_shows_the_stage_gaps_and_damage(full_inputs, full_report):
    sec = _section(full_report, "Data quality")
    imu = _table(sec, "IMU")
    assert list(imu) == ["ship", "person"]  # the manifest's order, whatever order the summary holds
    assert imu["person"][6] == "1" and imu["ship"][6] == "0" and imu["person"][7] == "0.31"
    assert imu["person"][-1] == "bad_checksum x2 (first at byte 4410); counter_gap x1 (first at byte 12040)"
    cams = _table(sec, "camera")
    assert cams["cam3"][5] == "1" and cams["cam1"][3] == "90"
    assert sec.status == "warn" and [f.id for f in sec.figures] == ["fig-imu-steps", "fig-led"]
    # the number of gaps is the ingest stage's, not counted again from the stream
    imus = {k: dict(v) for k, v in full_inputs.summary["ingest_imu"]["imus"].items()}
    imus["ship"]["gaps"] = 7
    r = dataclasses.replace(full_inputs, summary={**full_inputs.summary, "ingest_imu": {"imus": imus}})
    assert _table(quality.build_quality_section(r), "IMU")["ship"][6] == "7"


def test_imu_video_verdict_against_the_mtx_accuracy(full_inputs):
    for rms_deg, verdict in ((1.0, "ok"), (3.0, "warn"), (5.0, "fail")):
        summ = dict(full_inputs.summary)
        summ["angles"] = {"alpha_gamma_phi": {"rms_rad": rms_deg / DEG, "mean_rad": 0.0, "max_abs_rad": 0.1, "n": 9}}
        sec = cameras.build_imu_video_section(dataclasses.replace(full_inputs, summary=summ, streams={}))
        assert sec.status == verdict
        assert _table(sec, "alpha - (gamma + phi)")["rms"][1] == format_value(rms_deg)


def test_imu_video_figure_shows_alpha_against_gamma_plus_phi(full_report):
    sec = _section(full_report, "IMU against video")
    assert [f.id for f in sec.figures] == ["fig-alpha-gamma", "fig-com-path", "fig-imu-video-acc",
                                           "fig-imu-video-euler"]
    plate = _table(sec, "channel")
    assert set(plate) == {"acc_x", "acc_y", "acc_z", "roll", "pitch", "yaw"}
    assert plate["roll"][4] == "deg" and plate["acc_x"][4] == "m/s^2"


def test_criteria_rows_show_the_mii_stage_checks(full_inputs):
    rows = {(c[0], c[1]): c for c in motion.criteria_rows(full_inputs)}
    roll = full_inputs.streams["ship_at_subject"].column("roll")
    stanag = rows[("stanag4154", "roll (rms)")]
    assert stanag[2] == "4" and stanag[3] == format_value(np.std(roll) * DEG) and stanag[5] == "pass"
    assert rows[("nordforsk:heavy_manual", "roll (rms)")][2] == "4"
    crit = [{"standard": "stanag4154", "quantity": "roll", "measure": "rms", "value": 0.1, "limit": 0.0698,
             "unit": "rad", "passed": False}]
    r = dataclasses.replace(full_inputs, summary={**full_inputs.summary, "mii": {"criteria": crit}})
    assert motion.criteria_rows(r) == [["stanag4154", "roll (rms)", format_value(0.0698 * DEG),
                                        format_value(0.1 * DEG), "deg", "EXCEEDED"]]
    assert motion.build_ship_section(r).status == "warn"
    # no mii stage: no criteria, and none made up from the stream
    r = dataclasses.replace(full_inputs, summary={k: v for k, v in full_inputs.summary.items() if k != "mii"})
    assert motion.criteria_rows(r) == [] and motion.build_ship_section(r).status == "info"


def test_ship_section_tables_and_figures(full_report):
    sec = _section(full_report, "Ship motion")
    rms = _table(sec, "motion")
    assert rms["roll"][1] == format_value(0.038 * DEG) and rms["acc_z"][2] == "0.45"
    assert [f.id for f in sec.figures] == ["fig-ship-ts", "fig-ship-psd"]
    texts = _svg_texts(sec.figures[0].svg)
    assert "before band-pass" in texts and "after band-pass" in texts and "roll [deg]" in texts


def test_mii_section(full_report):
    sec = _section(full_report, "Motion Induced Interruptions")
    rows = _table(sec, "model")
    assert rows["boccadamo"][3] == "0.7" and rows["boccadamo"][4] == "probable"
    texts = _svg_texts(sec.figures[0].svg)
    # thresholds up to the data, each with its rate
    assert "probable (0.5/min)" in texts and "possible (0.1/min)" in texts and not any("serious" in t for t in texts)
    assert "Graham, any mode" in texts and "boccadamo rice" in texts
    assert any("Graham's rigid-body estimate: 0.4 MII/min" in p for p in sec.paragraphs)
    assert sec.status == "ok"  # 0.4/min is under STANAG 4154's 1/min
    # the caption names the models the stage ran, and no other
    assert sec.tables[0].caption.startswith("What the mii stage ran: graham (1 estimator), boccadamo (1 estimator), "
                                            "active (1 estimator);")
    only_graham = [{"model": "Graham", "estimator": f"tipping_{k}", "count": 0, "per_minute": 0.0,
                    "risk": "negligible"} for k in ("port", "starboard")]
    r = ReportInputs("t", {"mii": {"table": only_graham, "graham_per_minute": 0.0, "graham_risk": "negligible"}})
    cap = motion.build_mii_section(r).tables[0].caption
    assert cap.startswith("What the mii stage ran: Graham (2 estimators);") and "Boccadamo" not in cap


@pytest.mark.parametrize(("rate", "risk", "verdict"), [
    (0.4, "possible", "ok"), (1.0, "probable", "ok"), (1.2, "probable", "warn"), (2.5, "serious", "warn"),
    (3.0, "severe", "fail"), (5.0, "extreme", "fail")])
def test_mii_section_and_summary_carry_the_risk_level(full_inputs, rate, risk, verdict):
    mii = {**full_inputs.summary["mii"], "graham_per_minute": rate, "graham_risk": risk}
    r = dataclasses.replace(full_inputs, summary={**full_inputs.summary, "mii": mii}, streams={})
    sec = motion.build_mii_section(r)
    assert sec.status == verdict
    text = next(p for p in sec.paragraphs if p.startswith("Graham's rigid-body estimate"))
    assert f"{format_value(rate, 3)} MII/min, Graham (1990) risk level {risk} (thesis Table 2.7)" in text
    assert "ok up to 1/min (NATO STANAG 4154, thesis Table 1.4), fail from 3/min" in text
    check = {c[0]: c for c in assess_trial(r)}["MII rate (Graham)"]
    assert check[2] == verdict and check[3] == "Motion Induced Interruptions" and risk in check[1]


def test_mii_thresholds_are_the_criteria_modules():
    from trialproc.validation.criteria import PERSONNEL_LIMITS, RISK_LEVELS

    assert PERSONNEL_LIMITS["stanag4154"]["mii"]["limit"] == motion.MII_OK_PER_MIN
    assert next(lim for _, name, lim in RISK_LEVELS if name == "severe") == motion.MII_FAIL_PER_MIN


def test_mii_without_a_graham_rate_is_not_judged(full_inputs):
    mii = {k: v for k, v in full_inputs.summary["mii"].items() if k != "graham_per_minute"}
    r = dataclasses.replace(full_inputs, summary={**full_inputs.summary, "mii": mii}, streams={})
    assert motion.build_mii_section(r).status == "info"
    assert "MII rate (Graham)" not in {c[0] for c in assess_trial(r)}
    assert motion.mii_verdict({"graham_per_minute": float("nan")}) == ("info", "no MII rate from the mii stage")


def _linked(section) -> list[str]:
    from trialproc.report.html import Link

    return [x.section for p in section.paragraphs if not isinstance(p, str) for x in p if isinstance(x, Link)]


def test_summary_badge_is_the_worst_section_and_links_to_it(full_report):
    summary, others = full_report.sections[0], full_report.sections[1:]
    worst = worst_status(s.status for s in others)
    assert summary.status == worst == "warn"
    assert _linked(summary) == [s.title for s in others if s.status == worst]
    doc = render_html(full_report)
    assert "Verdict: warn, the worst of the sections&#x27; verdicts, set by " in doc
    assert '<a href="#data-quality">Data quality</a>' in doc and 'id="data-quality"' in doc
    # each check names its section with a link to it
    checks = [t for t in summary.tables if t.columns[0] == "check"][0]
    assert {c[-1].section for c in checks.rows} <= {s.title for s in others}
    # and states its thresholds with their source
    assert checks.columns[3] == "threshold (source)" and all("(" in c[3] for c in checks.rows)


def test_summary_warns_when_only_a_section_does(full_inputs):
    # clean IMUs: every at-a-glance check is ok, but a dropped video frame makes Data quality warn
    imus = {k: {**v, "gaps": 0, "damage": {"good": 10, "damaged": 0, "kinds": {}}}
            for k, v in full_inputs.summary["ingest_imu"]["imus"].items()}
    summ = {k: v for k, v in full_inputs.summary.items() if k not in ("mii",)}
    r = dataclasses.replace(full_inputs, summary={**summ, "ingest_imu": {"imus": imus}}, streams={})
    assert {c[2] for c in assess_trial(r)} <= {"ok", "info"}
    rep = build_report(r)
    assert _section(rep, "Data quality").status == "warn" and rep.sections[0].status == "warn"
    assert _linked(rep.sections[0]) == ["Data quality"]
    # built alone, the summary builds the other sections itself and says the same
    alone = build_summary_section(r)
    assert alone.status == "warn" and _linked(alone) == ["Data quality"]


def test_any_damaged_imu_unit_warns_and_more_than_5_percent_fails(full_inputs):
    def verdict(bad: int, good: int) -> str:
        imus = {"ship": {"damage": {"good": good, "damaged": bad}}}
        r = dataclasses.replace(full_inputs, summary={"ingest_imu": {"imus": imus}})
        return {c[0]: c for c in assess_trial(r)}["IMU data damaged"][2]

    assert [verdict(0, 100), verdict(1, 999), verdict(5, 95), verdict(6, 94)] == ["ok", "warn", "warn", "fail"]


def test_verdict_functions():
    assert grade(None, 1, 2) == "info" and grade(float("nan"), 1, 2) == "info"
    assert [grade(v, 1, 2) for v in (0.5, 1.0, 1.5, 2.5)] == ["ok", "ok", "warn", "fail"]
    assert worst_status([]) == "info" and worst_status(["ok", "warn", "info"]) == "warn"
    assert format_value(float("inf")) == "n/a" and format_value(None) == "n/a" and format_value(True) == "yes"
    assert format_value(np.float32(0.5)) == "0.5"


def test_running_median_ignores_spikes_and_follows_a_step():
    t = np.arange(0, 10, 0.02)
    y = np.where(t > 5, 4.0, 0.0)
    y[::37] += 50.0
    m = cameras.running_median(t, y, window_s=1.0)
    assert np.abs(m[t < 4.5]).max() == 0.0 and np.all(m[t > 5.6] == 4.0)


def test_panels_need_panels_and_positive_columns():
    with pytest.raises(ParameterError, match="panels: needs at least one panel"):
        panels_svg([])
    p = Panel([Line(np.arange(3.0), np.arange(3.0))], "t [s]", "x [m]")
    with pytest.raises(ParameterError, match="columns: must be finite and > 0"):
        panels_svg([p], columns=0)


def test_report_of_a_90_s_trial_stays_small(full_inputs, full_report):
    assert full_inputs.streams["ship_at_subject"].t[-1] >= 89.9
    doc = render_html(full_report)
    assert len(doc.encode()) < 3_000_000
    assert doc.count("<figure") == len(EXPECTED_FIGURES)


def test_svg_ids_are_repeatable_and_distinct_between_figures():
    t = np.linspace(0, 1, 50)
    a = panels_svg([Panel([Line(t, t)], "t [s]", "x [m]")])
    b = panels_svg([Panel([Line(t, t)], "t [s]", "x [m]")])
    c = panels_svg([Panel([Line(t, 2 * t)], "t [s]", "x [m]")])
    ids = set(re.findall(r'id="(p[0-9a-f]{6,})"', a))
    assert a == b and ids and not ids & set(re.findall(r'id="(p[0-9a-f]{6,})"', c))


def test_damage_of_several_readers_is_named_per_reader():
    from trialproc.types import Damage, DamageEntry

    both = {"video": Damage("cam1.avi", 900).to_dict(),
            "led": Damage("cam1", 880, {"no_led": DamageEntry(12, 249, "field")}).to_dict()}
    assert quality.describe_damage(both) == "led: no_led x12 (first at field 249)"
    assert quality.describe_damage({"video": Damage("a", 3).to_dict()}) == "none"
    assert quality.describe_damage(None) == "none"


def test_camera_streams_are_the_trial_cameras_only(full_inputs):
    from trialproc.report._common import camera_streams

    extra = dict(full_inputs.streams)
    extra["led_cam1_device"] = extra["led_cam1"]  # the LED track on the camera's own clock, not a camera
    r = dataclasses.replace(full_inputs, streams=extra)
    assert list(camera_streams(r, "led_")) == ["cam1", "cam2", "cam3"]
    bare = ReportInputs("x", {}, {"led_a": extra["led_cam1"], "led_b": extra["led_cam2"]})
    assert list(camera_streams(bare, "led_")) == ["a", "b"]


def test_interior_orientation_shows_sigmas_and_views(full_inputs):
    summ = dict(full_inputs.summary)
    intr = {c: dict(v) for c, v in summ["orientation"]["intrinsics"].items()}
    intr["cam1"]["sigmas"] = {"fx": 0.7, "cx": 0.81}
    summ["orientation"] = {**summ["orientation"], "intrinsics": intr,
                           "stability": {"cam1": {"moved": False, "shift_px": [3.0, 4.0], "vibrating": True}}}
    summ["interior"] = {"cameras": {"cam1": {"n_views": 12, "rejected_views": ["x#9"], "rms_px": 0.1}}}
    sec = cameras.build_orientation_section(dataclasses.replace(full_inputs, summary=summ, streams={}))
    rows = _table(sec, "camera")
    assert rows["cam1"][1] == "1650 \u00b1 0.7" and rows["cam1"][3] == "960 \u00b1 0.81" and rows["cam2"][1] == "1650"
    assert rows["cam1"][-2] == "12 (1 rejected)" and rows["cam2"][-2] == "n/a"
    stab = [t for t in sec.tables if t.columns[1] == "over the trial"][0].rows
    assert stab == [["cam1", "stable", "yes", "n/a", "5"]]


def test_identified_model_is_drawn_beside_the_designed_one(full_inputs):
    comp = full_inputs.streams["alpha_compared"]
    comp = comp.with_columns({"alpha_identified": comp.column("alpha_simulated")}, {"alpha_identified": "rad"})
    sec = motion.build_alpha_section(dataclasses.replace(full_inputs, streams={"alpha_compared": comp}))
    texts = _svg_texts(sec.figures[0].svg)
    assert "alpha, identified model" in texts and "alpha simulated" in texts and "ship roll" not in texts


def test_alpha_records_that_do_not_overlap_give_no_figure_but_no_crash(full_inputs):
    comp = full_inputs.streams["alpha_compared"]
    apart = comp.with_columns({"alpha_measured": np.full(len(comp), np.nan)}, {"alpha_measured": "rad"})
    summ = {k: v for k, v in full_inputs.summary.items() if k != "posture"}
    # no agreement from the stage (it could not compare) and none in the stream: no section
    bare = apart.replace(meta={})
    assert motion.build_alpha_section(dataclasses.replace(full_inputs, streams={"alpha_compared": bare},
                                                          summary=summ)) is None
    kept = motion.build_alpha_section(dataclasses.replace(full_inputs, streams={"alpha_compared": apart}))
    assert not kept.figures
    assert _table(kept, "statistic")["lag (model behind)"][1] == format_value(
        full_inputs.summary["posture"]["agreement"]["lag_s"], 3)  # the stage's own figures
    # the stream alone carries the stage's figures in its meta
    alone = motion.build_alpha_section(ReportInputs("t", {}, {"alpha_compared": comp}))
    assert _table(alone, "statistic")["RMSE"][1] == format_value(comp.meta["agreement"]["rmse"] * DEG)


def test_event_residuals_are_the_sync_stages():
    clocks = {"cam1": {"offset_s": -0.5, "rate": 1.0001}, "ship": {"offset_s": 0.0, "rate": 1.0}}
    events = [{"device": "cam1", "kind": "switch", "t_device": 10.0, "t_trial": 9.4995},
              {"device": "cam1", "kind": "led", "t_device": 2.0, "t_trial": 1.5, "residual_s": 0.004}]
    r = ReportInputs("t", {"sync": {"reference": "ship", "events": events}}, sync={"reference": "ship",
                                                                                   "clocks": clocks})
    sec = quality.build_sync_section(r)
    rows = [t for t in sec.tables if t.columns[0] == "device" and "event" in t.columns][0].rows
    # an event the stage gave no residual shows none: the report does not map it through the clocks itself
    assert [row[-1] for row in rows] == ["n/a", "4"] and [f.id for f in sec.figures] == ["fig-sync-timeline"]


def test_summary_lists_the_stages_by_name_whatever_the_run_order(full_inputs):
    summ = dict(full_inputs.summary)
    summ["_run"] = {"stages": {"sync": {"status": "done"}, "angles": {"status": "skipped", "reason": "no cameras"},
                               "ingest_imu": {"status": "done"}}}
    sec = build_summary_section(dataclasses.replace(full_inputs, summary=summ))
    stages = [t for t in sec.tables if t.columns[0] == "stage"][0].rows
    assert stages == [["angles", "skipped", "no cameras"], ["ingest_imu", "done", ""], ["sync", "done", ""]]


def test_damage_without_a_position_says_no_position():
    led = {"source": "cam2", "good": 917, "damaged": 10,
           "kinds": {"field_order_reversed": {"count": 1, "first_offset": None, "unit": "field"},
                     "no_led": {"count": 9, "first_offset": 71, "unit": "field"}}}
    text = quality.describe_damage({"led": led})
    assert text == "led: field_order_reversed x1; no_led x9 (first at field 71)" and "None" not in text


def test_sync_table_counts_each_devices_events_and_shows_held_rates():
    # as sync.json holds them: the events under the final clocks at the top level, each clock its own records
    events = ([{"device": "cam2", "kind": k, "t_device": 1.0 + i, "t_trial": 0.4 + i, "residual_s": 0.001}
               for i in range(6) for k in ("led_on", "led_off")]
              + [{"device": "cam1", "kind": "switch", "t_device": 3.0, "t_trial": 2.7, "residual_s": -0.002}] * 2)
    refine = [{"kind": "bundle_refinement", "offset_s": -0.003, "rate": 0.0, "t_ref_s": 12.8}]
    clocks = {"ship": {"offset_s": 0.0, "offset_sigma_s": 0.0, "rate": 1.0, "rate_sigma": 0.0, "events": []},
              "cam1": {"offset_s": -0.32, "offset_sigma_s": 0.002, "rate": 1.0, "rate_sigma": 0.0, "events": refine},
              "cam2": {"offset_s": -0.62, "offset_sigma_s": 0.0025, "rate": 1.00002, "rate_sigma": 3e-6,
                       "events": refine},
              "cam3": {"offset_s": -0.83, "offset_sigma_s": 0.003, "rate": 1.0, "rate_sigma": 57.735e-6,
                       "offset_rate_cov": 0.0, "held": ["rate"], "events": []}}
    r = ReportInputs("t", {"sync": {"max_offset_sigma_s": 0.0025}}, sync={"reference": "ship", "clocks": clocks,
                                                                           "events": events})
    rows = _table(quality.build_sync_section(r), "device")
    assert rows["cam2"][3:] == ["20", "3", "12", "1 bundle_refinement"]
    assert rows["cam1"][3:] == ["held", "held", "2", "1 bundle_refinement"]
    assert rows["ship"][3:] == ["held", "held", "0", "none"]
    assert rows["cam3"][3:5] == ["0 (held)", "57.7"]  # held at 1 within the clock tolerance, said with its sigma


def test_spectra_units_and_the_window_actually_used(full_inputs):
    assert motion.psd_unit("m/s^2") == "(m/s^2)^2/Hz" and motion.psd_unit("deg") == "deg^2/Hz"
    sec = motion.build_ship_section(full_inputs)  # 90 s at 100 Hz: 60 s windows
    psd = next(f for f in sec.figures if f.id == "fig-ship-psd")
    assert "PSD acc_y [(m/s^2)^2/Hz]" in _svg_texts(psd.svg) and "PSD roll [deg^2/Hz]" in _svg_texts(psd.svg)
    assert "Hann windows of 60 s, half overlapping" in psd.caption and "whole" not in psd.caption
    short = {k: s.replace(data=s.data.iloc[:2400]) if k.startswith("ship_") else s
             for k, s in full_inputs.streams.items()}
    psd = next(f for f in motion.build_ship_section(dataclasses.replace(full_inputs, streams=short)).figures
               if f.id == "fig-ship-psd")
    n = len(short["ship_at_subject"])
    assert f"one Hann window over the whole {format_value(n * 0.01, 3)} s record, shorter than 60 s" in psd.caption
    assert "windows of 60 s" not in psd.caption


def test_a_weak_datum_warns_in_the_orientation_section(make_inputs):
    r = make_inputs(moved=False)
    summ = dict(r.summary)
    weak = {"rotation_sigma_deg": 2.0, "weak_axis": [-0.64, -0.74, -0.22], "lever_m": 0.05, "warn_deg": 0.2}
    summ["orientation"] = {**summ["orientation"], "datum": weak}
    sec = cameras.build_orientation_section(dataclasses.replace(r, summary=summ))
    assert sec.status == "warn"
    assert sec.paragraphs[1].startswith("WEAK DATUM: the reference points fix the ship frame's rotation about its "
                                        "weakest axis (-0.64, -0.74, -0.22) to 2 deg")
    summ["orientation"] = {**summ["orientation"], "datum": {**weak, "rotation_sigma_deg": 0.05}}
    strong = cameras.build_orientation_section(dataclasses.replace(r, summary=summ))
    assert strong.status == "ok" and strong.paragraphs[1].startswith("The reference points fix")
