"""The stage runner: runs a pipeline on a trial, caching each stage under ``out/``.

A stage's cache key is the hash of its name, its code (the source of every
``trialproc`` module its module imports, directly or not: :func:`module_closure`),
its parameters, the content of the input files it reads and of the files its
upstream stages produced. The manifest sections it read during its last run
(recorded, not declared: :class:`RecordingManifest`) must also hold the same
values. A stage whose key matches the record in ``out/cache/<stage>.json``
and whose output files are intact is not run again. Every output is written
atomically; a stage that fails leaves the outputs of earlier stages and its
own previous outputs intact, and the error says how to resume.

The files of one run become valid together: the run marks ``out/`` as
incomplete before its first write and records the complete set last, in
``out/generation.json`` (:mod:`trialproc.runner.generation`;
:func:`check_generation` tells what ``out/`` holds).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import logging
import platform
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from .. import __version__
from ..errors import InputError, ManifestError, ProcessingError, TrialprocError
from ..io.atomic import ensure_writable_dir, write_json_atomic, write_text_atomic
from ..io.digest import sha256_file
from ..manifest import Manifest
from ..progress import ProgressFn
from .generation import (
    GenerationCheck,
    begin_generation,
    check_generation,
    complete_record,
    mark_stale,
    read_generation,
    write_generation,
)
from .hashing import hash_json, hash_modules, module_closure
from .pipeline import Pipeline
from .stage import MapFn, Stage, StageContext, StageOutput, StageRecord, params_to_dict, parse_params, serial_map

__all__ = ["Stage", "StageContext", "StageOutput", "StageRecord", "RunReport", "run_pipeline",
           "serial_map", "RecordingManifest", "manifest_values", "check_generation", "GenerationCheck", "json_safe",
           "runtime_warnings_logged", "one_blas_thread"]

log = logging.getLogger(__name__)


@dataclass
class RunReport:
    """What a run did, stage by stage."""

    trial_id: str
    records: list[StageRecord]

    @property
    def ran(self) -> list[str]:
        return [r.name for r in self.records if r.status == "ran"]

    @property
    def cached(self) -> list[str]:
        return [r.name for r in self.records if r.status == "cached"]

    def lines(self) -> list[str]:
        return [
            f"{r.name:<14} {r.status:<7} {r.seconds:7.2f} s" + (f"  ({r.reason})" if r.reason else "")
            for r in self.records
        ]


#: Manifest attributes that locate the trial rather than describe it: never part of a cache key
_LOCATION = frozenset({"path", "root", "out_dir"})


class RecordingManifest:
    """A read-only view of a :class:`~trialproc.manifest.Manifest` that notes which sections are read.

    Attribute reads go to the manifest; methods and properties run with this
    view as ``self``, so what they read is noted too. :attr:`read` is the set
    of top-level fields touched (``subject``, ``imus``, ``raw`` ...), the
    trial's location excepted.

    Pickled (for ``ctx.map`` in worker processes) it becomes the manifest
    itself, and what a worker reads is not noted: a stage hands its workers
    the values they need (plain data), read here.
    """

    __slots__ = ("_manifest", "read")

    def __init__(self, manifest: Manifest) -> None:
        object.__setattr__(self, "_manifest", manifest)
        object.__setattr__(self, "read", set())

    def __getattr__(self, name: str) -> Any:
        real = object.__getattribute__(self, "_manifest")
        attr = getattr(type(real), name, None)
        if isinstance(attr, property) and attr.fget is not None:
            return attr.fget(self)
        if callable(attr) and name not in {f.name for f in dataclasses.fields(real)}:
            return attr.__get__(self)
        if name not in _LOCATION:
            self.read.add(name)
        return getattr(real, name)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("the manifest is read-only")

    def __reduce__(self) -> Any:  # a worker process gets the manifest itself
        return (_identity, (object.__getattribute__(self, "_manifest"),))


def _identity(x: Any) -> Any:
    return x


def _plain(obj: Any, root: Path) -> Any:
    """Manifest values as JSON-able data; paths inside the trial relative to it (a moved trial keeps its cache)."""
    if isinstance(obj, Path):
        return _trial_path(obj, root)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _plain(getattr(obj, f.name), root) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): _plain(v, root) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v, root) for v in obj]
    if isinstance(obj, (set, frozenset)):  # in an order that does not depend on the process's hash seed
        return sorted((_plain(v, root) for v in obj), key=lambda v: json.dumps(v, sort_keys=True, default=str))
    if hasattr(obj, "tolist") and callable(obj.tolist):  # numpy: every value, not a shortened repr
        return _plain(obj.tolist(), root)
    return obj


def manifest_values(manifest: Manifest, names: Iterable[str]) -> dict[str, str]:
    """The hash of each named manifest field's value."""
    return {n: hash_json(_plain(getattr(manifest, n, None), manifest.root)) for n in sorted(names)}


@functools.cache
def _code_hash(stage: Stage) -> str:
    mod = stage.run.__module__
    return hash_modules((*module_closure(mod), *module_closure("trialproc.runner.stage")))


def _trial_path(p: Path, root: Path) -> str:
    """A file's name in provenance and cache keys: relative to the trial inside it, else absolute."""
    return str(p.relative_to(root)) if p.is_relative_to(root) else str(p)


def _stage_key(stage: Stage, manifest: Manifest, params: Any, upstream: Mapping[str, StageRecord]) -> str:
    files = {_trial_path(p, manifest.root): sha256_file(p) for p in stage.inputs(manifest)}
    return hash_json({
        "stage": stage.name,
        "version": __version__,
        "code": _code_hash(stage),
        "params": params_to_dict(params),
        "files": files,
        # content of what the upstream stages produced, so an identical redo upstream costs nothing here
        "upstream": {n: {f: sha256_file(p) for f, p in sorted(upstream[n].files.items())}
                     for n in (list(upstream) if "*" in stage.needs else stage.needs) if n in upstream},
    })


def _cached(path: Path, key: str, manifest: Manifest) -> StageRecord | None:
    if not path.exists():
        return None
    try:
        rec = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if rec.get("key") != key:
        return None
    reads = rec.get("manifest")
    if not isinstance(reads, dict) or manifest_values(manifest, reads) != reads:
        return None
    files: dict[str, Path] = {}
    for name, info in rec.get("files", {}).items():
        p = path.parent.parent / info["path"]
        if not p.exists() or sha256_file(p) != info["sha256"]:
            return None
        files[name] = p
    return StageRecord(rec["stage"], key, files, rec.get("summary", {}), "cached", 0.0, rec.get("reason", ""),
                       int(rec.get("generation", 0)))


@dataclass
class _Generation:
    """The generation of ``out/`` this run writes: begun at its first write (a run with nothing to do marks nothing)."""

    out_dir: Path
    pipeline: str
    stages: tuple[str, ...]
    number: int | None = None

    def begin(self) -> int:
        if self.number is None:
            self.number = begin_generation(self.out_dir, self.pipeline, self.stages)
        return self.number


def _typed_params(pipeline: Pipeline, table: Mapping[str, Stage], from_stage: str | None,
                  only: str | None) -> dict[str, Any]:
    """Check the pipeline against the table and the flags; each stage's parameters as its dataclass."""
    for name in pipeline.stages:
        if name not in table:
            raise ManifestError("pipeline.stages", f"known stage names ({', '.join(sorted(table))})", name,
                                pipeline.path)
    for flag, val in (("--from", from_stage), ("--only", only)):
        if val is not None and val not in pipeline.stages:
            raise ManifestError(flag, f"a stage of {pipeline.name} ({', '.join(pipeline.stages)})", val)
    for name in pipeline.params:
        if name not in pipeline.stages:
            raise ManifestError(f"params.{name}", f"a stage of {pipeline.name} ({', '.join(pipeline.stages)})",
                                name, pipeline.path)
    return {name: parse_params(table[name].params, pipeline.params.get(name), where=pipeline.path,
                               prefix=f"params.{name}") for name in pipeline.stages}


def run_pipeline(
    manifest: Manifest,
    pipeline: Pipeline,
    *,
    force: bool = False,
    from_stage: str | None = None,
    only: str | None = None,
    progress: ProgressFn | None = None,
    announce: Callable[[str], None] | None = None,
    map_fn: MapFn = serial_map,
    table: Mapping[str, Stage] | None = None,
    on_record: Callable[[StageRecord], None] | None = None,
) -> RunReport:
    """Run ``pipeline`` on a trial; returns what ran, what was cached, what was skipped.

    ``map_fn`` runs the independent pieces inside a stage (see :class:`StageContext`);
    ``table`` is where stage names are looked up (default :data:`trialproc.runner.table.STAGES`);
    ``on_record`` is handed each stage's record as soon as the stage is settled (ran, cached or skipped), so a
    caller knows what finished before a failure.
    The outputs of the run become valid together: see :mod:`trialproc.runner.generation`.
    """
    if table is None:
        from .table import STAGES

        table = STAGES
    typed = _typed_params(pipeline, table, from_stage, only)
    forced_from = pipeline.stages.index(from_stage) if from_stage else None
    out = manifest.out_dir
    ensure_writable_dir(out)  # before any stage runs: an unwritable out/ is one line, not a traceback
    ensure_writable_dir(out / "cache")
    gen = _Generation(out, pipeline.name, pipeline.stages)
    needed = _needed_by(only, pipeline.stages, table) if only is not None else set()
    records: dict[str, StageRecord] = {}
    stale: list[str] = []  # with --only: earlier outputs reused although their key changed
    for i, name in enumerate(pipeline.stages):
        stage = table[name]
        key = _stage_key(stage, manifest, typed[name], records)
        reason = stage.skip(manifest)
        if reason is not None:
            records[name] = StageRecord(name, key, {}, {}, "skipped", 0.0, reason)
            if on_record:
                on_record(records[name])
            continue
        cache_file = out / "cache" / f"{name}.json"
        must_run = force or (forced_from is not None and i >= forced_from) or only == name
        hit = None if must_run else _cached(cache_file, key, manifest)
        if hit is None and only is not None and only != name:
            hit, missing = _cached_any(cache_file, name)
            if hit is None and (i > pipeline.stages.index(only) or name not in needed):
                # a later stage never run, or an earlier one that --only's stage does not need: left for a full run
                records[name] = StageRecord(name, key, {}, {}, "skipped", 0.0, f"not run yet (--only {only})")
                stale.append(name)
                continue
            if hit is None:
                raise InputError(f"--only {only}: it needs the outputs of stage {name}, and {missing}; run "
                                 f"'trialproc process {manifest.root}' without --only, or first "
                                 f"'trialproc process {manifest.root} --only {name}'")
            stale += [name] if hit.key != key else []
        if hit is None:
            view = cast(Manifest, RecordingManifest(manifest))
            hit = _run_stage(stage, key, manifest, gen, StageContext(view, typed[name], dict(records), progress,
                                                                     map_fn), announce)
        records[name] = hit
        if on_record:
            on_record(hit)
    report = RunReport(manifest.trial.id, list(records.values()))
    _finish(manifest, pipeline, typed, report, gen, stale)
    return report


def _run_stage(stage: Stage, key: str, manifest: Manifest, gen: _Generation, ctx: StageContext,
               announce: Callable[[str], None] | None) -> StageRecord:
    """Run one stage and write its cache record (after marking ``out/`` as being rewritten)."""
    number = gen.begin()
    if announce:
        announce(f"stage {stage.name} ...")
    t0 = time.perf_counter()
    try:
        # tasks in this process are covered here; those in worker processes log their own
        quiet = ctx if ctx.map is serial_map else dataclasses.replace(ctx, map=_quiet_map(ctx.map, stage.name))
        with runtime_warnings_logged(stage.name), one_blas_thread():
            res = stage.run(quiet)
    except TrialprocError as err:
        err.args = (f"stage {stage.name} failed: {err}; {_resume(stage, manifest)}",)
        raise
    except np.linalg.LinAlgError as err:  # a solver fed NaN or a degenerate system: a failure, not a traceback
        raise ProcessingError(f"stage {stage.name} failed: a linear-algebra solution did not converge ({err}), "
                              f"its input is degenerate or holds non-finite values (see the damage in "
                              f"summary.json); {_resume(stage, manifest)}") from err
    dt = time.perf_counter() - t0
    summary = json_safe(res.summary)
    out = manifest.out_dir
    view: Any = ctx.manifest
    read: set[str] = view.read if isinstance(view, RecordingManifest) else set()
    write_json_atomic(out / "cache" / f"{stage.name}.json", {
        "stage": stage.name,
        "key": key,
        "generation": number,
        "summary": summary,
        "manifest": manifest_values(manifest, read),
        "files": {n: {"path": str(p.relative_to(out)), "sha256": sha256_file(p)} for n, p in res.files.items()},
    })
    return StageRecord(stage.name, key, dict(res.files), summary, "ran", dt, "", number)


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """The linear algebra (OpenBLAS, MKL, BLIS) on one thread while a stage or one of its pieces runs.

    A BLAS rounds the last bits of a product by how it splits the product among its threads, and a stage
    turns those bits into 1e-15 of a pose and 1e-6 of an identified gain: a trial would give other bits
    serially (all the cores' threads) than in a worker of a campaign (Dask's workers start with one).
    Pinned, every scheduler gives the same outputs. Nothing is lost on speed: the stages' products are
    small, where a threaded BLAS spends more on waking its threads than it saves (``docs/posture.md``).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


@contextlib.contextmanager
def runtime_warnings_logged(where: str) -> Iterator[None]:
    """Numerical warnings (numpy's ``RuntimeWarning``: a mean of an empty slice, NaN compared) go to the log.

    On damaged input they are expected (a gap is NaN) and say nothing the
    damage record does not: each distinct one is logged once at DEBUG with its
    count, never printed to stderr. Other warnings pass on as they were.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        yield
    counts: Counter[tuple[str, str]] = Counter()
    for w in caught:
        if issubclass(w.category, RuntimeWarning):
            counts[(str(w.message), f"{Path(w.filename).name}:{w.lineno}")] += 1
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    for (msg, at), n in counts.items():
        log.debug("%s: %s (%s, x%d)", where, msg, at, n)


def _call_quietly(fn: Callable[[Any], Any], where: str, item: Any) -> Any:
    with runtime_warnings_logged(where), one_blas_thread():
        return fn(item)


def _quiet_map(map_fn: MapFn, where: str) -> MapFn:
    """``map_fn`` whose tasks (in workers too) log their numerical warnings (:func:`runtime_warnings_logged`)."""
    def quiet(fn: Callable[..., Any], items: Sequence[Any]) -> list[Any]:
        return map_fn(functools.partial(_call_quietly, fn, where), items)

    return quiet


def _resume(stage: Stage, manifest: Manifest) -> str:
    return f"earlier outputs are intact, resume with 'trialproc process {manifest.root} --from {stage.name}'"


def json_safe(obj: Any) -> Any:
    """``obj`` with NaN and infinities as ``None`` (JSON has no such numbers) and numpy scalars as Python ones."""
    import math

    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [json_safe(v) for v in obj.tolist()]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _needed_by(stage: str, stages: Sequence[str], table: Mapping[str, Stage]) -> set[str]:
    """The stages whose outputs ``stage`` reads, directly or through others (``needs = ("*",)``: every earlier one)."""
    found: set[str] = set()
    todo = [stage]
    while todo:
        s = todo.pop()
        earlier = stages[:stages.index(s)]
        for n in (earlier if "*" in table[s].needs else [n for n in table[s].needs if n in earlier]):
            if n not in found:
                found.add(n)
                todo.append(n)
    return found


def _cached_any(path: Path, name: str) -> tuple[StageRecord | None, str]:
    """The last record of a stage regardless of key (for ``--only`` of a later stage), or None and what is missing.

    The record counts only while every file it names is there.
    """
    out = path.parent.parent
    try:
        rec = json.loads(path.read_text())
    except FileNotFoundError:
        return None, f"it has not run here ({path.relative_to(out.parent)} does not exist)"
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as err:
        return None, f"its record {path.relative_to(out.parent)} cannot be read ({type(err).__name__})"
    files = {n: out / i["path"] for n, i in rec.get("files", {}).items()}
    gone = [p for p in files.values() if not p.is_file()]
    if gone:
        return None, f"its output {gone[0].relative_to(out.parent)} is missing"
    return StageRecord(name, rec["key"], files, rec.get("summary", {}), "cached", 0.0, rec.get("reason", ""),
                       int(rec.get("generation", 0))), ""


def _finish(manifest: Manifest, pipeline: Pipeline, typed: Mapping[str, Any], report: RunReport,
            gen: _Generation, stale: list[str]) -> None:
    """Write ``summary.json`` and ``provenance.json``, then complete the generation (``generation.json`` last).

    When no stage ran and ``out/`` already holds exactly this set as a complete generation, nothing is written.
    With ``stale`` stages (reused by ``--only`` although out of date) the generation stays unfinished.
    """
    out = manifest.out_dir
    cur = read_generation(out)
    if gen.number is None and cur is not None and cur.get("complete") is True and not stale:
        number = int(cur["generation"])
        texts = _trial_records(manifest, pipeline, typed, report, number)
        if all(_holds(out / n, t) for n, t in texts.items()) and cur == complete_record(
                out, number, pipeline.name, report.records, [out / n for n in texts]):
            return
    number = gen.begin()
    texts = _trial_records(manifest, pipeline, typed, report, number)
    for n, t in texts.items():
        if not _holds(out / n, t):
            write_text_atomic(out / n, t)
    if stale:
        log.warning("%s: %s out of date or not run yet (--only): out/ is not the outputs of one run", out,
                    ", ".join(stale))
        mark_stale(out, number, pipeline.name, pipeline.stages, stale)
        return
    write_generation(out, complete_record(out, number, pipeline.name, report.records, [out / n for n in texts]))


def _holds(path: Path, text: str) -> bool:
    try:
        return path.read_text(encoding="utf-8") == text
    except OSError:
        return False


def _trial_records(manifest: Manifest, pipeline: Pipeline, typed: Mapping[str, Any], report: RunReport,
                   generation: int) -> dict[str, str]:
    """The text of ``summary.json`` and ``provenance.json`` for this run."""
    summary: dict[str, Any] = {r.name: dict(r.summary) for r in report.records if r.status != "skipped"}
    summary["_run"] = {
        "trial": manifest.trial.id,
        "pipeline": pipeline.name,
        "generation": generation,
        "stages": {r.name: ({"status": "skipped", "reason": r.reason} if r.status == "skipped" else {"status": "done"})
                   for r in report.records},
    }
    prov = {
        "trial": manifest.trial.id,
        "generation": generation,
        "trialproc_version": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(terse=True),
        "packages": _package_versions(),
        "pipeline": {"name": pipeline.name, "stages": list(pipeline.stages),
                     "params": {n: params_to_dict(typed[n]) for n in pipeline.stages}},
        "manifest": json.loads(json.dumps(manifest.raw, default=str)),
        "inputs": {
            _trial_path(p, manifest.root): {"sha256": sha256_file(p), "bytes": p.stat().st_size}
            for p in manifest.input_files()
        },
        "stage_keys": {r.name: r.key for r in report.records},
    }
    return {"summary.json": _json_text(summary), "provenance.json": _json_text(prov)}


def _json_text(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=True, default=str, allow_nan=False) + "\n"


def _package_versions() -> dict[str, str]:
    from importlib import metadata

    names = ("numpy", "scipy", "pandas", "pyarrow", "opencv-python-headless", "av", "mcap", "filterpy", "matplotlib")
    out: dict[str, str] = {}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = "not installed"
    return out
