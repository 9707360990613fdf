"""Read a deck-motion CSV (``MOTION.csv``) into a :class:`~trialproc.types.Stream`.

The file is plain comma-separated text (or semicolon-separated with decimal
commas, or tab-separated: told by the header row), one header row naming the
columns, then one sample per row::

    # optional comment lines start with '#'
    t,roll,pitch,yaw,acc_x,acc_y,acc_z
    0.00,0.0123,-0.0040,1.5708,0.012,-0.210,0.051
    0.02,...

Required columns: ``t`` [s], ``roll``, ``pitch``, ``yaw`` [rad], ``acc_x``,
``acc_y``, ``acc_z`` [m/s^2]: the deck motion at the subject in the ship frame,
as :mod:`trialproc.validation.mii` expects it. Optional columns ``roll_acc``,
``pitch_acc``, ``yaw_acc`` [rad/s^2] are kept; other columns are ignored with a
warning. The header may carry the angles in degrees as ``roll_deg``,
``pitch_deg``, ``yaw_deg``; they are converted to radians.

Damage: a row with the wrong number of fields or a value that is not a number
is skipped and counted (``bad_row``, first line number) unless ``strict=True``,
which raises :class:`~trialproc.errors.FormatError` naming the line. A missing
column, an empty file or a time that does not increase is always an error.
"""

from __future__ import annotations

import csv
import io
import logging
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import FormatError, MissingInputError
from ..types import Damage, DamageCounter, Stream

__all__ = ["read_motion_csv", "read_spectra_csv", "MOTION_UNITS", "REQUIRED_COLUMNS"]

log = logging.getLogger(__name__)

#: required columns, in the order they are written
REQUIRED_COLUMNS = ("t", "roll", "pitch", "yaw", "acc_x", "acc_y", "acc_z")

#: units of every column kept
MOTION_UNITS = {
    "roll": "rad",
    "pitch": "rad",
    "yaw": "rad",
    "acc_x": "m/s^2",
    "acc_y": "m/s^2",
    "acc_z": "m/s^2",
    "roll_acc": "rad/s^2",
    "pitch_acc": "rad/s^2",
    "yaw_acc": "rad/s^2",
}

_DEG = {"roll_deg": "roll", "pitch_deg": "pitch", "yaw_deg": "yaw"}


def _header(path: Path, line_no: int, fields: list[str]) -> tuple[dict[str, int], set[str]]:
    names = [f.strip().lower() for f in fields]
    where: dict[str, int] = {}
    in_deg = {_DEG[n] for n in names if n in _DEG}
    for i, n in enumerate(names):
        key = _DEG.get(n, n)
        if key in where:
            raise FormatError(path, line_no, f"column {key!r} appears twice in the header", unit="line")
        where[key] = i
    missing = [c for c in REQUIRED_COLUMNS if c not in where]
    if missing:
        raise FormatError(
            path,
            line_no,
            f"missing column(s) {', '.join(missing)}",
            f"the header needs {','.join(REQUIRED_COLUMNS)}",
            unit="line",
        )
    ignored = [n for n in names if _DEG.get(n, n) not in MOTION_UNITS and n != "t"]
    if ignored:
        log.warning("%s: ignoring column(s) %s", path, ", ".join(ignored))
    return where, in_deg


def read_motion_csv(path: str | Path, *, strict: bool = False) -> tuple[Stream, Damage]:
    """Read ``MOTION.csv`` (module docstring) into a ship-frame Stream.

    Parameters
    ----------
    path : path-like
        The CSV file.
    strict : bool
        Raise on the first bad row instead of skipping and counting it.

    Returns
    -------
    stream : Stream
        Columns ``roll, pitch, yaw, acc_x, acc_y, acc_z`` (+ optional angular
        accelerations), SI units, index ``t`` in s, ``frame="ship"``.
    damage : Damage
        Good rows and the skipped ones (``bad_row``, first line number).

    Raises
    ------
    MissingInputError
        If the file does not exist.
    FormatError
        Missing header or columns, no data rows, non-increasing time, or (with
        ``strict``) a bad row; the message names the line.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingInputError(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise FormatError(path, None, f"not a UTF-8 text file ({err.reason} at byte {err.start})") from err
    dmg = DamageCounter(path.name)
    where: dict[str, int] | None = None
    in_deg: set[str] = set()
    keep: list[str] = []
    rows: list[list[float]] = []
    lines: list[int] = []
    for line_no, fields in _records(text):
        if where is None:
            where, in_deg = _header(path, line_no, fields)
            keep = [c for c in where if c in MOTION_UNITS or c == "t"]
            continue
        vals = _parse_row(path, line_no, fields, where, keep, strict, dmg)
        if vals is not None:
            rows.append(vals)
            lines.append(line_no)
    if where is None:
        raise FormatError(
            path, None, "no header row", f"the first line must name the columns {','.join(REQUIRED_COLUMNS)}"
        )
    if not rows:
        raise FormatError(path, None, "no data rows after the header")
    data = np.asarray(rows, dtype=np.float64)
    t = data[:, keep.index("t")]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        raise FormatError(
            path,
            lines[i],
            f"time does not increase: t={float(t[i])!r} follows t={float(t[i - 1])!r}",
            "sort the rows or fix the clock",
            unit="line",
        )
    cols = {}
    for j, c in enumerate(keep):
        if c == "t":
            continue
        v = data[:, j]
        cols[c] = np.deg2rad(v) if c in in_deg else v
    stream = Stream.from_arrays(
        t, cols, {c: MOTION_UNITS[c] for c in cols}, frame="ship", source=path.name, meta={"file": path.name}
    )
    damage = dmg.freeze()
    if damage.total:
        log.warning("%s", damage.summary())
    return stream, damage


def _delimiter(text: str) -> str:
    """The field separator, told by the first row (the header, whose names hold no separator).

    A comma unless the header has none and has semicolons (the European
    spreadsheet export, whose numbers then use a decimal comma) or tabs.
    """
    for line in io.StringIO(text):
        s = line.strip()
        if s and not s.startswith("#"):
            if "," not in s:
                for d in (";", "\t"):
                    if d in s:
                        return d
            return ","
    return ","


def _records(text: str) -> list[tuple[int, list[str]]]:
    """(line number, fields) of every row that is not empty or a comment; separator by :func:`_delimiter`."""
    delim = _delimiter(text)
    out = []
    for line_no, line in enumerate(io.StringIO(text), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = next(csv.reader([s], delimiter=delim))
        out.append((line_no, fields if delim == "," else [f.replace(",", ".") for f in fields]))
    return out


def _parse_row(
    path: Path,
    line_no: int,
    fields: list[str],
    where: dict[str, int],
    keep: list[str],
    strict: bool,
    dmg: DamageCounter,
) -> list[float] | None:
    n_header = max(where.values()) + 1
    what = ""
    vals: list[float] = []
    if len(fields) < n_header:
        what = f"{len(fields)} fields, the header has {n_header}"
    else:
        for c in keep:
            raw = fields[where[c]].strip()
            try:
                v = float(raw)
            except ValueError:
                what = f"column {c!r} is not a number: {raw!r}"
                break
            if not math.isfinite(v):
                what = f"column {c!r} is {raw!r}"
                break
            vals.append(v)
    if what:
        if strict:
            raise FormatError(
                path, line_no, f"bad row: {what}", "fix the row or read with strict=False to skip it", unit="line"
            )
        dmg.add("bad_row", line_no, unit="line")
        return None
    dmg.good += 1
    return vals


def read_spectra_csv(path: str | Path) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Read estimator spectra: a CSV with column ``omega`` [rad/s] and one column per estimator.

    Each estimator column (``tipping_port``, ``sliding_starboard`` ... of
    :data:`trialproc.validation.mii.ESTIMATORS`) holds a one-sided spectral
    density in (m/s^2)^2 s/rad, e.g. ``|H|^2 S_zeta`` from a seakeeping code.
    Every row must be complete; ``omega`` must increase from >= 0.

    Parameters
    ----------
    path : path-like
        The CSV file.

    Returns
    -------
    omega : ndarray, shape (n,)
    spectra : dict of str to ndarray, shape (n,)

    Raises
    ------
    FormatError
        Missing ``omega`` column, unknown estimator name, a bad value, or
        ``omega`` not increasing; the message names the line.
    """
    from ..validation.mii import ESTIMATORS

    path = Path(path)
    if not path.is_file():
        raise MissingInputError(path)
    recs = _records(path.read_text(encoding="utf-8-sig"))
    if not recs:
        raise FormatError(path, None, "empty file", "the first line must name omega and the estimators")
    hl, head = recs[0]
    names = [h.strip().lower() for h in head]
    if "omega" not in names:
        raise FormatError(path, hl, "missing column omega", "frequency in rad/s", unit="line")
    unknown = [n for n in names if n != "omega" and n not in ESTIMATORS]
    if unknown:
        raise FormatError(
            path,
            hl,
            f"unknown estimator column(s) {', '.join(unknown)}",
            f"use names from {', '.join(ESTIMATORS)}",
            unit="line",
        )
    rows = []
    for line_no, fields in recs[1:]:
        try:
            vals = [float(v) for v in fields]
        except ValueError as err:
            raise FormatError(path, line_no, f"bad row: {err}", unit="line") from err
        if len(vals) != len(names) or not all(math.isfinite(v) and v >= 0 for v in vals):
            raise FormatError(path, line_no, f"bad row: need {len(names)} finite values >= 0", unit="line")
        rows.append(vals)
    if len(rows) < 2:
        raise FormatError(path, None, "needs at least 2 frequencies")
    data = np.asarray(rows, dtype=np.float64)
    omega = data[:, names.index("omega")]
    bad = np.flatnonzero(np.diff(omega) <= 0)
    if len(bad):
        raise FormatError(path, recs[1 + int(bad[0]) + 1][0], "omega does not increase", unit="line")
    return omega, {n: data[:, i] for i, n in enumerate(names) if n != "omega"}
