"""``trialproc com``: CSV and JSON output, files, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from trialproc.biomech.com import estimate_com
from trialproc.cli import main
from trialproc.io.markers import write_c3d, write_markers_csv


def _file(tmp_path: Path, pose: np.ndarray) -> tuple[Path, np.ndarray]:
    m = np.repeat(pose[None], 4, axis=0)
    m[:, :, 0] += np.arange(4)[:, None] * 0.01
    m[2, 12] = np.nan
    return write_markers_csv(tmp_path / "static.csv", np.arange(1, 5), m), m


def test_com_csv_to_stdout(tmp_path: Path, pose: np.ndarray, capsys: pytest.CaptureFixture[str]) -> None:
    p, m = _file(tmp_path, pose)
    assert main(["com", str(p)]) == 0
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert lines[0].startswith("frame,com_x,com_y,com_z,head_x") and len(lines[0].split(",")) == 4 + 42
    truth = estimate_com(m).body_com
    row = [float(v) for v in lines[1].split(",")[1:4]]
    np.testing.assert_allclose(row, truth[0], atol=1e-6)
    assert lines[3].split(",")[1] == ""  # frame 3: marker 13 missing, no CoM
    assert "3 of 4 frames with a body CoM" in err
    assert "mean CoM height above the ankles" in err


def test_com_json_to_file_with_gap_filling(tmp_path: Path, pose: np.ndarray) -> None:
    p, m = _file(tmp_path, pose)
    out = tmp_path / "com.json"
    assert main(["com", str(p), "--json", "--out", str(out), "--fill-gaps", "linear"]) == 0
    doc = json.loads(out.read_text())
    assert doc["frames"] == [1, 2, 3, 4] and doc["missing_markers"] == {"r_ear": 1} and doc["n_filled"] == 1
    full = m.copy()
    full[2, 12] = pose[12] + [0.02, 0.0, 0.0]  # the marker moves linearly: the linear fill is exact
    np.testing.assert_allclose(doc["body_com_m"], estimate_com(full).body_com, atol=1e-12)
    assert set(doc["segment_com_m"]) >= {"head", "pelvis", "l_lower_arm"}
    assert sum(doc["mass_fractions"].values()) == pytest.approx(1.0)
    body = np.asarray(doc["body_com_m"])
    ankle = 0.5 * (full[:, 0] + full[:, 1])
    assert doc["static"]["height_m"] == pytest.approx(float(np.mean(body[:, 2] - ankle[:, 2])), abs=1e-12)


def test_com_csv_out_and_c3d_input(tmp_path: Path, pose: np.ndarray) -> None:
    m = np.repeat(pose[None], 3, axis=0)
    c3d = write_c3d(tmp_path / "s.c3d", m, rate_hz=50.0)
    out = tmp_path / "com.csv"
    assert main(["com", str(c3d), "--out", str(out)]) == 0
    rows = out.read_text().strip().splitlines()
    assert len(rows) == 4
    np.testing.assert_allclose(
        [float(v) for v in rows[1].split(",")[1:4]], estimate_com(pose[None]).body_com[0], atol=2e-6
    )


def test_com_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["com", str(tmp_path / "none.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,marker,x,y,z\n1,40,0,0,0\n")
    assert main(["com", str(bad)]) == 2
    assert "at line 2: marker '40' is not one of the 21 markers" in capsys.readouterr().err


def _one_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def test_com_refuses_to_overwrite_its_input(tmp_path: Path, pose: np.ndarray,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    p, _ = _file(tmp_path, pose)
    before = p.read_bytes()
    for same in (str(p), str(tmp_path / "." / "static.csv")):
        assert main(["com", str(p), "--out", same]) == 2
        assert _one_error(capsys) == (f"error: --out {same}: is the input marker file; inputs are never overwritten, "
                                      "name another output file")
    assert p.read_bytes() == before


def test_com_without_a_single_body_com_is_a_processing_failure(tmp_path: Path, pose: np.ndarray,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    m = np.repeat(pose[None], 50, axis=0)
    m[:, 12] = np.nan  # the right ear never seen
    p = write_markers_csv(tmp_path / "no_ear.csv", np.arange(1, 51), m)
    out = tmp_path / "com.csv"
    assert main(["com", str(p), "--out", str(out)]) == 1
    assert _one_error(capsys) == (f"error: {p}: 0 of 50 frames with a body CoM (missing markers: 13 (r_ear) in 50 "
                                  "frame(s)); every frame lacks a marker: --fill-gaps fills interior gaps")
    assert not out.exists()


def test_com_names_millimetres_and_takes_them_with_unit(tmp_path: Path, pose: np.ndarray,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    p, m = _file(tmp_path, pose)
    mm = write_markers_csv(tmp_path / "mm.csv", np.arange(1, 5), m * 1000.0)
    assert main(["com", str(mm)]) == 2
    line = _one_error(capsys)
    span = float(np.max(pose.max(axis=0) - pose.min(axis=0)))  # the body's height here: the largest extent
    assert line == (f"error: {mm}: the markers span {span * 1000:.4g} m per frame (median), "
                    "but a body spans 0.25-3 m (the coordinates look like mm: rerun with --unit mm)")
    out_mm, out_m = tmp_path / "mm.json", tmp_path / "m.json"
    assert main(["com", str(mm), "--unit", "mm", "--json", "--out", str(out_mm)]) == 0
    assert main(["com", str(p), "--json", "--out", str(out_m)]) == 0
    capsys.readouterr()
    np.testing.assert_allclose(np.asarray(json.loads(out_mm.read_text())["body_com_m"], dtype=float),
                               np.asarray(json.loads(out_m.read_text())["body_com_m"], dtype=float), atol=2e-6)
    # centimetres said to be millimetres: the stated unit is shown, and the one that fits
    cm = write_markers_csv(tmp_path / "cm.csv", np.arange(1, 5), m * 100.0)
    assert main(["com", str(cm), "--unit", "mm"]) == 2
    assert _one_error(capsys) == (f"error: {cm}: the markers span {span * 100:.4g} mm ({span * 0.1:.4g} m) per "
                                  "frame (median), but a body spans 0.25-3 m (the coordinates look like cm: rerun "
                                  "with --unit cm)")
    # nothing makes 1 km a body
    km = write_markers_csv(tmp_path / "km.csv", np.arange(1, 5), m * 1e6)
    assert main(["com", str(km)]) == 2
    assert _one_error(capsys).endswith("(no unit makes that a body: check the columns are frame, marker, x, y, z)")
    # a C3D file states its own unit
    c3d = write_c3d(tmp_path / "s.c3d", m, rate_hz=100.0)
    assert main(["com", str(c3d), "--unit", "mm"]) == 2
    assert "applies to CSV marker files" in _one_error(capsys)
