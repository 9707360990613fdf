"""A person log whose recorder was stopped and started again (two recordings in one MTData2 file) runs through
``trialproc process``: each recording is placed on the trial clock by its own correlation with the ship log, a
third recording made after the ship log stopped is reported as outside the trial, and no sample is dropped from
the device-clock stream (issue 17, item 3, through the sync stage)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trialproc.cli import main
from trialproc.io.streams import read_stream
from trialproc.io.xsens_log import CANONICAL_UNITS
from trialproc.io.xsens_mtb import encode_xsens_mtb
from trialproc.types import Stream

DEV = "00300A01"


def _sea(t: np.ndarray) -> np.ndarray:
    """Ship body rates at trial times t, rad/s: incommensurate components from 0.05 to 0.3 Hz."""
    r = np.random.default_rng(7)
    f, ph, amp = r.uniform(0.05, 0.3, (30, 3)), r.uniform(0, 2 * np.pi, (30, 3)), r.uniform(0.002, 0.01, (30, 3))
    return np.stack([np.sum(amp[:, i] * np.sin(2 * np.pi * f[:, i] * t[:, None] + ph[:, i]), axis=1)
                     for i in range(3)], axis=1)


def _recording(seconds: float, trial_start: float, seed: int) -> Stream:
    """One recording at 100 Hz whose device clock starts at 0 (SampleTimeFine and counter restart)."""
    n = int(seconds * 100)
    t = np.arange(n) / 100.0
    r = np.random.default_rng(seed)
    g = _sea(t + trial_start) + r.normal(0, 5e-4, (n, 3))
    cols = {"packet_counter": np.arange(n) % 65536.0, "sample_time_fine": np.round(t * 1e4),
            **{f"gyr_{a}": g[:, i] for i, a in enumerate("xyz")},
            **{f"acc_{a}": (9.81 if a == "z" else 0.0) + r.normal(0, 0.02, n) for a in "xyz"}}
    return Stream.from_arrays(t, cols, {k: CANONICAL_UNITS[k] for k in cols}, frame="sensor:x", source="x")


def test_each_recording_of_a_restarted_person_log_is_placed_or_reported(tmp_path: Path) -> None:
    root = tmp_path / "restarted"
    (root / "imu").mkdir(parents=True)
    (root / "imu" / "ship.mtb").write_bytes(encode_xsens_mtb({"00500A1B": _recording(130.0, 0.0, 1)}))
    # recorded from trial 15 s for 50 s, again from 75 s for 45 s, and once more at 300 s (ship log ended at 130 s)
    parts = [(50.0, 15.0), (45.0, 75.0), (30.0, 300.0)]
    (root / "imu" / "person.mtb").write_bytes(b"".join(
        encode_xsens_mtb({DEV: _recording(s, t0, 2 + k)}) for k, (s, t0) in enumerate(parts)))
    (root / "trial.toml").write_text(
        '[trial]\nid = "restarted"\ndate = 2010-06-12\n[subject]\nmass_kg = 77.0\nheight_m = 1.75\n'
        '[[imu]]\nid = "ship"\nfile = "imu/ship.mtb"\n[[imu]]\nid = "person"\nfile = "imu/person.mtb"\n'
        '[sync]\nreference = "ship"\n')
    pipe = tmp_path / "pipe.toml"
    pipe.write_text('[pipeline]\nname = "imu_sync"\nstages = ["ingest_imu", "sync"]\n')
    assert main(["process", str(root), "--quiet", "--pipeline", str(pipe)]) == 0
    sync = json.loads((root / "out" / "summary.json").read_text())["sync"]
    segs = sync["segments"]["person"]
    assert [s["status"] for s in segs] == ["tied", "tied", "outside the trial"]
    device = read_stream(root / "out" / "streams" / "imu_person.parquet")
    assert len(device) == 12500  # every sample of the three recordings kept on the device clock
    on_trial = read_stream(root / "out" / "streams" / "imu_person_trial.parquet")
    assert len(on_trial) == 9500
    # each recording where it was made: its first sample at its trial start, to a few milliseconds
    starts = np.flatnonzero(np.diff(on_trial.column("t_device")) > 0.5) + 1
    np.testing.assert_allclose(on_trial.t[[0, *starts]], [15.0, 75.0], atol=5e-3)
    assert sync["methods"][0]["search"] == "per recording"
