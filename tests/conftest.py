"""Shared fixtures: a seeded rng, where the real test files are, small trials made from the sample trial."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: real files from public repositories, laid beside the repository (see their README)
SHARED_DATA = ROOT.parent / "shared" / "data"
#: small real files copied into the repository, with their licence notes
TEST_DATA = Path(__file__).resolve().parent / "data"
#: the committed sample trial and its ship IMU log
SAMPLE_TRIAL = ROOT / "sample_data" / "tiny-trial"
SAMPLE_SHIP_LOG = SAMPLE_TRIAL / "imu" / "ship_mtig_00500A1B.txt"
#: the sample ship IMU's mounting (sensor x to port, y aft)
R_SHIP_FROM_SAMPLE_IMU = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]

_IMU_ONLY_MANIFEST = """
[trial]
id = "imu-only"
date = 2010-06-12

[subject]
mass_kg = 77.3
height_m = 1.754
facing = "port"
ankle_position_m = [2.0, -0.1, 0.9]

[ship]
name = "San Gaetano"
length_m = 16.3

[[imu]]
id = "ship"
file = "{file}"
position_m = [1.1, 0.35, 0.9]
R_ship_from_sensor = {rotation}
"""


def write_imu_only_trial(trial: Path, *, stages: Sequence[str] = ("ingest_imu", "deck_motion"),
                         file: str = "imu/ship_mtig_00500A1B.txt", extra: str = "") -> Path:
    """A trial folder holding the sample trial's ship IMU alone (as ``file``), and a pipeline of ``stages``.

    ``extra`` is appended to trial.toml. Returns the pipeline file (``<trial>.pipeline.toml`` beside the folder).
    """
    log = (trial / file).resolve()
    log.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(SAMPLE_SHIP_LOG, log)
    (trial / "trial.toml").write_text(_IMU_ONLY_MANIFEST.format(file=file, rotation=R_SHIP_FROM_SAMPLE_IMU) + extra)
    pipeline = trial.parent / f"{trial.name}.pipeline.toml"
    pipeline.write_text(f'[pipeline]\nname = "imu_only"\nstages = {list(stages)!r}\n'.replace("'", '"'))
    return pipeline


@pytest.fixture
def imu_only_trial_writer() -> Callable[..., Path]:
    """:func:`write_imu_only_trial`, for the test modules (conftest is not importable under importlib mode)."""
    return write_imu_only_trial


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator so every random test is repeatable."""
    return np.random.default_rng(20100612)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of real Xsens/OpenCV files; a missing folder is an error, not a skip."""
    if not SHARED_DATA.is_dir():
        raise RuntimeError(f"real test data not found at {SHARED_DATA} (the shared/ folder beside the clone)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def synthetic_trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small synthetic trial folder (20 s, 640x360, three cameras), written once per test session."""
    from trialproc.synth.scene import SynthConfig
    from trialproc.synth.trial import generate_trial
    from trialproc.synth.write import write_trial

    out = tmp_path_factory.mktemp("synth") / "trial"
    write_trial(generate_trial(SynthConfig(seed=3, duration_s=20.0, width=640, height=360, calibration_views=12)), out)
    return out
