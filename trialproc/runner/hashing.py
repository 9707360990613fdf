"""Content hashes for caching and provenance (a file's: :func:`trialproc.io.digest.sha256_file`), and the import
closure of a module."""

from __future__ import annotations

import ast
import hashlib
import json
from collections.abc import Iterable, Iterator
from functools import cache
from pathlib import Path
from typing import Any

__all__ = ["hash_json", "hash_modules", "module_closure", "module_imports", "direct_imports",
           "package_modules", "PACKAGE"]

PACKAGE = "trialproc"


def hash_json(obj: Any) -> str:
    """SHA-256 of the canonical JSON form of ``obj``."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


#: the folder of the package (its modules are found by path: finding them by the import system would run every
#: package's ``__init__`` on the way, seconds of imports for a closure)
_ROOT = Path(__file__).resolve().parents[1]


@cache
def _source(name: str) -> Path | None:
    """The source file of ``trialproc`` module ``name`` (found by path, nothing imported), or None."""
    parts = name.split(".")
    if parts[0] != PACKAGE or not all(p.isidentifier() for p in parts):
        return None
    base = _ROOT.joinpath(*parts[1:])
    for cand in (base / "__init__.py", base.with_suffix(".py")) if len(parts) > 1 else (_ROOT / "__init__.py",):
        if cand.is_file():
            return cand
    return None


def _is_package(name: str) -> bool:
    src = _source(name)
    return src is not None and src.name == "__init__.py"


def _import_targets(node: ast.AST, base: str) -> list[list[str]]:
    """The modules one import statement names: per imported name, the candidates (most specific first)."""
    if isinstance(node, ast.Import):
        return [[a.name] for a in node.names]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level:
        parts = base.split(".")
        parent = ".".join(parts[: len(parts) - node.level + 1])
        mod = f"{parent}.{node.module}" if node.module else parent
    else:
        mod = node.module or ""
    # ``from pkg import x``: the module pkg.x if there is one, else a name defined in pkg
    return [[f"{mod}.{a.name}", mod] for a in node.names]


def _statements(nodes: list[ast.stmt]) -> Iterator[ast.AST]:
    """Every statement in ``nodes`` and the blocks nested in them (an import is a statement: no expression
    needs a visit, a tenth of the nodes of ``ast.walk``)."""
    for node in nodes:
        yield node
        for block in ("body", "orelse", "finalbody", "handlers", "cases"):
            sub = getattr(node, block, None)
            if isinstance(sub, list):
                yield from _statements(sub)


def _ours(name: str) -> bool:
    return (name == PACKAGE or name.startswith(PACKAGE + ".")) and _source(name) is not None


@cache
def direct_imports(name: str) -> tuple[str, ...]:
    """The ``trialproc`` modules that module ``name`` names in its import statements (function bodies too).

    ``import a.b`` names ``a.b``; ``from a import b`` names ``a.b`` when that is
    a module, else ``a``. The packages Python runs on the way (``a``) are not
    counted: this is the import graph as written (for the architecture checks);
    :func:`module_imports` adds them.
    """
    src = _source(name)
    if src is None:
        return ()
    tree = ast.parse(src.read_bytes(), filename=str(src))
    base = name if _is_package(name) else name.rpartition(".")[0]
    found: set[str] = set()
    for node in _statements(tree.body):
        for candidates in _import_targets(node, base):
            hit = next((c for c in candidates if _ours(c)), None)
            if hit is not None:
                found.add(hit)
    found.discard(name)
    return tuple(sorted(found))


@cache
def module_imports(name: str) -> tuple[str, ...]:
    """The ``trialproc`` modules that importing module ``name`` may run (its imports anywhere in its source).

    :func:`direct_imports` plus every package on the way (``trialproc``,
    ``trialproc.io``), since Python runs its ``__init__`` first.
    """
    found: set[str] = set()
    for t in direct_imports(name):
        parts = t.split(".")
        found.update(".".join(parts[:k]) for k in range(1, len(parts) + 1))
    found.discard(name)
    return tuple(sorted(m for m in found if _source(m) is not None))


def package_modules(package: str = PACKAGE) -> tuple[str, ...]:
    """Every module of ``package`` and its sub-packages, from the files beside its ``__init__`` (none imported)."""
    init = _source(package)
    if init is None or init.name != "__init__.py":
        return ()
    root = init.parent
    names = []
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).with_suffix("").parts
        if "__pycache__" in rel or not all(part.isidentifier() for part in rel):
            continue
        names.append(".".join((package, *rel[:-1])) if rel[-1] == "__init__" else ".".join((package, *rel)))
    return tuple(names)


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
