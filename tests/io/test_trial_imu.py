"""read_trial_imu on the sample trial's logs: the named device kept, the others beside it, the key figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import InputError, MissingInputError
from trialproc.io.imu_log import read_imu_log, read_trial_imu

IMU = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial" / "imu"


def test_a_two_device_xbus_log_keeps_the_named_device_and_the_other_beside_it():
    rec = read_trial_imu(IMU / "person_xbus.mtb", imu_id="person", device="00300a02")
    log, damage = read_imu_log(IMU / "person_xbus.mtb")
    assert rec.devices == ("00300A02", "00300A03") and rec.format == log.format
    np.testing.assert_array_equal(rec.stream.data.to_numpy(), log.device("00300A02").data.to_numpy())
    assert rec.stream.source == "person"
    assert rec.stream.meta["device_id"] == "00300A02" and rec.stream.meta["file"] == "person_xbus.mtb"
    assert list(rec.others) == ["00300A03"] and rec.others["00300A03"].source == "person/00300A03"
    assert rec.damage == damage


def test_without_a_device_the_one_with_most_samples_is_kept_and_summarised():
    rec = read_trial_imu(IMU / "ship_mtig_00500A1B.txt", imu_id="ship")
    s = rec.summary()
    t = rec.stream.t
    assert rec.stream.meta["device_id"] == "00500A1B" and not rec.others
    assert s["samples"] == len(t) == 2400 and s["rate_hz"] == 100.0
    assert (s["t_first_s"], s["t_last_s"]) == (float(t[0]), float(t[-1]))
    assert s["gaps"] == 0 and s["longest_step_s"] == pytest.approx(0.01)
    assert s["file"] == "ship_mtig_00500A1B.txt" and s["devices"] == ["00500A1B"]
    assert s["columns"] == list(rec.stream.data.columns) and s["damage"]["damaged"] == 0


def test_gaps_in_the_kept_stream_are_counted():
    rec = read_trial_imu(IMU / "ship_mtig_00500A1B.txt", imu_id="ship")
    keep = np.ones(len(rec.stream), bool)
    keep[1000:1030] = False  # 0.31 s without a sample
    gappy = type(rec)(rec.stream.replace(data=rec.stream.data[keep]), rec.others, rec.damage, rec.format,
                      rec.devices, rec.file_name)
    s = gappy.summary()
    assert s["gaps"] == 1 and s["longest_step_s"] == pytest.approx(0.31) and s["samples"] == 2370


def test_bad_input_is_named(tmp_path):
    with pytest.raises(InputError, match=r"person_xbus\.mtb: no device '00300A09' "
                                         r"\(holds \['00300A02', '00300A03'\]\)"):
        read_trial_imu(IMU / "person_xbus.mtb", imu_id="person", device="00300A09")
    with pytest.raises(MissingInputError, match="absent.txt: no such file"):
        read_trial_imu(tmp_path / "absent.txt", imu_id="ship")
