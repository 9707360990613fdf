"""The shape of the package, checked from its source: no import cycle, no import up into the runner, thin stages.

The import graph is the one the cache keys are built from
(:func:`trialproc.runner.hashing.direct_imports`): every import statement,
function-local ones too, as written.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytest

from trialproc.runner.hashing import direct_imports, package_modules

ROOT = Path(__file__).resolve().parents[1]
STAGES_DIR = ROOT / "trialproc" / "runner" / "stages"
#: the most lines a function of a stage driver may have (def to last line)
MAX_STAGE_FUNCTION_LINES = 40


def _graph() -> dict[str, tuple[str, ...]]:
    return {m: direct_imports(m) for m in package_modules()}


def strongly_connected(graph: Mapping[str, Sequence[str]]) -> list[list[str]]:
    """The strongly connected components of a directed graph with more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def test_strongly_connected_finds_cycles_and_only_them() -> None:
    g = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": ["e"], "e": [], "f": ["f"]}
    assert strongly_connected(g) == [["a", "b", "c"]]  # a self-import is not a cycle between modules
    assert strongly_connected({"x": ["y"], "y": []}) == []


def test_the_import_graph_sees_function_local_and_relative_imports() -> None:
    g = _graph()
    assert len(g) > 100 and "trialproc.runner.core" in g
    # core imports the stage table inside run_pipeline only
    assert "trialproc.runner.table" in g["trialproc.runner.core"]
    assert "trialproc.runner.generation" in g["trialproc.runner.core"]


def test_no_import_cycle() -> None:
    cycles = strongly_connected(_graph())
    assert cycles == [], "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_nothing_outside_the_runner_and_the_cli_imports_the_runner() -> None:
    up = sorted(f"{m} imports {t}" for m, targets in _graph().items()
                if not m.startswith(("trialproc.runner", "trialproc.cli"))
                for t in targets if t == "trialproc.runner" or t.startswith("trialproc.runner."))
    assert up == [], "imports from a domain package up into the runner:\n" + "\n".join(up)


def _stage_modules() -> list[Path]:
    return sorted(p for p in STAGES_DIR.glob("*.py") if not p.name.startswith("_"))


def test_no_long_function_in_the_stage_drivers() -> None:
    assert _stage_modules(), "no stage driver found"
    long = []
    for path in sorted(STAGES_DIR.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = (node.end_lineno or node.lineno) - node.lineno + 1
                if n > MAX_STAGE_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert long == [], f"functions over {MAX_STAGE_FUNCTION_LINES} lines:\n" + "\n".join(long)


def test_one_stage_per_module_named_after_it() -> None:
    from trialproc.runner.table import STAGES

    wrong = []
    for path in _stage_modules():
        if path.name == "__init__.py":
            continue
        mod = f"trialproc.runner.stages.{path.stem}"
        module = __import__(mod, fromlist=["STAGES"])
        names = [s.name for s in getattr(module, "STAGES", ())]
        if names != [path.stem]:
            wrong.append(f"{path.name}: STAGES holds {names}, not [{path.stem!r}]")
        for s in getattr(module, "STAGES", ()):
            if s.run.__module__ != mod:
                wrong.append(f"{path.name}: {s.name} runs {s.run.__module__}.{s.run.__name__}")
    for name, s in STAGES.items():
        if s.run.__module__ != f"trialproc.runner.stages.{name}":
            wrong.append(f"table: {name} runs {s.run.__module__}.{s.run.__name__}")
    assert wrong == [], "\n".join(wrong)


@pytest.mark.parametrize("module", ["trialproc.runner.stage", "trialproc.runner.hashing"])
def test_the_contract_modules_import_no_stage(module: str) -> None:
    assert not any(t.startswith("trialproc.runner.stages") for t in direct_imports(module))
    assert "trialproc.runner.table" not in direct_imports(module)
