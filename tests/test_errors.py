"""trialproc's errors cross process boundaries whole: a stage's piece that fails in a worker process reaches
the caller as the same error, with the same message."""

import pickle
from pathlib import Path

import pytest

from trialproc import errors
from trialproc.photogrammetry.calibrate import CalibrationRefusedError

CASES = [
    errors.ManifestError("cameras[0].files", "a list of paths", 3, Path("trial.toml")),
    errors.FormatError(Path("cam1.mp4"), 1024, "cannot decode the video", "re-encode it with ffmpeg"),
    errors.MissingInputError(Path("imu/ship.txt"), "imus[0].file"),
    errors.ParameterError("every_nth_frame", "must be at least 1, got 0"),
    errors.ConvergenceError("the bundle did not converge", result={"cost": 1.5}),
    errors.CalibrationError("camera cam1: no chessboard found in any of 45 image(s)"),
    CalibrationRefusedError("camera cam1: ", ["rms 3.1 px > 1.0 px", "coverage 12 % < 30 %"], result=None),
]


@pytest.mark.parametrize("err", CASES, ids=lambda e: type(e).__name__)
def test_an_error_pickles_to_the_same_type_message_and_attributes(err: errors.TrialprocError) -> None:
    err.args = (f"stage interior failed: {err}",)  # as the runner re-words a stage's error
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err)
    assert str(back) == str(err) and str(back).startswith("stage interior failed: ")
    assert back.__dict__ == err.__dict__
