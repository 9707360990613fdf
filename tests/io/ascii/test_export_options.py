"""ASCII exports of every generation and export option (issue 16, item 2).

Each fixture is cut from a real export (a few rows) and rewritten here the way
the export option in question writes it: an MT Manager 4.x export of an MTi-G
whose UTC and Euler columns are empty in every row, the 'Space' delimiter, an
"Update Rate: Various" header or none, without SampleTimeFine.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from trialproc.cli import main
from trialproc.errors import FormatError, ParameterError
from trialproc.io.imu_log import read_trial_imu
from trialproc.io.xsens_ascii import read_xsens_ascii

#: the MT Manager 4.x header (no version line, "Update Rate", "Filter Profile", "Option Flags")
MTM4_HEADER = ["// Start Time: Unknown", "// Update Rate: 120.0Hz", "// Filter Profile: General",
               "// Option Flags: AHS Disabled, ICC Disabled", "// Firmware Version: 1.1.2"]
#: columns MT Manager 4.x writes for an MTi-G output with UTC and Euler angles selected
UNFILLED = ["UTC_Nano", "UTC_Year", "UTC_Month", "UTC_Day", "UTC_Hour", "Roll", "Pitch", "Yaw"]


def _rows(path: Path, n: int) -> tuple[list[str], list[list[str]]]:
    """Column names and the first ``n`` data rows of a tab-delimited export (trailing tab removed)."""
    lines = [ln for ln in path.read_text(encoding="utf-8-sig").splitlines() if ln.strip() and not ln.startswith("//")]
    split = [ln.strip().split("\t") for ln in lines[: n + 1]]
    return split[0], split[1:]


def _mtm4_mtig(src: Path, dst: Path, *, n: int = 20, header: list[str] | None = None, delim: str = "\t") -> Path:
    """The real MTi-G rows (Counter, Acc, Gyr, Mag, Latitude ...) as MT Manager 4.x writes them, UTC and Euler
    columns present and empty in every row."""
    names, rows = _rows(src, n)
    names = ["PacketCounter", *names[1:], *UNFILLED]
    body = [delim.join([*r, *[""] * len(UNFILLED)]) for r in rows]
    dst.write_text("\n".join([*(MTM4_HEADER if header is None else header), delim.join(names), *body]) + "\n")
    return dst


def test_mtm4_export_with_trailing_empty_columns_is_read(real: dict[str, Path], tmp_path: Path) -> None:
    p = _mtm4_mtig(real["02"], tmp_path / "mtig710.txt")
    assert p.read_text().splitlines()[6].endswith("\t" * len(UNFILLED))  # the fixture is what the issue saw
    log, damage = read_xsens_ascii(p, strict=True)
    assert log.format == "xsens-ascii/mtm4"
    assert log.header["rate_hz"] == 120.0 and log.header["filter_profile"] == "General"
    assert set(UNFILLED) <= set(log.header["empty_columns"])
    s = log.device()
    assert len(s) == 20 and damage.good == 20 and damage.to_dict()["damaged"] == 0
    assert "roll" not in s.data.columns and "utc_time" not in s.data.columns
    _, rows = _rows(real["02"], 20)
    np.testing.assert_allclose(s.column("acc_x"), [float(r[1]) for r in rows])
    np.testing.assert_allclose(s.column("mag_z"), [float(r[9]) for r in rows])
    np.testing.assert_allclose(s.t, (np.array([int(r[0]) for r in rows]) - int(rows[0][0])) / 120.0 + s.t[0])


def test_a_row_short_of_fields_is_still_refused(real: dict[str, Path], tmp_path: Path) -> None:
    p = _mtm4_mtig(real["02"], tmp_path / "short.txt")
    lines = p.read_text().splitlines()
    lines[6:] = [ln[:-1] for ln in lines[6:]]  # every row one field short: no column of its own for Yaw
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=r"short.txt at line 7: data row has 20 field\(s\) but the column header "
                                          r"names 21"):
        read_xsens_ascii(p)


def test_the_old_software_s_trailing_tab_is_still_no_column(real: dict[str, Path]) -> None:
    log, damage = read_xsens_ascii(real["02"], strict=True)
    assert log.format == "xsens-ascii/mt-software-2009" and damage.to_dict()["damaged"] == 0
    assert log.header["columns"][-1] == "Altitude" and len(log.device()) == 2995


def test_space_delimited_export_reads_as_the_tab_export(real: dict[str, Path], tmp_path: Path) -> None:
    src = real["05"]
    p = tmp_path / "space.txt"
    p.write_text(src.read_text(encoding="utf-8-sig").replace("\t", " "))
    tab, _ = read_xsens_ascii(src, rate_hz=100.0)
    space, damage = read_xsens_ascii(p, rate_hz=100.0, strict=True)
    assert space.header["delimiter"] == " " and damage.to_dict()["damaged"] == 0
    a, b = tab.device(), space.device()
    assert list(a.data.columns) == list(b.data.columns) and len(b) == 4
    np.testing.assert_array_equal(a.data.to_numpy(), b.data.to_numpy())
    np.testing.assert_array_equal(a.t, b.t)


def test_space_delimited_mtm4_export_with_empty_columns(real: dict[str, Path], tmp_path: Path) -> None:
    # with spaces the export writes NaN for a missing value: an empty field would be two delimiters
    names, rows = _rows(real["02"], 5)
    p = tmp_path / "space_mtig.txt"
    lines = [*MTM4_HEADER, " ".join(["PacketCounter", *names[1:], "Roll"]), *(" ".join([*r, "NaN"]) for r in rows)]
    p.write_text("\n".join(lines) + "\n")
    log, _ = read_xsens_ascii(p, strict=True)
    assert log.format == "xsens-ascii/mtm4" and "Roll" in log.header["empty_columns"]
    np.testing.assert_allclose(log.device().column("mag_z"), [float(r[9]) for r in rows])


@pytest.mark.parametrize("rate_line", ["// Update Rate: Various", None])
def test_export_without_a_time_base_takes_rate_hz(real: dict[str, Path], tmp_path: Path, rate_line: str | None) -> None:
    header = [h for h in MTM4_HEADER if not h.startswith("// Update Rate")]
    if rate_line:
        header.insert(1, rate_line)
    p = _mtm4_mtig(real["02"], tmp_path / "various.txt", header=header)
    log, _ = read_xsens_ascii(p)
    assert log.format == "xsens-ascii/mtm4" and "rate_hz" not in log.header
    assert log.header.get("rate_text") == ("Various" if rate_line else None)
    s = log.device()
    assert s.meta["time_unit"] == "sample"
    np.testing.assert_array_equal(np.diff(s.t), 1.0)
    given = read_xsens_ascii(p, rate_hz=120.0)[0].device()
    assert given.meta["time_unit"] == "s"
    np.testing.assert_allclose(given.t, s.t / 120.0)
    with pytest.raises(ParameterError, match=r"rate_hz: must be finite and > 0, got 0"):
        read_xsens_ascii(p, rate_hz=0)


def test_inspect_says_samples_without_a_time_base(real: dict[str, Path], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    header = [h if not h.startswith("// Update Rate") else "// Update Rate: Various" for h in MTM4_HEADER]
    p = _mtm4_mtig(real["02"], tmp_path / "various.txt", header=header)
    assert main(["inspect", str(p)]) == 0
    out = capsys.readouterr().out
    assert "format:  xsens-ascii/mtm4" in out and "rate_text: Various" in out
    assert "device unknown: 20 samples, no time base" in out and "sample numbers 37328 .. 37347" in out
    assert " Hz" not in out.split("rate_text")[1]
    assert main(["inspect", str(p), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["devices"]["unknown"]
    assert (d["time_unit"], d["rate_hz"]) == ("sample", None)
    assert main(["inspect", str(p), "--rate-hz", "120"]) == 0
    out = capsys.readouterr().out
    assert "device unknown: 20 samples at 120.000 Hz, t 311.06666666666666 .. 311.225 s (0.158 s)" in out


def test_manifest_rate_hz_reaches_the_reader(real: dict[str, Path], tmp_path: Path) -> None:
    header = [h if not h.startswith("// Update Rate") else "// Update Rate: Various" for h in MTM4_HEADER]
    p = _mtm4_mtig(real["02"], tmp_path / "deck.txt", n=600, header=header)
    assert read_trial_imu(p, imu_id="ship").stream.meta["time_unit"] == "sample"
    trial = tmp_path / "t"
    (trial / "imu").mkdir(parents=True)
    p.rename(trial / "imu" / "deck.txt")
    (trial / "trial.toml").write_text(
        '[trial]\nid = "various"\ndate = 2010-06-12\n[subject]\nmass_kg = 77.0\nheight_m = 1.75\n'
        '[[imu]]\nid = "ship"\nfile = "imu/deck.txt"\nrate_hz = 120.0\n[sync]\nreference = "ship"\n')
    (trial / "pipe.toml").write_text('[pipeline]\nname = "imu_only"\nstages = ["ingest_imu"]\n')
    assert main(["process", str(trial), "--quiet", "--pipeline", str(trial / "pipe.toml")]) == 0
    s = json.loads((trial / "out" / "summary.json").read_text())["ingest_imu"]["imus"]["ship"]
    assert (s["format"], s["samples"], s["rate_hz"]) == ("xsens-ascii/mtm4", 600, 120.0)
    assert s["t_last_s"] - s["t_first_s"] == pytest.approx(599 / 120.0)
