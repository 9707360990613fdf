"""The stage contract: what a stage declares, what it is given, what it returns.

A stage is a thin adapter: it reads its inputs through :mod:`trialproc.io`,
calls one library function and writes the results through :mod:`trialproc.io`.
It declares

* ``params``: a frozen dataclass of its parameters, defaults in one place.
  The pipeline's ``[params.<stage>]`` table is parsed into it by
  :func:`parse_params`; an unknown key or a value of the wrong type is an
  error that names it. Nested tables are nested frozen dataclasses.
* ``needs``: the stages whose *files* it reads (``ctx.file(stage, name)``).
  Stages exchange data only through files that ``io/`` reads and writes; the
  summaries are for people and the report.
* ``inputs(manifest)``: the trial's input files it reads (hashed into its key).
* ``skip(manifest)``: a reason when the trial has nothing for it, else ``None``.

Which manifest values a stage reads is not declared: the runner records the
sections the stage touched (:class:`~trialproc.runner.core.RecordingManifest`) and keys its cache on
their values.

This module imports no stage; the table of stages is :mod:`trialproc.runner.table`.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ManifestError, ProcessingError
from ..manifest import Manifest
from ..progress import ProgressFn

__all__ = ["Stage", "StageContext", "StageOutput", "StageRecord", "NoParams", "parse_params", "params_to_dict",
           "serial_map", "MapFn"]

MapFn = Callable[[Callable[..., Any], Sequence[Any]], list[Any]]


@dataclass(frozen=True)
class NoParams:
    """A stage without parameters."""


@dataclass
class StageOutput:
    """What a stage returns: the files it wrote (logical name -> path) and its key figures (for people)."""

    files: dict[str, Path] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class StageRecord:
    """A finished (or cached, or skipped) stage as later stages and the run report see it."""

    name: str
    key: str
    files: Mapping[str, Path]
    summary: Mapping[str, Any]
    status: str  # "ran" | "cached" | "skipped"
    seconds: float = 0.0
    reason: str = ""
    #: the generation of ``out/`` its files were written in (:mod:`trialproc.runner.generation`); 0: unknown
    generation: int = 0


def serial_map(fn: Callable[..., Any], items: Sequence[Any]) -> list[Any]:
    """The default :attr:`StageContext.map`: one item after the other, in this process."""
    return [fn(x) for x in items]


@dataclass
class StageContext:
    """Everything a stage may use.

    ``map(fn, items) -> list`` runs independent pieces of a stage (one camera's
    video each) and returns their results in order; the caller chooses where
    they run (this process, local processes, Dask workers). ``fn`` and the
    items must be picklable: module-level functions and plain data.
    """

    manifest: Manifest
    params: Any
    upstream: Mapping[str, StageRecord]
    progress: ProgressFn | None = None
    map: MapFn = serial_map

    @property
    def out_dir(self) -> Path:
        return self.manifest.out_dir

    def has(self, stage: str, name: str) -> bool:
        """Whether an upstream stage produced the file ``name`` (it may have been skipped)."""
        rec = self.upstream.get(stage)
        return rec is not None and name in rec.files

    def file(self, stage: str, name: str) -> Path:
        """A file written by an upstream stage."""
        rec = self.upstream.get(stage)
        if rec is None or name not in rec.files:
            raise ProcessingError(f"stage needs {stage}:{name}, which was not produced")
        return rec.files[name]

    def files(self, stage: str, prefix: str = "") -> dict[str, Path]:
        """Every file of an upstream stage whose logical name starts with ``prefix`` (empty if it did not run)."""
        rec = self.upstream.get(stage)
        return {} if rec is None else {k: v for k, v in rec.files.items() if k.startswith(prefix)}


def _always_none(m: Manifest) -> str | None:
    return None


def _no_inputs(m: Manifest) -> Sequence[Path]:
    return ()


@dataclass(frozen=True)
class Stage:
    """One step of a pipeline.

    ``needs = ("*",)`` means every stage before it in the pipeline (the report, the MCAP export).
    """

    name: str
    run: Callable[[StageContext], StageOutput]
    params: type = NoParams
    needs: tuple[str, ...] = ()
    inputs: Callable[[Manifest], Sequence[Path]] = _no_inputs
    skip: Callable[[Manifest], str | None] = _always_none


# --- parameters ---------------------------------------------------------------------------------------------


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _convert(value: Any, tp: Any, key: str, where: Path | None) -> Any:
    """``value`` as an instance of the annotation ``tp``, or a ManifestError naming ``key``."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, key, where)
            except ManifestError as err:
                errors.append(err)
        raise ManifestError(key, " or ".join(_type_name(a) for a in args), value, where)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, Mapping):
            raise ManifestError(key, f"a table of {tp.__name__} keys", value, where)
        return parse_params(tp, value, where=where, prefix=key)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ManifestError(key, "a list", value, where)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]", where) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ManifestError(key, f"a list of {len(args)} values", value, where)
        return tuple(_convert(v, a, f"{key}[{i}]", where) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ManifestError(key, "true or false", value, where)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ManifestError(key, "an integer", value, where)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ManifestError(key, "a number", value, where)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ManifestError(key, "a string", value, where)
        return value
    if typing.get_origin(tp) is typing.Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise ManifestError(key, "one of " + ", ".join(repr(c) for c in choices), value, where)
        return value
    raise TypeError(f"parameter {key}: unsupported annotation {tp!r}")


def parse_params(cls: type, values: Mapping[str, Any] | None, *, where: Path | None = None,
                 prefix: str = "") -> Any:
    """An instance of the frozen dataclass ``cls`` from a pipeline's ``[params.<stage>]`` table.

    Keys not given keep their defaults; an unknown key, or a value of the
    wrong type, raises :class:`~trialproc.errors.ManifestError` naming it
    (``params.<stage>.<key>``) and listing the known keys.
    """
    values = dict(values or {})
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for k in values:
        if k not in fields:
            known = ", ".join(sorted(fields)) or "none"
            raise ManifestError(f"{prefix}.{k}" if prefix else k, f"a known parameter ({known})", values[k], where)
    kwargs = {k: _convert(v, hints[k], f"{prefix}.{k}" if prefix else k, where) for k, v in values.items()}
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as err:  # a __post_init__ check
        raise ManifestError(prefix or cls.__name__, str(err), values, where) from err


def params_to_dict(p: Any) -> dict[str, Any]:
    """A parameter dataclass as plain data (for cache keys and provenance)."""
    return dataclasses.asdict(p) if dataclasses.is_dataclass(p) and not isinstance(p, type) else dict(p)
