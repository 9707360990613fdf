"""Content hashes for caching and provenance, and the import closure of a module."""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import json
from collections.abc import Iterable
from functools import cache
from pathlib import Path
from typing import Any

__all__ = ["sha256_file", "hash_json", "hash_modules", "module_closure", "module_imports", "PACKAGE"]

PACKAGE = "trialproc"

_FILE_CACHE: dict[tuple[str, int, int], str] = {}


def sha256_file(path: str | Path) -> str:
    """SHA-256 of a file's bytes (memoised by path, size and mtime within a process)."""
    p = Path(path)
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    hit = _FILE_CACHE.get(key)
    if hit is not None:
        return hit
    h = hashlib.sha256()
    with open(p, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    digest = h.hexdigest()
    _FILE_CACHE[key] = digest
    return digest


def hash_json(obj: Any) -> str:
    """SHA-256 of the canonical JSON form of ``obj``."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


@cache
def _source(name: str) -> Path | None:
    """The source file of module ``name`` (found, not imported), or None."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _is_package(name: str) -> bool:
    src = _source(name)
    return src is not None and src.name == "__init__.py"


@cache
def module_imports(name: str) -> tuple[str, ...]:
    """The ``trialproc`` modules that module ``name`` imports anywhere in its source (function bodies too).

    ``from pkg import x`` counts ``pkg.x`` when that is a module; every
    package on the way (``trialproc``, ``trialproc.io``) counts, since Python
    runs its ``__init__`` first.
    """
    src = _source(name)
    if src is None:
        return ()
    tree = ast.parse(src.read_bytes(), filename=str(src))
    base = name if _is_package(name) else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base.split(".")
                parent = ".".join(parts[: len(parts) - node.level + 1])
                mod = f"{parent}.{node.module}" if node.module else parent
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for t in targets:
            if (t == PACKAGE or t.startswith(PACKAGE + ".")) and _source(t) is not None:
                parts = t.split(".")
                found.update(".".join(parts[:k]) for k in range(1, len(parts) + 1))
    found.discard(name)
    return tuple(sorted(m for m in found if _source(m) is not None))


def module_closure(name: str) -> tuple[str, ...]:
    """``name`` and every ``trialproc`` module it imports, directly or not (sorted)."""
    seen: set[str] = set()
    todo = [name]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(module_imports(m))
    return tuple(sorted(seen))


def hash_modules(names: Iterable[str]) -> str:
    """SHA-256 over the source files of the named modules (read, not imported)."""
    h = hashlib.sha256()
    for name in sorted(set(names)):
        src = _source(name)
        h.update(name.encode())
        if src is not None:
            h.update(src.read_bytes())
    return h.hexdigest()
