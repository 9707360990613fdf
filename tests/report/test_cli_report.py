"""``trialproc report TRIAL_DIR``: the report rebuilt from ``out/`` alone, only from one complete run."""

from __future__ import annotations

import json

import pytest

from trialproc.cli import main
from trialproc.errors import InputError, MissingInputError
from trialproc.runner.generation import check_generation


@pytest.fixture
def trial_dir(imu_only_trial):
    """The IMU-only trial, not processed."""
    return imu_only_trial


def test_report_without_a_processed_trial_is_a_clear_error(trial_dir, capsys):
    assert main(["report", str(trial_dir)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "summary.json: no such file" in err and "trialproc process" in err
    with pytest.raises(MissingInputError, match=r"summary\.json: no such file \(named by the processed trial"):
        main(["--debug", "report", str(trial_dir)])


def test_report_of_a_processed_trial_is_the_stages_page(processed_imu_trial, capsys):
    out = processed_imu_trial / "out"
    before = (out / "report.html").read_bytes()
    assert main(["report", str(processed_imu_trial)]) == 0
    assert "report.html" in capsys.readouterr().out
    # the same outputs give the same page as the report stage wrote, so out/ stays one complete generation
    assert (out / "report.html").read_bytes() == before and check_generation(out).ok
    doc = before.decode()
    assert "trialproc validation report: imu-only" in doc and "San Gaetano (16.3 m)" in doc
    for fid in ("fig-ship-ts", "fig-ship-psd", "fig-mii"):
        assert f'id="{fid}"' in doc
    assert "stanag4154" in doc and "nordforsk:heavy_manual" in doc  # the mii stage's criteria


def test_report_of_a_mixed_out_is_refused_unless_asked(processed_imu_trial, capsys):
    out = processed_imu_trial / "out"
    stream = out / "streams" / "ship_at_sensor.parquet"
    stream.write_bytes((out / "streams" / "ship_at_subject.parquet").read_bytes())  # a file of another run
    assert main(["report", str(processed_imu_trial)]) == 2
    err = capsys.readouterr().err
    assert "is mixed" in err and "streams/ship_at_sensor.parquet changed" in err and "--allow-mixed" in err
    with pytest.raises(InputError, match=r"is mixed: .*rerun 'trialproc process .*--allow-mixed"):
        main(["--debug", "report", str(processed_imu_trial)])
    assert main(["report", str(processed_imu_trial), "--allow-mixed"]) == 0
    assert "warning: " in capsys.readouterr().err


def test_report_of_an_out_without_a_generation_is_refused(trial_dir, full_inputs, capsys):
    from trialproc.io.streams import write_stream

    out = trial_dir / "out"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps(full_inputs.summary))
    (out / "sync.json").write_text(json.dumps(full_inputs.sync))
    for name in ("ship_at_subject", "ship_at_subject_unfiltered", "alpha_compared"):
        write_stream(full_inputs.streams[name], out / "streams" / f"{name}.parquet")
    assert main(["report", str(trial_dir)]) == 2
    assert "holds no processed run" in capsys.readouterr().err and not (out / "report.html").exists()
    # built anyway on request, from out/ alone
    assert main(["report", str(trial_dir), "--allow-mixed"]) == 0
    doc = (out / "report.html").read_text()
    for fid in ("fig-ship-ts", "fig-ship-psd", "fig-alpha", "fig-alpha-xcorr", "fig-alpha-freq", "fig-sync-timeline"):
        assert f'id="{fid}"' in doc
    # the orientation summary is there but no residual stream: the section stands without its figure
    assert 'id="camera-orientation"' in doc and 'id="fig-residuals"' not in doc
