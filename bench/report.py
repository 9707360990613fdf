"""Benchmark: the validation report of a 90 s trial - build time and size against plain matplotlib SVG.

Run: ``python3 dev.py bench report`` (``--rounds N``)

Workload: the time-series figures of a 90 s trial at 100 Hz (ship motion before
and after the band-pass, five channels; measured and simulated alpha with the
ship roll; alpha against gamma + phi; LED intensity of three cameras at
50 fields/s). "trialproc" draws them with :func:`trialproc.report.figures.panels_svg`
(min/max decimation, text as ``<text>``, compact coordinates). The reference
draws the same panels with plain matplotlib (every sample, default SVG
settings: glyphs as paths), the way a report without those measures would.
The whole report (every section, inputs as the stages write them) is timed
too. Both run in this process, alternated.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from typing import Any

import _harness as h
import numpy as np

from trialproc.report.figures import Line, Panel, panels_svg

DURATION_S = 90.0
RATE_HZ = 100.0


def _panels(rng: np.random.Generator) -> list[list[Panel]]:
    t = np.arange(0.0, DURATION_S, 1.0 / RATE_HZ)
    tv = np.arange(0.0, DURATION_S, 0.02)
    ship = []
    for k, name in enumerate(("roll [deg]", "pitch [deg]", "acc_x [m/s^2]", "acc_y [m/s^2]", "acc_z [m/s^2]")):
        clean = np.sin(2 * np.pi * (0.2 + 0.03 * k) * t)
        ship.append(Panel([Line(t, clean + 0.2 * rng.standard_normal(len(t)), "before band-pass"),
                           Line(t, clean, "after band-pass")], "trial time [s]", name))
    alpha = 0.03 * np.sin(2 * np.pi * 0.3 * t)
    sway = [Panel([Line(t, alpha + 0.002 * rng.standard_normal(len(t)), "measured"),
                   Line(t, np.roll(alpha, 25), "simulated", "--"), Line(t, 0.05 * np.sin(0.4 * t), "roll")],
                  "trial time [s]", "angle [deg]")]
    leds = [Panel([Line(tv, 40 + 180 * (np.sin(0.3 * tv + c) > 0.9) + 5 * rng.standard_normal(len(tv)), "LED")],
                  "trial time [s]", "intensity [luma]") for c in range(3)]
    return [ship, sway, leds]


def _reference_svg(panels: Sequence[Panel], columns: int) -> str:
    """Plain matplotlib: every sample, default SVG settings."""
    from matplotlib.figure import Figure

    rows = math.ceil(len(panels) / columns)
    fig = Figure(figsize=(10.0, 2.6 * rows), layout="constrained")
    axes = fig.subplots(rows, columns, squeeze=False)
    for k, p in enumerate(panels):
        ax = axes[k // columns][k % columns]
        for ln in p.lines:
            ax.plot(ln.x, ln.y, ln.style, lw=1.0, label=ln.label)
        ax.set_xlabel(p.xlabel)
        ax.set_ylabel(p.ylabel)
        ax.legend()
    buf = io.StringIO()
    fig.savefig(buf, format="svg")
    return buf.getvalue()


def _full_report() -> Any:
    """Every section of a 90 s trial (hand-made inputs shaped like the stages' outputs)."""
    from trialproc.report.build import ReportInputs, build_report
    from trialproc.report.html import render_html
    from trialproc.types import Stream

    rng = np.random.default_rng(7)
    t = np.arange(0.0, DURATION_S, 1.0 / RATE_HZ)
    su = {"roll": "rad", "pitch": "rad", "acc_x": "m/s^2", "acc_y": "m/s^2", "acc_z": "m/s^2"}

    def ship(noise: float) -> Stream:
        cols = {c: 0.05 * np.sin(2 * np.pi * (0.2 + 0.02 * k) * t) + noise * rng.standard_normal(len(t))
                for k, c in enumerate(su)}
        return Stream.from_arrays(t, cols, su, frame="ship", source="bench")

    alpha = 0.03 * np.sin(2 * np.pi * 0.3 * t)
    streams = {"ship_at_subject": ship(0.0), "ship_at_subject_unfiltered": ship(0.1),
               "alpha_measured": Stream.from_arrays(t, {"alpha": alpha + 0.002 * rng.standard_normal(len(t))},
                                                    {"alpha": "rad"}, frame="ship", source="bench"),
               "simulation": Stream.from_arrays(t, {"alpha": np.roll(alpha, 25)}, {"alpha": "rad"}, frame="ship",
                                                source="bench")}
    summary = {"deck_motion": {"band_hz": [0.05, 2.0], "filter": "ideal"}}
    inputs = ReportInputs("bench", summary, streams, {"trial": {"id": "bench"}})
    return lambda: render_html(build_report(inputs))


def main() -> None:
    a = h.options(__doc__).parse_args()
    groups = _panels(np.random.default_rng(3))
    cols = (2, 1, 1)

    def ours() -> list[str]:
        return [panels_svg(g, columns=c) for g, c in zip(groups, cols, strict=True)]

    def reference() -> list[str]:
        return [_reference_svg(g, c) for g, c in zip(groups, cols, strict=True)]

    full = _full_report()
    rep = h.Report("report", f"report figures of a {DURATION_S:.0f} s trial at {RATE_HZ:.0f} Hz against plain "
                             "matplotlib")
    rep.add_runs(h.alternate([h.call("trialproc panels_svg", ours), h.call("plain matplotlib SVG", reference),
                              h.call("trialproc whole report", full)], rounds=a.rounds, warmup=a.warmup))
    size_ours = sum(len(s.encode()) for s in ours())
    size_ref = sum(len(s.encode()) for s in reference())
    size_full = len(str(full()).encode())
    rep.extra.update({"svg_kb": size_ours / 1e3, "reference_svg_kb": size_ref / 1e3, "report_kb": size_full / 1e3})
    rep.row(f"report figures, {DURATION_S:.0f} s trial at {RATE_HZ:.0f} Hz",
            f"{h.fmt_s(rep.stats('trialproc panels_svg'))}, SVG {size_ours / 1e3:.0f} kB; whole report "
            f"{h.fmt_s(rep.stats('trialproc whole report'))}, {size_full / 1e3:.0f} kB",
            f"plain matplotlib SVG of every sample {h.fmt_s(rep.stats('plain matplotlib SVG'))}, "
            f"{size_ref / 1e3:.0f} kB",
            h.fmt_ratio(rep.ratio("trialproc panels_svg", "plain matplotlib SVG"), unit="x matplotlib's time") +
            f"; SVG {size_ref / size_ours:.1f} x smaller", "python3 dev.py bench report")
    rep.finish()


if __name__ == "__main__":
    main()
