"""Where the text of a report figure lands: every ``<text>`` of an inline SVG as a box, in the SVG's own units.

The figures keep their text as ``<text>`` (``svg.fonttype: none``), so a
browser sets it in a font of its own; the boxes here are measured with
matplotlib's own text metrics for the font the SVG names (DejaVu Sans, which
matplotlib ships), so they are the extents matplotlib laid the figure out
with. Used by the tests to check that no label leaves its figure, crosses the
frame of an axes or overprints another label.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["TextBox", "text_boxes", "axes_frames", "view_box", "layout_problems"]

_TEXT = re.compile(r"<text\b([^>]*)>([^<]*)</text>")
_ATTR = re.compile(r'([\w:-]+)="([^"]*)"')
_ROTATE = re.compile(r"rotate\((-?[\d.e+-]+)\s+(-?[\d.e+-]+)\s+(-?[\d.e+-]+)\)")
_TRANSLATE = re.compile(r"translate\((-?[\d.e+-]+)[\s,]+(-?[\d.e+-]+)\)\s*(?:rotate\((-?[\d.e+-]+)\))?")
_NUM = r"\s*([\d.]+)\s+([\d.]+)\s*"
_FRAME = re.compile(r'<g id="axes_\d+">\s*<g id="patch_\d+">\s*<path d="M' + _NUM + "L" + _NUM + "L" + _NUM + "L" + _NUM
                    + r'z\s*"')


@dataclass(frozen=True)
class TextBox:
    """One text's box in SVG units (y down): its four corners (rotated with the text) and their bounds."""

    text: str
    x0: float
    y0: float
    x1: float
    y1: float
    corners: tuple[tuple[float, float], ...] = ()

    def overlaps(self, other: TextBox, margin: float = 0.0) -> bool:
        """True when the two (possibly rotated) boxes overlap by more than ``margin`` (separating axes)."""
        a, b = self.corners, other.corners
        for poly in (a, b):
            for (px, py), (qx, qy) in zip(poly, poly[1:] + poly[:1], strict=True):
                nx, ny = qy - py, px - qx
                norm = math.hypot(nx, ny)
                if norm == 0.0:
                    continue
                pa = [(x * nx + y * ny) / norm for x, y in a]
                pb = [(x * nx + y * ny) / norm for x, y in b]
                if min(max(pa), max(pb)) - max(min(pa), min(pb)) <= margin:
                    return False
        return True


def view_box(svg: str) -> tuple[float, float, float, float]:
    """``(x, y, width, height)`` of the SVG's ``viewBox``."""
    m = re.search(r'viewBox="([^"]+)"', svg)
    if m is None:
        raise ValueError("SVG without a viewBox")
    x, y, w, h = (float(v) for v in m.group(1).split())
    return x, y, w, h


def _extent(text: str, size: float) -> tuple[float, float, float]:
    """Width, height above the baseline and descent of ``text`` at ``size`` pt in DejaVu Sans."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    w, h, d = TextToPath().get_text_width_height_descent(text, FontProperties(family="DejaVu Sans", size=size),
                                                         ismath=False)
    return float(w), float(h - d), float(d)


def text_boxes(svg: str) -> list[TextBox]:
    """The box of every ``<text>`` element: anchor, font size and rotation from its attributes."""
    import html

    boxes = []
    for m in _TEXT.finditer(svg):
        attrs = dict(_ATTR.findall(m.group(1)))
        text = html.unescape(m.group(2))
        style = attrs.get("style", "")
        size_m = re.search(r"font-size:\s*([\d.]+)px", style) or re.search(r"font:\s*([\d.]+)px", style)
        size = float(size_m.group(1)) if size_m else 10.0
        anchor_m = re.search(r"text-anchor:\s*(\w+)", style)
        anchor = anchor_m.group(1) if anchor_m else "start"
        transform = attrs.get("transform", "")
        rot, moved = _ROTATE.search(transform), _TRANSLATE.search(transform)
        # the transform carries the anchor point at full precision (x, y attributes are rounded); rotated
        # tick labels come as translate(x y) rotate(a) about their own origin
        if moved:
            angle, x, y = float(moved.group(3) or 0.0), float(moved.group(1)), float(moved.group(2))
            x += float(attrs.get("x", 0))
            y += float(attrs.get("y", 0))
        elif rot:
            angle, x, y = float(rot.group(1)), float(rot.group(2)), float(rot.group(3))
        else:
            angle, x, y = 0.0, float(attrs.get("x", 0)), float(attrs.get("y", 0))
        w, up, down = _extent(text, size)
        left = {"start": 0.0, "middle": -w / 2, "end": -w}.get(anchor, 0.0)
        corners = [(x + left, y - up), (x + left + w, y - up), (x + left + w, y + down), (x + left, y + down)]
        a = math.radians(angle)  # SVG rotate(): clockwise on the page for a positive angle
        rotated = [(x + (px - x) * math.cos(a) - (py - y) * math.sin(a),
                    y + (px - x) * math.sin(a) + (py - y) * math.cos(a)) for px, py in corners]
        xs, ys = [p[0] for p in rotated], [p[1] for p in rotated]
        boxes.append(TextBox(text, min(xs), min(ys), max(xs), max(ys), tuple(rotated)))
    return boxes


def axes_frames(svg: str) -> list[tuple[float, float, float, float]]:
    """``(x0, y0, x1, y1)`` of every axes' background rectangle (matplotlib's first patch of ``axes_N``)."""
    frames = []
    for m in _FRAME.finditer(svg):
        v = [float(g) for g in m.groups()]
        xs, ys = v[0::2], v[1::2]
        frames.append((min(xs), min(ys), max(xs), max(ys)))
    return frames


def layout_problems(svg: str, *, tol: float = 0.5, clear: float = 1.0) -> list[str]:
    """What is wrong with the text layout of one figure, one line each (empty when nothing is).

    A text is wrong when its box leaves the viewBox, when it crosses or touches
    the frame of an axes (inside it but closer than ``clear`` to its edge, or
    partly inside and partly outside: the frame runs through it), or when it
    overlaps another text by more than ``tol``. Units are the SVG's (pt).
    """
    vx, vy, vw, vh = view_box(svg)
    boxes = [b for b in text_boxes(svg) if b.text.strip()]
    frames = axes_frames(svg)
    out = []
    for b in boxes:
        if b.x0 < vx - tol or b.y0 < vy - tol or b.x1 > vx + vw + tol or b.y1 > vy + vh + tol:
            out.append(f"{b.text!r} leaves the figure: {b}")
        for f in frames:
            inside = b.x0 >= f[0] + clear and b.y0 >= f[1] + clear and b.x1 <= f[2] - clear and b.y1 <= f[3] - clear
            apart = b.x1 <= f[0] + tol or b.x0 >= f[2] - tol or b.y1 <= f[1] + tol or b.y0 >= f[3] - tol
            if not inside and not apart:
                out.append(f"{b.text!r} crosses or touches the frame of the axes at {f}: {b}")
    for i, a in enumerate(boxes):
        out += [f"{a.text!r} overlaps {c.text!r}" for c in boxes[i + 1:] if a.overlaps(c, tol)]
    return out
