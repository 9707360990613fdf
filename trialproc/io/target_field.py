"""Target-field CSV files: ``id,x,y,z`` in metres, optionally ``diameter_m``, one target per line.

```
id,x,y,z,diameter_m
T000,0.0,0.0,-0.031,0.04
T001,0.1,0.0,-0.118,0.02
```

The header names the columns (in any order; more columns are refused so a
typo is not ignored). Lines that are empty or start with ``#`` are skipped.
Without ``diameter_m`` every target has the same size and the field has no
reference targets (:mod:`trialproc.photogrammetry.target_field`).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import FormatError, MissingInputError, ParameterError
from ..photogrammetry.target_field import TargetField
from .atomic import write_text_atomic

__all__ = ["read_target_field", "write_target_field", "TARGET_FIELD_COLUMNS"]

#: required columns, then the optional one
TARGET_FIELD_COLUMNS = ("id", "x", "y", "z", "diameter_m")
_HINT = "give one target per line as id,x,y,z[,diameter_m] (metres) under a header naming the columns"


def read_target_field(path: str | Path, *, key: str = "") -> TargetField:
    """Read a target field.

    Parameters
    ----------
    path : path-like
    key : str
        The manifest key or option that named the file (for messages).

    Returns
    -------
    TargetField

    Raises
    ------
    MissingInputError
        No such file.
    FormatError
        A bad header, a short line, a value that is no number, a duplicate id, too few targets (with the line).
    """
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p, key)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise FormatError(p, None, "is not UTF-8 text", "save it as a UTF-8 CSV file") from err
    rows = [(i, r) for i, r in enumerate(csv.reader(io.StringIO(text)), start=1)
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise FormatError(p, None, "holds no targets", _HINT)
    line0, header = rows[0]
    cols = [c.strip().lower() for c in header]
    missing = [c for c in TARGET_FIELD_COLUMNS[:4] if c not in cols]
    extra = [c for c in cols if c not in TARGET_FIELD_COLUMNS]
    if missing or extra or len(set(cols)) != len(cols):
        what = f"header {','.join(cols)!r}: " + (f"missing column(s) {', '.join(missing)}" if missing else
                                                  f"unknown or repeated column(s) {', '.join(extra) or 'repeated'}")
        raise FormatError(p, line0, what, _HINT, unit="line")
    ids: list[str] = []
    values: list[list[float]] = []
    seen: dict[str, int] = {}
    for line, r in rows[1:]:
        if len(r) != len(cols):
            raise FormatError(p, line, f"has {len(r)} field(s), the header {len(cols)}", _HINT, unit="line")
        rec = dict(zip(cols, (c.strip() for c in r), strict=True))
        if rec["id"] in seen:
            raise FormatError(p, line, f"target id {rec['id']!r} was given before (line {seen[rec['id']]})",
                              "give every target its own id", unit="line")
        seen[rec["id"]] = line
        try:
            nums = [float(rec[c]) for c in ("x", "y", "z")] + [float(rec.get("diameter_m", "1"))]
        except ValueError as err:
            raise FormatError(p, line, f"a value is not a number ({err})", "write numbers with a decimal point",
                              unit="line") from err
        if not all(np.isfinite(nums)) or nums[3] <= 0:
            raise FormatError(p, line, "coordinates must be finite and the diameter positive", _HINT, unit="line")
        ids.append(rec["id"])
        values.append(nums)
    if len(ids) < 6:
        raise FormatError(p, None, f"has {len(ids)} target(s); a target field needs at least 6", _HINT)
    arr = np.array(values, dtype=np.float64)
    try:
        return TargetField(tuple(ids), arr[:, :3], arr[:, 3], source=p.name)
    except ParameterError as err:
        raise FormatError(p, None, str(err), _HINT) from err


def write_target_field(path: str | Path, ids: Sequence[str], points_m: np.ndarray,
                       diameters_m: np.ndarray | None = None) -> Path:
    """Write a target field CSV (atomically); ``diameters_m`` None leaves the column out."""
    cols = list(TARGET_FIELD_COLUMNS if diameters_m is not None else TARGET_FIELD_COLUMNS[:4])
    lines = [",".join(cols)]
    for k, (i, X) in enumerate(zip(ids, np.asarray(points_m, dtype=np.float64), strict=True)):
        vals = [repr(float(x)) for x in X] + ([repr(float(diameters_m[k]))] if diameters_m is not None else [])
        lines.append(",".join([i, *vals]))
    return write_text_atomic(path, "\n".join(lines) + "\n")
