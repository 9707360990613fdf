"""The ``interior`` stage: calibration libraries searched in order, and a new library entry reruns the stage."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import InputError
from trialproc.io.calibration_store import CalibrationEntry, read_calibration, write_calibration
from trialproc.manifest import load_manifest
from trialproc.photogrammetry.camera import CameraModel
from trialproc.runner.core import run_pipeline
from trialproc.runner.pipeline import Pipeline
from trialproc.synth.calibration_media import CalibrationRenderer, interlaced_frames, target_motions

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


def test_a_rational_library_entry_is_refused_naming_the_option(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TRIALPROC_CALIBRATION", str(tmp_path / "user"))
    root = _trial(tmp_path / "trial")
    write_calibration(root / "calibration", _entry("lib-cam1", "2010-01-01", 500.0))
    rational = CameraModel(640, 360, 500.0, 500.0, 320.0, 180.0, k1=-0.2, k4=0.1)
    write_calibration(root / "calibration", CalibrationEntry("lib-cam2", dt.date(2010, 1, 1), rational, 0.1))
    with pytest.raises(InputError, match=r"camera cam2: .*2010-01-01.toml: the entry uses the rational lens model "
                                         r"\(k4-k6\), .*calibrate the camera with --model standard"):
        run_pipeline(load_manifest(root, check_files=False), PIPELINE)


def _calibration_trial(root: Path, media: list[str], target: list[str]) -> Path:
    _trial(root)
    text = (root / "trial.toml").read_text().replace(
        'calibration = "lib-cam1"', "calibration = \"lib-cam1\"\ncalibration_media = [" +
        ", ".join(f'"{m}"' for m in media) + "]")
    (root / "trial.toml").write_text(text + "\n[calibration_target]\n" + "\n".join(target) + "\n")
    return root


def _only_cam1(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[CameraModel, CalibrationRenderer]:
    """cam2 from the user's library; cam1's true camera and its renderer."""
    monkeypatch.setenv("TRIALPROC_CALIBRATION", str(tmp_path / "user"))
    write_calibration(tmp_path / "user", _entry("lib-cam2", "2010-05-01", 520.0))
    truth = CameraModel(640, 360, 531.2, 529.0, 321.3, 179.0, k1=-0.105, k2=0.085)
    return truth, CalibrationRenderer(truth)


EVERY_FRAME = Pipeline("interior-only", ("interior",), params={"interior": {"every_nth_frame": 1}})


def test_an_interlaced_calibration_video_is_used_field_by_field(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from trialproc.io.video import write_video_mjpeg
    from trialproc.synth.calibration_media import chessboard_outline, chessboard_points

    truth, r = _only_cam1(tmp_path, monkeypatch)
    pts = np.vstack([chessboard_points(10, 7, 0.05), chessboard_outline(10, 7, 0.05)])
    motions = target_motions(truth, pts, 6, seed=8, moving=[True, True, False, True, True, True])
    frames = interlaced_frames(lambda R, t: r.chessboard(R, t, n_cols=10, n_rows=7, square_m=0.05), motions, seed=8)
    root = _calibration_trial(tmp_path / "trial", ["calib/board.avi"],
                              ['pattern = "chessboard"', "rows = 6", "cols = 9", "square_m = 0.05"])
    (root / "calib").mkdir()
    write_video_mjpeg(root / "calib" / "board.avi", (f for _, f in frames), quality=98)
    rep = run_pipeline(load_manifest(root, check_files=False), EVERY_FRAME)
    cam = rep.records[0].summary["cameras"]["cam1"]
    assert cam["media_used"] == "fields and frames"
    assert (cam["n_frames_still"], cam["n_frames_moving"]) == (1, 5)
    assert cam["n_frame_views"] == 1 and cam["n_field_views"] >= 8
    entry = read_calibration(root / "out" / cam["path"])
    assert entry.model.size == (640, 360) and entry.quality["media_used"] == "fields and frames"
    asked = load_manifest(root, check_files=False).target.subpix_window  # the entry says which window was asked
    assert entry.target["subpix_window"] == ("auto" if asked is None else asked)
    # the frame camera (a field's is fy/2, cy/2: 265 px and 90 px off); six frames of Motion-JPEG say no more
    assert abs(entry.model.fy - truth.fy) < 0.03 * truth.fy and abs(entry.model.cy - truth.cy) < 10


def test_a_target_field_calibrates_through_the_manifest(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import cv2

    from trialproc.io.target_field import write_target_field
    from trialproc.synth.calibration_media import make_target_field

    truth, r = _only_cam1(tmp_path, monkeypatch)
    ids, pts, diam = make_target_field(depth_m=0.1, seed=2)
    pictures = [f"calib/view{i}.png" for i in range(6)]
    root = _calibration_trial(tmp_path / "trial", pictures, ['pattern = "field"', 'file = "calib/field.csv"',
                                                             'polarity = "bright"'])
    (root / "calib").mkdir()
    write_target_field(root / "calib" / "field.csv", ids, pts, diam)
    motions = target_motions(truth, pts, 6, seed=2, distance_m=(0.9, 1.6))
    for i, (_, img) in enumerate(interlaced_frames(lambda R, t: r.target_field(R, t, pts, diam), motions, seed=2)):
        cv2.imwrite(str(root / pictures[i]), img)
    rep = run_pipeline(load_manifest(root, check_files=False), EVERY_FRAME)
    cam = rep.records[0].summary["cameras"]["cam1"]
    assert cam["media_used"] == "frames" and cam["n_views"] >= 5
    entry = read_calibration(root / "out" / cam["path"])
    assert entry.target["pattern"] == "field" and entry.target["n_targets"] == len(ids)
    assert abs(entry.model.fx - truth.fx) < 0.005 * truth.fx and entry.rms_px < 0.1
    # the field's file is an input of the stage: a change reruns it
    assert run_pipeline(load_manifest(root, check_files=False), EVERY_FRAME).cached == ["interior"]
    write_target_field(root / "calib" / "field.csv", ids, pts * 1.001, diam)
    assert run_pipeline(load_manifest(root, check_files=False), EVERY_FRAME).ran == ["interior"]


def test_calibration_settings_are_checked_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from trialproc.errors import ManifestError, MissingInputError

    monkeypatch.setenv("TRIALPROC_CALIBRATION", str(tmp_path / "user"))
    write_calibration(tmp_path / "user", _entry("lib-cam2", "2010-05-01", 520.0))
    root = _calibration_trial(tmp_path / "trial", ["video/cam1.avi"], ['pattern = "field"', 'file = "none.csv"'])
    with pytest.raises(MissingInputError, match=r"none.csv: no such file \(named by calibration_target.file\)"):
        run_pipeline(load_manifest(root, check_files=False), PIPELINE)
    bad = Pipeline("interior-only", ("interior",), params={"interior": {"calibration_fields": "weave"}})
    with pytest.raises(ManifestError, match=r"params.interior.calibration_fields.*one of 'auto', 'fields', 'frames'"):
        run_pipeline(load_manifest(root, check_files=False), bad)


def _two_media_cameras(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, cam2_media: str) -> Path:
    """cam1 calibrated from an interlaced board video, cam2 from ``cam2_media``."""
    from trialproc.io.video import write_video_mjpeg
    from trialproc.synth.calibration_media import chessboard_points

    truth, r = _only_cam1(tmp_path, monkeypatch)
    motions = target_motions(truth, chessboard_points(10, 7, 0.05), 5, seed=3, moving=[False] * 5)
    frames = interlaced_frames(lambda R, t: r.chessboard(R, t, n_cols=10, n_rows=7, square_m=0.05), motions, seed=3)
    root = _calibration_trial(tmp_path / "trial", ["calib/board.avi"],
                              ['pattern = "chessboard"', "rows = 6", "cols = 9", "square_m = 0.05"])
    text = (root / "trial.toml").read_text().replace('calibration = "lib-cam2"',
                                                      f'calibration = "lib-cam2"\ncalibration_media = ["{cam2_media}"]')
    (root / "trial.toml").write_text(text)
    (root / "calib").mkdir()
    write_video_mjpeg(root / "calib" / "board.avi", (f for _, f in frames), quality=98)
    return root


def test_cameras_calibrated_in_worker_processes_give_the_serial_entries(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    from trialproc.runner.campaign import ProcessMap

    root = _two_media_cameras(tmp_path, monkeypatch, "calib/board.avi")
    serial = run_pipeline(load_manifest(root, check_files=False), EVERY_FRAME).records[0].summary["cameras"]
    files = {c: (root / "out" / s["path"]).read_bytes() for c, s in serial.items()}
    rep = run_pipeline(load_manifest(root, check_files=False), EVERY_FRAME, force=True, map_fn=ProcessMap(2))
    assert rep.ran == ["interior"] and rep.records[0].summary["cameras"] == serial
    assert {c: (root / "out" / s["path"]).read_bytes() for c, s in serial.items()} == files
    assert serial["cam1"]["source"] == serial["cam2"]["source"] == "calibration_media"


def test_a_camera_that_fails_in_a_worker_process_fails_the_stage_with_its_own_message(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from trialproc.errors import CalibrationError
    from trialproc.runner.campaign import ProcessMap

    root = _two_media_cameras(tmp_path, monkeypatch, "calib/blank")
    (root / "calib" / "blank").mkdir()
    import cv2

    cv2.imwrite(str(root / "calib" / "blank" / "grey.png"), np.full((360, 640), 128, np.uint8))
    with pytest.raises(CalibrationError, match=r"^stage interior failed: camera cam2: no chessboard of 9x6 found in "
                                               r"any of 1 image\(s\) or their fields; check \[calibration_target\]"):
        run_pipeline(load_manifest(root, check_files=False), EVERY_FRAME, map_fn=ProcessMap(2))
