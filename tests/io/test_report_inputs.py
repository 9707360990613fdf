"""What the report is given: out/'s streams and JSON documents, read in one place."""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest

from trialproc.errors import FormatError
from trialproc.io.report_inputs import read_json_document, read_report_inputs
from trialproc.io.streams import read_streams, write_stream
from trialproc.manifest import parse_manifest
from trialproc.types import Stream

MANIFEST = {"trial": {"id": "t1", "date": dt.date(2010, 6, 12)},
            "subject": {"mass_kg": 70.0, "height_m": 1.7}, "imu": [{"id": "ship", "file": "ship.txt"}]}


def _stream(v: float) -> Stream:
    t = np.arange(4.0)
    return Stream.from_arrays(t, {"a": v + t}, {"a": "m"}, frame="ship", source="s")


def test_streams_of_a_folder_by_name(tmp_path):
    assert read_streams(tmp_path / "streams") == {}
    for name, v in (("b", 2.0), ("a", 1.0)):
        write_stream(_stream(v), tmp_path / "streams" / f"{name}.parquet")
    (tmp_path / "streams" / "notes.txt").write_text("not a stream")
    got = read_streams(tmp_path / "streams")
    assert list(got) == ["a", "b"] and got["b"].column("a")[0] == 2.0


def test_report_inputs_from_out(tmp_path):
    m = parse_manifest(MANIFEST, tmp_path / "trial.toml", check_files=False)
    out = tmp_path / "out"
    write_stream(_stream(0.0), out / "streams" / "phi.parquet")
    (out / "sync.json").write_text(json.dumps({"reference": "ship", "clocks": {}}))
    r = read_report_inputs(m, {"deck_motion": {"band_hz": [0.05, 2.0]}}, version="9.9")
    assert r.trial_id == "t1" and r.version == "9.9" and list(r.streams) == ["phi"]
    assert r.sync == {"reference": "ship", "clocks": {}} and r.orientation is None  # an IMU-only trial
    assert r.manifest["trial"]["date"] == "2010-06-12" and r.summary["deck_motion"]["band_hz"] == [0.05, 2.0]


def test_a_damaged_json_document_is_named(tmp_path):
    (tmp_path / "sync.json").write_text('{"reference": "ship",\n "clocks": }')
    with pytest.raises(FormatError, match=r"sync\.json at line 2: not valid JSON: Expecting value \(rerun 'trialproc "
                                          r"process'\)"):
        read_json_document(tmp_path / "sync.json")
    assert read_json_document(tmp_path / "absent.json") is None
