"""Damaged and wrong input: recovered and counted, or refused with the line and a fix."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import FormatError, MissingInputError, ParameterError
from trialproc.io.xsens_ascii import read_xsens_ascii

Mutate = Callable[..., Path]


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def _insert(at: int, *rows: bytes) -> Callable[[bytes], bytes]:
    """Insert rows so that the first becomes file line ``at`` (1-based)."""

    def edit(data: bytes) -> bytes:
        lines = _lines(data)
        return b"\n".join(lines[: at - 1] + list(rows) + lines[at - 1:])

    return edit


def test_crlf_and_byte_order_mark_read_like_lf(real: dict[str, Path], mutate: Mutate) -> None:
    ref = read_xsens_ascii(real["01"])[0].device()
    crlf = mutate(real["01"], lambda d: b"\xef\xbb\xbf" + d.replace(b"\n", b"\r\n"))
    log, damage = read_xsens_ascii(crlf)
    assert log.header["rate_hz"] == 50.0 and damage.total == 0
    np.testing.assert_array_equal(log.device().data.to_numpy(), ref.data.to_numpy())


def test_truncated_tail_dropped_and_counted(real: dict[str, Path], mutate: Mutate) -> None:
    cut = mutate(real["01"], lambda d: d[:-40])  # the last row loses its last fields and the newline
    log, damage = read_xsens_ascii(cut)
    assert len(log.device()) == 952 and damage.good == 952
    assert damage.count("truncated_tail") == 1 and damage.first_offset("truncated_tail") == 958
    assert damage.kinds["truncated_tail"].unit == "line"
    with pytest.raises(FormatError, match=r"at line 958: the last line is cut short .*strict=True"):
        read_xsens_ascii(cut, strict=True)


def test_truncated_tail_of_old_export_detected_by_missing_trailing_tab(real: dict[str, Path], mutate: Mutate) -> None:
    cut = mutate(real["01"], lambda d: d[:-3])  # "0.289699\t\n" -> "0.2896": field count intact
    log, damage = read_xsens_ascii(cut)
    assert damage.count("truncated_tail") == 1 and log.device().column("q_z")[-1] == 0.289144


def test_garbage_lines_skipped_and_counted(real: dict[str, Path], mutate: Mutate) -> None:
    bad = mutate(real["01"], _insert(300, b"\x00\xff\xfe@@ radio dropout @@", b"12\t34"))
    log, damage = read_xsens_ascii(bad)
    assert len(log.device()) == 953
    assert damage.count("garbage_line") == 2 and damage.first_offset("garbage_line") == 300
    assert damage.count("counter_gap") == 0
    with pytest.raises(FormatError, match=r"at line 300: lines that are not data rows"):
        read_xsens_ascii(bad, strict=True)


def test_repeated_header_mid_file(real: dict[str, Path], mutate: Mutate) -> None:
    lines = _lines(real["01"].read_bytes())
    joined = mutate(real["01"], _insert(500, *lines[:5]))  # a second export appended in the middle
    log, damage = read_xsens_ascii(joined)
    assert len(log.device()) == 953
    assert damage.count("repeated_header") == 5 and damage.first_offset("repeated_header") == 500
    assert damage.total == 5


def test_malformed_number_goes_through_the_slow_path(real: dict[str, Path], mutate: Mutate) -> None:
    def edit(data: bytes) -> bytes:
        lines = _lines(data)
        fields = lines[99].split(b"\t")  # file line 100
        fields[3] = b"1.2.3"  # passes the character pre-scan, fails the number parser
        lines[99] = b"\t".join(fields)
        return b"\n".join(lines)

    log, damage = read_xsens_ascii(mutate(real["01"], edit))
    s = log.device()
    assert len(s) == 952 and damage.count("garbage_line") == 1 and damage.first_offset("garbage_line") == 100
    assert damage.count("counter_gap") == 1
    ref = read_xsens_ascii(real["01"])[0].device()
    np.testing.assert_array_equal(s.column("acc_x"), np.delete(ref.column("acc_x"), 94))


def test_decimal_commas_with_semicolons_converted(real: dict[str, Path], mutate: Mutate) -> None:
    def commas(data: bytes) -> bytes:
        head, _, body = data.partition(b"Mat[3][3]\n")
        return head + b"Mat[3][3]\n" + body.replace(b".", b",")

    log, damage = read_xsens_ascii(mutate(real["06b"], commas))
    ref = read_xsens_ascii(real["06b"])[0].device()
    assert log.header["decimal"] == "," and damage.total == 0
    np.testing.assert_array_equal(log.device().data.to_numpy(), ref.data.to_numpy())


def test_decimal_commas_with_tabs_converted(real: dict[str, Path], mutate: Mutate) -> None:
    def commas(data: bytes) -> bytes:
        head, _, body = data.partition(b"Mat[3][3]\n")
        return head + b"Mat[3][3]\n" + body.replace(b".", b",")

    log, _ = read_xsens_ascii(mutate(real["06a"], commas))
    ref = read_xsens_ascii(real["06a"])[0].device()
    np.testing.assert_array_equal(log.device().data.to_numpy(), ref.data.to_numpy())


def test_mixed_decimal_marks_refused(real: dict[str, Path], mutate: Mutate) -> None:
    def one_row(data: bytes) -> bytes:
        lines = _lines(data)
        lines[14] = lines[14].replace(b".", b",")  # file line 15
        return b"\n".join(lines)

    with pytest.raises(FormatError, match=r"at line 15: both decimal commas and decimal points .*one number format"):
        read_xsens_ascii(mutate(real["06b"], one_row))


def test_decimal_commas_with_comma_delimiter_refused(real: dict[str, Path], mutate: Mutate) -> None:
    edit = _semicolon_to_comma_with_decimal_commas
    with pytest.raises(FormatError, match=r"at line 14: data row has 36 field\(s\) but the column header names 21 "
                                          r"\(decimal commas with a ',' delimiter are ambiguous"):
        read_xsens_ascii(mutate(real["06b"], edit))


def _semicolon_to_comma_with_decimal_commas(data: bytes) -> bytes:
    head, _, body = data.partition(b"Mat[3][3]\n")
    return head.replace(b";", b",") + b"Mat[3][3]\n" + body.replace(b".", b",").replace(b";", b",")


def test_rows_with_another_delimiter_than_the_header(real: dict[str, Path], mutate: Mutate) -> None:
    def rows_semicolon(data: bytes) -> bytes:
        head, _, body = data.partition(b"Mat[3][3]\n")
        return head + b"Mat[3][3]\n" + body.replace(b"\t", b";")

    with pytest.raises(FormatError, match=r"at line 14: data row has 1 field\(s\) but the column header names 28 "
                                          r"\(the rows are separated by ';' but the column header by tabs"):
        read_xsens_ascii(mutate(real["06a"], rows_semicolon))


def test_space_separated_export_is_read_and_a_header_without_delimiter_refused(tmp_path: Path) -> None:
    (tmp_path / "s.txt").write_bytes(b"// Sample rate: 50.0Hz\nCounter Acc_X Acc_Y\n1 2 3\n2 4 5\n")
    log, _ = read_xsens_ascii(tmp_path / "s.txt")
    assert log.header["delimiter"] == " "
    np.testing.assert_array_equal(log.device().column("acc_y"), [3.0, 5.0])
    (tmp_path / "one.txt").write_bytes(b"// Sample rate: 50.0Hz\nCounter\n1\n")
    with pytest.raises(FormatError, match=r"one.txt at line 2: the column header 'Counter' has no tab, ';', ',' or "
                                          r"space delimiter.*export again from MT Manager"):
        read_xsens_ascii(tmp_path / "one.txt")


def test_no_known_column_names_the_line(tmp_path: Path) -> None:
    (tmp_path / "c.csv").write_bytes(b"// exported by something else\ntime;x;y\n0;1;2\n")
    with pytest.raises(FormatError, match=r"at line 2: no known Xsens column in the column header \('time', 'x', 'y'\)"
                                          r" \(expected a time column \(PacketCounter, Counter, SampleTimeFine\)"):
        read_xsens_ascii(tmp_path / "c.csv")


def test_header_without_column_line_or_rows(tmp_path: Path) -> None:
    (tmp_path / "h.txt").write_bytes(b"// Start Time: 0\n// Sample rate: 50.0Hz\n")
    with pytest.raises(FormatError, match=r"at line 2: no column header line found"):
        read_xsens_ascii(tmp_path / "h.txt")
    (tmp_path / "e.txt").write_bytes(b"// Sample rate: 50.0Hz\nCounter\tAcc_X\n")
    with pytest.raises(FormatError, match=r"at line 3: no data rows after the column header \(the export is empty"):
        read_xsens_ascii(tmp_path / "e.txt")


def test_mostly_garbage_is_refused_not_recovered(real: dict[str, Path], mutate: Mutate) -> None:
    def shred(data: bytes) -> bytes:
        lines = _lines(data)
        return b"\n".join(lines[:5] + [ln[: len(ln) // 2] for ln in lines[5:-100]] + lines[-100:])

    with pytest.raises(FormatError, match=r"at line 6: data row has \d+ field\(s\) but the column header names 14"):
        read_xsens_ascii(mutate(real["01"], shred))


def test_nan_runs_kept_and_counted(real: dict[str, Path], mutate: Mutate) -> None:
    def holes(data: bytes) -> bytes:
        lines = _lines(data)
        for i in (19, 20, 21, 40):  # file lines 20-22 and 41
            f = lines[i].split(b"\t")
            f[1] = b"NaN"
            lines[i] = b"\t".join(f)
        return b"\n".join(lines)

    log, damage = read_xsens_ascii(mutate(real["01"], holes))
    acc_x = log.device().column("acc_x")
    assert np.isnan(acc_x).sum() == 4 and len(acc_x) == 953  # kept, not interpolated
    assert damage.count("nan_run") == 2 and damage.first_offset("nan_run") == 20


def test_missing_time_stamp_rows_dropped(real: dict[str, Path], mutate: Mutate) -> None:
    path = mutate(real["06b"], lambda d: d.replace(b"\n51402;", b"\n;"))  # file line 16 loses its counter
    log, damage = read_xsens_ascii(path)
    assert len(log.device()) == 4
    assert damage.count("missing_time") == 1 and damage.first_offset("missing_time") == 16


def test_device_id_from_file_name_and_a_disagreeing_header(real: dict[str, Path], mutate: Mutate) -> None:
    no_id = mutate(real["06b"], lambda d: d.replace(b"//  DeviceId: 00B42D4B\n", b""), "walk_00B4ABCD.txt")
    assert list(read_xsens_ascii(no_id)[0].devices) == ["00B4ABCD"]
    other = mutate(real["06b"], lambda d: d, "walk_00B4ABCD.csv")
    log, _ = read_xsens_ascii(other)
    assert list(log.devices) == ["00B42D4B"] and log.header["file_name_device_id"] == "00B4ABCD"


def test_device_column_splits_rows(tmp_path: Path) -> None:
    rows = [b"DeviceId\tPacketCounter\tAcc_X\tGyr_Z (deg/s)\tRoll (deg)\tPressure (hPa)"]
    for c in range(4):
        for dev, v in ((b"00300A02", 1.0), (b"00300A03", 2.0)):
            rows.append(b"%s\t%d\t%.1f\t180.0\t90.0\t1013.25" % (dev, c, v + c))
    (tmp_path / "xbus.txt").write_bytes(b"// Sample rate: 100.0Hz\n" + b"\n".join(rows) + b"\n")
    log, damage = read_xsens_ascii(tmp_path / "xbus.txt")
    assert sorted(log.devices) == ["00300A02", "00300A03"] and damage.total == 0
    s = log.device("00300A03")
    np.testing.assert_array_equal(s.column("acc_x"), [2.0, 3.0, 4.0, 5.0])
    np.testing.assert_array_equal(s.t, [0.0, 0.01, 0.02, 0.03])
    assert s.column("gyr_z")[0] == np.pi and s.column("roll")[0] == np.pi / 2
    assert s.column("pressure")[0] == 101325.0 and s.units["pressure"] == "Pa"


def test_bad_arguments(tmp_path: Path, real: dict[str, Path]) -> None:
    with pytest.raises(MissingInputError, match=r"nope.txt: no such file"):
        read_xsens_ascii(tmp_path / "nope.txt")
    with pytest.raises(ParameterError, match=r"rate_hz: must be finite and > 0, got -50"):
        read_xsens_ascii(real["05"], rate_hz=-50)


def test_xbus_master_shared_counter_with_prefixed_groups(tmp_path: Path) -> None:
    head = b"Counter\t00300A02_Acc_X\t00300A02_Roll\t00300A03_Acc_X\t00300A03_Roll\t\n"
    rows = b"".join(b"%d\t%d.0\t10.0\t-%d.0\t-10.0\t\n" % (65535 + c if c == 0 else c - 1, c, c) for c in range(4))
    (tmp_path / "xm.txt").write_bytes(b"// Start Time: 0\n// Sample rate: 50.0Hz\n// Scenario: 4.9\n" + head + rows)
    log, damage = read_xsens_ascii(tmp_path / "xm.txt")
    assert sorted(log.devices) == ["00300A02", "00300A03"] and damage.total == 0
    a, b = log.device("00300A02"), log.device("00300A03")
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.t, np.arange(65535, 65539) / 50.0)  # counter 65535, 0, 1, 2
    np.testing.assert_array_equal(b.column("acc_x"), [-0.0, -1.0, -2.0, -3.0])
    assert a.column("roll")[0] == np.deg2rad(10.0) and a.frame == "sensor:00300A02"


def test_strict_refuses_repeated_header(real: dict[str, Path], mutate: Mutate) -> None:
    joined = mutate(real["01"], _insert(700, b"// Start Time: 0"))
    with pytest.raises(FormatError, match=r"at line 700: header lines repeated inside the data \(they are skipped"):
        read_xsens_ascii(joined, strict=True)


def test_blank_lines_are_not_damage(real: dict[str, Path], mutate: Mutate) -> None:
    ref = read_xsens_ascii(real["01"])[0].device()
    for edit in (lambda d: d + b"\n\n\n", _insert(400, b"", b"")):
        log, damage = read_xsens_ascii(mutate(real["01"], edit))
        assert damage.total == 0
        np.testing.assert_array_equal(log.device().data.to_numpy(), ref.data.to_numpy())
