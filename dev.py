#!/usr/bin/env python3
"""Set up and run trialproc with nothing but python3.

    python3 dev.py demo      # set up, then process the sample trial
    python3 dev.py test      # set up, then run the test suite, ruff check and mypy --strict
    python3 dev.py test --all    # include the slow tests
    python3 dev.py test --no-gates tests/runner   # only the named tests (no ruff, no mypy)
    python3 dev.py bench NAME    # set up (with benchmark extras), run bench/NAME.py
    python3 dev.py bench all     # every benchmark (quick, honest settings), then the README's table

The environment lives in .venv/ (benchmarks: .venv-bench/, which also holds the peer tools they
compare against) and is updated when pyproject.toml changes.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
#: the benchmarks' peers (aniposelib pulls in its own OpenCV build) live in a separate environment
BENCH_VENV = ROOT / ".venv-bench"


def _bin(venv: Path) -> Path:
    return venv / ("Scripts" if os.name == "nt" else "bin")


BIN = _bin(VENV)
PY = BIN / "python"
SAMPLE = ROOT / "sample_data" / "tiny-trial"


def _stamp(extras: str) -> str:
    h = hashlib.sha256((ROOT / "pyproject.toml").read_bytes())
    h.update(extras.encode())
    return h.hexdigest()


def setup(extras: str = "test", env: Path = VENV) -> Path:
    """Create ``env`` and install trialproc (editable) with ``extras``; returns its python."""
    py = _bin(env) / "python"
    stamp_file = env / f".trialproc-{extras.replace(',', '-')}"
    want = _stamp(extras)
    if stamp_file.exists() and stamp_file.read_text() == want and py.exists():
        return py
    if not py.exists():
        print(f"creating {env.name} ...", flush=True)
        venv.EnvBuilder(with_pip=True).create(env)
    pip = [str(py), "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(pip + ["install", "--upgrade", "pip"], check=True)
    print(f"installing trialproc[{extras}] ...", flush=True)
    subprocess.run(pip + ["install", "-e", f".[{extras}]"], check=True, cwd=ROOT)
    stamp_file.write_text(want)
    return py


def run(cmd: list[str]) -> int:
    return subprocess.run(cmd, cwd=ROOT).returncode


#: the static gates of `test`: each must pass, like the tests
GATES = (
    ("ruff", ["-m", "ruff", "check", "trialproc", "tests"]),
    ("mypy", ["-m", "mypy", "--strict", "trialproc"]),
)


def test(rest: list[str]) -> int:
    """The test suite (pytest exit code 5, no test ran, is a failure), then the gates; 0 only if all pass."""
    py = setup("test,dev")
    marker = [] if "--all" in rest else ["-m", "not slow"]
    gates = "--no-gates" not in rest
    rest = [a for a in rest if a not in {"--all", "--no-gates"}]
    failed = []
    code = run([str(py), "-m", "pytest", "-q", *marker, *rest])
    if code == 5:
        print("error: no tests ran", file=sys.stderr)
    if code != 0:
        failed.append("pytest")
    for name, args in GATES if gates else ():
        print(f"{name} ...", flush=True)
        if run([str(py), *args]) != 0:
            failed.append(name)
    if failed:
        print(f"error: failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


#: the inputs `bench all` writes once (bench/_work/, kept between runs) before the timed benchmarks
BENCH_PREPARE: tuple[tuple[str, ...], ...] = (
    ("bench_video", "--prepare", "--durations", "30"),
    ("bench_end_to_end", "--prepare", "--duration", "90"),
)
#: what `bench all` runs: every benchmark through the harness, alternated rounds (3 or more; 2 of the 90 s trial), the
#: settings its README row states
BENCH_ALL: tuple[tuple[str, ...], ...] = (
    ("bench_posture", "--rounds", "5"),
    ("bench_bundle", "--rounds", "5"),
    ("bench_binary_reader", "--rounds", "3"),
    ("bench_ascii_reader", "--rounds", "3"),
    ("mii", "--rounds", "3"),
    ("deck_and_seakeeping", "--rounds", "3", "--minutes", "10"),
    ("biomech", "--rounds", "3"),
    ("static_capture", "--rounds", "3"),
    ("report", "--rounds", "3"),
    ("sync_accuracy", "--seeds", "3", "5", "7", "11"),
    ("bench_campaign", "--rounds", "3", "--trials", "2", "--duration", "20"),
    ("bench_video", "--rounds", "3", "--durations", "30"),
    # the 90 s LED stage, both layouts, inside the 90 s end-to-end runs: 2 rounds keep `bench all` near 20 minutes
    ("bench_end_to_end", "--rounds", "2", "--duration", "90", "--jobs", "3"),
)


def bench(rest: list[str]) -> int:
    """One benchmark (``NAME [ARGS]``), or ``all`` of them and then the README's performance table."""
    if not rest:
        print("usage: python3 dev.py bench NAME [ARGS] | all", file=sys.stderr)
        return 2
    py = setup("test,bench", BENCH_VENV)
    if rest[0] != "all":
        return run([str(py), str(ROOT / "bench" / f"{rest[0]}.py"), *rest[1:]])
    t0 = time.perf_counter()
    for name, *args in BENCH_PREPARE:
        if run([str(py), str(ROOT / "bench" / f"{name}.py"), *args]) != 0:
            print(f"error: preparing bench {name} failed", file=sys.stderr)
            return 1
    print(f"inputs ready ({time.perf_counter() - t0:.0f} s; written once, then reused)", flush=True)
    t_all = time.perf_counter()
    spent = []
    for name, *args in BENCH_ALL:
        t0 = time.perf_counter()
        print(f"== bench {name} {' '.join(args)}", flush=True)
        if run([str(py), str(ROOT / "bench" / f"{name}.py"), *args]) != 0:
            print(f"error: bench {name} failed", file=sys.stderr)
            return 1
        spent.append((name, time.perf_counter() - t0))
    print("\ntime per benchmark: " + ", ".join(f"{n} {s:.0f} s" for n, s in spent))
    print(f"all benchmarks: {time.perf_counter() - t_all:.0f} s")
    return run([str(py), str(ROOT / "bench" / "readme_table.py")])


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"demo", "test", "bench"}:
        print(__doc__)
        return 2
    what, rest = argv[0], argv[1:]
    if what == "demo":
        setup("test")
        return run([str(BIN / "trialproc"), "process", str(SAMPLE), *rest])
    if what == "test":
        return test(rest)
    return bench(rest)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
