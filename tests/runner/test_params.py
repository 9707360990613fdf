"""Typed parameters: a pipeline's ``[params.<stage>]`` tables and the manifest refuse what they do not know.

The pipeline files list every parameter of every stage they run, with its
default: checked here against the stages' dataclasses, so the files cannot
drift from the code.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import tomllib
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import pytest

from trialproc.errors import ManifestError
from trialproc.manifest import load_manifest, parse_manifest
from trialproc.resources import pipeline_dir
from trialproc.runner.core import run_pipeline
from trialproc.runner.pipeline import load_pipeline
from trialproc.runner.stage import NoParams, params_to_dict, parse_params
from trialproc.runner.table import STAGES

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_MANIFEST = ROOT / "sample_data" / "tiny-trial" / "trial.toml"
PIPELINES = sorted(pipeline_dir().glob("*.toml"))


@dataclass(frozen=True)
class Inner:
    """A nested table."""

    threshold: float = 40.0
    step: tuple[int, int] = (1, 2)


@dataclass(frozen=True)
class Outer:
    """Every kind of annotation a stage's parameters use."""

    n: int = 3
    gain: float = 0.5
    on: bool = False
    name: str = "x"
    mode: Literal["a", "b"] = "a"
    limit: float | None = None
    sizes: tuple[float, ...] = ()
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        if self.n < 0:
            raise ValueError("n must be >= 0")


def test_parse_params_converts_and_keeps_defaults() -> None:
    p = parse_params(Outer, {"n": 4, "gain": 2, "sizes": [1, 2.5], "inner": {"step": [2, 3]}, "limit": 1})
    assert p == Outer(n=4, gain=2.0, sizes=(1.0, 2.5), inner=Inner(step=(2, 3)), limit=1.0)
    assert isinstance(p.gain, float) and isinstance(p.limit, float)
    assert parse_params(Outer, None) == Outer() and parse_params(NoParams, {}) == NoParams()
    assert params_to_dict(p)["inner"] == {"threshold": 40.0, "step": (2, 3)}


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"m": 1}, r"params.s.m: expected a known parameter \(gain, inner, limit, mode, n, name, on, sizes\); got 1"),
        ({"inner": {"thresold": 1.0}}, r"params.s.inner.thresold: expected a known parameter \(step, threshold\)"),
        ({"inner": 5}, r"params.s.inner: expected a table of Inner keys; got 5"),
        ({"n": 2.5}, r"params.s.n: expected an integer; got 2.5"),
        ({"n": True}, r"params.s.n: expected an integer; got True"),
        ({"gain": "high"}, r"params.s.gain: expected a number; got 'high'"),
        ({"gain": False}, r"params.s.gain: expected a number; got False"),
        ({"on": 1}, r"params.s.on: expected true or false; got 1"),
        ({"name": 3}, r"params.s.name: expected a string; got 3"),
        ({"mode": "c"}, r"params.s.mode: expected one of 'a', 'b'; got 'c'"),
        ({"limit": "none"}, r"params.s.limit: expected float or NoneType; got 'none'"),
        ({"sizes": 1.0}, r"params.s.sizes: expected a list; got 1.0"),
        ({"sizes": [1.0, "x"]}, r"params.s.sizes\[1\]: expected a number; got 'x'"),
        ({"inner": {"step": [1, 2, 3]}}, r"params.s.inner.step: expected a list of 2 values; got \[1, 2, 3\]"),
        ({"n": -1}, r"params.s: expected n must be >= 0"),
    ],
)
def test_parse_params_names_the_bad_key(values: dict[str, Any], match: str) -> None:
    with pytest.raises(ManifestError, match=match):
        parse_params(Outer, values, prefix="params.s")


def test_parse_params_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ManifestError, match=r"p.toml: params.s.m: expected a known parameter"):
        parse_params(Outer, {"m": 1}, where=tmp_path / "p.toml", prefix="params.s")


@pytest.fixture
def sample_manifest_only(tmp_path: Path) -> Path:
    """The sample trial's manifest alone (no data files: nothing can run by mistake)."""
    (tmp_path / "trial.toml").write_text(SAMPLE_MANIFEST.read_text())
    return tmp_path


@pytest.mark.parametrize(
    ("table", "line", "match"),
    [
        ("video_leds.track", "thresold = 30.0",
         r"p.toml: params.video_leds.track.thresold: expected a known parameter \(.*threshold.*\); got 30.0"),
        ("orientation", "max_point = 10", r"p.toml: params.orientation.max_point: expected a known parameter"),
        ("orientation", "max_points = 1.5", r"p.toml: params.orientation.max_points: expected an integer; got 1.5"),
        ("static_com.detect", 'min_count = "one"', r"params.static_com.detect.min_count: expected an integer"),
    ],
)
def test_a_real_pipeline_refuses_an_unknown_or_mistyped_key(sample_manifest_only: Path, table: str, line: str,
                                                           match: str) -> None:
    stages = load_pipeline("onboard_trial").stages
    p = sample_manifest_only / "p.toml"
    p.write_text(f'[pipeline]\nname = "p"\nstages = {list(stages)!r}\n[params.{table}]\n{line}\n'.replace("'", '"'))
    m = load_manifest(sample_manifest_only, check_files=False)
    with pytest.raises(ManifestError, match=match):
        run_pipeline(m, load_pipeline(p))
    assert not (sample_manifest_only / "out").exists()


def _tables(doc: dict[str, Any], prefix: str = "") -> Iterator[tuple[str, tuple[str | int, ...]]]:
    """Every table of a TOML document (arrays of tables and inline tables too): its key and where it is."""
    for k, v in doc.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            yield key, (k,)
            yield from ((kk, (k, *where)) for kk, where in _tables(v, key))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                if isinstance(x, dict):
                    yield f"{key}[{i}]", (k, i)
                    yield from ((kk, (k, i, *where)) for kk, where in _tables(x, f"{key}[{i}]"))


def test_every_manifest_table_refuses_an_unknown_key() -> None:
    doc = tomllib.loads(SAMPLE_MANIFEST.read_text())
    found = list(_tables(doc))
    assert len(found) >= 15  # the sample trial uses every section
    for key, where in found:
        bad = copy.deepcopy(doc)
        t: Any = bad
        for w in where:
            t = t[w]
        t["colour"] = "red"
        # static.videos maps camera ids to files: an unknown camera is refused as such
        match = (r"static.videos: expected a table camera id \(cam1, cam2, cam3\)" if key == "static.videos"
                 else re.escape(f"trial.toml: {key}.colour: expected one of the known keys"))
        with pytest.raises(ManifestError, match=match):
            parse_manifest(bad, SAMPLE_MANIFEST, check_files=False)


# --- the pipeline files list every parameter with its default ------------------------------------------------


def _commented_keys(text: str) -> dict[str, set[str]]:
    """``# key = ...`` lines (parameters whose default is unset, which TOML cannot write) per ``[params.x]`` table."""
    found: dict[str, set[str]] = {}
    table = ""
    for line in text.splitlines():
        head = re.match(r"^\[params\.([\w.]+)\]", line)
        if head:
            table = head.group(1)
        elif table and (m := re.match(r"^#\s*(\w+)\s*=", line)):
            found.setdefault(table, set()).add(m.group(1))
    return found


def _plain(v: Any) -> Any:
    return [_plain(x) for x in v] if isinstance(v, tuple | list) else v


def _compare(cls: type, given: dict[str, Any], table: str, unset: dict[str, set[str]]) -> list[str]:
    """What differs between a pipeline's ``[params.<table>]`` and the defaults of ``cls``."""
    problems = [f"[params.{table}] {k}: not a parameter of the stage" for k in sorted(set(given) - {
        f.name for f in dataclasses.fields(cls)})]
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default  # type: ignore[misc]
        if dataclasses.is_dataclass(hints[f.name]):
            sub = given.get(f.name)
            if not isinstance(sub, dict):
                problems.append(f"[params.{table}.{f.name}] missing")
            else:
                problems += _compare(hints[f.name], sub, f"{table}.{f.name}", unset)
        elif default is None:
            if f.name not in unset.get(table, set()) or f.name in given:
                problems.append(f"[params.{table}] {f.name}: unset by default: list it as a comment '# {f.name} = '")
        elif f.name not in given:
            problems.append(f"[params.{table}] {f.name}: missing (default {default!r})")
        elif _plain(given[f.name]) != _plain(default) or type(_plain(given[f.name])) is not type(_plain(default)):
            problems.append(f"[params.{table}] {f.name} = {given[f.name]!r}, but the default is {default!r}")
    return problems


@pytest.mark.parametrize("path", PIPELINES, ids=lambda p: p.stem)
def test_pipeline_file_lists_every_parameter_with_its_default(path: Path) -> None:
    pipe = load_pipeline(path)
    unset = _commented_keys(path.read_text())
    problems = [f"[params.{n}]: not a stage of the pipeline" for n in sorted(set(pipe.params) - set(pipe.stages))]
    for name in pipe.stages:
        cls = STAGES[name].params
        if not dataclasses.fields(cls):
            assert name not in pipe.params, f"{path.name}: {name} has no parameters"
            continue
        problems += _compare(cls, dict(pipe.params.get(name, {})), name, unset)
    assert problems == [], f"{path.name}:\n" + "\n".join(problems)
    # and the file as a whole parses into the defaults
    for name in pipe.stages:
        assert parse_params(STAGES[name].params, pipe.params.get(name)) == STAGES[name].params()


@pytest.mark.parametrize("path", PIPELINES, ids=lambda p: p.stem)
def test_pipeline_names_known_stages_and_ends_with_the_report(path: Path) -> None:
    pipe = load_pipeline(path)
    assert [s for s in pipe.stages if s not in STAGES] == []
    assert pipe.stages[-1] == "report" and pipe.name == path.stem
