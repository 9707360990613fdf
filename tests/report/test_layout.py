"""No text of a report figure leaves its figure, crosses an axes frame or overprints another (label boxes
measured by :mod:`svg_layout` with matplotlib's own text metrics), and the labels that used to do so."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from trialproc.report import motion
from trialproc.report.figures import Line, Panel, panels_svg


def _load_helper() -> ModuleType:
    """``tests/report/svg_layout.py`` (the tests import in importlib mode: a sibling is not on the path)."""
    spec = importlib.util.spec_from_file_location("svg_layout", Path(__file__).with_name("svg_layout.py"))
    if spec is None or spec.loader is None:
        raise ImportError("tests/report/svg_layout.py not found")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("svg_layout", module)  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


_layout = _load_helper()
layout_problems, text_boxes = _layout.layout_problems, _layout.text_boxes


def _broken_svg() -> str:
    """A matplotlib SVG with the three faults on purpose: a label over the frame, one outside, two on top of
    each other."""
    import io

    import matplotlib
    from matplotlib.figure import Figure

    with matplotlib.rc_context({"svg.fonttype": "none"}):
        fig = Figure(figsize=(4, 2))
        ax = fig.add_axes((0.1, 0.1, 0.8, 0.8))
        ax.text(0.5, 1.0, "over the frame", transform=ax.transAxes, ha="center", va="center")
        ax.text(0.3, 0.5, "twice here", transform=ax.transAxes)
        ax.text(0.31, 0.5, "twice here too", transform=ax.transAxes)
        fig.text(0.99, 0.5, "off the edge", ha="left")
        buf = io.StringIO()
        fig.savefig(buf, format="svg")
    return buf.getvalue()


def test_layout_check_finds_each_fault():
    problems = layout_problems(_broken_svg())
    assert any(p.startswith("'over the frame' crosses or touches the frame") for p in problems)
    assert any(p.startswith("'off the edge' leaves the figure") for p in problems)
    assert "'twice here' overlaps 'twice here too'" in problems
    # and a clean panel has none
    t = np.linspace(0, 10, 200)
    assert layout_problems(panels_svg([Panel([Line(t, np.sin(t), "x")], "t [s]", "x [m]")])) == []


def test_text_boxes_follow_anchor_and_rotation():
    t = np.linspace(0, 10, 200)
    svg = panels_svg([Panel([Line(t, np.sin(t), "x")], "time of day [s]", "x [m]")])
    boxes = {b.text: b for b in text_boxes(svg)}
    xl, yl = boxes["time of day [s]"], boxes["x [m]"]
    assert xl.x1 - xl.x0 > 3 * (xl.y1 - xl.y0)  # horizontal
    assert yl.y1 - yl.y0 > 2 * (yl.x1 - yl.x0)  # the y label is turned by 90 degrees


def test_no_figure_of_the_full_report_has_a_layout_fault(full_report):
    for s in full_report.sections:
        for f in s.figures:
            assert layout_problems(f.svg) == [], f.id


@pytest.mark.parametrize("top_rate", [0.3, 2.0, 6.0, 20.0])
def test_mii_risk_labels_do_not_overprint_whatever_the_scale(top_rate):
    rates = np.array([0.0, 0.05, top_rate / 2, top_rate / 4, top_rate])
    fig = motion._mii_figure([f"estimator {k}" for k in range(len(rates))], rates)
    texts = [b.text for b in text_boxes(fig.svg)]
    assert layout_problems(fig.svg) == []
    shown = [t for t in texts if "/min)" in t]
    # every risk level up to the top of the axes is drawn and labelled with its rate
    assert shown[0] == "possible (0.1/min)" and len(shown) == sum(
        lim <= 1.2 * max(top_rate, 0.5) for lim in (0.1, 0.5, 1.5, 3.0, 5.0))


def test_reference_labels_keep_clear_of_the_frame_and_of_their_line():
    t = np.linspace(0, 24, 200)
    resid = Panel([Line(t, 5 * np.sin(t), "cam1", ".")], "trial time [s]", "event residual [ms]",
                  hlines=((20.0, "+1 field"), (-20.0, "-1 field")))
    lag = Panel([Line(t - 12, np.cos(t - 12), "xcorr")], "lag [s]", "correlation [-]", vlines=((0.08, "0.08 s"),))
    svg = panels_svg([resid, lag])
    assert layout_problems(svg) == []
    line_x = [float(m.group(1)) for m in re.finditer(r'<path d="M ([\d.]+) [\d.]+ L \1 [\d.]+"[^>]*#b03a2e', svg)]
    box = next(b for b in text_boxes(svg) if b.text == "0.08 s")
    assert len(line_x) == 1 and box.x0 > line_x[0] + 1.0  # beside its dashed line, not under it
