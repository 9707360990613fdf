"""The README's performance table is the one the benchmark results make, and the timing harness works as documented."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


h = _load("_harness")
readme_table = _load("readme_table")


def test_readme_table_is_made_from_the_results() -> None:
    readme = readme_table.README.read_text(encoding="utf-8")
    block = readme_table.table(readme_table.load())
    assert block in readme, "README.md's performance table differs from bench/results/ (run bench/readme_table.py)"
    assert readme_table.main(["--check"]) == 0


def test_table_lists_every_row_of_every_result(tmp_path: Path) -> None:
    rep = h.Report("demo", "two rows")
    rep.row("first | measure", "1 s", "peer 2 s", "0.50 / 0.50 x", "python3 dev.py bench demo")
    rep.row("second", "3 s", "peer 3 s", "1.00 / 1.00 x", "python3 dev.py bench demo --x")
    rep.write(tmp_path)
    text = readme_table.table(readme_table.load(tmp_path))
    lines = text.splitlines()
    assert lines[0] == readme_table.START and lines[-1] == readme_table.END
    assert "| first \\| measure | 1 s | peer 2 s | 0.50 / 0.50 x | `python3 dev.py bench demo` |" in lines
    assert "| second | 3 s | peer 3 s | 1.00 / 1.00 x | `python3 dev.py bench demo --x` |" in lines
    # a README whose block differs is refused by --check's comparison
    stale = "intro\n" + text.replace("3 s", "2 s") + "\nafter\n"
    assert readme_table.splice(stale, text) == "intro\n" + text + "\nafter\n"


def test_splice_without_markers_is_refused() -> None:
    with pytest.raises(SystemExit, match="marker lines of the performance table are missing"):
        readme_table.splice("# README\nno table here\n", readme_table.table([]))


def _recorder(log: list[str], name: str, walls: list[float]) -> Any:
    def run() -> Any:
        log.append(name)
        return h.Run(walls.pop(0), 0.5, 10.0)

    return h.Case(name, run)


def test_alternate_warms_up_then_rotates_the_order() -> None:
    log: list[str] = []
    cases = [_recorder(log, n, [1.0] * 5) for n in "ABC"]
    runs = h.alternate(cases, rounds=3, warmup=1, progress=False)
    assert log == ["A", "B", "C", "A", "B", "C", "B", "C", "A", "C", "A", "B"]
    assert {k: len(v) for k, v in runs.items()} == {"A": 3, "B": 3, "C": 3}


def test_alternate_refuses_bad_settings() -> None:
    a = h.Case("A", lambda: h.Run(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="rounds must be >= 1"):
        h.alternate([a], rounds=0)
    with pytest.raises(ValueError, match="case names must be unique"):
        h.alternate([a, a], rounds=1)


def test_report_stats_ratio_and_json(tmp_path: Path) -> None:
    log: list[str] = []
    rep = h.Report("unit", "harness unit test")
    cases = [_recorder(log, "ours", [9.0, 1.0, 3.0, 2.0]), _recorder(log, "peer", [9.0, 4.0, 2.0, 8.0])]
    rep.add_runs(h.alternate(cases, rounds=3, warmup=1, progress=False))
    assert rep.stats("ours") == h.Stats(1.0, 2.0, 3.0)
    assert rep.stats("peer") == h.Stats(2.0, 4.0, 8.0)
    assert rep.ratio("ours", "peer") == (0.5, 0.5)
    assert h.fmt_ratio(rep.ratio("ours", "peer")) == "0.50 / 0.50 x"
    assert h.fmt_s(rep.stats("ours")) == "1.00 / 2.00 s"
    rep.row("m", "t", "p", "r", "c")
    doc = json.loads(rep.write(tmp_path).read_text())
    assert set(doc) == {"name", "description", "date", "machine", "load_average", "cases", "rows", "extra"}
    assert set(doc["machine"]) >= {"cores", "cpu", "memory_gb", "python", "platform"}
    assert set(doc["load_average"]) == {"before", "after"}
    ours = doc["cases"]["ours"]
    assert ours["runs"] == 3 and ours["wall_s_each"] == [1.0, 3.0, 2.0]  # the warm-up run (9 s) is not kept
    assert ours["wall_s"] == {"min": 1.0, "median": 2.0, "max": 3.0}
    assert ours["cpu_s"]["median"] == 0.5 and ours["peak_rss_mb"]["max"] == 10.0
    assert doc["rows"] == [{"measure": "m", "trialproc": "t", "peer": "p", "ratio": "r", "command": "c"}]


def test_commands_count_every_process() -> None:
    py = [sys.executable, "-c"]
    burn = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.05: pass\nprint('x 0.25')"
    case = h.commands("two", [[*py, burn], [*py, burn]], labels=["a", "b"],
                      parse=lambda out: {"printed": float(out.count("x 0.25"))})
    run = case.run()
    assert run.cpu_s >= 0.1  # both children's CPU time
    assert run.wall_s >= run.extra["a wall_s"] + run.extra["b wall_s"] > 0
    assert run.extra["printed"] == 2.0 and run.peak_rss_mb > 1.0
    at_once = h.commands("two at once", [[*py, burn], [*py, burn]], concurrent=True).run()
    assert at_once.cpu_s >= 0.1 and not at_once.extra


def test_stages_sum_their_parts_and_time_each() -> None:
    py = [sys.executable, "-c"]
    burn = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.05: pass\nprint('x 0.25')"
    case = h.stages("peer", [h.commands("at once", [[*py, burn], [*py, burn]], concurrent=True),
                             h.commands("after", [[*py, burn]], parse=lambda out: {"printed": float(out.count("x"))})])
    run = case.run()
    assert run.wall_s == pytest.approx(run.extra["at once wall_s"] + run.extra["after wall_s"])
    assert run.extra["after wall_s"] > 0.04 and run.extra["printed"] == 1.0
    assert run.cpu_s >= 0.15 and run.peak_rss_mb > 1.0


def test_a_failing_command_names_itself() -> None:
    case = h.command("fails", [sys.executable, "-c", "import sys; sys.stderr.write('broken input'); sys.exit(3)"])
    with pytest.raises(RuntimeError, match="fails: .* exited 3: broken input"):
        case.run()
    with pytest.raises(ValueError, match="labels: one per command"):
        h.commands("x", [["true"]], concurrent=True, labels=["a"])


def test_call_with_setup_times_only_the_work() -> None:
    import time

    def setup() -> int:
        time.sleep(0.2)
        return 1

    case = h.call("work", lambda x: time.sleep(0.01 * x), setup=setup)
    run = case.run()
    assert 0.01 <= run.wall_s < 0.2  # the 0.2 s setup is not in it
