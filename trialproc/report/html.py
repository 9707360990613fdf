"""The validation report as one self-contained HTML string (no network, plots inline as SVG).

:class:`ReportData` is a list of :class:`Section`; each holds paragraphs,
tables and figures (SVG text made by :mod:`trialproc.report.figures`) with a
one-line caption saying what to look for. Nothing here opens a file.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = ["Link", "Figure", "Table", "Section", "ReportData", "render_html", "anchor"]


@dataclass(frozen=True)
class Link:
    """A link to a section of the same page: ``text`` shown, ``section`` the title of the section it opens."""

    text: str
    section: str


#: a table cell or a paragraph fragment: plain text or a link to a section
Cell = str | Link


@dataclass(frozen=True)
class Figure:
    """An inline SVG figure and what to look for in it."""

    svg: str
    caption: str
    id: str = ""


@dataclass(frozen=True)
class Table:
    """A small table: header and rows of already formatted cells."""

    columns: Sequence[str]
    rows: Sequence[Sequence[Cell]]
    caption: str = ""


@dataclass(frozen=True)
class Section:
    """One part of the report."""

    title: str
    #: each paragraph is a text, or a sequence of texts and links shown one after the other
    paragraphs: Sequence[str | Sequence[Cell]] = ()
    tables: Sequence[Table] = ()
    figures: Sequence[Figure] = ()
    status: str = "info"  # "ok" | "warn" | "fail" | "info"
    #: folded when the page opens (a reference part such as the provenance), open otherwise
    folded: bool = False


@dataclass(frozen=True)
class ReportData:
    """Everything the report shows."""

    title: str
    subtitle: str
    sections: Sequence[Section] = field(default_factory=tuple)
    footer: str = ""


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0;color:#1d2733;background:#f5f7fa}
header{background:#0f3b5f;color:#fff;padding:18px 32px}header h1{margin:0;font-size:22px}
header p{margin:4px 0 0;opacity:.85}nav{padding:8px 32px;background:#e3e9f0;font-size:13px}
nav a{margin-right:14px;color:#0f3b5f;text-decoration:none}main{padding:8px 32px 40px;max-width:1200px}
section{background:#fff;border-radius:6px;margin:18px 0;padding:14px 22px;box-shadow:0 1px 2px rgba(0,0,0,.08)}
section h2{font-size:18px;margin:4px 0 10px;display:inline}section>details>summary{cursor:pointer;margin:4px 0 10px}
section>details:not([open])>summary{margin-bottom:0}
.badge{font-size:11px;padding:2px 8px;border-radius:9px;margin-left:8px;
vertical-align:middle;color:#fff}.ok{background:#2e7d32}.warn{background:#e08a00}.fail{background:#c62828}
.info{background:#607d8b}table{border-collapse:collapse;margin:8px 0 14px;font-size:13px}
th,td{border-bottom:1px solid #dde3ea;padding:4px 10px;text-align:right}th{background:#f0f3f7}
td:first-child,th:first-child{text-align:left}caption{caption-side:bottom;font-size:12px;color:#555;padding-top:4px;
text-align:left}figure{margin:10px 0 18px}figure svg{max-width:100%;height:auto;display:block}
figcaption{font-size:12.5px;color:#444;margin-top:2px}
.dot{display:inline-block;width:8px;height:8px;border-radius:4px;margin-left:4px}td .badge{margin-left:0}
footer{font-size:11px;color:#777;padding:0 32px 24px}
"""


_VERDICTS = ("ok", "warn", "fail")


def _link(link: Link) -> str:
    return f'<a href="#{anchor(link.section)}">{html.escape(link.text)}</a>'


def _paragraph(p: str | Sequence[Cell]) -> str:
    parts = [p] if isinstance(p, str) else p
    return "<p>" + "".join(_link(x) if isinstance(x, Link) else html.escape(x) for x in parts) + "</p>"


def _cell(c: object) -> str:
    if isinstance(c, Link):
        return f"<td>{_link(c)}</td>"
    text = html.escape(str(c))
    # a verdict cell gets the section badge's colour, so a table of checks reads at a glance
    return f'<td><span class="badge {text}">{text}</span></td>' if text in _VERDICTS else f"<td>{text}</td>"


def _table(t: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in t.columns)
    body = "".join("<tr>" + "".join(_cell(c) for c in r) + "</tr>" for r in t.rows)
    cap = f"<caption>{html.escape(t.caption)}</caption>" if t.caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def anchor(title: str) -> str:
    """The ``id`` of a section's element on the page, from its title (``Ship motion`` -> ``ship-motion``)."""
    return "".join(ch if ch.isalnum() else "-" for ch in title.lower()).strip("-")


def render_html(data: ReportData) -> str:
    """The whole report as one HTML document.

    Parameters
    ----------
    data : ReportData
        Sections in page order.

    Returns
    -------
    str
        One self-contained document: CSS inline, figures as inline SVG, no script
        and no reference to anything outside the file. Figures are numbered in page order.
        Each section folds under its title and badge (HTML ``<details>``, open at first unless ``folded``).
    """
    nav = "".join(f'<a href="#{anchor(s.title)}">{html.escape(s.title)}<span class="dot {s.status}"></span></a>'
                  for s in data.sections)
    parts = []
    n_fig = 0
    for s in data.sections:
        # each section folds (<details>, open to start with) under its title and verdict; no script needed
        opened = "" if s.folded else " open"
        body = [f'<details{opened}><summary><h2>{html.escape(s.title)}<span class="badge {s.status}">{s.status}'
                '</span></h2></summary>']
        body += [_paragraph(p) for p in s.paragraphs]
        body += [_table(t) for t in s.tables]
        for f in s.figures:
            fid = f' id="{html.escape(f.id)}"' if f.id else ""
            n_fig += 1
            body.append(f'<figure class="plot"{fid}>{f.svg}<figcaption><b>Figure {n_fig}.</b> '
                        f'{html.escape(f.caption)}</figcaption></figure>')
        parts.append(f'<section id="{anchor(s.title)}">' + "".join(body) + "</details></section>")
    return (
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{html.escape(data.title)}</title><style>{_CSS}</style></head><body>"
        f"<header><h1>{html.escape(data.title)}</h1><p>{html.escape(data.subtitle)}</p></header>"
        f"<nav>{nav}</nav><main>{''.join(parts)}</main>"
        f"<footer>{html.escape(data.footer)}</footer></body></html>\n"
    )
