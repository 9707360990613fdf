"""The whole-chain judge: rows of known errors and sigmas from a truth and an estimate made from it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from trialproc.validation.chain_honesty import _rotvec, judge
from trialproc.validation.posture_honesty import z_table

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial"


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = (axis + 1) % 3, (axis + 2) % 3  # right-handed about the axis
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rotvec_is_the_small_angle_about_its_axis(axis: int) -> None:
    v = _rotvec(_rot(axis, 0.01))
    assert v[axis] == pytest.approx(0.01, rel=1e-9)
    assert np.abs(np.delete(v, axis)).max() < 1e-12
    assert np.linalg.norm(_rotvec(_rot(axis, 2.0))) == pytest.approx(2.0, rel=1e-9)


@pytest.fixture()
def judged(tmp_path: Path) -> dict[str, dict[str, float]]:
    """An estimate made from the sample trial's truth: the person clock 3 ms late (sigma 1 ms), cam1 5 mm off in x
    (sigma 2 mm) and turned 2 mrad about z (sigma 1 mrad), cam2 without a stated rate sigma."""
    trial = tmp_path / "trial"
    (trial / "out").mkdir(parents=True)
    shutil.copytree(SAMPLE / "truth", trial / "truth")
    clocks = json.loads((SAMPLE / "truth" / "clocks.json").read_text())["clocks"]
    est = {d: {**c, "offset_sigma_s": 0.001, "rate_sigma": 1e-5} for d, c in clocks.items()}
    est["person"]["offset_s"] += 0.003
    est["cam2"]["rate_sigma"] = 0.0
    (trial / "out" / "sync.json").write_text(json.dumps({"clocks": est}))
    cams = json.loads((SAMPLE / "truth" / "cameras.json").read_text())["cameras"]
    for c in cams.values():
        c["position_sigma_m"] = [0.002] * 3
        c["rotation_sigma_rad"] = [0.001] * 3
    cams["cam1"]["position_m"][0] += 0.005
    cams["cam1"]["R_ship_from_camera"] = (_rot(2, 0.002) @ np.asarray(cams["cam1"]["R_ship_from_camera"])).tolist()
    (trial / "out" / "orientation.json").write_text(json.dumps({"cameras": cams}))
    return z_table(judge(trial))


def test_the_judge_measures_clock_errors_in_sigmas(judged: dict[str, dict[str, float]]) -> None:
    assert judged["clock offset person (s)"]["error_rms"] == pytest.approx(0.003, rel=1e-6)
    # the map's own sigma at the record's middle (24 s trial): 1 ms at device time 0, grown by the rate's 1e-5
    # over the distance (its offset_rate_cov is 0, as in the truth file the estimate was made from)
    tc = json.loads((SAMPLE / "truth" / "clocks.json").read_text())["clocks"]["person"]
    d_mid = (12.0 - tc["offset_s"]) / tc["rate"]
    sigma_mid = float(np.hypot(0.001, d_mid * 1e-5))
    assert judged["clock offset person (s)"]["z_rms"] == pytest.approx(0.003 / sigma_mid, rel=1e-6)
    assert 2.9 < 0.003 / sigma_mid < 3.0
    assert judged["clock offset camera (s)"]["error_rms"] == pytest.approx(0.0, abs=1e-12)
    assert judged["clock rate (-)"]["n_sigma_zero"] == 1


def test_the_judge_measures_camera_pose_errors_about_ship_axes(judged: dict[str, dict[str, float]]) -> None:
    pos, rot = judged["camera position (m)"], judged["camera rotation (rad)"]
    assert pos["n"] == 9 and rot["n"] == 9
    assert pos["max_abs_z"] == pytest.approx(2.5, rel=1e-6)
    assert rot["max_abs_z"] == pytest.approx(2.0, rel=1e-6)
    assert rot["z_rms"] == pytest.approx(2.0 / 3.0, rel=1e-6)  # one of nine components off


def test_the_judge_says_what_a_trial_without_outputs_lacks(judged: dict[str, dict[str, float]]) -> None:
    assert judged["LED position 3-D (m)"]["n_without_value"] == 1
    assert judged["gamma (rad)"]["n_without_value"] == 1


def test_an_led_far_off_is_gross_only_when_its_sigma_does_not_reach_it(tmp_path: Path) -> None:
    from trialproc.io.streams import write_stream
    from trialproc.types import Stream

    trial = tmp_path / "trial"
    (trial / "out" / "streams").mkdir(parents=True)
    shutil.copytree(SAMPLE / "truth", trial / "truth")
    switch = np.asarray(json.loads((SAMPLE / "truth" / "config.json").read_text())["switch_led_m"])
    # at the switch LED (before the wand is out): 6 cm off with 3 cm sigmas (a loosely tied clock: judged),
    # 6 cm off with 1 mm sigmas (60 sigmas: gross), 1 m off with 3 cm sigmas (another LED: gross)
    xyz = switch + np.array([[0.06, 0.0, 0.0], [0.06, 0.0, 0.0], [1.0, 0.0, 0.0]])
    sig = np.array([[0.03] * 3, [0.001] * 3, [0.03] * 3])
    cols = {**{a: xyz[:, i] for i, a in enumerate("xyz")}, **{f"sigma_{a}": sig[:, i] for i, a in enumerate("xyz")}}
    write_stream(Stream.from_arrays(np.array([0.90, 0.94, 0.98]), cols, {c: "m" for c in cols}, frame="ship",
                                    source="points3d_led"), trial / "out" / "streams" / "points3d_led.parquet")
    rows = [r for r in judge(trial) if r[0].startswith("LED")]
    fixed = [r for r in rows if r[0] == "LED position 3-D, fixed (m)"]
    assert [r[0] for r in rows].count("LED gross (m)") == 2 and len(fixed) == 3
    assert fixed[0][1] == pytest.approx(0.06) and fixed[0][2] == 0.03


def test_the_judge_counts_a_rigid_camera_flagged_moved_or_vibrating(tmp_path: Path) -> None:
    trial = tmp_path / "trial"
    (trial / "out").mkdir(parents=True)
    shutil.copytree(SAMPLE / "truth", trial / "truth")
    stability = {"cam1": {"moved": False, "vibrating": False}, "cam2": {"moved": False, "vibrating": True},
                 "cam3": {"moved": True, "vibrating": False}}
    (trial / "out" / "summary.json").write_text(json.dumps({"orientation": {"stability": stability}}))
    rows = [r for r in judge(trial) if r[0] == "rigid camera flagged (1) or not (0)"]
    assert [r[1] for r in rows] == [0.0, 1.0, 1.0]
