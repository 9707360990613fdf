"""The sample trial's outputs change only where a reviewed change says so, shown against a reference.

``tests/data/sample_outputs/reference.json`` is the fingerprint (see
``tests/sample_outputs.py``) of ``sample_data/tiny-trial`` processed by the
commit that last recorded it (first the code before the stage refactor of
issue 14, commit 0712f0f). The guard below processes a copy with the current
code and compares.

Bit-exact (SHA-256 of every column's float64 values, NaNs canonical): every
``streams/*.parquet`` column, its units, frame, source and meta; every number
and string of ``sync.json``, ``sync_initial.json``, ``orientation.json``,
``static_com.json`` and ``summary.json``; the input hashes and stage list of
``provenance.json``; the values of ``calibration/*/*.toml``; the bytes of the
``diagnostics/`` images; each ``trial.mcap`` channel's schema, message count
and message data, and the file's time range; ``report.html``'s title, section
titles with their badges and its figure, SVG and table counts; the set of
files in ``out/`` (``cache/`` aside).

The guard processes the trial with one BLAS thread (``PINNED_THREADS`` of
``tests/sample_outputs.py``), as the reference was recorded: the bundle's and
OpenCV's linear algebra round their last bits differently with the OpenBLAS
thread count (1 thread against 2 moves the camera poses by 1e-15, the
identified gains by 1e-6 relative), so a bit-exact comparison holds for one
thread count and one CPU's BLAS kernels. Within a tolerance: the intrinsic
sigmas of the calibration (in the calibration files, ``orientation.json``
and ``summary.json``), relative 1e-12.

Not compared: the bytes of ``trial.mcap`` and ``report.html`` (their
structure is, and each MCAP channel's message data) and the report's byte
count in ``summary.json``; in ``provenance.json`` the versions and platform
(they describe the machine, not the outputs), the parameters and the stage
keys (the refactor types the parameters and keys the cache on the code, by
design); the stage cache; the run bookkeeping of ``summary.json`` beyond
each stage's status.

A difference that is a deliberate change goes into a topic file of
``tests/data/sample_outputs/accepted/`` with its reason (or the reference is
recorded again, saying so in the commit). Run the guard
alone with ``.venv/bin/python -m pytest -q tests/test_sample_outputs.py``, or
compare an already processed folder with ``.venv/bin/python
tests/sample_outputs.py compare TRIAL/out --limit 0``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "tiny-trial"


def _load_helper() -> ModuleType:
    spec = importlib.util.spec_from_file_location("sample_outputs", Path(__file__).with_name("sample_outputs.py"))
    if spec is None or spec.loader is None:
        raise ImportError("tests/sample_outputs.py not found")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("sample_outputs", module)  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


so = _load_helper()


# --------------------------------------------------------------------------- the guard


@pytest.fixture(scope="module")
def processed_sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the sample trial processed by the current code (once for this module), one BLAS thread."""
    import os
    import subprocess

    trial = tmp_path_factory.mktemp("sample-outputs") / "tiny-trial"
    shutil.copytree(SAMPLE, trial, ignore=shutil.ignore_patterns("out"))
    env = {**os.environ, **so.PINNED_THREADS}
    run = subprocess.run([sys.executable, "-m", "trialproc", "process", str(trial), "--quiet"], env=env,
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    return trial / "out"


def test_sample_trial_outputs_match_the_reference(processed_sample: Path) -> None:
    differences = so.compare_out_dir(processed_sample)
    listing = "\n  ".join(differences)
    assert differences == [], f"{len(differences)} difference(s) from the pre-refactor outputs:\n  {listing}"


# --------------------------------------------------------------------------- the reference itself


def test_reference_was_recorded_from_the_committed_sample_trial() -> None:
    ref = so.load_reference()
    inputs = ref["json"]["provenance.json"]["inputs"]
    assert len(inputs) == 12
    for rel, entry in inputs.items():
        data = (SAMPLE / rel).read_bytes()
        assert (hashlib.sha256(data).hexdigest(), len(data)) == (entry["sha256"], entry["bytes"]), rel


def test_reference_is_compact_and_covers_every_output() -> None:
    ref = so.load_reference()
    assert so.REFERENCE.stat().st_size < 400_000
    streams = [f for f in ref["files"] if f.startswith("streams/")]
    assert len(streams) == 26 and sorted(ref["streams"]) == streams
    assert sum(len(s["columns"]) for s in ref["streams"].values()) == 303
    assert set(ref["json"]) == {"sync.json", "sync_initial.json", "orientation.json", "static_com.json",
                                "summary.json", "provenance.json"}
    assert len(ref["calibration"]) == 3 and len(ref["binary"]) == 36
    assert ref["mcap"]["channels"]["/streams/simulation"]["messages"] == 2400
    assert len(ref["mcap"]["channels"]) == ref["json"]["summary.json"]["export_mcap"]["channels"] == 36
    assert ref["report"]["figures"] == 15 and "h2 Synchronisation ok" in ref["report"]["sections"]
    assert all(t.reason for t in so.TOLERANCES.values()) and all(so.ACCEPTED.values())


# --------------------------------------------------------------------------- the comparison catches what it must


def _write_stream(path: Path, columns: dict[str, np.ndarray], units: dict[str, str]) -> None:
    """A stream file laid out as ``trialproc.io.streams`` writes it."""
    fields = [pa.field(name, pa.float64(), metadata={b"unit": units[name].encode()}) for name in columns]
    meta = {b"trialproc": json.dumps({"frame": "ship", "source": "test", "meta": {}, "version": 1}).encode()}
    table = pa.Table.from_arrays([pa.array(v, pa.float64()) for v in columns.values()],
                                 schema=pa.schema(fields, metadata=meta))
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def _out_dir(root: Path, *, roll: np.ndarray | None = None, summary: dict[str, Any] | None = None) -> Path:
    t = np.arange(100) * 0.01
    _write_stream(root / "streams" / "deck.parquet",
                  {"t": t, "roll": np.sin(t) if roll is None else roll}, {"t": "s", "roll": "rad"})
    doc = summary if summary is not None else {"deck": {"rms": 0.25, "n": 100, "filter": "ideal"},
                                               "report": {"bytes": 1234}, "_run": {"trial": "x", "stages": {}}}
    (root / "summary.json").write_text(json.dumps(doc))
    (root / "cache").mkdir(exist_ok=True)
    (root / "cache" / "deck.json").write_text("{}")
    return root


def _diff(ref_dir: Path, act_dir: Path, **kw: Any) -> list[str]:
    result: list[str] = so.compare(_as_read_back(ref_dir), _as_read_back(act_dir), **kw)
    return result


def _as_read_back(out_dir: Path) -> Any:
    """A fingerprint as the committed reference is read: through JSON."""
    return json.loads(json.dumps(so.fingerprint(out_dir)))


@pytest.fixture
def ref_dir(tmp_path: Path) -> Path:
    return _out_dir(tmp_path / "ref")


def test_identical_outputs_compare_equal_whatever_the_cache_and_report_size(ref_dir: Path, tmp_path: Path) -> None:
    act = _out_dir(tmp_path / "act", summary={"deck": {"rms": 0.25, "n": 100.0, "filter": "ideal"},
                                              "report": {"bytes": 99}, "_run": {"trial": "x", "stages": {},
                                                                                "elapsed_s": 3.0}})
    (act / "cache" / "other.json").write_text("{}")
    assert _diff(ref_dir, act) == []


def test_one_ulp_in_one_stream_value_is_a_difference_located_in_its_rows(ref_dir: Path, tmp_path: Path) -> None:
    roll = np.sin(np.arange(100) * 0.01)
    roll[90] = np.nextafter(roll[90], 2.0)
    diff = _diff(ref_dir, _out_dir(tmp_path / "act", roll=roll))
    assert len(diff) == 1
    assert diff[0].startswith("streams/deck.parquet: roll: values differ from block 8/8 of the rows")


def test_a_stream_change_within_its_tolerance_passes_and_beyond_it_fails(ref_dir: Path, tmp_path: Path) -> None:
    tol = {"streams/deck.parquet:roll": so.Tolerance(1e-6, 0.0, "test")}
    small = _out_dir(tmp_path / "small", roll=np.sin(np.arange(100) * 0.01) + 1e-7)
    big = _out_dir(tmp_path / "big", roll=np.sin(np.arange(100) * 0.01) + 1e-5)
    assert _diff(ref_dir, small, tolerances=tol) == []
    assert _diff(ref_dir, small) != []
    (line,) = _diff(ref_dir, big, tolerances=tol)
    assert line.startswith("streams/deck.parquet: roll: outside tolerance (atol 1e-06, rtol 0): min 0.0 -> 1e-05")


def test_nan_payload_is_not_a_difference_but_a_new_nan_is(ref_dir: Path, tmp_path: Path) -> None:
    ref = _out_dir(tmp_path / "nan-ref", roll=np.where(np.arange(100) == 5, np.nan, np.sin(np.arange(100) * 0.01)))
    other_nan = np.sin(np.arange(100) * 0.01)
    other_nan[5] = -np.float64(np.nan)  # the sign bit set: another NaN bit pattern
    assert np.signbit(other_nan[5])
    assert _diff(ref, _out_dir(tmp_path / "nan-act", roll=other_nan)) == []
    (line,) = _diff(ref_dir, _out_dir(tmp_path / "act", roll=other_nan))
    assert line == "streams/deck.parquet: roll: values differ: nan 1 (reference 0)"


def test_json_numbers_strings_and_keys_are_compared(ref_dir: Path, tmp_path: Path) -> None:
    act = _out_dir(tmp_path / "act", summary={"deck": {"rms": 0.25000000000000006, "filter": "butter", "extra": 1},
                                              "report": {"bytes": 5}, "_run": {"trial": "x", "stages": {}}})
    assert _diff(ref_dir, act, accepted={}) == [
        "summary.json: deck.rms: 0.25000000000000006, reference 0.25 (d 5.55e-17)",
        "summary.json: deck.n: missing (reference 100)",
        'summary.json: deck.filter: "butter", reference "ideal"',
        "summary.json: deck.extra: unexpected (1)",
    ]
    assert _diff(ref_dir, act, accepted={"summary.json:deck.*": "test"}) == []


def test_a_missing_or_new_file_is_a_difference(ref_dir: Path, tmp_path: Path) -> None:
    act = _out_dir(tmp_path / "act")
    (act / "streams" / "deck.parquet").rename(act / "streams" / "deck2.parquet")
    assert _diff(ref_dir, act, accepted={}) == ["files: missing streams/deck.parquet",
                                                "files: unexpected streams/deck2.parquet"]
    assert _diff(ref_dir, act, accepted={"files:streams/deck*.parquet": "renamed in a test"}) == []


def _mcap(path: Path, rows: Iterator[tuple[str, int, bytes]]) -> None:
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        writer = Writer(fh)
        writer.start()
        schema = writer.register_schema(name="row", encoding="jsonschema", data=b"{}")
        ids: dict[str, int] = {}
        for topic, t_ns, data in rows:
            if topic not in ids:
                ids[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema)
            writer.add_message(ids[topic], log_time=t_ns, data=data, publish_time=t_ns)
        writer.finish()  # type: ignore[no-untyped-call]


def test_mcap_channels_counts_and_message_data_are_compared(ref_dir: Path, tmp_path: Path) -> None:
    act = _out_dir(tmp_path / "act")
    _mcap(ref_dir / "trial.mcap", iter([("/a", 1, b'{"x":1}'), ("/a", 2, b'{"x":2}'), ("/b", 2, b"{}")]))
    _mcap(act / "trial.mcap", iter([("/a", 1, b'{"x":1}'), ("/a", 2, b'{"x":3}')]))
    diff = _diff(ref_dir, act, accepted={})  # the real table accepts the count change of a new channel
    assert diff[0].startswith("trial.mcap: channels./a.data_sha256: ")
    assert diff[1].startswith("trial.mcap: channels./b: missing (reference ")
    assert diff[2] == "trial.mcap: messages: 2, reference 3 (d -1)"


def test_report_structure_is_compared(ref_dir: Path, tmp_path: Path) -> None:
    act = _out_dir(tmp_path / "act")
    page = "<title>r</title><h2>Sync<span class='badge'>ok</span></h2><figure><svg></svg></figure>"
    (ref_dir / "report.html").write_text(page)
    (act / "report.html").write_text(page.replace("ok", "warn") + "<!-- a comment is not structure -->")
    assert _diff(ref_dir, act, accepted={}) == ['report.html: sections.0: "h2 Sync warn", reference "h2 Sync ok"']


def test_the_command_line_records_and_compares(ref_dir: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    reference = tmp_path / "reference.json"
    assert so.main(["record", str(ref_dir), "--reference", str(reference)]) == 0
    assert so.main(["compare", str(ref_dir), "--reference", str(reference)]) == 0
    assert "outputs match the reference" in capsys.readouterr().out
    act = _out_dir(tmp_path / "act", roll=np.cos(np.arange(100) * 0.01))
    assert so.main(["compare", str(act), "--reference", str(reference)]) == 1
    out = capsys.readouterr().out
    assert "streams/deck.parquet: roll: values differ from block 1/8" in out and "1 difference(s)" in out


def test_a_folder_that_is_not_a_processed_trial_is_refused(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no summary.json; is this the out/ folder of a processed trial"):
        so.fingerprint(tmp_path)


def test_a_reference_of_another_format_is_refused(ref_dir: Path) -> None:
    doc = _as_read_back(ref_dir)
    assert so.compare({**doc, "format": 0}, doc) == ["fingerprint format 1 != reference format 0"]
