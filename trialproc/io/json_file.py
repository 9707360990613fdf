"""Reading a JSON file of ``out/`` (or a synthetic trial's ``truth/``): one place for its errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import FormatError, MissingInputError

__all__ = ["read_json"]


def read_json(path: str | Path, *, hint: str = "") -> Any:
    """The plain data of a JSON file.

    Parameters
    ----------
    path : path-like
    hint : str
        What would fix a file that is not valid JSON (part of the error).

    Raises
    ------
    MissingInputError
        No such file.
    FormatError
        Not valid JSON (the line is named).
    """
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise FormatError(p, err.lineno, f"not valid JSON: {err.msg}", hint, unit="line") from err
