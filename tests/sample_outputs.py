"""Fingerprint of a processed sample trial's ``out/`` folder, and its comparison with the committed reference.

The reference (``tests/data/sample_outputs/reference.json``) is recorded from
the sample trial (``sample_data/tiny-trial``) processed by the commit that
last wrote it (``git log tests/data/sample_outputs/reference.json``). It was
first recorded by the code before the stage refactor of issue 14 (commit
0712f0f); the changes accepted against that one since (issues 14, 17, 18,
20, with their reasons in the history of ``accepted/``) are folded into the
present recording, so that every output is compared again. It is compact: per stream column a
SHA-256 of its float64 values plus counts, extremes, mean, standard deviation,
quantiles, block hashes (to say where two columns first differ) and a few
evenly spaced samples; the JSON outputs in full (minus what is legitimately
variable, see ``_JSON_KEEP`` and ``_JSON_DROP``); the calibration files' values;
the diagnostics images' SHA-256; the structure of ``trial.mcap`` (channels,
schemas, message counts, time range, a hash of each channel's message data) and
of ``report.html`` (title, section titles with their badges, figure and table
counts).

Every value is compared exactly unless ``TOLERANCES`` names it; a difference
that is a deliberate, reviewed change goes into ``ACCEPTED`` (or a topic file in
``data/sample_outputs/accepted/``) with its reason.
How the tolerances were measured: the code of commit 0712f0f processed the
sample trial six more times on a 2-core machine (serially, ``--jobs 2``, 4
and 1 OpenBLAS threads); the intrinsic sigmas moved by up to 1.4e-13
relative with the thread count: hence the sigma tolerance below. The outputs
downstream of the camera orientation move too (1e-15 in the poses, 1e-6
relative in the identified gains, measured on the present code: 1 thread
against 2), which the changes accepted then had hidden.

The linear algebra rounds its last bits with the BLAS thread count. Every
stage now runs on one BLAS thread whatever the environment
(:func:`trialproc.runner.core.one_blas_thread`); the reference is still
recorded, and the guard still processes, with the environment pinned too
(:data:`PINNED_THREADS`), so nothing outside a stage can differ either::

    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 python -m trialproc process TRIAL

Usage::

    python tests/sample_outputs.py compare OUT_DIR   # exit 1 and a diff when OUT_DIR differs
    python tests/sample_outputs.py record OUT_DIR    # rewrite the reference from OUT_DIR
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import html
import json
import math
import re
import sys
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
from numpy.typing import NDArray

__all__ = [
    "ACCEPTED",
    "PINNED_THREADS",
    "REFERENCE",
    "TOLERANCES",
    "Tolerance",
    "compare",
    "compare_out_dir",
    "fingerprint",
    "main",
]

#: the environment of a pinned run: one BLAS / OpenMP thread (the module docstring)
PINNED_THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: the committed reference fingerprint
REFERENCE = Path(__file__).resolve().parent / "data" / "sample_outputs" / "reference.json"

_FORMAT = 1
#: quantile levels kept per stream column (for tolerance checks and a readable diff)
_QUANTILES = (0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99, 1.0)
#: how many block hashes and evenly spaced samples per column
_BLOCKS = 8
_SAMPLES = 8
#: the most difference lines shown per output file
_MAX_LINES = 12


@dataclass(frozen=True)
class Tolerance:
    """How far a value may move from the reference, and why it is allowed to."""

    #: absolute tolerance, in the value's own unit
    atol: float
    #: relative tolerance, of the reference value's magnitude
    rtol: float
    #: why this output is not bit-reproducible (measured, not guessed)
    reason: str


_SIGMAS = Tolerance(
    0.0, 1e-12,
    "OpenCV's stdDeviationsIntrinsics comes out of a matrix inverse whose rounding depends on the OpenBLAS thread "
    "count: 1 thread against 2 or 4 moved these sigmas by up to 1.4e-13 relative; nothing downstream uses them",
)

#: ``"<output pattern>:<key pattern>"`` (fnmatch) -> tolerance. Keys: ``streams/NAME.parquet:COLUMN`` (``t`` is the
#: index), ``NAME.json:dotted.path`` (list items by position), ``calibration/CAMERA/DATE.toml:table.key``.
_LAST_BIT = Tolerance(
    1e-15, 0.0,
    "the deck angles come out of trigonometric and filtering sums whose last bit changed with numpy 2.4 "
    "(measured: at most 1.1e-16 rad on the sample trial, same code); nothing downstream moves more than that",
)

TOLERANCES: dict[str, Tolerance] = {
    "streams/ship_at_*.parquet:roll": _LAST_BIT,
    "streams/ship_at_*.parquet:pitch": _LAST_BIT,
    "streams/ship_at_*.parquet:yaw": _LAST_BIT,
    "streams/phi.parquet:phi": _LAST_BIT,
    "calibration/*.toml:sigmas.*": _SIGMAS,
    "orientation.json:cameras.*.intrinsics.sigmas.*": _SIGMAS,
    "summary.json:orientation.intrinsics.*.sigmas.*": _SIGMAS,
}

#: ``"<output>:<key pattern>"`` (fnmatch) -> why a difference there is a deliberate change, not a regression.
#: Also ``"files:<path pattern>"`` for a file added or removed on purpose.
ACCEPTED: dict[str, str] = {}

#: more accepted changes, one JSON file per topic (``{"<output>:<key pattern>": "reason"}``), so that work on
#: separate topics never edits the same lines
ACCEPTED_DIR = REFERENCE.parent / "accepted"
for _path in sorted(ACCEPTED_DIR.glob("*.json")):
    ACCEPTED.update(json.loads(_path.read_text(encoding="utf-8")))

#: JSON outputs compared in full, except the dotted paths in ``_JSON_DROP``
_JSON_FILES = ("sync.json", "sync_initial.json", "orientation.json", "static_com.json", "summary.json")
#: provenance.json: only what the refactor must not change (the inputs it hashed, the stage list)
_JSON_KEEP = {"provenance.json": ("trial", "inputs", "pipeline.name", "pipeline.stages")}
#: legitimately variable: the report's byte count (report.html bytes are not compared, only its structure)
_JSON_DROP = {"summary.json": ("report.bytes",)}
#: run bookkeeping in summary.json beyond each stage's status (timings, generations) is not an output
_RUN_KEEP = ("trial", "pipeline")
#: calibration files: the software version that wrote them is not an output
_TOML_DROP = ("software",)
#: never part of the fingerprint: the stage cache (keys cover the code, which the refactor changes by design)
_IGNORED_DIRS = ("cache",)


# --------------------------------------------------------------------------- fingerprint


def fingerprint(out_dir: Path) -> dict[str, Any]:
    """The comparable description of a processed trial's ``out/`` folder (see the module docstring)."""
    out_dir = Path(out_dir)
    if not (out_dir / "summary.json").is_file():
        raise FileNotFoundError(f"{out_dir}: no summary.json; is this the out/ folder of a processed trial?")
    files = sorted(str(p.relative_to(out_dir)) for p in out_dir.rglob("*")
                   if p.is_file() and p.relative_to(out_dir).parts[0] not in _IGNORED_DIRS)
    doc: dict[str, Any] = {"format": _FORMAT, "files": files, "streams": {}, "json": {}, "calibration": {},
                           "binary": {}}
    for rel in files:
        path = out_dir / rel
        if rel.startswith("streams/") and rel.endswith(".parquet"):
            doc["streams"][rel] = _stream_fingerprint(path)
        elif rel in _JSON_FILES or rel in _JSON_KEEP:
            doc["json"][rel] = _json_fingerprint(rel, json.loads(path.read_text(encoding="utf-8")))
        elif rel.startswith("calibration/") and rel.endswith(".toml"):
            table = tomllib.loads(path.read_text(encoding="utf-8"))
            doc["calibration"][rel] = json.loads(json.dumps(
                {k: v for k, v in table.items() if k not in _TOML_DROP}, default=str))
        elif rel.startswith("diagnostics/"):
            doc["binary"][rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    if (out_dir / "trial.mcap").is_file():
        doc["mcap"] = _mcap_fingerprint(out_dir / "trial.mcap")
    if (out_dir / "report.html").is_file():
        doc["report"] = _report_fingerprint((out_dir / "report.html").read_text(encoding="utf-8"))
    return doc


def _stream_fingerprint(path: Path) -> dict[str, Any]:
    table = pq.read_table(path)
    meta = (table.schema.metadata or {}).get(b"trialproc", b"{}")
    columns: dict[str, Any] = {}
    units: dict[str, str] = {}
    for field in table.schema:
        units[field.name] = (field.metadata or {}).get(b"unit", b"").decode()
        values = table.column(field.name).to_numpy(zero_copy_only=False).astype(np.float64)
        columns[field.name] = _column_fingerprint(values)
    return {"rows": table.num_rows, "columns": columns, "units": units,
            "dtypes": {f.name: str(f.type) for f in table.schema}, "metadata": json.loads(meta)}


def _column_fingerprint(values: NDArray[np.float64]) -> dict[str, Any]:
    """Hash, counts and statistics of one column; NaNs are hashed as one canonical NaN (their payload is noise)."""
    x = np.where(np.isnan(values), np.nan, values).astype("<f8")
    finite = x[np.isfinite(x)]
    blocks = np.array_split(x, _BLOCKS) if len(x) >= _BLOCKS else [x]
    pick = np.linspace(0, len(x) - 1, _SAMPLES).round().astype(int) if len(x) else np.zeros(0, int)
    stats: dict[str, Any] = {"min": None, "max": None, "mean": None, "std": None, "q": None}
    if len(finite):
        stats = {"min": float(finite.min()), "max": float(finite.max()), "mean": float(finite.mean()),
                 "std": float(finite.std()), "q": [float(v) for v in np.quantile(finite, _QUANTILES)]}
    return {"n": len(x), "nan": int(np.isnan(x).sum()), "inf": int(np.isinf(x).sum()),
            "sha256": hashlib.sha256(x.tobytes()).hexdigest(),
            "blocks": [hashlib.sha256(b.tobytes()).hexdigest()[:12] for b in blocks],
            "sample": [_num(x[i]) for i in pick], **stats}


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _json_fingerprint(name: str, obj: Any) -> Any:
    if name in _JSON_KEEP:
        kept: dict[str, Any] = {}
        for dotted in _JSON_KEEP[name]:
            value = _get(obj, dotted)
            if value is not None:
                kept[dotted] = value
        return kept
    for dotted in _JSON_DROP.get(name, ()):
        _pop(obj, dotted)
    if name == "summary.json" and isinstance(obj.get("_run"), dict):
        run = obj["_run"]
        obj["_run"] = {k: run[k] for k in _RUN_KEEP if k in run}
        obj["_run"]["stages"] = {k: {"status": v.get("status"), **({"reason": v["reason"]} if "reason" in v else {})}
                                 for k, v in run.get("stages", {}).items()}
    return obj


def _get(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(obj, dict) or part not in obj:
            return None
        obj = obj[part]
    return obj


def _pop(obj: Any, dotted: str) -> None:
    *head, last = dotted.split(".")
    parent = _get(obj, ".".join(head)) if head else obj
    if isinstance(parent, dict):
        parent.pop(last, None)


def _mcap_fingerprint(path: Path) -> dict[str, Any]:
    from mcap.reader import make_reader

    channels: dict[str, dict[str, Any]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise ValueError(f"{path}: no summary section")
        digests: dict[int, Any] = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            digests.setdefault(channel.id, hashlib.sha256()).update(message.data)
        for cid, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            channels[channel.topic] = {
                "schema": None if schema is None else schema.name,
                "schema_encoding": None if schema is None else schema.encoding,
                "message_encoding": channel.message_encoding,
                "messages": int(summary.statistics.channel_message_counts.get(cid, 0)),
                "data_sha256": digests[cid].hexdigest() if cid in digests else None,
            }
        stats = summary.statistics
    return {"channels": dict(sorted(channels.items())), "messages": int(stats.message_count),
            "start_ns": int(stats.message_start_time), "end_ns": int(stats.message_end_time)}


def _report_fingerprint(text: str) -> dict[str, Any]:
    def plain(fragment: str) -> str:
        return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", fragment)).split())

    headings = [(int(m.group(1)), plain(m.group(2))) for m in re.finditer(r"<h([1-3])[^>]*>(.*?)</h\1>", text, re.S)]
    return {"title": plain(m.group(1)) if (m := re.search(r"<title>(.*?)</title>", text, re.S)) else None,
            "sections": [f"h{level} {title}" for level, title in headings],
            "figures": len(re.findall(r"<figure\b", text)), "svg": len(re.findall(r"<svg\b", text)),
            "tables": len(re.findall(r"<table\b", text))}


# --------------------------------------------------------------------------- comparison


def compare(reference: Mapping[str, Any], actual: Mapping[str, Any], *,
            tolerances: Mapping[str, Tolerance] | None = None,
            accepted: Mapping[str, str] | None = None, limit: int = _MAX_LINES) -> list[str]:
    """Every difference of ``actual`` from ``reference``, one line each (empty when they agree).

    Differences whose key matches ``accepted`` are left out; numbers whose key
    matches ``tolerances`` are compared within it. At most ``limit`` lines per
    output file are listed (0: all), then a count of the rest.
    """
    tol = TOLERANCES if tolerances is None else tolerances
    ok = ACCEPTED if accepted is None else accepted
    if reference.get("format") != actual.get("format"):
        return [f"fingerprint format {actual.get('format')} != reference format {reference.get('format')}"]
    found: dict[str, list[str]] = {}

    def note(output: str, key: str, text: str) -> None:
        if not any(fnmatch.fnmatchcase(f"{output}:{key}", pat) for pat in ok):
            found.setdefault(output, []).append(f"{output}: {text}")

    ref_files, act_files = set(reference["files"]), set(actual["files"])
    for f in sorted(ref_files - act_files):
        note("files", f, f"missing {f}")
    for f in sorted(act_files - ref_files):
        note("files", f, f"unexpected {f}")
    for name in sorted(set(reference["streams"]) & set(actual["streams"])):
        for key, text in _compare_stream(reference["streams"][name], actual["streams"][name], _tol_for(name, tol)):
            note(name, key, text)
    for section in ("json", "calibration"):
        for name in sorted(set(reference[section]) & set(actual[section])):
            for key, text in _compare_tree(reference[section][name], actual[section][name], "", _tol_for(name, tol)):
                note(name, key, text)
    for name in sorted(set(reference["binary"]) & set(actual["binary"])):
        if reference["binary"][name] != actual["binary"][name]:
            note(name, "", "bytes differ (sha256)")
    for section, label in (("mcap", "trial.mcap"), ("report", "report.html")):
        if section in reference and section in actual:
            for key, text in _compare_tree(reference[section], actual[section], "", {}):
                note(label, key, text)
    lines: list[str] = []
    for output, texts in found.items():
        shown = texts[:limit] if limit > 0 else texts
        lines.extend(shown)
        if len(texts) > len(shown):
            lines.append(f"{output}: ... and {len(texts) - len(shown)} more difference(s)")
    return lines


def _tol_for(output: str, table: Mapping[str, Tolerance]) -> dict[str, Tolerance]:
    """The key patterns of ``table`` whose output part (before the first ``:``) matches ``output``."""
    found: dict[str, Tolerance] = {}
    for pat, t in table.items():
        out_pat, _, key_pat = pat.partition(":")
        if fnmatch.fnmatchcase(output, out_pat):
            found[key_pat] = t
    return found


def _lookup(key: str, table: Mapping[str, Tolerance]) -> Tolerance | None:
    return next((t for pat, t in table.items() if fnmatch.fnmatchcase(key, pat)), None)


def _compare_stream(ref: Mapping[str, Any], act: Mapping[str, Any],
                    tolerances: Mapping[str, Tolerance]) -> Iterator[tuple[str, str]]:
    if ref["rows"] != act["rows"]:
        yield "rows", f"{act['rows']} rows, reference {ref['rows']}"
    ref_cols, act_cols = list(ref["columns"]), list(act["columns"])
    if ref_cols != act_cols:
        gone = [c for c in ref_cols if c not in act_cols]
        new = [c for c in act_cols if c not in ref_cols]
        what = f"missing {gone}, unexpected {new}" if gone or new else f"order {act_cols}"
        yield "columns", f"columns differ: {what}"
    for part in ("units", "dtypes", "metadata"):
        for key, text in _compare_tree(ref[part], act[part], "", {}):
            yield f"{part}.{key}", f"{part} {text}"
    for col in ref_cols:
        if col in act["columns"]:
            change = _compare_column(ref["columns"][col], act["columns"][col], _lookup(col, tolerances))
            if change:
                yield col, f"{col}: {change}"


def _compare_column(ref: Mapping[str, Any], act: Mapping[str, Any], tol: Tolerance | None) -> str | None:
    if ref["sha256"] == act["sha256"]:
        return None
    counts = [f"{k} {act[k]} (reference {ref[k]})" for k in ("n", "nan", "inf") if ref[k] != act[k]]
    if counts:
        return "values differ: " + ", ".join(counts)
    if tol is not None:
        worst = _worst_excess(ref, act, tol)
        return None if worst is None else f"outside tolerance (atol {tol.atol:g}, rtol {tol.rtol:g}): {worst}"
    first = next((i for i, (a, b) in enumerate(zip(ref["blocks"], act["blocks"], strict=True)) if a != b), None)
    where = f"from block {first + 1}/{len(ref['blocks'])} of the rows" if first is not None else "somewhere"
    return f"values differ {where}; {_largest_change(ref, act)}"


def _stat_pairs(ref: Mapping[str, Any], act: Mapping[str, Any]) -> Iterator[tuple[str, float | None, float | None]]:
    for k in ("min", "max", "mean", "std"):
        yield k, ref[k], act[k]
    for label, key in (("q", "q"), ("sample", "sample")):
        for i, (a, b) in enumerate(zip(ref[key] or [], act[key] or [], strict=False)):
            yield f"{label}[{i}]", a, b


def _largest_change(ref: Mapping[str, Any], act: Mapping[str, Any]) -> str:
    moved = [(abs(b - a), k, a, b) for k, a, b in _stat_pairs(ref, act) if a is not None and b is not None and a != b]
    if not moved:
        return "statistics and samples equal (a change smaller than they show)"
    d, k, a, b = max(moved)
    return f"largest change in the kept statistics: {k} {a!r} -> {b!r} (|d| {d:.3g})"


def _worst_excess(ref: Mapping[str, Any], act: Mapping[str, Any], tol: Tolerance) -> str | None:
    for k, a, b in _stat_pairs(ref, act):
        if (a is None) != (b is None):
            return f"{k} {a!r} -> {b!r}"
        if a is not None and b is not None and abs(b - a) > tol.atol + tol.rtol * abs(a):
            return f"{k} {a!r} -> {b!r}"
    return None


def _compare_tree(ref: Any, act: Any, key: str, table: Mapping[str, Tolerance]) -> Iterator[tuple[str, str]]:
    """Leaf-by-leaf comparison of two JSON values; keys are dotted paths (list items by position)."""
    where = key or "(top)"
    if isinstance(ref, dict) and isinstance(act, dict):
        for k in ref:
            sub = f"{key}.{k}" if key else str(k)
            if k not in act:
                yield sub, f"{sub}: missing (reference {_short(ref[k])})"
            else:
                yield from _compare_tree(ref[k], act[k], sub, table)
        for k in act:
            if k not in ref:
                sub = f"{key}.{k}" if key else str(k)
                yield sub, f"{sub}: unexpected ({_short(act[k])})"
    elif isinstance(ref, list) and isinstance(act, list):
        if len(ref) != len(act):
            yield key, f"{where}: {len(act)} items, reference {len(ref)}"
        else:
            for i, (a, b) in enumerate(zip(ref, act, strict=True)):
                yield from _compare_tree(a, b, f"{key}.{i}" if key else str(i), table)
    elif _is_number(ref) and _is_number(act):
        if ref != act:
            tol = _lookup(key, table)
            if tol is None or abs(act - ref) > tol.atol + tol.rtol * abs(ref):
                yield key, f"{where}: {act!r}, reference {ref!r} (d {act - ref:.3g})"
    elif ref != act or type(ref) is not type(act):
        yield key, f"{where}: {_short(act)}, reference {_short(ref)}"


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _short(v: Any) -> str:
    text = json.dumps(v, default=str)
    return text if len(text) <= 80 else text[:77] + "..."


# --------------------------------------------------------------------------- files and command line


def load_reference(path: Path = REFERENCE) -> dict[str, Any]:
    """The committed reference fingerprint."""
    doc: dict[str, Any] = json.loads(Path(path).read_text(encoding="utf-8"))
    return doc


def write_reference(doc: Mapping[str, Any], path: Path = REFERENCE) -> Path:
    """Write a fingerprint as the reference: one stream column or top-level entry per line, for readable diffs."""
    parts = [f'{{"format": {json.dumps(doc["format"])},', f' "files": {json.dumps(doc["files"])},', ' "streams": {']
    streams = list(doc["streams"].items())
    for i, (name, s) in enumerate(streams):
        head = {k: v for k, v in s.items() if k != "columns"}
        parts.append(f"  {json.dumps(name)}: {{{json.dumps(head)[1:-1]}, \"columns\": {{")
        cols = list(s["columns"].items())
        parts.extend(f"   {json.dumps(c)}: {json.dumps(v)}{',' if j < len(cols) - 1 else ''}"
                     for j, (c, v) in enumerate(cols))
        parts.append("  }}" + ("," if i < len(streams) - 1 else ""))
    parts.append(" },")
    rest = [k for k in doc if k not in ("format", "files", "streams")]
    for i, k in enumerate(rest):
        parts.append(f" {json.dumps(k)}: {json.dumps(doc[k], sort_keys=True)}{',' if i < len(rest) - 1 else ''}")
    parts.append("}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts) + "\n", encoding="utf-8")
    if json.loads(path.read_text(encoding="utf-8")) != json.loads(json.dumps(doc)):
        raise RuntimeError(f"{path}: the written reference does not read back as recorded")
    return path


def compare_out_dir(out_dir: Path, reference: Path = REFERENCE, *, limit: int = _MAX_LINES) -> list[str]:
    """Differences of a processed sample trial's ``out/`` from the reference (empty when none)."""
    return compare(load_reference(reference), json.loads(json.dumps(fingerprint(out_dir))), limit=limit)


def main(argv: Sequence[str] | None = None) -> int:
    """``compare OUT_DIR`` (exit 1 on a difference) or ``record OUT_DIR`` (rewrite the reference)."""
    parser = argparse.ArgumentParser(prog="sample_outputs", description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=["compare", "record"])
    parser.add_argument("out_dir", type=Path, help="the out/ folder of a processed sample trial (or the trial folder)")
    parser.add_argument("--reference", type=Path, default=REFERENCE, help="reference file (default: the committed one)")
    parser.add_argument("--limit", type=int, default=_MAX_LINES, help="lines per output file (0: all)")
    args = parser.parse_args(argv)
    out_dir: Path = args.out_dir
    if (out_dir / "out" / "summary.json").is_file():
        out_dir = out_dir / "out"
    if args.action == "record":
        path = write_reference(fingerprint(out_dir), args.reference)
        print(f"recorded {path} ({path.stat().st_size} bytes)")
        return 0
    differences = compare_out_dir(out_dir, args.reference, limit=args.limit)
    for line in differences:
        print(line)
    print(f"{len(differences)} difference(s) from the reference" if differences else "outputs match the reference")
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main())
