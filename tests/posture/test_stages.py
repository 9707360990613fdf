"""The posture and mii stages on an IMU-only trial (the sample trial's ship log): CoM height, heel, bridged share."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import pytest

from trialproc.cli import main
from trialproc.filters import unsound_share
from trialproc.io.streams import read_stream
from trialproc.posture import anthropometry

STAGES = ("ingest_imu", "deck_motion", "posture", "mii")


def _process(trial: Path, writer: Callable[..., Path], *, subject: str = "", lose: tuple[int, ...] = ()) -> dict:
    """Write the IMU-only trial (``subject`` lines added to ``[subject]``, data rows ``lose`` deleted), process it."""
    pipe = writer(trial, stages=STAGES)
    toml = trial / "trial.toml"
    toml.write_text(toml.read_text().replace('facing = "port"', 'facing = "port"\n' + subject))
    if lose:
        log = trial / "imu" / "ship_mtig_00500A1B.txt"
        lines = log.read_text().splitlines(keepends=True)
        head = next(i for i, x in enumerate(lines) if x.startswith("Counter")) + 1
        drop = {head + k for k in lose}
        log.write_text("".join(x for i, x in enumerate(lines) if i not in drop))
    assert main(["process", str(trial), "--pipeline", str(pipe), "--quiet"]) == 0
    return json.loads((trial / "out" / "summary.json").read_text())


def test_com_height_m_is_above_the_ankle_for_the_model_and_the_mii_thresholds(tmp_path, imu_only_trial_writer):
    # docs/manifest.md: [subject].com_height_m is the CoM above the ankle joint, the pendulum's length h
    summary = _process(tmp_path / "t", imu_only_trial_writer, subject="com_height_m = 0.95")
    body = summary["posture"]["body"]
    ankle = 0.04 * 1.754  # the regression's ankle height above the sole (Winter)
    assert body["h"] == pytest.approx(0.95) and body["com_height"] == pytest.approx(0.95 + ankle)
    # the MII thresholds take the CoM above the deck
    assert f"subject CoM height {0.95 + ankle:.3f} m" in summary["mii"]["notes"][0]
    ref = anthropometry(77.3, 1.754, com_above_ankle_m=0.95)
    assert ref.h == pytest.approx(0.95) and body["J_A"] == pytest.approx(ref.J_A)


def test_the_mii_stage_restores_the_heel_and_both_stages_state_the_bridged_share(tmp_path, imu_only_trial_writer):
    summary = _process(tmp_path / "t", imu_only_trial_writer, lose=(300, 301, 900, 1500))
    out = tmp_path / "t" / "out"
    raw = read_stream(out / "streams" / "ship_at_subject_unfiltered.parquet")
    deck = read_stream(out / "streams" / "ship_at_subject.parquet")
    # what the band-pass took from the mean roll (the sample ship lists 0.3 deg to port) is put back
    heel = math.degrees(float(raw.column("roll").mean() - deck.column("roll").mean()))
    assert abs(heel) > 0.1
    assert any(f"steady heel {heel:.2f} deg" in n for n in summary["mii"]["notes"])
    share = unsound_share(deck)
    # 4 lost samples in 3 gaps: deck_motion flags the 2 neighbours of each gap; the model and the counts also
    # rest on the 4 samples the grid misses (interpolated onto it)
    n = len(deck)
    assert summary["deck_motion"]["bridged_share"] == pytest.approx(6 / n)
    assert share == pytest.approx((6 + 4) / (n + 4))
    assert summary["mii"]["bridged_share"] == share and summary["posture"]["bridged_share"] == share
