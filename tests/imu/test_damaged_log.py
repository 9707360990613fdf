"""The sample trial's ship log with lost samples: read as the ingest stage reads it, then the deck motion."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trialproc.imu.deck import DECK_UNITS, deck_motion_record
from trialproc.io.imu_log import read_trial_imu
from trialproc.manifest import load_manifest

TRIAL = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial"


def _damaged_copy(src: Path, dst: Path, seed: int, share_lost: float = 0.02) -> tuple[int, int]:
    """Drop ``share_lost`` of the samples, isolated, and the 100 samples of 7.0-8.0 s; return (kept, all)."""
    lines = src.read_text().splitlines(keepends=True)
    head = [ln for ln in lines if not ln[:1].isdigit()]
    rows = [ln for ln in lines if ln[:1].isdigit()]
    n = len(rows)
    gap = set(range(700, 800))
    candidates = [i for i in range(10, n - 10, 3) if not 695 <= i <= 805]
    lost = set(np.random.default_rng(seed).choice(candidates, round(n * share_lost), replace=False).tolist())
    kept = [r for i, r in enumerate(rows) if i not in lost | gap]
    dst.write_text("".join(head + kept))
    return len(kept), n


def _record(log: Path):  # type: ignore[no-untyped-def]
    m = load_manifest(TRIAL / "trial.toml")
    ref = m.imu("ship")
    rec = read_trial_imu(log, imu_id="ship", device=ref.device)
    deck = deck_motion_record(rec.stream, position_sensor_m=ref.position_m, R_ship_from_sensor=ref.R_ship_from_sensor,
                              global_frame=ref.global_frame, points={"subject": m.subject.ankle_position_m},
                              band_hz=m.processing.band_hz, filter=m.processing.filter,
                              filter_order=m.processing.filter_order)
    return rec, deck


def test_lost_samples_and_a_one_second_gap_cost_only_themselves(tmp_path: Path) -> None:
    src = TRIAL / "imu" / "ship_mtig_00500A1B.txt"
    kept, n = _damaged_copy(src, tmp_path / "ship.txt", seed=17)
    rec, deck = _record(tmp_path / "ship.txt")
    assert len(rec.stream) == kept and rec.damage.count("counter_gap") == n // 50 + 1
    _damaged_copy(src, tmp_path / "gap_only.txt", seed=17, share_lost=0.0)
    _, gap_only = _record(tmp_path / "gap_only.txt")
    for name in ("sensor", "subject"):
        s = deck.streams[name]
        assert len(s) == kept
        for c in DECK_UNITS:
            assert np.isfinite(s.column(c)).all(), (name, c)
    # the lost samples cost nothing beyond themselves: within 2 % of the range of the same log with only the
    # 1 s gap, sample for sample (the sensor noise the bridges replace is not all outside the band)
    for c in ("roll", "pitch", "roll_rate", "roll_acc", "acc_y", "acc_z"):
        ref = gap_only.streams["subject"]
        x, y = deck.streams["subject"].column(c), ref.column(c)[np.searchsorted(ref.t, deck.streams["subject"].t)]
        assert np.abs(x - y).max() < 0.02 * np.abs(y).max(), c
    share = deck.bridged_share()
    assert share == 96 / kept  # 48 lost samples flag their two neighbours each


def test_the_deck_motion_stage_states_the_bridged_share(tmp_path: Path) -> None:
    from trialproc.cli import main
    from trialproc.io.streams import read_stream

    trial = tmp_path / "trial"
    (trial / "imu").mkdir(parents=True)
    kept, _ = _damaged_copy(TRIAL / "imu" / "ship_mtig_00500A1B.txt", trial / "imu" / "ship.txt", seed=17)
    text = (TRIAL / "trial.toml").read_text()
    head = text[:text.index("[[imu]]")]
    ship = text[text.index("[[imu]]"):text.index("[[imu]]", text.index("[[imu]]") + 1)]
    processing = text[text.index("[processing]"):text.index("[model]")]
    (trial / "trial.toml").write_text(head + ship.replace("ship_mtig_00500A1B.txt", "ship.txt") + processing)
    (tmp_path / "p.toml").write_text('[pipeline]\nname = "deck"\nstages = ["ingest_imu", "deck_motion"]\n')
    assert main(["process", str(trial), "--pipeline", str(tmp_path / "p.toml"), "--quiet"]) == 0
    summary = json.loads((trial / "out" / "summary.json").read_text())
    assert summary["deck_motion"]["bridged_share"] == 96 / kept
    s = read_stream(trial / "out" / "streams" / "ship_at_subject.parquet")
    assert len(s) == kept and np.isfinite(s.data.to_numpy()).all()
    assert s.meta["bridged_share"] == 96 / kept
