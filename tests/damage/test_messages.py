"""Unclear messages of issue 17 made clear: each user mistake ends in one line that names what is wrong."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from trialproc.cli import main
from trialproc.io.motion_csv import read_motion_csv
from trialproc.manifest import load_manifest
from trialproc.runner.core import run_pipeline, runtime_warnings_logged
from trialproc.runner.pipeline import Pipeline
from trialproc.runner.stage import Stage, StageContext, StageOutput, serial_map

ROWS = [(0.00, 0.0123, -0.0040, 1.5708, 0.012, -0.210, 0.051), (0.02, 0.0125, -0.0041, 1.5709, 0.013, -0.205, 0.050),
        (0.04, 0.0127, -0.0042, 1.5710, 0.011, -0.200, 0.052)]


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


@pytest.mark.parametrize(("sep", "decimal"), [(";", ","), ("\t", "."), (";", ".")])
def test_a_semicolon_or_tab_separated_motion_csv_is_read(tmp_path: Path, sep: str, decimal: str) -> None:
    text = "# exported from a spreadsheet\n" + sep.join(("t", "roll", "pitch", "yaw", "acc_x", "acc_y", "acc_z")) + "\n"
    text += "".join(sep.join(str(v).replace(".", decimal) for v in row) + "\n" for row in ROWS)
    (tmp_path / "m.csv").write_text(text)
    stream, damage = read_motion_csv(tmp_path / "m.csv")
    assert damage.total == 0 and damage.good == 3
    np.testing.assert_array_equal(stream.t, [r[0] for r in ROWS])
    np.testing.assert_array_equal(stream.column("acc_y"), [r[5] for r in ROWS])


def test_a_comma_separated_motion_csv_keeps_its_meaning(tmp_path: Path) -> None:
    text = "t,roll,pitch,yaw,acc_x,acc_y,acc_z\n" + "".join(",".join(map(str, r)) + "\n" for r in ROWS)
    (tmp_path / "m.csv").write_text(text)
    stream, _ = read_motion_csv(tmp_path / "m.csv")
    np.testing.assert_array_equal(stream.column("roll"), [r[1] for r in ROWS])


def test_inspect_on_a_folder_says_it_is_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "imu").mkdir()
    assert main(["inspect", str(tmp_path / "imu")]) == 2
    assert _one_line(capsys) == f"error: {tmp_path / 'imu'}: is a folder, not a file"


def _minimal_trial(root: Path) -> None:
    """A trial folder for stages that read nothing: the least trial.toml, one IMU file."""
    (root / "ship.txt").write_text("x")
    (root / "trial.toml").write_text('[trial]\nid = "s"\ndate = 2010-06-12\n[subject]\nmass_kg = 70\n'
                                     'height_m = 1.7\n[[imu]]\nid = "ship"\nfile = "ship.txt"\n')


def _noisy(ctx: StageContext) -> StageOutput:
    empty = np.array([], dtype=float)
    mean = float(np.nanmean(empty))  # "Mean of empty slice"
    ratio = float(np.divide(np.zeros(1), np.zeros(1))[0])  # "invalid value encountered in divide"
    halves = ctx.map(_half_of_nan, [1.0, 2.0])
    return StageOutput({}, {"mean": mean, "ratio": ratio, "halves": halves})


def _half_of_nan(x: float) -> float:  # a task of ctx.map
    return float(np.nanmedian(np.array([np.nan, np.nan]))) * x  # "All-NaN slice encountered"


def test_numerical_warnings_of_a_stage_go_to_the_log_not_stderr(tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                                                  caplog: pytest.LogCaptureFixture) -> None:
    _minimal_trial(tmp_path)
    table = {"noisy": Stage("noisy", _noisy)}
    with warnings.catch_warnings():
        warnings.simplefilter("default")  # as a user's interpreter shows them
        caplog.set_level("DEBUG", logger="trialproc.runner.core")
        rep = run_pipeline(load_manifest(tmp_path), Pipeline("p", ("noisy",)), table=table, map_fn=serial_map)
    assert rep.ran == ["noisy"]
    out, err = capfd.readouterr()
    assert "Warning" not in err and "Warning" not in out
    assert "noisy: Mean of empty slice" in caplog.text
    assert "noisy: All-NaN slice encountered (test_messages.py" in caplog.text and "x2)" in caplog.text  # 2 tasks


def test_other_warnings_pass_on() -> None:
    with pytest.warns(DeprecationWarning, match="old"), runtime_warnings_logged("here"):
        warnings.warn("old", DeprecationWarning, stacklevel=1)


def _singular(ctx: StageContext) -> StageOutput:
    np.linalg.svd(np.full((3, 3), np.nan))  # LAPACK does not converge on NaN
    return StageOutput()


def test_a_solver_that_does_not_converge_is_one_line_not_a_traceback(tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from trialproc.errors import ProcessingError

    _minimal_trial(tmp_path)
    table = {"solve": Stage("solve", _singular)}
    with pytest.raises(ProcessingError, match=r"^stage solve failed: a linear-algebra solution did not converge "
                                              r"\(SVD did not converge\), its input is degenerate or holds "
                                              r"non-finite values .*; earlier outputs are intact, resume with "
                                              r"'trialproc process .* --from solve'$"):
        run_pipeline(load_manifest(tmp_path), Pipeline("p", ("solve",)), table=table)
