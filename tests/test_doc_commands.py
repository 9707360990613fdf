"""Every ``trialproc`` command documented in README.md and docs/*.md runs (issue 18).

Commands are taken from fenced blocks (a line starting with ``trialproc``,
with its indented continuation lines) and from inline code spans whose first
argument is not an option (``trialproc report TRIAL``; a span naming an
option alone, ``trialproc inspect --rate-hz``, is prose). A synopsis is
expanded into runs: the command with every optional ``[...]`` group left
out, then each group in turn (its first alternative, then each other
alternative of an ``a | b`` group or an ``a|b`` word). Placeholders
(``TRIAL_DIR``, ``FILE``, ``KG`` ...) stand for small real inputs made here:
the sample trial's ship log as an IMU-only trial, processed once; a deck
motion CSV; the sample trial's chessboard video. Every run must exit 0.

Runs that need the whole sample trial processed (a camera export, the report
of a full trial) or write a full-size synthetic trial are marked slow.
"""

from __future__ import annotations

import itertools
import re
import shlex
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from trialproc.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SAMPLE = ROOT / "sample_data" / "tiny-trial"

#: documented runs that cannot run here, with why (each must still be documented: see the test below)
NOT_RUN = {
    "trialproc campaign ROOT --scheduler tcp://head:8786": "a Dask cluster at the reader's own address",
    "trialproc init trial-2010-06-12a": "the walk-through of the reader's own recording (docs/real-trial.md)",
    "trialproc process trial-2010-06-12a": "the same",
}
#: documented sub-commands not run here, with why
NOT_RUN_COMMANDS: dict[str, str] = {}
#: placeholders -> what stands for them (names of the ``inputs`` fixture, or literal values)
VALUES = {
    "KG": "77.3", "M": "1.754", "P": "6.0", "N": "1", "HZ": "100", "ID": "00500A1B", "HS": "1.0", "TP": "6.0",
    "HS_M": "1.0", "TP_S": "6.0", "X": "0", "Y": "0", "Z": "0", "DEG": "1", "STAGE": "deck_motion",
    "YYYY-MM-DD": "2010-06-12", "LABEL": "doc", "CAMERA_ID": "cam1", "ADDRESS": "local", "TERM": "k3", "W": "5",
}
#: values for documented options given without one (a table's short synopsis), where the option has no default
OPTION_VALUES = {"--rows": "6", "--cols": "9", "--square-m": "0.025", "--library": "DIR", "--out": "FILE",
                 "--wn": "2.02", "--zeta": "1.06", "--third-pole": "-6", "--b-over-h": "0.25", "--d-over-h": "0.17",
                 "--mu": "0.7", "--facing-deg": "90", "--seed": "2", "--duration": "16", "--width": "320",
                 "--height": "240", "--hs": "1.0", "--tp": "6.0"}
#: a documented value the inputs here cannot meet: runs with another value are left out (why)
FIXED = {"--pattern": ("chessboard", "the calibration media here is a chessboard video")}
#: a run needing one of these is slow: the whole sample trial, a synthetic trial, a campaign (worker processes
#: or a Dask cluster starting), a rerun of the pipeline (the inputs fixture runs it once), a report rebuilt
SLOW = {"sample_trial", "OUT_DIR", "campaign", "rerun", "report"}


@dataclass(frozen=True)
class Documented:
    """One documented command: where it is and its text (continuation lines joined)."""

    where: str
    text: str


def _fenced(path: Path, text: str) -> Iterator[Documented]:
    for block in re.finditer(r"^```[a-z]*\n(.*?)^```", text, re.S | re.M):
        lines = block.group(1).splitlines()
        start = text[: block.start()].count("\n") + 2
        for i, line in enumerate(lines):
            if not line.startswith("trialproc "):
                continue
            more = itertools.takewhile(lambda s: s.startswith((" ", "\t")) and s.strip(), lines[i + 1:])
            joined = " ".join([line, *(m.strip() for m in more)])
            yield Documented(f"{path.name}:{start + i}", joined.split("  #", 1)[0].strip())


def _inline(path: Path, text: str) -> Iterator[Documented]:
    for m in re.finditer(r"`(trialproc [^`]+)`", text):
        words = m.group(1).replace("\\|", "|").split()
        rest = words[2:] if words[1] != "model" else words[3:]
        if rest and not rest[0].startswith(("-", "...", "[")):
            yield Documented(f"{path.name}:{text[: m.start()].count(chr(10)) + 1}", m.group(1).replace("\\|", "|"))


def documented_commands() -> list[Documented]:
    """Every documented command of README.md and docs/*.md, in file order."""
    out: list[Documented] = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        out += [*_fenced(path, text), *_inline(path, text)]
    return out


# ----------------------------------------------------------------------------- synopsis -> runs


@dataclass
class Group:
    """``[a | b]`` (optional) or ``(a | b)`` (one of them required): its alternatives, each a list of items."""

    alternatives: list[list[Any]]
    required: bool


def _parse(tokens: list[str]) -> list[Any]:
    """Tokens -> a list of words and :class:`Group`; ``tokens`` is consumed up to a closing bracket."""
    out: list[Any] = []
    while tokens:
        tok = tokens.pop(0)
        if tok in ("[", "("):
            alts: list[list[Any]] = [[]]
            for item in _parse(tokens):
                if item == "|":
                    alts.append([])
                else:
                    alts[-1].append(item)
            if tokens and tokens[0] in ("]", ")"):
                tokens.pop(0)
            out.append(Group(alts, tok == "("))
        elif tok in ("]", ")"):
            tokens.insert(0, tok)
            return out
        else:
            out.append(tok)
    return out


def _words(items: list[Any], pick: dict[int, int], counter: list[int], nested: bool = False) -> list[str]:
    """The words of ``items``: each top-level group's chosen alternative (``pick``), else left out (a required
    group: its first); groups inside a chosen alternative are taken whole (their first alternative)."""
    words: list[str] = []
    for item in items:
        if not isinstance(item, Group):
            words.append(item)
            continue
        k = counter[0]
        counter[0] += 1
        choice = 0 if nested else pick.get(k, 0 if item.required else None)
        for a, alt in enumerate(item.alternatives):
            got = _words(alt, pick, counter, nested=True)
            if a == choice:
                words += got
    return words


def _groups(items: list[Any]) -> list[tuple[int, int]]:
    """(index, number of alternatives) of every top-level group, indices as :func:`_words` counts them."""
    found: list[tuple[int, int]] = []
    counter = 0

    def walk(seq: list[Any], top: bool) -> None:
        nonlocal counter
        for item in seq:
            if isinstance(item, Group):
                if top:
                    found.append((counter, len(item.alternatives)))
                counter += 1
                for alt in item.alternatives:
                    walk(alt, False)

    walk(items, True)
    return found


def runs(text: str) -> list[list[str]]:
    """The runs of a synopsis (module docstring), each a list of words (placeholders not yet filled)."""
    spaced = re.sub(r"([\[\]()])", r" \1 ", text)
    tokens = [t for t in spaced.split() if t not in ("...", "trialproc")]
    tokens = [t for t in tokens if not t.endswith("...") or t == "MEDIA..."]
    items = _parse(tokens)
    variants = [_words(items, {}, [0])]
    for k, n in _groups(items):
        variants += [_words(items, {k: a}, [0]) for a in range(n)]
    out: list[list[str]] = []
    for words in variants:  # a word a|b: its first choice, then each other one
        for j, w in enumerate(words):
            if "|" in w and not w.startswith("-"):
                for alt in w.split("|")[1:]:
                    out.append([*words[:j], alt, *words[j + 1:]])
        out.append([w.split("|")[0] if "|" in w and not w.startswith("-") else w for w in words])
    unique: list[list[str]] = []
    for r in out:
        if r not in unique:
            unique.append(r)
    return unique


# ----------------------------------------------------------------------------- inputs


def _motion_csv(path: Path) -> Path:
    t = np.arange(0, 60, 0.02)
    rows = ["t,roll,pitch,yaw,acc_x,acc_y,acc_z"]
    rows += [f"{v:.2f},{0.08 * np.sin(v):.5f},{0.02 * np.cos(v):.5f},0,0,{1.2 * np.sin(v + 0.3):.5f},"
             f"{0.1 * np.sin(v):.5f}" for v in t]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory, shared_data: Path) -> dict[str, Path]:
    """Small real inputs for the placeholders, made once for this module."""
    import importlib.util

    from trialproc.io.streams import read_stream, write_stream

    base = tmp_path_factory.mktemp("doc")
    trial = base / "trial"
    trial.mkdir()
    spec = importlib.util.spec_from_file_location("_shared_conftest", Path(__file__).parent / "conftest.py")
    assert spec is not None and spec.loader is not None
    shared = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(shared)
    pipeline = shared.write_imu_only_trial(trial)
    assert main(["process", str(trial), "--pipeline", str(pipeline), "--quiet"]) == 0
    root = base / "campaign"
    shutil.copytree(trial, root / "t1", ignore=shutil.ignore_patterns("out"))
    (root / "t1" / "trial.toml").write_text((trial / "trial.toml").read_text() + '\n')
    deck = base / "deck.parquet"
    write_stream(read_stream(trial / "out" / "streams" / "ship_at_subject.parquet"), deck)
    import csv

    with open(base / "deck.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        s = read_stream(deck)
        w.writerow(["t", "roll", "acc_y", "acc_z"])
        w.writerows(zip(s.t, s.column("roll"), s.column("acc_y"), s.column("acc_z"), strict=True))
    spectra = base / "spectra.csv"
    omega = np.linspace(0.2, 3.0, 60)
    spectra.write_text("omega,sliding_port\n" + "\n".join(f"{w:.4f},{0.01 * np.exp(-(w - 1) ** 2):.6g}"
                                                            for w in omega) + "\n")
    from trialproc.io.markers import read_markers, write_markers_csv

    frames, markers, _ = read_markers(ROOT / "tests" / "biomech" / "data" / "peer_c3d_float.c3d")
    per_unit = {}
    for unit, scale in (("m", 1.0), ("cm", 100.0), ("mm", 1000.0)):  # the same body, its CSV in each unit
        per_unit[f"markers_{unit}"] = write_markers_csv(base / f"markers_{unit}.csv", frames, markers * scale)
    case = base / "case.toml"
    case.write_text('[subject]\nmass_kg = 77.3\nheight_m = 1.754\n[input]\nkind = "step"\nphi_deg = 1.0\n')
    # calibrate's media: OpenCV's chessboard photographs (they pass every quality gate), and a library holding an
    # entry of the camera for `calibrate --check`
    boards = base / "chessboard"
    boards.mkdir()
    for p in sorted((shared_data / "opencv-chessboard").glob("left*.jpg")):
        shutil.copy2(p, boards / p.name)
    library = base / "library"
    assert main(["calibrate", "cam1", str(boards), "--library", str(library), "--date", "2010-06-01", "--rows", "6",
                 "--cols", "9", "--square-m", "0.025", "--quiet"]) == 0
    # the sample trial's files are copied: a documented command never gets a path inside the repository to write
    copies = base / "copies"
    copies.mkdir()
    for rel in ("imu/ship_mtig_00500A1B.txt", "imu/person_xbus.mtb", "calib/cam1_chessboard.avi"):
        shutil.copy2(SAMPLE / rel, copies / Path(rel).name)
    return {"TRIAL_DIR": trial, "TRIAL": trial, "ROOT": root, "FILE": copies / "ship_mtig_00500A1B.txt",
            "imu/ship.mtb": copies / "person_xbus.mtb", "MOTION.csv": _motion_csv(base / "motion.csv"),
            "deck.parquet": deck, "deck.csv": base / "deck.csv", "SPECTRA.csv": spectra, "case.toml": case,
            "MARKERS": ROOT / "tests" / "biomech" / "data" / "peer_c3d_float.c3d",
            "MEDIA...": copies / "cam1_chessboard.avi", "NAME": pipeline, "base": base,
            "boards": boards, "library": library, **per_unit}


#: what a placeholder stands for after a given option, where it differs from the placeholder's own input
AFTER = {("--pipeline", "FILE"): "NAME", ("--input", "FILE"): "deck.csv"}


def _fill(words: list[str], inputs: dict[str, Path], tmp: Path, sample_trial: Path | None) -> list[str]:
    out: list[str] = []
    for w in words:
        w = AFTER.get((out[-1], w), w) if out else w
        if out[-1:] == ["--library"] and "--check" in words:  # the library holding the entry to check
            out.append(str(inputs["library"]))
        elif out and out[-1] in ("--out", "--library"):  # whatever the placeholder, a new path in this test's folder
            out.append(str(tmp / ("out.parquet" if w == "result.parquet" else f"out_{len(out)}")))
        elif w in ("sample_data/tiny-trial", "TRIAL_DIR", "TRIAL") and sample_trial is not None:
            out.append(str(sample_trial))
        elif w == "TRIAL_DIR" and words[:1] == ["init"]:  # a folder of recordings without its trial.toml
            shutil.copytree(inputs[w], tmp / "trial", ignore=shutil.ignore_patterns("out"))
            (tmp / "trial" / "trial.toml").unlink()
            out.append(str(tmp / "trial"))
        elif w == "MEDIA..." and words[:1] == ["calibrate"]:
            out.append(str(inputs["boards"]))
        elif w in ("TRIAL_DIR", "TRIAL"):  # a copy of the processed trial each: runs do not see each other's
            shutil.copytree(inputs[w], tmp / "trial")
            out.append(str(tmp / "trial"))
        elif w == "MARKERS" and "--unit" in words:
            out.append(str(inputs[f"markers_{words[words.index('--unit') + 1]}"]))
        elif w in ("OUT_DIR", "DIR", "result.parquet"):
            # an output is always a new path of this test's own: never one of the inputs
            out.append(str(tmp / ("out.parquet" if w == "result.parquet" else f"out_{len(out)}")))
        elif w in inputs:
            out.append(str(inputs[w]))
        elif w in VALUES:
            out.append(VALUES[w])
        else:
            out.append(w)
    return out


def _complete(words: list[str]) -> list[str] | None:
    """``words`` with a value after each option documented without one (:data:`OPTION_VALUES`, else the
    option's default or first choice, from the parser itself); None when :data:`FIXED` rules the run out."""
    import argparse

    from trialproc.cli import build_parser

    parser: Any = build_parser()
    for w in words[:2]:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        if sub is None or w not in sub.choices:
            break
        parser = sub.choices[w]
    out: list[str] = []
    for i, w in enumerate(words):
        out.append(w)
        if w in FIXED and i + 1 < len(words) and words[i + 1] != FIXED[w][0]:
            return None
        action = parser._option_string_actions.get(w)
        if action is None or action.nargs == 0:
            continue
        nxt = words[i + 1] if i + 1 < len(words) else "--"
        if not nxt.startswith("--"):
            continue
        value = OPTION_VALUES.get(w) or action.default or (list(action.choices)[0] if action.choices else None)
        assert value is not None, f"no value for {w}: add it to OPTION_VALUES"
        out += [str(v) for v in value] if isinstance(value, list) else [str(value)]
    return out


def _needs(words: list[str]) -> set[str]:
    need = set()
    if "sample_data/tiny-trial" in words or "anipose" in words:
        need.add("sample_trial")
    if words[:1] == ["synth"]:
        need.add("OUT_DIR")
    if words[:1] in (["campaign"], ["report"]):
        need.add(words[0])
    if words[:1] == ["process"]:  # the inputs fixture has processed the trial once already
        need.add("rerun")
    if "--nonlinear" in words:  # the nonlinear plant integrates step by step: 10-20 s a run
        need.add("rerun")
    return need


def _all_runs() -> list[tuple[str, list[str]]]:
    out = []
    for d in documented_commands():
        if d.text in NOT_RUN:
            continue
        for r in runs(d.text):
            if r[:1] and r[0] in NOT_RUN_COMMANDS:
                continue
            done = _complete(r)
            if done is not None and done not in (x for _, x in out):
                out.append((d.where, done))
    return out


_RUNS = _all_runs()


def _param(where: str, words: list[str]) -> Any:
    marks = [pytest.mark.slow] if _needs(words) & SLOW else []
    return pytest.param(words, id=f"{where}: {' '.join(words)}"[:150], marks=marks)


def test_the_docs_document_commands() -> None:
    found = documented_commands()
    assert len(found) >= 20
    texts = {d.text for d in found}
    assert set(NOT_RUN) <= texts, "a NOT_RUN entry no longer documented: " + str(set(NOT_RUN) - texts)
    assert len(_RUNS) >= 40


def test_a_synopsis_expands_into_runs() -> None:
    got = runs("trialproc mii M.csv --h 1 [--json] [--welch | --spectra S.csv [--heel-deg 0]] [--unit m|cm]")
    base = ["mii", "M.csv", "--h", "1"]
    assert got == [base, [*base, "--json"], [*base, "--welch"], [*base, "--spectra", "S.csv", "--heel-deg", "0"],
                   [*base, "--unit", "cm"], [*base, "--unit", "m"]]
    got = runs("trialproc model simulate [c.toml] (--step-deg 5 | --input d.csv) --out r.parquet")
    assert got == [["model", "simulate", "--step-deg", "5", "--out", "r.parquet"],
                   ["model", "simulate", "c.toml", "--step-deg", "5", "--out", "r.parquet"],
                   ["model", "simulate", "--input", "d.csv", "--out", "r.parquet"]]


@pytest.fixture(scope="module")
def sample_trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sample trial processed (a copy): for the runs that need cameras (slow)."""
    dest = tmp_path_factory.mktemp("sample") / "tiny-trial"
    assert main(["process", str(SAMPLE), "--out", str(dest), "--quiet"]) == 0
    return dest


@pytest.mark.parametrize("words", [_param(w, r) for w, r in _RUNS])
def test_documented_command_runs(words: list[str], inputs: dict[str, Path], tmp_path: Path,
                                 request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    # the user's calibration library is this test's own (calibrate writes there without --library)
    monkeypatch.setenv("TRIALPROC_CALIBRATION", str(inputs["library"]))
    full = request.getfixturevalue("sample_trial") if "sample_trial" in _needs(words) else None
    argv = _fill(words, inputs, tmp_path, full)
    if argv[:1] == ["synth"]:  # a small trial (the defaults write a minute of 1920x1080 video)
        argv += [x for o, v in (("--duration", "16"), ("--width", "320"), ("--height", "240")) if o not in argv
                 for x in (o, v)]
    before = {p: p.stat().st_mtime_ns for p in (SAMPLE / "imu").iterdir()}
    code = main([*argv, "--quiet"])
    assert code == 0, f"exit {code}: trialproc {shlex.join(argv)}"
    assert {p: p.stat().st_mtime_ns for p in (SAMPLE / "imu").iterdir()} == before, "the sample trial was written"
