"""The report in a real browser: Debian's headless Chromium over the DevTools protocol.

Checks what a user would see: no console errors, nothing fetched from
anywhere but the file itself, every figure laid out and drawn (pixels of its
own screenshot), and a full-page screenshot saved beside the test's files.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from trialproc.report.figures import Line, Panel, panels_svg
from trialproc.report.html import Figure, ReportData, Section, render_html

pytestmark = pytest.mark.needs_chromium

_FIGURE_BOXES = """JSON.stringify(Array.from(document.querySelectorAll('figure.plot')).map(f => {
  const s = f.querySelector('svg'); const r = s ? s.getBoundingClientRect() : null;
  return {id: f.id, svg: !!s, x: r ? r.x + scrollX : 0, y: r ? r.y + scrollY : 0, w: r ? r.width : 0,
          h: r ? r.height : 0, caption: (f.querySelector('figcaption') || {}).textContent || ''};
}))"""


def figure_ink(img: np.ndarray) -> dict[str, float]:
    """How much a rendered figure draws: share of non-white pixels and of coloured (non-grey) pixels."""
    rgb = img.astype(np.int32)
    chroma = rgb.max(axis=2) - rgb.min(axis=2)
    return {"ink": float((rgb < 235).any(axis=2).mean()), "colour_px": float((chroma > 60).sum())}


def _drawn(ink: dict[str, float]) -> bool:
    """A figure with data: some ink (a plan of the deck is mostly white) and over 150 coloured pixels."""
    return ink["ink"] > 0.02 and ink["colour_px"] > 150


def _figures(browser: Any) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = json.loads(browser.evaluate(_FIGURE_BOXES))
    return out


def _offsite(urls: list[str], page: Path) -> list[str]:
    """Requests other than the page itself and its inline ``data:`` images."""
    return [u for u in urls if u != page.resolve().as_uri() and not u.startswith("data:")]


def _clip(b: dict[str, Any]) -> dict[str, float]:
    return {"x": b["x"], "y": b["y"], "width": b["w"], "height": b["h"]}


def test_report_in_chromium_has_no_errors_and_every_figure_drawn(browser, full_report, tmp_path):
    page = tmp_path / "report.html"
    page.write_text(render_html(full_report), encoding="utf-8")
    browser.open(page)
    assert browser.problems() == []
    assert _offsite(browser.requests(), page) == []
    titles = browser.evaluate("Array.from(document.querySelectorAll('section h2')).map(h => h.firstChild.data)")
    assert titles == [s.title for s in full_report.sections]
    boxes = _figures(browser)
    assert [b["id"] for b in boxes] == [f.id for s in full_report.sections for f in s.figures]
    for k, b in enumerate(boxes, start=1):
        assert b["svg"] and b["w"] > 300 and b["h"] > 100, b
        assert b["caption"].startswith(f"Figure {k}.") and len(b["caption"]) > 40
        ink = figure_ink(browser.screenshot(_clip(b)))
        # axes, ticks and labels alone cover a few per cent (grey); the data add colour: even the sparsest
        # figure (13 sync events) draws over 100 coloured pixels beyond its legend
        assert _drawn(ink), (b["id"], ink)
    shot = browser.screenshot()
    import cv2

    assert cv2.imwrite(str(tmp_path / "report.png"), shot[:, :, ::-1])
    assert (tmp_path / "report.png").stat().st_size > 50_000
    assert shot.shape[1] == 1280 and shot.shape[0] > boxes[-1]["y"] + boxes[-1]["h"]


def test_the_checks_catch_errors_offsite_requests_and_blank_figures(browser, tmp_path):
    """The same checks on a page that is broken on purpose must fail: they are not vacuous."""
    t = np.linspace(0, 10, 200)
    drawn = panels_svg([Panel([Line(t, np.sin(t), "x")], "t [s]", "x [m]")])
    blank = '<svg xmlns="http://www.w3.org/2000/svg" width="720" height="200" viewBox="0 0 720 200"></svg>'
    # axes, ticks and a legend but no data: what a figure of an empty (all-NaN) stream would look like
    empty = panels_svg([Panel([Line(t, np.full_like(t, np.nan), "x")], "t [s]", "x [m]")])
    figs = [Figure(drawn, "drawn", "f-drawn"), Figure(blank, "blank", "f-blank"), Figure(empty, "empty", "f-empty")]
    doc = render_html(ReportData("broken", "on purpose", [Section("s", [], [], figs)]))
    doc = doc.replace("</body>", "<script>console.error('boom'); undefinedFunction();</script>"
                                 "<img src='missing-picture.png'></body>")
    page = tmp_path / "broken.html"
    page.write_text(doc, encoding="utf-8")
    browser.open(page)
    problems = browser.problems()
    assert any("boom" in p for p in problems) and any("undefinedFunction" in p for p in problems)
    assert any(u.endswith("missing-picture.png") for u in _offsite(browser.requests(), page))
    ink = {b["id"]: figure_ink(browser.screenshot(_clip(b))) for b in _figures(browser)}
    assert _drawn(ink["f-drawn"]) and not _drawn(ink["f-blank"]) and not _drawn(ink["f-empty"])
    assert ink["f-blank"]["ink"] < 0.001 and ink["f-blank"]["colour_px"] == 0.0
    assert ink["f-empty"]["ink"] > 0.01 and ink["f-empty"]["colour_px"] < 150


@pytest.mark.slow
@pytest.mark.video
def test_processed_synthetic_trial_report_in_chromium(browser, synthetic_trial, tmp_path):
    """End to end: a synthetic trial processed by ``trialproc process``, its report opened in Chromium."""
    import shutil

    from trialproc.cli import main

    trial = tmp_path / "trial"
    shutil.copytree(synthetic_trial, trial, ignore=shutil.ignore_patterns("out"))
    assert main(["process", str(trial)]) == 0
    page = trial / "out" / "report.html"
    assert page.stat().st_size < 3_000_000
    browser.open(page)
    assert browser.problems() == [] and _offsite(browser.requests(), page) == []
    boxes = _figures(browser)
    ids = {b["id"] for b in boxes}
    assert {"fig-imu-steps", "fig-led", "fig-ship-ts", "fig-ship-psd"} <= ids
    for b in boxes:
        ink = figure_ink(browser.screenshot(_clip(b)))
        assert _drawn(ink), (b["id"], ink)
    import cv2

    assert cv2.imwrite(str(tmp_path / "report.png"), browser.screenshot()[:, :, ::-1])


_VERDICTS = """JSON.stringify(Array.from(document.querySelectorAll('main > section')).map(s => ({
  id: s.id, title: s.querySelector('h2').firstChild.data, badge: s.querySelector('h2 .badge').textContent,
  open: s.querySelector(':scope > details').open, folded: s.id === 'provenance',
  links: Array.from(s.querySelectorAll(':scope > details > p a')).map(a => a.getAttribute('href'))})))"""


def _check_verdicts(browser: Any, page: Path) -> list[dict[str, Any]]:
    """The summary's badge, as the browser shows it, is the worst section's, and it links to the sections
    that set it; every section but the provenance starts open."""
    browser.open(page)
    assert browser.problems() == []
    secs: list[dict[str, Any]] = json.loads(browser.evaluate(_VERDICTS))
    order = ["info", "ok", "warn", "fail"]
    summary, others = secs[0], secs[1:]
    worst = max((s["badge"] for s in others), key=order.index)
    assert summary["title"] == "Trial summary" and summary["badge"] == worst
    assert summary["links"] == [f"#{s['id']}" for s in others if s["badge"] == worst]
    # every section starts open but the provenance, folded (it is looked up, not read)
    assert all(s["open"] != s["folded"] for s in secs)
    return secs


def test_summary_verdict_is_the_worst_sections_in_the_browser(browser, full_report, make_inputs, tmp_path):
    from trialproc.report.build import build_report

    page = tmp_path / "report.html"
    page.write_text(render_html(full_report), encoding="utf-8")
    assert _check_verdicts(browser, page)[0]["badge"] == "warn"
    failing = tmp_path / "moved.html"  # a camera knocked during the trial fails the orientation
    failing.write_text(render_html(build_report(make_inputs(moved=True))), encoding="utf-8")
    secs = _check_verdicts(browser, failing)
    assert secs[0]["badge"] == "fail" and secs[0]["links"] == ["#camera-orientation"]


def test_processed_trial_verdict_in_the_browser(browser, processed_imu_trial):
    # the sample trial's ship IMU processed by the real pipeline: the MII section (Graham's serious level) sets it
    secs = _check_verdicts(browser, processed_imu_trial / "out" / "report.html")
    mii = next(s for s in secs if s["title"] == "Motion Induced Interruptions")
    assert secs[0]["badge"] == mii["badge"]


def test_sections_fold_and_their_figures_with_them(browser, full_report, tmp_path):
    page = tmp_path / "report.html"
    page.write_text(render_html(full_report), encoding="utf-8")
    browser.open(page)
    shown = 'Array.from(document.querySelectorAll("#ship-motion figure")).map(f => f.checkVisibility())'
    height = 'document.querySelector("#ship-motion").getBoundingClientRect().height'
    open_height = browser.evaluate(height)
    assert browser.evaluate(shown) == [True, True] and open_height > 500
    browser.evaluate('document.querySelector("#ship-motion > details > summary").click()')
    assert browser.evaluate('document.querySelector("#ship-motion > details").open') is False
    assert browser.evaluate(shown) == [False, False] and browser.evaluate(height) < 80
    # the title and the badge stay in view while folded
    assert browser.evaluate('document.querySelector("#ship-motion h2").getBoundingClientRect().height') > 10


# ---------------------------------------------------------------- the done-when of the report (issue 18)

#: figures a trial with cameras, a static capture, the sway and the MII comparison must show, each with its
#: content: the deck plan, the sync timeline, the static capture, the CoM path, the observed-MII rule on the lean
FULL_TRIAL_FIGURES = ("fig-deck-plan", "fig-sync-timeline", "fig-static", "fig-com-path", "fig-alpha",
                      "fig-alpha-freq", "fig-mii", "fig-mii-lean", "fig-ship-ts", "fig-ship-psd")
#: tables (by their first column) such a trial must show: anthropometry, designed against identified gains,
#: the phase of alpha against roll and lateral acceleration, provenance (inputs, versions, settings)
FULL_TRIAL_TABLES = ("quantity", "parameter", "pair", "input file", "software", "setting")
_FIGURE_SVG = re.compile(r'<figure class="plot" id="([^"]+)">(<svg.*?</svg>)', re.S)
_TABLE_HEADS = """JSON.stringify(Array.from(document.querySelectorAll('table')).map(
  t => (t.querySelector('th') || {}).textContent || ''))"""


def _layout_helper() -> Any:
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("svg_layout", Path(__file__).with_name("svg_layout.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("svg_layout", module)
    spec.loader.exec_module(module)
    return module


def check_report_page(browser: Any, page: Path, shots: Path, figures: tuple[str, ...],
                      tables: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """Issue 18's done-when on one page in Chromium: the summary's verdict is the worst section's (and links to
    them), every listed figure is there and drawn, no text of any figure leaves it, crosses an axes frame or
    overprints another, the listed tables are there, no console error or off-page request; screenshots of the
    page and of each figure are saved in ``shots``."""
    import cv2

    secs = _check_verdicts(browser, page)
    assert browser.problems() == [] and _offsite(browser.requests(), page) == []
    boxes = {b["id"]: b for b in _figures(browser)}
    missing = [f for f in figures if f not in boxes]
    assert not missing, missing
    shots.mkdir(parents=True, exist_ok=True)
    for fid, b in boxes.items():
        img = browser.screenshot(_clip(b))
        assert cv2.imwrite(str(shots / f"{fid}.png"), img[:, :, ::-1])
        assert b["svg"] and b["w"] > 300 and b["h"] > 100 and _drawn(figure_ink(img)), (fid, figure_ink(img))
    layout = _layout_helper()
    svgs = dict(_FIGURE_SVG.findall(page.read_text(encoding="utf-8")))
    assert set(svgs) == set(boxes)
    faults = {fid: p for fid, svg in svgs.items() if (p := layout.layout_problems(svg))}
    assert faults == {}
    heads = json.loads(browser.evaluate(_TABLE_HEADS))
    assert [t for t in tables if t not in heads] == []
    assert cv2.imwrite(str(shots / "report.png"), browser.screenshot()[:, :, ::-1])
    return secs


def test_every_figure_of_the_full_report_in_chromium(browser, full_report, tmp_path):
    page = tmp_path / "report.html"
    page.write_text(render_html(full_report), encoding="utf-8")
    secs = check_report_page(browser, page, tmp_path / "shots", FULL_TRIAL_FIGURES, FULL_TRIAL_TABLES)
    assert secs[0]["badge"] == "warn" and (tmp_path / "shots" / "report.png").stat().st_size > 50_000


def test_a_processed_trial_with_a_failing_check_in_chromium(browser, imu_only_trial_writer, tmp_path):
    """The sample trial's ship log processed by the real pipeline for a subject standing with the feet close
    together (half stance over CoM height b/h 0.1 instead of 0.25): Graham's tipping estimators then count
    15 MII/min, the extreme level, and the MII check fails."""
    from trialproc.cli import main

    trial = tmp_path / "narrow-stance"
    pipe = imu_only_trial_writer(trial, stages=("ingest_imu", "deck_motion", "posture", "mii", "report"),
                                 extra="\n[mii]\nb_over_h = 0.1\nd_over_h = 0.1\n")
    assert main(["process", str(trial), "--pipeline", str(pipe), "--quiet"]) == 0
    secs = check_report_page(browser, trial / "out" / "report.html", tmp_path / "shots",
                             ("fig-ship-ts", "fig-ship-psd", "fig-mii"), ("quantity", "input file"))
    by_title = {s["title"]: s for s in secs}
    assert secs[0]["badge"] == "fail" == by_title["Motion Induced Interruptions"]["badge"]
    assert secs[0]["links"] == ["#motion-induced-interruptions"]
    summary = json.loads((trial / "out" / "summary.json").read_text())
    assert summary["mii"]["graham_risk"] == "extreme" and summary["mii"]["graham_per_minute"] >= 3.0


@pytest.fixture(scope="session")
def processed_sample_trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sample trial (sample_data/tiny-trial) processed end to end by ``trialproc process``, once."""
    import shutil

    from trialproc.cli import main

    trial = tmp_path_factory.mktemp("sample") / "tiny-trial"
    shutil.copytree(Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial", trial,
                    ignore=shutil.ignore_patterns("out"))
    assert main(["process", str(trial), "--quiet"]) == 0
    return trial


@pytest.mark.slow
@pytest.mark.video
def test_the_sample_trials_report_in_chromium(browser, processed_sample_trial, tmp_path):
    secs = check_report_page(browser, processed_sample_trial / "out" / "report.html", tmp_path / "shots",
                             FULL_TRIAL_FIGURES, FULL_TRIAL_TABLES)
    # the sample warns at least: LED fields missed (data quality), NORDFORSK's lateral acceleration for heavy
    # manual work exceeded (ship motion), and its MII section is graded on Graham's rate
    by_title = {s["title"]: s for s in secs}
    assert secs[0]["badge"] in ("warn", "fail") and by_title["Ship motion"]["badge"] in ("warn", "fail")
    assert by_title["Motion Induced Interruptions"]["badge"] in ("ok", "warn", "fail")


@pytest.mark.slow
@pytest.mark.video
def test_the_sample_trial_with_a_moved_camera_fails_in_chromium(browser, processed_sample_trial, tmp_path):
    """The processed sample trial with one failing check more: its orientation summary says cam2 moved (a
    knocked camera), and the page is rebuilt from those outputs by ``trialproc report``."""
    import shutil

    from trialproc.cli import main

    trial = tmp_path / "moved"
    shutil.copytree(processed_sample_trial, trial)
    path = trial / "out" / "summary.json"
    summ = json.loads(path.read_text())
    summ["orientation"]["stability"]["cam2"].update(moved=True, change_s=12.0)
    summ["orientation"]["any_camera_moved"] = True
    path.write_text(json.dumps(summ))
    assert main(["report", str(trial), "--allow-mixed"]) == 0
    secs = check_report_page(browser, trial / "out" / "report.html", tmp_path / "shots", FULL_TRIAL_FIGURES,
                             FULL_TRIAL_TABLES)
    assert secs[0]["badge"] == "fail" and "#camera-orientation" in secs[0]["links"]
