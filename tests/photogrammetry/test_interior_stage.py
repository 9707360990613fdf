"""The ``interior`` stage: calibration libraries searched in order, and a new library entry reruns the stage."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pytest

from trialproc.errors import InputError
from trialproc.io.calibration_store import CalibrationEntry, read_calibration, write_calibration
from trialproc.manifest import load_manifest
from trialproc.photogrammetry.camera import CameraModel
from trialproc.runner.core import run_pipeline
from trialproc.runner.pipeline import Pipeline

PIPELINE = Pipeline("interior-only", ("interior",))


def _entry(camera: str, day: str, fx: float) -> CalibrationEntry:
    return CalibrationEntry(camera, dt.date.fromisoformat(day), CameraModel(640, 360, fx, fx, 320.0, 180.0), 0.1)


def _trial(root: Path) -> Path:
    lines = ["[trial]", 'id = "interior-test"', "date = 2010-06-12", "", "[subject]", "mass_kg = 80.0",
             "height_m = 1.78", 'facing = "port"', "ankle_position_m = [2.0, 1.8, 0.2]", "", "[ship]",
             'name = "test"', "length_m = 16.3", "", "[[imu]]", 'id = "ship"', 'file = "imu/ship.txt"', ""]
    for cid in ("cam1", "cam2"):
        lines += ["[[camera]]", f'id = "{cid}"', f'file = "video/{cid}.avi"', f'calibration = "lib-{cid}"', ""]
    for d in ("imu", "video"):
        (root / d).mkdir(parents=True)
    (root / "imu" / "ship.txt").write_text("not read by this stage\n")
    for cid in ("cam1", "cam2"):
        (root / "video" / f"{cid}.avi").write_bytes(b"")
    (root / "trial.toml").write_text("\n".join(lines) + "\n")
    return root


def test_libraries_in_order_and_a_new_entry_reruns(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    user = tmp_path / "user"
    monkeypatch.setenv("TRIALPROC_CALIBRATION", str(user))
    root = _trial(tmp_path / "trial")
    write_calibration(root / "calibration", _entry("lib-cam1", "2010-01-01", 500.0))  # the trial's own library
    write_calibration(user, _entry("lib-cam1", "2010-05-01", 510.0))  # found later in the order: not used
    write_calibration(user, _entry("lib-cam2", "2010-05-01", 520.0))
    rep = run_pipeline(load_manifest(root, check_files=False), PIPELINE)
    assert rep.ran == ["interior"]
    summary = rep.records[0].summary["cameras"]
    assert summary["cam1"]["source"] == "library lib-cam1/2010-01-01.toml"
    assert summary["cam2"]["path"] == "calibration/lib-cam2/2010-05-01.toml"
    assert read_calibration(root / "out" / "calibration" / "lib-cam1" / "2010-01-01.toml").model.fx == 500.0
    assert run_pipeline(load_manifest(root, check_files=False), PIPELINE).cached == ["interior"]
    # a recalibration into the user's library is an input of the stage: it runs again and takes it
    write_calibration(user, _entry("lib-cam2", "2010-06-01", 530.0))
    rep = run_pipeline(load_manifest(root, check_files=False), PIPELINE)
    assert rep.ran == ["interior"] and rep.records[0].summary["cameras"]["cam2"]["source"].endswith("2010-06-01.toml")


def test_a_camera_in_no_library_says_where_it_looked(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TRIALPROC_CALIBRATION", str(tmp_path / "user"))
    root = _trial(tmp_path / "trial")
    write_calibration(root / "calibration", _entry("lib-cam1", "2010-01-01", 500.0))
    with pytest.raises(InputError, match=r"no calibration of camera 'lib-cam2' in .*trial/calibration, .*user, "):
        run_pipeline(load_manifest(root, check_files=False), PIPELINE)
