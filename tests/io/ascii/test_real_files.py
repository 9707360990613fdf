"""What the real Xsens exports in the shared data folder hold, read through read_xsens_ascii."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from trialproc.errors import FormatError
from trialproc.io.xsens_ascii import read_xsens_ascii
from trialproc.testing import check_stream_contract

IMU9 = [f"{k}_{a}" for k in ("acc", "gyr", "mag") for a in "xyz"]
RM_FILE_ORDER = [f"rm_{i}{j}" for j in "123" for i in "123"]  # Mat[1][1], Mat[2][1], Mat[3][1], Mat[1][2] ...


def test_mt_software_2009_quaternion_50hz(real: dict[str, Path]) -> None:
    log, damage = read_xsens_ascii(real["01"])
    assert log.format == "xsens-ascii/mt-software-2009"
    assert log.header["rate_hz"] == 50.0
    assert log.header["scenario"] == "4.9"
    assert log.header["firmware"] == "2.5.1"
    assert log.header["start_time"] == "0"
    s = log.device()
    check_stream_contract(s)
    assert list(log.devices) == ["unknown"]
    assert list(s.data.columns) == ["packet_counter", *IMU9, "q_w", "q_x", "q_y", "q_z"]
    assert len(s) == 953 and damage.good == 953 and damage.total == 0
    first, last = s.data.iloc[0], s.data.iloc[-1]
    assert first["packet_counter"] == 2552 and last["packet_counter"] == 3504
    assert s.t[0] == 2552 / 50.0 and s.t[-1] == 3504 / 50.0
    np.testing.assert_array_equal(np.diff(s.data["packet_counter"]), 1.0)
    assert first["acc_x"] == 4.374240 and first["gyr_y"] == -0.030138 and first["q_z"] == 0.292765
    assert last["acc_z"] == -2.205020 and last["q_w"] == 0.554986
    assert s.meta["time_source"] == "packet_counter" and s.meta["time_unit"] == "s"
    q = s.data[["q_w", "q_x", "q_y", "q_z"]].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=2e-6)


def test_mt_software_2009_mtig_120hz_position_in_radians(real: dict[str, Path]) -> None:
    log, damage = read_xsens_ascii(real["02"])
    s = log.device()
    check_stream_contract(s)
    assert log.header["rate_hz"] == 120.0 and log.header["scenario"] == "5.9"
    assert list(s.data.columns) == ["packet_counter", *IMU9, "lat", "lon", "alt"]
    assert len(s) == 2995 and damage.total == 0
    assert s.data["packet_counter"].iloc[0] == 37328 and s.data["packet_counter"].iloc[-1] == 40322
    assert s.t[0] == 37328 / 120.0
    np.testing.assert_allclose(np.diff(s.t), 1 / 120.0, rtol=1e-9)
    # no GPS fix in that recording: the export's 0, 0, 0 is missing, with the reason
    assert s.data[["lat", "lon", "alt"]].isna().all().all()
    assert s.meta["not_measured"]["lat"] == {"count": 2995, "first_sample": 0,
                                             "reason": "no GNSS fix (latitude and longitude 0)"}
    assert s.data["acc_x"].iloc[0] == -9.404340 and s.data["mag_z"].iloc[-1] == -0.363840
    assert s.units["lat"] == "rad" and s.units["gyr_x"] == "rad/s"


def test_mtm2019_long_header_without_rate(real: dict[str, Path]) -> None:
    log, damage = read_xsens_ascii(real["05"])
    assert log.format == "xsens-ascii/mtm2019"
    h = log.header
    assert h["software"] == "MT Manager 2019.2.0"
    assert h["xda_version"].startswith("2019.2.0 build 3853")
    assert h["product_code"] == "MTW2-3A7G6" and h["firmware"] == "4.3.5" and h["hardware_version"] == "1.1.0"
    assert h["filter_profile"] == "human(46.1)" and h["global_frame"] == "ENU"
    assert "rate_hz" not in h
    assert list(log.devices) == ["00B40DE4"]
    s = log.device("00b40de4")
    check_stream_contract(s)
    assert s.frame == "sensor:00B40DE4"
    assert list(s.data.columns) == ["packet_counter", *IMU9, *RM_FILE_ORDER]
    # no rate and no SampleTimeFine: time is in samples, and says so
    assert s.meta["time_unit"] == "sample"
    np.testing.assert_array_equal(s.t, [3027.0, 3028.0, 3029.0, 3030.0])
    assert s.data["rm_11"].iloc[0] == 0.087806 and s.data["rm_21"].iloc[0] == 0.323040
    assert s.data["rm_12"].iloc[0] == -0.947288 and s.data["rm_33"].iloc[-1] == 0.274573
    R = s.data[[f"rm_{i}{j}" for i in "123" for j in "123"]].to_numpy().reshape(-1, 3, 3)
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-5)
    assert damage.total == 0


def test_mtm2019_rate_given_by_caller(real: dict[str, Path]) -> None:
    log, _ = read_xsens_ascii(real["05"], rate_hz=100.0)
    s = log.device()
    assert s.meta["time_unit"] == "s"
    np.testing.assert_array_equal(s.t, np.array([3027.0, 3028.0, 3029.0, 3030.0]) / 100.0)


def test_mtm2022_tab_nan_quaternion_matrix_and_euler_agree(real: dict[str, Path]) -> None:
    log, damage = read_xsens_ascii(real["06a"])
    assert log.format == "xsens-ascii/mtm2022"
    assert log.header["software"] == "MT Manager 2022.2.0" and log.header["firmware"] == "4.4.0"
    # SampleTimeFine and the date columns are NaN throughout: dropped, listed
    assert log.header["empty_columns"] == ["SampleTimeFine", "Year", "Month", "Day", "Second"]
    s = log.device("00B42D4B")
    check_stream_contract(s)
    assert len(s) == 5
    assert "sample_time_fine" not in s.data.columns and "utc_time" not in s.data.columns
    assert np.isnan(s.data["acc_x"].iloc[0]) and s.data["acc_x"].iloc[1] == 0.057993
    assert damage.count("nan_run") == 1 and damage.first_offset("nan_run") == 14 and damage.total == 1
    assert s.data["yaw"].iloc[0] == pytest.approx(np.deg2rad(-116.105418), abs=1e-15)
    assert s.data["yaw"].iloc[-1] == pytest.approx(np.deg2rad(-116.108018), abs=1e-15)
    assert s.data["roll"].iloc[-1] == pytest.approx(np.deg2rad(-0.035352), abs=1e-15)
    np.testing.assert_array_equal(s.column("packet_counter"), [51400, 51401, 51402, 51403, 51404])
    for _, r in s.data.iterrows():
        rot = Rotation.from_quat([r.q_x, r.q_y, r.q_z, r.q_w])
        M = np.array([[r[f"rm_{i}{j}"] for j in "123"] for i in "123"])
        # Mat[i][j] is element (i, j) of R_global_from_sensor, the matrix of the quaternion
        np.testing.assert_allclose(M, rot.as_matrix(), atol=5e-6)
        # Euler angles: Z-Y-X sequence (yaw, pitch, roll), now in radians
        np.testing.assert_allclose(rot.as_euler("ZYX")[::-1], [r.roll, r.pitch, r.yaw], atol=2e-6)


def test_mtm2022_semicolon_empty_fields_match_tab_export(real: dict[str, Path]) -> None:
    semi, damage = read_xsens_ascii(real["06b"])
    tab, _ = read_xsens_ascii(real["06a"])
    assert semi.header["delimiter"] == ";" and tab.header["delimiter"] == "\t"
    a, b = semi.device(), tab.device()
    check_stream_contract(a)
    assert damage.total == 0  # the ';' export keeps the Acc_X that the tab file lost
    assert a.data["acc_x"].iloc[0] == 0.074225
    assert list(a.data.columns) == ["packet_counter", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z",
                                    *RM_FILE_ORDER]
    last = a.data.iloc[-1]
    assert (last["packet_counter"], last["acc_z"], last["gyr_z"], last["rm_33"]) == (51404, 9.956912, -0.001358,
                                                                                       0.999947)
    assert list(semi.devices) == ["00B42D4B"] and semi.header["product_code"] == "MTW2-3A7G6"
    shared = [c for c in a.data.columns if c != "acc_x"]
    np.testing.assert_array_equal(a.data[shared].to_numpy(), b.data[shared].to_numpy())
    np.testing.assert_array_equal(a.t, b.t)


@pytest.mark.parametrize("key", ["01", "02", "05", "06a", "06b"])
def test_every_real_file_strict_reads_or_names_its_damage(real: dict[str, Path], key: str) -> None:
    if key == "06a":
        with pytest.raises(FormatError, match=r"at line 14: 1 runs of missing values .*strict=True"):
            read_xsens_ascii(real[key], strict=True)
    else:
        log, damage = read_xsens_ascii(real[key], strict=True)
        assert damage.total == 0 and damage.good == len(log.device())
