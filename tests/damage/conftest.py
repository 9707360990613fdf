"""Seeds for the damage tests: small, sound files of every format a reader takes, written once per session."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data" / "tiny-trial"


def _ascii(d: Path) -> Path:
    lines = (SAMPLE / "imu" / "ship_mtig_00500A1B.txt").read_text().splitlines(keepends=True)
    p = d / "ship.txt"
    p.write_text("".join(lines[:300]))
    return p


def _binary_and_bag(d: Path) -> tuple[Path, Path]:
    from trialproc.io.imu_log import read_imu_log
    from trialproc.io.mcap_bag import write_ros2_imu_mcap
    from trialproc.io.xsens_mtb import encode_xsens_mtb

    log, _ = read_imu_log(SAMPLE / "imu" / "person_xbus.mtb")
    short = {k: s.replace(data=s.data.iloc[:120]) for k, s in log.devices.items()}
    mtb = d / "person.mtb"
    mtb.write_bytes(encode_xsens_mtb(short))
    bag = write_ros2_imu_mcap(d / "ship.mcap", next(iter(short.values())), chunk_size=2048)
    return mtb, bag


def _markers(d: Path) -> tuple[Path, Path]:
    from trialproc.io.markers import read_markers, write_c3d

    lines = (SAMPLE / "truth" / "static_markers.csv").read_text().splitlines(keepends=True)
    csv = d / "markers.csv"
    csv.write_text("".join(lines[:1 + 21 * 5]))  # five frames of the 21 markers
    _, markers, _ = read_markers(csv)
    return csv, write_c3d(d / "markers.c3d", markers, rate_hz=50.0)


def _motion(d: Path) -> Path:
    t = np.arange(60) * 0.05
    rows = ["t,roll,pitch,yaw,acc_x,acc_y,acc_z"]
    rows += [f"{x:.2f},{0.05 * np.sin(x):.5f},{0.02 * np.cos(x):.5f},1.5,0.1,{0.3 * np.sin(2 * x):.4f},0.05" for x in t]
    p = d / "motion.csv"
    p.write_text("\n".join(rows) + "\n")
    return p


def _video(d: Path) -> Path:
    from trialproc.io.video import write_video_mjpeg

    rng = np.random.default_rng(5)
    frames = [np.clip(rng.normal(60, 8, (48, 64)) + 150 * (np.hypot(*np.mgrid[-24:24, -32:32]) < 3 + i % 4), 0, 255)
              .astype(np.uint8) for i in range(20)]
    p = d / "cam.avi"
    write_video_mjpeg(p, frames, fps=25.0)
    return p


@pytest.fixture(scope="session")
def seed_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Format name -> a small sound file of it."""
    d = tmp_path_factory.mktemp("seeds")
    mtb, bag = _binary_and_bag(d)
    csv, c3d = _markers(d)
    calib = next((ROOT / "calibration" / "opencv-left-sample").glob("*.toml"))
    return {"ascii": _ascii(d), "mtb": mtb, "mcap": bag, "markers_csv": csv, "c3d": c3d, "motion_csv": _motion(d),
            "rao": ROOT / "trialproc" / "data" / "rao_purse_seiner_16m.csv", "calibration": calib,
            "manifest": SAMPLE / "trial.toml", "video": _video(d)}


@pytest.fixture(scope="session")
def damage_bytes() -> Callable[..., bytes]:
    """``damage_bytes(data, ops)``: ``data`` with each ``(op, position, size, seed)`` of ``ops`` applied."""
    return apply_damage


def apply_damage(data: bytes, ops: list[tuple[str, float, int, int]]) -> bytes:
    """Byte flips, cuts (a stretch removed, or the tail), insertions of random bytes, at relative positions."""
    b = bytearray(data)
    for op, where, size, seed in ops:
        if not b:
            break
        rng = np.random.default_rng(seed)
        i = min(int(where * len(b)), len(b) - 1)
        if op == "flip":
            for j in rng.integers(0, len(b), size):
                b[j] ^= 1 << int(rng.integers(0, 8))
        elif op == "cut":
            del b[i:i + size]
        elif op == "truncate":
            del b[i:]
        elif op == "insert":
            b[i:i] = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
    return bytes(b)


def damage_ops() -> Any:
    """A hypothesis strategy of 1-4 damage operations for :func:`apply_damage`."""
    from hypothesis import strategies as st

    op = st.tuples(st.sampled_from(["flip", "cut", "truncate", "insert"]), st.floats(0.0, 1.0),
                   st.integers(1, 600), st.integers(0, 2**31))
    return st.lists(op, min_size=1, max_size=4)
