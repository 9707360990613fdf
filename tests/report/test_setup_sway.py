"""The set-up, sway, MII-rule, provenance and bridged-input parts of the report against analytic cases."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from trialproc.report import motion, setup, sway
from trialproc.report._common import BRIDGED_WARN_SHARE, ReportInputs, bridged_check
from trialproc.report.html import Section, render_html
from trialproc.report.provenance import build_provenance_section, flatten_settings

REPO = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------- the plan of the deck


def test_fov_outline_of_a_camera_looking_forward_spans_its_half_angle():
    # camera at the origin looking along ship +x, image right = starboard (-y), image down = -z
    cam = {"position_m": [0.0, 0.0, 2.0], "R_ship_from_camera": [[0, 0, 1], [-1, 0, 0], [0, -1, 0]],
           "intrinsics": {"fx": 500.0, "fy": 500.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480}}
    hull = setup.fov_outline(cam, 5.0, (0, 1))
    assert hull is not None and np.allclose(hull[0], hull[-1])  # closed
    half = math.atan(320.0 / 500.0)
    # the widest corner ray, projected on the deck, makes the horizontal half angle with the axis
    ang = np.arctan2(hull[:, 1], hull[:, 0])[np.hypot(hull[:, 0], hull[:, 1]) > 1.0]
    assert np.isclose(ang.max(), half, atol=1e-9) and np.isclose(ang.min(), -half, atol=1e-9)
    # in the elevation (x-z) the vertical half angle, about the camera height
    side = setup.fov_outline(cam, 5.0, (0, 2))
    vert = np.arctan2(side[:, 1] - 2.0, side[:, 0])[side[:, 0] > 1.0]
    assert np.isclose(vert.max(), math.atan(240.0 / 500.0), atol=1e-9)
    assert setup.fov_outline({"position_m": [0, 0, 0]}, 5.0, (0, 1)) is None


def test_deck_plan_and_static_capture_draw_what_the_trial_places(full_report, full_inputs):
    sec = next(s for s in full_report.sections if s.title == "Set-up and subject")
    plan, static = (next(f for f in sec.figures if f.id == k) for k in ("fig-deck-plan", "fig-static"))
    for label in ("camera cam1", "camera cam3", "IMU ship", "subject's ankles", "measurement volume",
                  "reference LEDs", "x forward [m]", "y to port [m]", "z up [m]"):
        assert f">{label}<" in plan.svg, label
    assert "field of view" in plan.caption and "pinhole" in plan.caption
    assert ">markers (11, median)<" in static.svg and ">body CoM<" in static.svg
    rows = {r[0]: r for t in sec.tables for r in t.rows}
    assert rows["mass"][1:] == ["77.3", "kg"] and rows["inertia about the ankle, J_A"][2] == "kg m^2"
    assert "Matsuo" in sec.tables[0].caption


def test_marker_positions_are_the_medians_of_the_static_capture(full_inputs):
    pos = setup.marker_positions(full_inputs)
    s = full_inputs.streams["static_markers"]
    assert len(pos) == 11
    assert np.allclose(pos["c7"], [np.median(s.column(f"c7_{a}")) for a in "xyz"])


# ---------------------------------------------------------------- thesis 5.5.3: the phase of alpha


@pytest.mark.parametrize("lag_deg", [0.0, 180.0, 90.0, -60.0])
def test_cross_phase_recovers_a_known_phase_with_its_sigma(rng, lag_deg):
    dt, f0 = 0.01, 0.25
    t = np.arange(0.0, 120.0, dt)
    x = np.sin(2 * np.pi * f0 * t) + 0.3 * rng.standard_normal(len(t))
    y = 0.5 * np.sin(2 * np.pi * f0 * t + math.radians(lag_deg)) + 0.3 * rng.standard_normal(len(t))
    p = sway.cross_phase(x, y, dt=dt, segment_s=20.0)
    assert p is not None and abs(p.f_hz - f0) < 0.05
    err = (math.degrees(p.phase_rad) - lag_deg + 180.0) % 360.0 - 180.0
    assert abs(err) < max(3.0, 4 * math.degrees(p.sigma_rad)) and p.coherence > 0.8
    reading = sway.phase_reading(p)
    if abs(lag_deg) in (0.0, 180.0):
        assert reading == ("in phase" if lag_deg == 0.0 else "opposition")
    else:  # "leads by 90 deg", "lags by 59 deg": the estimate to two digits
        verb, deg = reading.split(" by ")
        assert verb == ("leads" if lag_deg > 0 else "lags") and abs(float(deg.removesuffix(" deg")) - abs(lag_deg)) < 3


def test_phase_sigma_grows_as_the_coherence_falls(rng):
    dt = 0.01
    t = np.arange(0.0, 60.0, dt)
    x = np.sin(2 * np.pi * 0.3 * t)
    quiet = sway.cross_phase(x + 0.05 * rng.standard_normal(len(t)), x, dt=dt, segment_s=10.0)
    noisy = sway.cross_phase(x + 3.0 * rng.standard_normal(len(t)), x, dt=dt, segment_s=10.0)
    assert quiet is not None and noisy is not None
    assert noisy.coherence < quiet.coherence and noisy.sigma_rad > 5 * quiet.sigma_rad
    # Bendat & Piersol eq. 9.52 with n_d = 60 s / 10 s
    g2 = noisy.coherence
    assert math.isclose(noisy.sigma_rad, math.sqrt(1 - g2) / math.sqrt(g2) / math.sqrt(2 * 6.0), rel_tol=1e-9)
    assert sway.cross_phase(x[:20], x[:20], dt=dt, segment_s=10.0) is None


def test_phase_table_reads_alpha_in_opposition_to_the_roll(make_inputs):
    inp = make_inputs(duration_s=60.0)
    comp, ship = inp.streams["alpha_compared"], inp.streams["ship_at_subject"]
    t = comp.t
    roll = np.interp(t, ship.t, ship.column("roll"))
    opposed = comp.replace(data=comp.data.assign(alpha_measured=-2.0 * roll, alpha_simulated=0.5 * roll))
    table = sway.phase_table(dataclasses.replace(inp, streams={**inp.streams, "alpha_compared": opposed}))
    rows = {r[0]: r for r in table.rows}
    assert rows["alpha measured against ship roll"][-1] == "opposition"
    assert abs(abs(float(rows["alpha measured against ship roll"][2])) - 180.0) < 1.0
    assert rows["alpha simulated against ship roll"][-1] == "in phase"
    assert "Bendat & Piersol" in table.caption and "dominant frequency" in table.caption


# ---------------------------------------------------------------- designed and identified gains, the fit verdict


def test_identified_gains_are_the_pole_placement_at_the_fitted_poles(full_inputs):
    from trialproc.posture import anthropometry
    from trialproc.posture.design import design_controller

    summ = {**full_inputs.summary, "posture": {**full_inputs.summary["posture"], "identification": {
        "parameters": [{"name": "wn", "value": 2.5, "sigma": 0.1}, {"name": "zeta", "value": 0.8, "sigma": 0.05}]}}}
    table = sway.gains_table(dataclasses.replace(full_inputs, summary=summ))
    rows = {r[0]: r for r in table.rows}
    want = design_controller(anthropometry(77.3, 1.754), wn=2.5, zeta=0.8)
    designed = design_controller(anthropometry(77.3, 1.754), wn=2.02, zeta=1.06)
    assert rows["K_P [N m/rad]"][1:] == [f"{designed.K_P:.4g}", f"{want.K_P:.4g}"]
    assert rows["K_I [N m/(rad s)]"][2] == f"{want.K_I:.4g}" and rows["zeta [-]"][1:] == ["1.06", "0.8"]
    # without a fit, the identified column is empty
    bare = {**full_inputs.summary, "posture": {k: v for k, v in full_inputs.summary["posture"].items()
                                               if k != "identification"}}
    rows = {r[0]: r for r in sway.gains_table(dataclasses.replace(full_inputs, summary=bare)).rows}
    assert rows["K_D [N m s/rad]"][2] == "n/a"


@pytest.mark.parametrize(("fit", "status"), [(78.3, "ok"), (50.0, "ok"), (49.9, "warn"), (0.0, "warn"),
                                             (-3.0, "fail"), (None, "info")])
def test_model_fit_verdict_states_its_thresholds(fit, status):
    got, text = sway.fit_verdict({"fit_percent": fit})
    assert got == status
    if fit is not None:
        assert "ok from 50 %" in text and "fail below 0 %" in text and "MATLAB" in text


def test_a_poor_fit_warns_the_sway_section_and_the_summary(full_inputs):
    from trialproc.report.build import assess_trial, build_summary_section

    posture = full_inputs.summary["posture"]
    poor = {**full_inputs.summary, "posture": {**posture, "agreement": {**posture["agreement"], "fit_percent": 20.0}}}
    inp = dataclasses.replace(full_inputs, summary=poor, streams={})
    assert motion.build_alpha_section(inp).status == "warn"
    row = next(c for c in assess_trial(inp) if c[0] == "simulated against measured sway")
    assert row[2] == "warn" and "ok from 50 %" in row[4]
    assert build_summary_section(inp).status in ("warn", "fail")


# ---------------------------------------------------------------- the observed-MII rule


def test_observed_rule_is_stated_with_the_settings_the_stage_runs():
    from trialproc.validation.mii_compare import detect_interruptions

    text = motion.observed_rule()
    assert "above 10 deg" in text and "more than 5 deg within 0.5 s" in text and "within 2 s" in text
    t = np.arange(0.0, 20.0, 0.01)
    # the rule as stated: |alpha| over 10 deg from 5 s to 6 s (the fall at 6 s is within 2 s: the same
    # interruption), then a ramp of 60 deg/s from 12 s to 6 deg, 5 deg reached at 12.083 s
    deg = np.zeros_like(t)
    deg[(t >= 5.0) & (t < 6.0)] = 11.0
    deg[t >= 12.0] = np.minimum(60.0 * (t[t >= 12.0] - 12.0), 6.0)
    assert np.allclose(detect_interruptions(t, np.radians(deg)), [5.0, 12.083], atol=0.011)


def test_mii_section_shows_the_rule_on_the_lean(full_report):
    sec = next(s for s in full_report.sections if s.title == "Motion Induced Interruptions")
    fig = next(f for f in sec.figures if f.id == "fig-mii-lean")
    assert ">+10 deg<" in fig.svg and ">5 deg<" in fig.svg and ">observed<" in fig.svg
    assert any("Observed interruptions: an interruption starts" in p for p in sec.paragraphs)


# ---------------------------------------------------------------- bridged input


@pytest.mark.parametrize(("share", "status"), [(0.0, "ok"), (BRIDGED_WARN_SHARE, "ok"), (0.05, "warn")])
def test_bridged_share_degrades_the_section(full_inputs, share, status):
    inp = dataclasses.replace(full_inputs, streams={},
                              summary={**full_inputs.summary,
                                       "deck_motion": {**full_inputs.summary["deck_motion"], "bridged_share": share}})
    got = bridged_check(inp, "deck_motion")
    assert got is not None and got[0] == status and "warn above 1 %" in got[1]
    sec = motion.build_ship_section(inp)
    assert any("rests on bridged or missing input" in p for p in sec.paragraphs)
    assert (sec.status == "warn") == (status == "warn" or any(r[-1] == "EXCEEDED" for r in sec.tables[-1].rows))
    assert bridged_check(dataclasses.replace(inp, summary={}), "deck_motion") is None


# ---------------------------------------------------------------- provenance


def test_provenance_is_folded_and_lists_hashes_versions_and_settings(full_report):
    sec = next(s for s in full_report.sections if s.title == "Provenance")
    assert sec.folded and sec.status == "info"
    doc = render_html(full_report)
    assert '<section id="provenance"><details><summary>' in doc and doc.count("<details open>") == \
        len(full_report.sections) - 1
    cells = [c for t in sec.tables for r in t.rows for c in r]
    assert "ab" * 32 in cells and "processing.band_hz" in cells and "[0.05, 2.0]" in cells
    assert build_provenance_section(ReportInputs("x", {})) is None


def test_flatten_settings_names_nested_keys_with_dots():
    assert flatten_settings({"a": {"b": 1, "c": {"d": [1, 2]}}, "e": "x"}) == [
        ("a.b", "1"), ("a.c.d", "[1, 2]"), ("e", '"x"')]


def test_page_provenance_hashes_the_trials_inputs():
    from trialproc.io.report_inputs import page_provenance
    from trialproc.manifest import load_manifest

    m = load_manifest(REPO / "sample_data" / "tiny-trial")
    prov = page_provenance(m, version="9.9")
    toml = (REPO / "sample_data" / "tiny-trial" / "trial.toml").read_bytes()
    assert prov["inputs"]["trial.toml"] == {"sha256": hashlib.sha256(toml).hexdigest(), "bytes": len(toml)}
    assert set(prov["inputs"]) >= {"imu/ship_mtig_00500A1B.txt", "video/cam1.avi", "static/cam2.avi"}
    assert prov["versions"]["trialproc"] == "9.9" and "numpy" in prov["versions"]
    assert prov["parameters"]["processing"]["band_hz"] == [0.083, 2.0] and prov["parameters"]["pipeline"]


def test_a_section_folded_or_open(full_report):
    doc = render_html(dataclasses.replace(full_report, sections=[Section("a"), Section("b", folded=True)]))
    assert '<section id="a"><details open>' in doc and '<section id="b"><details><summary>' in doc


def test_bridged_video_and_triangulation_degrade_their_sections(full_inputs):
    from trialproc.report import cameras, quality

    summ = {**full_inputs.summary, "video_leds": {**full_inputs.summary["video_leds"], "bridged_share": 0.05},
            "triangulate": {"bridged_share": 0.002}}
    inp = dataclasses.replace(full_inputs, summary=summ, streams={})
    dq = quality.build_quality_section(inp)
    assert dq.paragraphs == ["5 % of the video_leds stage's output rests on bridged or missing input (warn above "
                             "1 %)."]
    clean = {"cam1": {"fields": 100, "led_fields": 90, "dropped_frames": 0, "damage": {"good": 100, "kinds": {}}}}
    for share, status in ((0.0, "ok"), (0.05, "warn")):
        alone = ReportInputs("v", {"video_leds": {"cameras": clean, "bridged_share": share}})
        assert quality.build_quality_section(alone).status == status
    orient = cameras.build_orientation_section(inp)
    assert orient.status == "ok" and any("0.2 % of the triangulate stage's" in p for p in orient.paragraphs)
