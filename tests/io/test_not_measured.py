"""Missing is missing (issue 16, item 4): the values devices and exports write for "not measured"
(no GNSS fix, no valid UTC, zeros of mixed-rate rows) are NaN, with the reason counted."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from trialproc.cli import main
from trialproc.io.imu_log import read_imu_log, read_trial_imu
from trialproc.io.xsens_ascii import read_xsens_ascii, write_xsens_ascii
from trialproc.io.xsens_log import CANONICAL_UNITS, mask_not_measured
from trialproc.types import Stream

MTIG = "xsens/02_oldMTM_MTiG_fw2.5.1_120Hz_LatLonAlt_skinematics_walking_lowerLeg.txt"
NO_FIX = "no GNSS fix (latitude and longitude 0)"
#: 1980-01-06, the GPS epoch, and 2010-06-12 12:00 UTC, in s since the Unix epoch
GPS_EPOCH, TRIAL_NOON = 315964800.0, 1276344000.0


def _stream(**cols: np.ndarray) -> Stream:
    n = len(next(iter(cols.values())))
    cols = {"packet_counter": np.arange(n, dtype=float), **cols}
    return Stream.from_arrays(np.arange(n) / 100.0, cols, {k: CANONICAL_UNITS[k] for k in cols},
                              frame="sensor:00500A1B", source="x", meta={"device_id": "00500A1B", "rate_hz": 100.0})


def test_the_real_mtig_export_without_a_fix_has_no_position(shared_data: Path) -> None:
    rec = read_trial_imu(shared_data / MTIG, imu_id="ship")
    s = rec.stream
    assert s.data[["lat", "lon", "alt"]].isna().all().all()
    assert np.isfinite(s.data[["acc_x", "gyr_y", "mag_z"]].to_numpy()).all()
    summary = rec.summary()
    assert summary["not_measured"]["lon"] == {"count": 2995, "first_sample": 0, "reason": NO_FIX}
    assert summary["damage"]["damaged"] == 0  # a recording without a fix is not a damaged file


def test_only_the_rows_without_a_fix_are_missing() -> None:
    lat = np.array([0.0, 0.0, 0.7091, 0.0, 0.7092])
    lon = np.array([0.0, 0.0, 0.2509, 0.2510, 0.2511])  # row 3: on the equator, a real fix
    alt = np.array([0.0, 5.0, 2.5, 2.6, 2.7])
    s = mask_not_measured(_stream(lat=lat, lon=lon, alt=alt))
    np.testing.assert_array_equal(np.isnan(s.column("lat")), [True, True, False, False, False])
    np.testing.assert_array_equal(np.isnan(s.column("alt")), [True, True, False, False, False])
    np.testing.assert_array_equal(s.column("lon")[2:], lon[2:])
    assert s.meta["not_measured"]["alt"] == {"count": 2, "first_sample": 0, "reason": NO_FIX}


@pytest.mark.parametrize(
    ("cols", "masked", "reason"),
    [
        ({"utc_time": np.array([GPS_EPOCH, 0.0, TRIAL_NOON, TRIAL_NOON + 0.01])}, [True, True, False, False],
         "no valid UTC"),
        ({"pressure": np.array([101325.0, 0.0, 101320.0, 0.0])}, [False, True, False, True], "pressure 0 Pa"),
        ({f"mag_{a}": np.array([0.0, 0.4, 0.0, 0.1 * (a == "z")]) for a in "xyz"}, [True, False, True, False],
         "magnetic field 0 0 0"),
        ({f"q_{a}": np.array([0.0, 1.0 * (a == "w"), 0.0, 0.5]) for a in "wxyz"}, [True, False, True, False],
         "quaternion 0 0 0 0"),
    ],
)
def test_placeholders_are_missing_with_their_reason(cols: dict[str, np.ndarray], masked: list[bool],
                                                    reason: str) -> None:
    s = mask_not_measured(_stream(**cols))
    for c in cols:
        np.testing.assert_array_equal(np.isnan(s.column(c)), masked)
        kept = ~np.array(masked)
        np.testing.assert_array_equal(s.column(c)[kept], cols[c][kept])
        assert s.meta["not_measured"][c]["count"] == sum(masked) and reason in s.meta["not_measured"][c]["reason"]


def test_a_stream_without_placeholders_is_returned_as_is() -> None:
    s = _stream(lat=np.array([0.7, 0.7]), lon=np.array([0.0, 0.0]), pressure=np.array([1e5, 1e5]))
    assert mask_not_measured(s) is s and "not_measured" not in s.meta


def test_a_mixed_rate_export_reads_its_zero_placeholders_as_missing(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    # GNSS and UTC at 25 Hz in a 100 Hz export: the rows between two fixes hold 0 (written by our own writer)
    n = 40
    fix = np.arange(n) % 4 == 0
    lat = np.where(fix, np.radians(40.85 + 1e-6 * np.arange(n)), 0.0)
    lon = np.where(fix, np.radians(14.27), 0.0)
    utc = np.where(fix, TRIAL_NOON + np.arange(n) / 100.0, GPS_EPOCH)
    acc = 9.81 + 0.01 * np.sin(np.arange(n))
    s = _stream(acc_z=acc, lat=lat, lon=lon, alt=np.where(fix, 3.0, 0.0), utc_time=utc)
    p = write_xsens_ascii(s, tmp_path / "mixed_00500A1B.txt")
    log, damage = read_xsens_ascii(p, strict=True)
    got = log.device()
    for c in ("lat", "lon", "alt", "utc_time"):
        np.testing.assert_array_equal(np.isfinite(got.column(c)), fix, err_msg=c)
    np.testing.assert_allclose(got.column("lat")[fix], lat[fix], rtol=1e-12)
    np.testing.assert_allclose(got.column("utc_time")[fix], utc[fix], atol=1e-6)
    np.testing.assert_allclose(got.column("acc_z"), acc, rtol=1e-12)
    assert got.meta["not_measured"]["utc_time"]["count"] == n - fix.sum() and damage.to_dict()["damaged"] == 0
    assert read_imu_log(p)[0].device().meta["not_measured"] == got.meta["not_measured"]
    assert main(["inspect", str(p)]) == 0
    out = capsys.readouterr().out
    assert f"not measured: lat x30, lon x30, alt x30: {NO_FIX}" in out
    assert "not measured: utc_time x30: no valid UTC" in out
    assert main(["inspect", str(p), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["devices"]["00500A1B"]
    assert d["not_measured"]["lat"]["count"] == 30 and d["nan_counts"]["lat"] == 30
