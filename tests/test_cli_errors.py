"""User mistakes end with exit 2 and one line naming the file or folder, never a traceback (issue 17)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import pytest

from trialproc.cli import main

SHIP_LOG = Path(__file__).resolve().parent.parent / "sample_data" / "tiny-trial" / "imu" / "ship_mtig_00500A1B.txt"


@pytest.fixture
def make_trial(tmp_path: Path, imu_only_trial_writer: Any) -> Any:
    """``make_trial(file="imu/ship.txt")``: an IMU-only trial whose ship log is ``file`` (the sample log put there)."""
    def make(file: str = "imu/ship.txt") -> Path:
        trial = tmp_path / "trial"
        trial.mkdir()
        imu_only_trial_writer(trial, file=file)
        return trial

    return make


def _process(trial: Path) -> int:
    return main(["process", str(trial), "--pipeline", str(trial.parent / f"{trial.name}.pipeline.toml"), "--quiet"])


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


@pytest.mark.parametrize("where", ["../elsewhere/ship.txt", "absolute"])
def test_an_input_outside_the_trial_folder_simply_works(tmp_path: Path, make_trial: Any, where: str) -> None:
    outside = tmp_path / "elsewhere" / "ship.txt"
    file = str(outside) if where == "absolute" else where
    trial = make_trial(file)
    assert _process(trial) == 0
    prov = json.loads((trial / "out" / "provenance.json").read_text())
    assert str(outside) in prov["inputs"] and "trial.toml" in prov["inputs"]  # given outside, named absolute
    assert json.loads((trial / "out" / "generation.json").read_text())["complete"] is True
    # the cache holds: a rerun runs nothing
    assert _process(trial) == 0
    assert json.loads((trial / "out" / "provenance.json").read_text()) == prov


def test_out_a_regular_file_is_one_line(tmp_path: Path, make_trial: Any,
        capsys: pytest.CaptureFixture[str]) -> None:
    trial = make_trial()
    (trial / "out").write_text("not a folder")
    assert _process(trial) == 2
    line = _one_line(capsys)
    assert line == f"error: {trial / 'out'}: is a file, not a folder; trialproc writes its outputs there " \
                   "(move or rename the file)"
    assert (trial / "out").read_text() == "not a folder"


def test_out_not_writable_is_one_line(tmp_path: Path, make_trial: Any, capsys: pytest.CaptureFixture[str],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    trial = make_trial()
    (trial / "out").mkdir()
    real = tempfile.mkstemp

    def refuse(*args: object, dir: str | Path | None = None, **kw: object) -> tuple[int, str]:
        # the tests may run as root, whom chmod does not stop: refuse what a read-only out/ refuses
        if dir is not None and Path(dir) == trial / "out":
            raise PermissionError(13, "Permission denied", str(Path(dir) / "x"))
        return real(*args, dir=dir, **kw)  # type: ignore[call-overload,no-any-return]

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    assert _process(trial) == 2
    line = _one_line(capsys)
    assert line.startswith(f"error: {trial / 'out'}: cannot write there (permission denied); make it writable")
    assert list((trial / "out").iterdir()) == []  # no stage ran


def test_trial_toml_in_utf16_is_one_line(tmp_path: Path, make_trial: Any,
        capsys: pytest.CaptureFixture[str]) -> None:
    trial = make_trial()
    text = (trial / "trial.toml").read_text()
    (trial / "trial.toml").write_bytes(text.encode("utf-16"))
    assert _process(trial) == 2
    assert _one_line(capsys) == (f"error: {trial / 'trial.toml'} at byte 0: is UTF-16 text, not UTF-8 (byte-order "
                                 "mark FF FE) (save it as UTF-8, as TOML requires)")
    # without a byte-order mark (ASCII in UTF-16 is valid UTF-8, NULs included): the first NUL is the offset
    (trial / "trial.toml").write_bytes(text.encode("utf-16-le"))
    assert _process(trial) == 2
    assert _one_line(capsys) == (f"error: {trial / 'trial.toml'} at byte 1: is UTF-16 text, not UTF-8 (NUL bytes) "
                                 "(save it as UTF-8, as TOML requires)")


def test_a_latin1_byte_in_trial_toml_names_its_offset(tmp_path: Path, make_trial: Any,
        capsys: pytest.CaptureFixture[str]) -> None:
    trial = make_trial()
    text = (trial / "trial.toml").read_text().replace('id = "imu-only"', 'id = "imu-only"\nnotes = "Sørvær"')
    data = text.encode("latin-1")
    offset = data.index(b"\xf8")
    (trial / "trial.toml").write_bytes(data)
    assert _process(trial) == 2
    assert _one_line(capsys) == (f"error: {trial / 'trial.toml'} at byte {offset}: byte 0xF8 (line 4) is not UTF-8; "
                                 "in Latin-1 it would be 'ø' (save the file as UTF-8, as TOML requires)")


def test_trial_toml_a_folder_is_one_line(tmp_path: Path, make_trial: Any,
        capsys: pytest.CaptureFixture[str]) -> None:
    trial = make_trial()
    (trial / "trial.toml").unlink()
    (trial / "trial.toml").mkdir()
    assert _process(trial) == 2
    assert _one_line(capsys) == (f"error: {trial / 'trial.toml'}: is a folder, not a file (the manifest trial.toml "
                                 "must be a TOML file)")


def test_a_camera_file_that_is_a_folder_is_one_line(tmp_path: Path, make_trial: Any,
        capsys: pytest.CaptureFixture[str]) -> None:
    trial = make_trial()
    (trial / "video" / "cam1.avi").mkdir(parents=True)
    with (trial / "trial.toml").open("a") as fh:
        fh.write('\n[[camera]]\nid = "cam1"\nfile = "video/cam1.avi"\n')
    assert _process(trial) == 2
    line = (trial / "trial.toml").read_text().splitlines().index('file = "video/cam1.avi"') + 1
    assert _one_line(capsys) == (f"error: trial.toml:{line}: camera[0].file: expected a file; got 'video/cam1.avi "
                                 f"(a folder: {trial / 'video' / 'cam1.avi'})'")


def test_inspect_into_a_closed_pipe_ends_quietly() -> None:
    # the reader is gone before the first byte is written (what `| head -1` leaves once it has its line):
    # every write fails, deterministically, whatever the pipe's buffer holds
    script = ("import sys\nfrom trialproc.cli import main\nsys.exit(main(['inspect', '--json', sys.argv[1]]))\n")
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        writer = subprocess.run([sys.executable, "-c", script, str(SHIP_LOG)], stdout=write_end,
                                stderr=subprocess.PIPE, timeout=120)
    finally:
        os.close(write_end)
    assert writer.returncode == 141
    assert writer.stderr.decode() == ""


def test_only_the_first_stage_on_a_fresh_trial_runs_it_alone(make_trial: Any) -> None:
    trial = make_trial()
    pipeline = str(trial.parent / f"{trial.name}.pipeline.toml")
    assert main(["process", str(trial), "--pipeline", pipeline, "--quiet", "--only", "ingest_imu"]) == 0
    run = json.loads((trial / "out" / "summary.json").read_text())["_run"]["stages"]
    assert run == {"ingest_imu": {"status": "done"},
                   "deck_motion": {"status": "skipped", "reason": "not run yet (--only ingest_imu)"}}
    gen = json.loads((trial / "out" / "generation.json").read_text())
    assert gen["complete"] is False and gen["stale"] == ["deck_motion"]  # not the outputs of a whole run
    assert (trial / "out" / "streams" / "imu_ship.parquet").exists()
    assert not (trial / "out" / "streams" / "ship_at_sensor.parquet").exists()
    assert _process(trial) == 0  # a full run then completes it
    assert json.loads((trial / "out" / "generation.json").read_text())["complete"] is True
