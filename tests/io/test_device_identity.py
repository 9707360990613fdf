"""Which device of a log is the IMU's never depends on the file name (issue 16, item 1).

A renamed real export (``imu/deck.txt``, no id in its name or header) processes end
to end; the manifest's ``device`` names a log's only unnamed device and picks one
of several.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from trialproc.cli import main
from trialproc.errors import InputError
from trialproc.io.imu_log import read_trial_imu
from trialproc.io.xsens_ascii import write_xsens_ascii
from trialproc.io.xsens_log import XsensLog
from trialproc.types import Stream

#: MT Software 2009-era exports without a device id anywhere (see tests/data/xsens/LICENSE-NOTES.md)
MTIG = "xsens/02_oldMTM_MTiG_fw2.5.1_120Hz_LatLonAlt_skinematics_walking_lowerLeg.txt"
QUAT = "xsens/01_oldMTM_fw2.5.1_50Hz_quat_skinematics_data_xsens.txt"


def _imu_only_trial(root: Path, log: Path, stages: list[str], device: str | None = None) -> Path:
    (root / "imu").mkdir(parents=True)
    shutil.copyfile(log, root / "imu" / "deck.txt")
    dev = f'device = "{device}"\n' if device else ""
    (root / "trial.toml").write_text(
        '[trial]\nid = "renamed"\ndate = 2010-06-12\n[subject]\nmass_kg = 77.0\nheight_m = 1.75\n'
        f'[[imu]]\nid = "ship"\nfile = "imu/deck.txt"\n{dev}[sync]\nreference = "ship"\n')
    names = ", ".join(f'"{s}"' for s in stages)
    (root / "pipe.toml").write_text(f'[pipeline]\nname = "imu_only"\nstages = [{names}]\n')
    return root


def test_a_renamed_mtig_export_is_ingested(shared_data: Path, tmp_path: Path) -> None:
    trial = _imu_only_trial(tmp_path / "t", shared_data / MTIG, ["ingest_imu"])
    assert main(["process", str(trial), "--quiet", "--pipeline", str(trial / "pipe.toml")]) == 0
    s = json.loads((trial / "out" / "summary.json").read_text())["ingest_imu"]["imus"]["ship"]
    # 3000 lines: four comment lines, the column header and 2995 rows at 120 Hz
    assert (s["file"], s["devices"], s["samples"], s["rate_hz"]) == ("deck.txt", ["unknown"], 2995, 120.0)
    assert {"lat", "lon", "alt", "acc_x", "gyr_z", "mag_y"} <= set(s["columns"])


def test_the_manifest_names_a_renamed_export_s_only_device(shared_data: Path, tmp_path: Path) -> None:
    trial = _imu_only_trial(tmp_path / "t", shared_data / MTIG, ["ingest_imu"], device="00a00001")
    assert main(["process", str(trial), "--quiet", "--pipeline", str(trial / "pipe.toml")]) == 0
    s = json.loads((trial / "out" / "summary.json").read_text())["ingest_imu"]["imus"]["ship"]
    assert s["devices"] == ["00A00001"]
    rec = read_trial_imu(trial / "imu" / "deck.txt", imu_id="ship", device="00a00001")
    assert rec.stream.meta["device_id"] == "00A00001" and rec.stream.frame == "sensor:00A00001"


def test_a_renamed_export_with_orientation_gives_the_deck_motion(shared_data: Path, tmp_path: Path) -> None:
    trial = _imu_only_trial(tmp_path / "t", shared_data / QUAT, ["ingest_imu", "deck_motion"])
    assert main(["process", str(trial), "--quiet", "--pipeline", str(trial / "pipe.toml")]) == 0
    summary = json.loads((trial / "out" / "summary.json").read_text())
    assert summary["ingest_imu"]["imus"]["ship"]["samples"] == 953
    assert (trial / "out" / "streams" / "ship_at_subject.parquet").is_file()
    assert summary["deck_motion"]["ship_at_sensor"]["roll"] > 0.0


def _device(n: int, offset: float) -> Stream:
    t = np.arange(n) / 100.0
    return Stream.from_arrays(t, {"packet_counter": np.arange(n, dtype=float), "acc_z": np.full(n, 9.81 + offset)},
                              units={"packet_counter": "count", "acc_z": "m/s^2"}, frame="sensor", source="x")


def _two_device_log(path: Path) -> Path:
    log = XsensLog(path, "xsens-ascii/mtm2022", {"00300A01": _device(200, 0.0), "00300A02": _device(200, 1.0)},
                   {"rate_hz": 100.0})
    write_xsens_ascii(log, path)
    return path


def test_a_multi_device_log_keeps_the_manifest_s_device(tmp_path: Path) -> None:
    p = _two_device_log(tmp_path / "bus.txt")
    rec = read_trial_imu(p, imu_id="person", device="00300a02")
    assert rec.stream.meta["device_id"] == "00300A02" and rec.devices == ("00300A01", "00300A02")
    np.testing.assert_allclose(rec.stream.column("acc_z"), 10.81)
    assert list(rec.others) == ["00300A01"]
    with pytest.raises(InputError, match=r"no device '00300A03' \(holds \['00300A01', '00300A02'\]\); "
                                         r"set \[\[imu\]\]\.device"):
        read_trial_imu(p, imu_id="person", device="00300A03")


def test_a_named_log_refuses_another_id(tmp_path: Path) -> None:
    p = tmp_path / "ship.txt"
    write_xsens_ascii(XsensLog(p, "xsens-ascii/mtm2022", {"00500A1B": _device(50, 0.0)}, {"rate_hz": 100.0}), p)
    assert read_trial_imu(p, imu_id="ship").stream.meta["device_id"] == "00500A1B"
    with pytest.raises(InputError, match=r"no device '00500A1C' \(holds \['00500A1B'\]\)"):
        read_trial_imu(p, imu_id="ship", device="00500A1C")
