"""MOTION.csv reader and the ``trialproc mii`` command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from trialproc.cli import main
from trialproc.errors import FormatError, MissingInputError
from trialproc.io.motion_csv import read_motion_csv, read_spectra_csv
from trialproc.testing import check_stream_contract
from trialproc.validation import mii

HEADER = "t,roll,pitch,yaw,acc_x,acc_y,acc_z"


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _sea_csv(path: Path, *, duration_s: float = 600.0, fs: float = 10.0) -> Path:
    """A roll-and-sway record: lateral tipping estimator crosses (b/h) g a few times a minute."""
    t = np.arange(0, duration_s, 1 / fs)
    rng = np.random.default_rng(7)
    roll = sum(0.08 * np.sin(w * t + rng.uniform(0, 6.3)) for w in (0.8, 1.0, 1.25))
    acc_y = sum(0.6 * np.sin(w * t + rng.uniform(0, 6.3)) for w in (0.9, 1.1))
    acc_z = 0.4 * np.sin(1.3 * t)
    rows = [HEADER] + [
        f"{a:.2f},{b:.6f},0.0,0.0,0.0,{c:.6f},{d:.6f}" for a, b, c, d in zip(t, roll, acc_y, acc_z, strict=True)
    ]
    return _write(path, rows)


def test_read_motion_csv(tmp_path: Path) -> None:
    p = _write(tmp_path / "MOTION.csv", ["# deck motion at the subject", HEADER,
                                         "0.0,0.01,0.02,0.5,0.1,0.2,0.3", "0.1,0.02,0.03,0.5,0.1,0.2,0.3",
                                         "", "0.2,0.03,0.04,0.5,0.1,0.2,0.3"])  # fmt: skip
    s, dmg = read_motion_csv(p)
    check_stream_contract(s)
    assert s.t == pytest.approx([0.0, 0.1, 0.2])
    assert s.column("roll") == pytest.approx([0.01, 0.02, 0.03])
    assert s.units["acc_z"] == "m/s^2" and s.frame == "ship"
    assert dmg.good == 3 and dmg.total == 0


def test_degrees_header_and_optional_columns(tmp_path: Path) -> None:
    p = _write(tmp_path / "m.csv", ["t,roll_deg,pitch_deg,yaw_deg,acc_x,acc_y,acc_z,roll_acc,note",
                                    "0,90,0,0,0,0,0,0.5,x", "1,45,0,0,0,0,0,0.25,y"])  # fmt: skip
    s, _ = read_motion_csv(p)
    assert s.column("roll") == pytest.approx([math.pi / 2, math.pi / 4])
    assert s.column("roll_acc") == pytest.approx([0.5, 0.25])
    assert "note" not in s.data.columns


def test_bad_rows_are_counted_or_refused(tmp_path: Path) -> None:
    p = _write(tmp_path / "m.csv", [HEADER, "0,0,0,0,0,0,0", "1,0,0,0,0,x,0", "2,0,0,0", "3,0,0,0,0,0,0"])
    s, dmg = read_motion_csv(p)
    assert len(s) == 2 and dmg.count("bad_row") == 2 and dmg.first_offset("bad_row") == 3
    with pytest.raises(FormatError, match=r"m.csv at line 3: bad row: column 'acc_y' is not a number: 'x'"):
        read_motion_csv(p, strict=True)
    p2 = _write(tmp_path / "m2.csv", [HEADER, "0,0,0,0,0,0,0", "1,0,0,0"])
    with pytest.raises(FormatError, match="at line 3: bad row: 4 fields, the header has 7"):
        read_motion_csv(p2, strict=True)


def test_format_errors(tmp_path: Path) -> None:
    p = _write(tmp_path / "a.csv", ["t,roll,pitch,yaw,acc_x,acc_y", "0,0,0,0,0,0"])
    with pytest.raises(FormatError, match=r"a.csv at line 1: missing column\(s\) acc_z"):
        read_motion_csv(p)
    p = _write(tmp_path / "b.csv", [HEADER, "0,0,0,0,0,0,0", "1,0,0,0,0,0,0", "# c", "1,0,0,0,0,0,0"])
    with pytest.raises(FormatError, match=r"b.csv at line 5: time does not increase: t=1.0 follows t=1.0"):
        read_motion_csv(p)
    p = _write(tmp_path / "c.csv", [HEADER])
    with pytest.raises(FormatError, match="no data rows after the header"):
        read_motion_csv(p)
    p = _write(tmp_path / "d.csv", ["# only a comment"])
    with pytest.raises(FormatError, match="no header row"):
        read_motion_csv(p)
    with pytest.raises(MissingInputError, match="no such file"):
        read_motion_csv(tmp_path / "nope.csv")


def test_cli_json_matches_library(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _sea_csv(tmp_path / "MOTION.csv")
    assert main(["mii", str(p), "--h", "1.0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    motion, _ = read_motion_csv(p)
    # the CLI's default facing is the manifest's ([subject].facing = "port")
    ref = mii.count_mii(motion, params=mii.MIIParameters(height_m=1.0, facing_rad=mii.FACING_RAD["port"]))
    for name in ("tipping_port", "tipping_starboard", "sliding_port"):
        assert out["estimators"][name]["count"] == ref.estimators[name].count
    assert out["estimators"]["tipping_port"]["count"] > 5  # the record does trip the estimator
    merged = ref.merged(min_separation_s=2.0)
    assert out["mii"]["count"] == len(merged)
    assert out["mii"]["risk"]["level"] >= 1


def test_cli_table_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _sea_csv(tmp_path / "MOTION.csv")
    wide = ["--b-over-h", "0.6", "--mu", "2.0"]
    # facing port, the lateral motion acts front/back: the foot length d/h = 0.17 still tips
    assert main(["mii", str(p), "--h", "1.0", *wide, "--facing-deg", "90"]) == 0
    text = capsys.readouterr().out
    assert "facing 90 deg" in text and "risk level 0" not in text
    assert main(["mii", str(p), "--h", "1.0", *wide, "--d-over-h", "0.6", "--facing-deg", "90"]) == 0
    text = capsys.readouterr().out
    assert "risk level 0 (negligible)" in text  # a base 0.6 h wide each way does not tip in this sea
    assert "tipping_left" in text


def test_cli_spectra(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _sea_csv(tmp_path / "MOTION.csv")
    # narrow band at 1 rad/s with m0 = 1 (m/s^2)^2 for tipping_port: Rice rate at (b/h) g = 2.4516625,
    # 60/(2 pi) exp(-2.4516625^2/2) = 9.5493 * 0.049544 = 0.47311 per minute
    w = np.linspace(0.9, 1.1, 401)
    S = 1.0 / (0.002 * math.sqrt(2 * math.pi)) * np.exp(-0.5 * ((w - 1.0) / 0.002) ** 2)
    sp = _write(tmp_path / "spec.csv", ["omega,tipping_port"] + [f"{a:.6f},{b:.9g}" for a, b in zip(w, S, strict=True)])
    omega, spectra = read_spectra_csv(sp)
    assert set(spectra) == {"tipping_port"} and len(omega) == 401
    assert main(["mii", str(p), "--h", "1.0", "--spectra", str(sp), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frequency_domain_rate_per_min"]["tipping_port"] == pytest.approx(0.47311, rel=2e-3)


def test_cli_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = _write(tmp_path / "bad.csv", ["t,roll,pitch", "0,0,0"])
    assert main(["mii", str(bad), "--h", "1.0"]) == 2
    assert "missing column(s) yaw, acc_x, acc_y, acc_z" in capsys.readouterr().err
    assert main(["mii", str(tmp_path / "none.csv"), "--h", "1.0"]) == 2
    assert "no such file" in capsys.readouterr().err
    good = _sea_csv(tmp_path / "MOTION.csv", duration_s=30.0)
    assert main(["mii", str(good), "--h", "-1"]) == 2
    assert "height_m: must be finite and > 0" in capsys.readouterr().err
    sp = _write(tmp_path / "spec.csv", ["omega,tipping_up", "0.5,1", "1.0,1"])
    assert main(["mii", str(good), "--h", "1.0", "--spectra", str(sp)]) == 2
    assert "unknown estimator column(s) tipping_up" in capsys.readouterr().err
    sp = _write(tmp_path / "spec2.csv", ["omega,tipping_port", "0.5,1", "0.4,1"])
    with pytest.raises(FormatError, match="spec2.csv at line 3: omega does not increase"):
        read_spectra_csv(sp)
    strict_bad = _write(tmp_path / "sb.csv", [HEADER, "0,0,0,0,0,0,0", "1,0,0,0,0,nan,0", "2,0,0,0,0,0,0"])
    assert main(["mii", str(strict_bad), "--h", "1.0", "--strict"]) == 2
    assert "line 3: bad row: column 'acc_y' is 'nan'" in capsys.readouterr().err


def test_cli_sea_state(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("trialproc.seakeeping.rao", reason="seakeeping RAOs not in this tree")
    p = _sea_csv(tmp_path / "MOTION.csv", duration_s=60.0)
    rates = {}
    for heading in ("90", "180"):
        assert main(["mii", str(p), "--h", "1.0", "--sea-state", "3.0", "5.0", "--heading-deg", heading, "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["frequency_domain_source"] == "sea state"
        rates[heading] = out["frequency_domain_rate_per_min"]
    # beam seas tip the subject sideways (several per minute), head seas fore and aft only
    assert rates["90"]["tipping_port"] > 1.0 and rates["180"]["tipping_port"] < 1e-3
    assert rates["180"]["tipping_forward"] > 0.1 and rates["90"]["tipping_forward"] < 1e-3
    sp = _write(tmp_path / "spec.csv", ["omega,tipping_port", "0.5,1", "1.0,1"])
    assert main(["mii", str(p), "--h", "1.0", "--sea-state", "2", "6", "--spectra", str(sp)]) == 2
    assert "give only one of --spectra, --sea-state or --welch" in capsys.readouterr().err


def test_cli_criteria(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from trialproc.validation.criteria import check_record

    p = _sea_csv(tmp_path / "MOTION.csv")
    assert main(["mii", str(p), "--h", "1.0", "--standard", "uscg", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    crit = {c["quantity"]: c for c in out["criteria"]}
    assert set(crit) == {"roll", "pitch", "vertical_acc", "lateral_acc", "mii", "msi"}
    assert all(c["standard"] == "uscg" for c in crit.values())
    motion, _ = read_motion_csv(p)
    ref = {c.quantity: c for c in check_record(motion, standard="uscg", mii_per_min=out["mii"]["rate_per_min"])}
    assert crit["roll"]["value"] == pytest.approx(ref["roll"].value)
    assert crit["mii"]["passed"] == (out["mii"]["rate_per_min"] <= 2.1)
    assert main(["mii", str(p), "--h", "1.0"]) == 0
    assert "stanag4154 roll (rms)" in capsys.readouterr().out


def test_crlf_and_byte_order_mark(tmp_path: Path) -> None:
    p = tmp_path / "win.csv"
    p.write_bytes(b"\xef\xbb\xbf" + f"{HEADER}\r\n0,0.1,0,0,0,0,0\r\n1,0.2,0,0,0,0,0\r\n".encode())
    s, dmg = read_motion_csv(p)
    assert s.column("roll") == pytest.approx([0.1, 0.2]) and dmg.total == 0


def test_cli_welch(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _sea_csv(tmp_path / "MOTION.csv", duration_s=1800.0)
    assert main(["mii", str(p), "--h", "1.0", "--welch", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frequency_domain_source"] == "Welch+Rice"
    counted = out["estimators"]["tipping_port"]["rate_per_min"]
    rice = out["frequency_domain_rate_per_min"]["tipping_port"]
    # this record is a sum of five sines, not Gaussian: only the order of magnitude must agree
    assert counted > 1.0 and 0.3 * counted < rice < 3 * counted
