"""Generations of ``out/``: the outputs of one run become valid together.

Every file in ``out/`` is written atomically, but a run writes many files,
so a run killed half way would leave new streams beside an old
``summary.json`` and ``report.html``. A *generation* makes the set atomic:

1. Before a run writes anything, it marks ``out/generation.json`` as
   incomplete: ``{"generation": N, "complete": false, ...}``, N being one more
   than the last complete generation. A run that finds an incomplete mark
   continues that generation (same N): generation N is the N-th complete set.
2. Each stage's cache record (``out/cache/<stage>.json``) names the
   generation it was written in.
3. After the last stage, ``summary.json`` and ``provenance.json``, the run
   rewrites ``out/generation.json``, small and last, as complete: the
   generation, each stage's cache key, the generation its outputs come from,
   and the SHA-256 of every file of the set.

A run with nothing to do writes nothing, so the generation stays the same.
A run of some stages only (``--only``) that had to reuse out-of-date outputs
of the others leaves the generation unfinished and names them
(:func:`mark_stale`).
:func:`check_generation` tells whether ``out/`` holds one complete set, and
if not, says which stages are from which generation; ``trialproc report``
and the campaign use it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..io.atomic import write_json_atomic
from ..io.digest import sha256_file
from .stage import StageRecord

__all__ = ["GENERATION_FILE", "GenerationCheck", "begin_generation", "check_generation", "complete_record",
           "mark_stale", "read_generation", "write_generation"]

#: the file, in ``out/``, that names the generation ``out/`` holds
GENERATION_FILE = "generation.json"


def read_generation(out_dir: Path) -> dict[str, Any] | None:
    """The content of ``out/generation.json``, or None when it is missing or unreadable."""
    path = out_dir / GENERATION_FILE
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get("generation"), int):
        return None
    return doc


def begin_generation(out_dir: Path, pipeline: str, stages: Sequence[str]) -> int:
    """Mark ``out/`` as being rewritten; returns the number of the generation being written.

    Continues an unfinished generation (same number); otherwise the next
    number after the last complete one (1 for a fresh ``out/``).
    """
    cur = read_generation(out_dir)
    if cur is not None and cur.get("complete") is False:
        return int(cur["generation"])
    number = int(cur["generation"]) + 1 if cur is not None else 1
    before = cur.get("stages", {}) if cur is not None else {}
    write_json_atomic(out_dir / GENERATION_FILE, {
        "generation": number, "complete": False, "pipeline": pipeline, "stages": list(stages),
        # stages the last complete generation skipped: they have no files to wait for
        "skipped": sorted(n for n, s in before.items() if isinstance(s, dict) and "skipped" in s),
    })
    return number


def mark_stale(out_dir: Path, number: int, pipeline: str, stages: Sequence[str], stale: Sequence[str]) -> None:
    """Leave generation ``number`` unfinished, naming the stages whose outputs are out of date.

    For a run of some stages only (``--only``) that reused outputs of stages
    whose key has changed since: the set is not the outputs of one run.
    """
    write_json_atomic(out_dir / GENERATION_FILE, {
        "generation": number, "complete": False, "pipeline": pipeline, "stages": list(stages), "stale": list(stale),
    })


def complete_record(out_dir: Path, number: int, pipeline: str, records: Sequence[StageRecord],
                    extra: Sequence[Path]) -> dict[str, Any]:
    """The content of a complete ``generation.json``: every stage's key and files, and the ``extra`` files.

    Paths are relative to ``out_dir``; nothing in it depends on where the trial lies
    or when it ran, so the same outputs give the same record.
    """
    stages: dict[str, Any] = {}
    for r in records:
        if r.status == "skipped":
            stages[r.name] = {"key": r.key, "skipped": r.reason}
        else:
            stages[r.name] = {"key": r.key, "generation": r.generation,
                              "files": {_rel(p, out_dir): sha256_file(p) for p in sorted(r.files.values())}}
    return {
        "generation": number,
        "complete": True,
        "pipeline": pipeline,
        "stages": stages,
        "records": {_rel(p, out_dir): sha256_file(p) for p in extra},
    }


def write_generation(out_dir: Path, record: Mapping[str, Any]) -> None:
    """Write ``out/generation.json`` (atomically): the last write of a run."""
    write_json_atomic(out_dir / GENERATION_FILE, dict(record))


def _rel(p: Path, out_dir: Path) -> str:
    return p.relative_to(out_dir).as_posix() if p.is_relative_to(out_dir) else str(p)


@dataclass(frozen=True)
class GenerationCheck:
    """What ``out/`` holds: one complete generation, or a mixed or unfinished set.

    Attributes
    ----------
    out_dir : Path
        The ``out/`` folder checked.
    generation : int or None
        The complete generation ``out/`` holds, or the one a run was writing
        when it stopped; None when there is no ``generation.json``.
    complete : bool
        ``generation.json`` says the generation was completed.
    stages : mapping of str to int
        For each stage with outputs, the generation they were written in
        (0: by a trialproc that kept no generations).
    message : str
        Empty when ``out/`` holds exactly the complete set; otherwise one line
        saying what is wrong and how to fix it.
    """

    out_dir: Path
    generation: int | None
    complete: bool
    stages: Mapping[str, int] = field(default_factory=dict)
    message: str = ""

    @property
    def ok(self) -> bool:
        """``out/`` holds one complete generation, every file as it was completed."""
        return self.complete and not self.message


def _stage_generations(out_dir: Path) -> dict[str, int]:
    """The generation named by each cache record in ``out/cache/`` (0 when it names none)."""
    found: dict[str, int] = {}
    for p in sorted((out_dir / "cache").glob("*.json")):
        try:
            rec = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            continue
        if isinstance(rec, dict) and isinstance(rec.get("stage"), str):
            gen = rec.get("generation", 0)
            found[rec["stage"]] = gen if isinstance(gen, int) else 0
    return found


def _names(names: Sequence[str]) -> str:
    return ("stage " if len(names) == 1 else "stages ") + ", ".join(names)


def _rerun(out_dir: Path) -> str:
    return f"rerun 'trialproc process {out_dir.parent}'"


def check_generation(out_dir: str | Path) -> GenerationCheck:
    """Whether ``out_dir`` holds the complete outputs of one run, and if not, what it holds.

    Parameters
    ----------
    out_dir : str or Path
        A trial's ``out/`` folder.

    Returns
    -------
    GenerationCheck
        ``check.ok`` when every file of the last complete generation is there
        as it was written and no run was interrupted since; otherwise
        ``check.message`` says, in one line, which stages are from which
        generation and what to run. Never raises for a damaged ``out/``.
    """
    out = Path(out_dir)
    doc = read_generation(out)
    gens = _stage_generations(out)
    if doc is None:
        if (out / GENERATION_FILE).exists():
            return GenerationCheck(out, None, False, gens, f"{out / GENERATION_FILE} is unreadable; {_rerun(out)}")
        what = ("holds outputs of a run that did not finish (or of a trialproc without generations)" if gens
                else "holds no processed run")
        return GenerationCheck(out, None, False, gens, f"{out} {what}; {_rerun(out)}")
    number = int(doc["generation"])
    if doc.get("complete") is not True:
        return GenerationCheck(out, number, False, gens, _interrupted(out, number, doc, gens))
    stages = doc.get("stages", {})
    done = {n: int(s.get("generation", 0)) for n, s in stages.items() if isinstance(s, dict) and "files" in s}
    changed = _changed_files(out, doc)
    moved = sorted(n for n, s in stages.items() if isinstance(s, dict) and "files" in s
                   and _record_key(out, n) != s.get("key"))
    if changed or moved:
        parts = ([f"{', '.join(changed)} changed"] if changed else []) + (
            [f"the cache record of {_names(moved)} changed"] if moved else [])
        msg = f"{out} is mixed: since generation {number} was completed, {'; '.join(parts)}; {_rerun(out)}"
        return GenerationCheck(out, number, True, done, msg)
    return GenerationCheck(out, number, True, done)


def _interrupted(out: Path, number: int, doc: Mapping[str, Any], gens: Mapping[str, int]) -> str:
    stale = [s for s in doc.get("stale", []) if isinstance(s, str)]
    if stale:
        return (f"{out} was written by a run of some stages only (--only): {_names(stale)} "
                f"{'is' if len(stale) == 1 else 'are'} out of date (inputs, parameters or code changed since); "
                f"{_rerun(out)}")
    order = [s for s in doc.get("stages", []) if isinstance(s, str)] or sorted(gens)
    new = [s for s in order if gens.get(s) == number]
    old: dict[int, list[str]] = {}
    for s in order:
        if s in gens and gens[s] != number:
            old.setdefault(gens[s], []).append(s)
    skipped = set(doc.get("skipped", []))
    none = [s for s in order if s not in gens and s not in skipped]
    if new:
        parts = [f"{_names(new)} {'is' if len(new) == 1 else 'are'} from generation {number} (unfinished)"]
    else:
        parts = [f"generation {number} was started but none of its stages finished"]
    parts += [f"{_names(v)} from generation {g}" if g else f"{_names(v)} from an earlier trialproc"
              for g, v in sorted(old.items(), reverse=True)]
    if none:
        parts.append(f"{_names(none)} not yet written")
    return f"{out} holds an interrupted run: {'; '.join(parts)}; {_rerun(out)} to complete it"


def _changed_files(out: Path, doc: Mapping[str, Any]) -> list[str]:
    listed: dict[str, str] = {}
    for s in doc.get("stages", {}).values():
        if isinstance(s, dict):
            listed.update(s.get("files", {}))
    listed.update(doc.get("records", {}))
    changed = []
    for rel, digest in sorted(listed.items()):
        p = out / rel
        if not p.is_file() or sha256_file(p) != digest:
            changed.append(rel)
    return changed


def _record_key(out: Path, stage: str) -> str | None:
    try:
        rec = json.loads((out / "cache" / f"{stage}.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    key = rec.get("key") if isinstance(rec, dict) else None
    return key if isinstance(key, str) else None
