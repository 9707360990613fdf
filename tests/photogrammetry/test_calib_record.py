"""The calibration library as a record: drift between entries, and an entry checked on new images."""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from trialproc.cli import main
from trialproc.io.calibration_store import CalibrationEntry, read_calibration, write_calibration
from trialproc.photogrammetry.calib_record import check_fit, compare_models, distortion_difference_px
from trialproc.photogrammetry.calibrate import detect_target
from trialproc.photogrammetry.camera import CameraModel

MODEL = CameraModel(640, 480, 532.8, 532.9, 342.5, 233.9, k1=-0.281, k2=0.029, p1=0.0012, p2=-0.00014,
                    k3=0.155, sigmas={"fx": 0.43, "fy": 0.45, "cx": 0.46, "cy": 0.5, "k1": 0.0054, "k2": 0.041,
                                      "p1": 0.00011, "p2": 0.00014, "k3": 0.088})


def test_drift_in_combined_sigmas() -> None:
    moved = dataclasses.replace(MODEL, fx=MODEL.fx + 3.0, cx=MODEL.cx + 0.5)
    d = {x.name: x for x in compare_models(moved, MODEL)}
    assert d["fx"].flagged and abs(d["fx"].z - 3.0 / np.hypot(0.43, 0.43)) < 1e-9
    assert not d["cx"].flagged and not d["k1"].flagged
    held = dataclasses.replace(MODEL, k3=0.0, sigmas={k: v for k, v in MODEL.sigmas.items() if k != "k3"})
    assert not {x.name: x for x in compare_models(held, MODEL)}["k3"].flagged  # 0.155 is 1.8 combined sigmas
    assert distortion_difference_px(MODEL, MODEL) == 0.0
    assert 0.5 < distortion_difference_px(held, MODEL) < 20  # k3 alone moves the image corners by pixels


def test_check_fit_holds_the_intrinsics(shared_data: Path) -> None:
    files = sorted((shared_data / "opencv-chessboard").glob("left1*.jpg"))
    views = [detect_target(cv2.imread(str(f), cv2.IMREAD_GRAYSCALE), label=f.name) for f in files]
    good = check_fit(MODEL, [v for v in views if v is not None])
    assert good.verdict == "fits" and good.rms_px < 0.3 and len(good.per_view_rms_px) == 4
    wrong = check_fit(dataclasses.replace(MODEL, k1=0.0, k2=0.0, k3=0.0), [v for v in views if v is not None])
    assert wrong.verdict == "does not fit" and wrong.rms_px > 0.5


@pytest.mark.slow
def test_cli_drift_and_check(tmp_path: Path, shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = shared_data / "opencv-chessboard"
    old = dataclasses.replace(MODEL, fx=MODEL.fx - 4.0, fy=MODEL.fy - 4.0)
    write_calibration(tmp_path, CalibrationEntry("cam-d", dt.date(2010, 1, 1), old, 0.2))
    assert main(["calibrate", "cam-d", str(folder), "--library", str(tmp_path), "--date", "2010-06-01",
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["drift"] and rep["drift"][0].startswith("against 2010-01-01.toml: fx +4")
    assert read_calibration(tmp_path / "cam-d" / "2010-06-01.toml").quality["drift"] == rep["drift"]
    assert main(["calibrate", "--check", "cam-d", str(folder / "left01.jpg"), str(folder / "left02.jpg"),
                 "--library", str(tmp_path), "--json"]) == 0
    chk = json.loads(capsys.readouterr().out)
    assert chk["verdict"] == "fits" and chk["entry"].endswith("2010-06-01.toml") and chk["n_views"] == 2
    assert main(["calibrate", "--check", "cam-d", str(folder / "left01.jpg"), "--library", str(tmp_path),
                 "--date", "2010-03-01", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["entry"].endswith("2010-01-01.toml")


def test_cli_check(tmp_path: Path, shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = shared_data / "opencv-chessboard"
    write_calibration(tmp_path, CalibrationEntry("cam-c", dt.date(2010, 1, 1), MODEL, 0.19))
    assert main(["calibrate", "--check", "cam-c", str(folder / "left03.jpg"), str(folder / "left04.jpg"),
                 "--library", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "2010-01-01.toml: RMS 0." in out and "with its intrinsics held (its own RMS 0.1900 px): fits" in out
    assert not (tmp_path / "cam-c" / "2010-01-01.coverage.png").exists()  # --check writes nothing
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 90, np.uint8))
    assert main(["calibrate", "--check", "cam-c", str(blank), "--library", str(tmp_path)]) == 1
    assert "no usable chessboard of 9x6 in any of 1 image(s); nothing to check the entry on" in capsys.readouterr().err
    assert main(["calibrate", "--check", "cam-none", str(blank), "--library", str(tmp_path)]) == 2
    assert "no calibration of camera 'cam-none'" in capsys.readouterr().err
