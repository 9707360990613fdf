"""``<trial>/static/label_fixes.csv``: the user's corrections of the static capture's marker labels.

The format is :func:`trialproc.biomech.static_labels.parse_label_fixes`'
(``marker,point`` or ``x,y,z,marker`` rows after a header).
"""

from __future__ import annotations

from pathlib import Path

from ..biomech.static_labels import LabelFixes, parse_label_fixes
from ..errors import FormatError

__all__ = ["read_label_fixes"]


def read_label_fixes(path: str | Path) -> LabelFixes | None:
    """The label fixes of ``path``, or None when there is no such file.

    Raises
    ------
    FormatError
        Not UTF-8 text.
    ParameterError
        A bad header, marker or number (the message names the file and line).
    """
    p = Path(path)
    if not p.is_file():
        return None
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise FormatError(p, err.start, "not UTF-8 text", "save it as a UTF-8 CSV") from err
    return parse_label_fixes(text, source=p.name)
