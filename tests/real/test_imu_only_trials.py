"""Trial folders made by hand from real Xsens recordings process end to end (issue 16).

* an MTi-G export of MT Software 2009 (Acc/Gyr/Mag, no orientation output, no
  device id anywhere) renamed ``imu/deck.txt``: its orientation is computed by
  trialproc and flagged as such;
* a raw MTData2 serial capture of an MTi-G-710 (``deck.bin``, 0.95 s of data).

The files are public recordings (tests/data/xsens/LICENSE-NOTES.md and
``shared/data/README.md``). The default run takes the stages that use the IMU
(ingest_imu, deck_motion, mii); the whole onboard pipeline, report included,
runs in the slow tests.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from trialproc.cli import main
from trialproc.io.streams import read_stream

MTIG = "xsens/02_oldMTM_MTiG_fw2.5.1_120Hz_LatLonAlt_skinematics_walking_lowerLeg.txt"
CAPTURE = "xsens-binary/einride-xsens-go/1/output.bin"

#: the walking log's sensor has its x axis down the leg (acc_x ~ -9.4 m/s^2): sensor x -> ship -z, z -> ship x
R_LEG = "[[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]"

#: the stages an IMU-only trial has work for, without the report and the MCAP export
IMU_STAGES = ["ingest_imu", "deck_motion", "mii"]


def _trial(root: Path, log: Path, name: str, *, extra: str = "", stages: list[str] | None = None) -> list[str]:
    """A trial folder holding ``log`` as ``imu/<name>``; the ``trialproc process`` arguments that run it."""
    (root / "imu").mkdir(parents=True)
    shutil.copyfile(log, root / "imu" / name)
    (root / "trial.toml").write_text(
        '[trial]\nid = "by-hand"\ndate = 2010-06-12\n[subject]\nmass_kg = 77.0\nheight_m = 1.75\n'
        f'[[imu]]\nid = "ship"\nfile = "imu/{name}"\n{extra}[sync]\nreference = "ship"\n')
    args = ["process", str(root), "--quiet"]
    if stages is not None:
        pipe = root.parent / f"{root.name}.pipeline.toml"
        pipe.write_text(f'[pipeline]\nname = "imu_only"\nstages = {json.dumps(stages)}\n')
        args += ["--pipeline", str(pipe)]
    return args


def _summary(root: Path) -> dict[str, object]:
    return dict(json.loads((root / "out" / "summary.json").read_text()))


def _mtig_checks(root: Path) -> dict[str, object]:
    s = _summary(root)
    imu = s["ingest_imu"]["imus"]["ship"]  # type: ignore[index]
    assert imu["file"] == "deck.txt" and imu["samples"] == 2995
    assert imu["orientation"]["source"] == "computed by trialproc"
    assert imu["orientation"]["filter"]["heading"] == "magnetic"
    assert {"q_w", "q_x", "q_y", "q_z"} <= set(imu["columns"])
    deck = read_stream(root / "out" / "streams" / "ship_at_sensor.parquet")
    # a walking leg swings by tens of degrees: band-passed roll and pitch finite throughout and within that
    for c in ("roll", "pitch", "acc_y"):
        assert np.isfinite(deck.column(c)).all()
    assert 0.01 < s["deck_motion"]["ship_at_sensor"]["pitch"] < 0.6  # type: ignore[index]
    return s


def test_a_renamed_mtig_export_without_orientation_runs(shared_data: Path, tmp_path: Path) -> None:
    root = tmp_path / "mtig"
    assert main(_trial(root, shared_data / MTIG, "deck.txt", extra=f"R_ship_from_sensor = {R_LEG}\n",
                       stages=IMU_STAGES)) == 0
    s = _mtig_checks(root)
    assert s["mii"]["criteria"]  # type: ignore[index]


def test_a_raw_mtdata2_capture_runs(shared_data: Path, tmp_path: Path) -> None:
    root = tmp_path / "capture"
    # 0.95 s of data: a band whose low edge has half a period inside it (the default one is refused below)
    args = _trial(root, shared_data / CAPTURE, "deck.bin", stages=IMU_STAGES)
    (root / "trial.toml").write_text((root / "trial.toml").read_text() + "[processing]\nband_hz = [1.0, 20.0]\n")
    assert main(args) == 0
    imu = _summary(root)["ingest_imu"]["imus"]["ship"]  # type: ignore[index]
    assert imu["format"] == "xbus/mtdata2" and imu["samples"] == 96
    # the capture holds the MTi-G's Euler angles: converted exactly, not estimated
    assert imu["orientation"] == {"source": "log (Euler angles)"}
    deck = read_stream(root / "out" / "streams" / "ship_at_sensor.parquet")
    assert np.isfinite(deck.column("roll")).sum() >= 90


def test_a_log_too_short_for_the_band_names_the_key(shared_data: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "short"
    assert main(_trial(root, shared_data / CAPTURE, "deck.bin", stages=IMU_STAGES)) == 2
    err = capsys.readouterr().err
    assert ("deck_motion: the ship log 'deck.bin' spans 0.95 s, too short to band-pass at "
            "[processing].band_hz = [0.05, 2.0]; a band from 0.05 Hz needs about 10 s of gap-free log") in err


@pytest.mark.slow
def test_the_renamed_mtig_export_runs_the_onboard_pipeline(shared_data: Path, tmp_path: Path) -> None:
    root = tmp_path / "mtig"
    assert main(_trial(root, shared_data / MTIG, "deck.txt", extra=f"R_ship_from_sensor = {R_LEG}\n")) == 0
    s = _mtig_checks(root)
    assert s["_run"]["stages"]["report"]["status"] == "done"  # type: ignore[index]
    assert (root / "out" / "report.html").is_file()


@pytest.mark.slow
def test_the_raw_capture_runs_the_onboard_pipeline(shared_data: Path, tmp_path: Path) -> None:
    root = tmp_path / "capture"
    args = _trial(root, shared_data / CAPTURE, "deck.bin", extra="")
    (root / "trial.toml").write_text((root / "trial.toml").read_text() + "[processing]\nband_hz = [1.0, 20.0]\n")
    assert main(args) == 0
    assert _summary(root)["_run"]["stages"]["report"]["status"] == "done"  # type: ignore[index]
