"""Random damage to the ship log of a small trial, then ``trialproc process``: exit 0 with the damage counted, or
exit 2 with one line; never a traceback or a numerical warning on stderr, and the inputs never changed (issue 17)."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings

from trialproc.cli import main

_spec = importlib.util.spec_from_file_location("damage_conftest", Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_conf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_conf)
apply_damage, damage_ops = _conf.apply_damage, _conf.damage_ops

LOG = "imu/ship.txt"


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _data_lines(text: str) -> set[str]:
    return {ln for ln in text.splitlines() if ln[:1].isdigit()}


def _process_damaged(writer: Callable[..., Path], capfd: pytest.CaptureFixture[str],
                     ops: list[tuple[str, float, int, int]]) -> None:
    with tempfile.TemporaryDirectory() as d:
        trial = Path(d) / "trial"
        pipeline = writer(trial, file=LOG)
        log = trial / LOG
        sound = log.read_text()
        log.write_bytes(apply_damage(log.read_bytes(), ops))
        before = {p: _digest(p) for p in (log, trial / "trial.toml")}
        capfd.readouterr()
        rc = main(["process", str(trial), "--pipeline", str(pipeline), "--quiet"])
        out, err = capfd.readouterr()
        assert "Traceback" not in err and "Warning:" not in err, err
        assert {p: _digest(p) for p in before} == before  # inputs never changed
        if rc == 2:
            lines = [ln for ln in err.splitlines() if ln.startswith("error: ")]
            assert len(lines) == 1, err
            return
        assert rc == 0, err
        ship = json.loads((trial / "out" / "summary.json").read_text())["ingest_imu"]["imus"]["ship"]
        damage = ship["damage"]
        assert damage["source"] == "ship.txt" and damage["good"] >= 0
        # every sample line left intact by the damage is kept, or its loss counted
        text = log.read_bytes().decode("utf-8", "replace")
        intact = len(_data_lines(text) & _data_lines(sound))
        assert ship["samples"] + damage["damaged"] >= intact, (ship["samples"], damage, intact)


def test_process_survives_a_damaged_ship_log(imu_only_trial_writer: Any, capfd: pytest.CaptureFixture[str]) -> None:
    @settings(max_examples=10, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(ops=damage_ops())
    def run(ops: list[tuple[str, float, int, int]]) -> None:
        _process_damaged(imu_only_trial_writer, capfd, ops)

    run()


@pytest.mark.slow
def test_process_survives_much_damage_to_the_ship_log(imu_only_trial_writer: Any,
                                                      capfd: pytest.CaptureFixture[str]) -> None:
    @settings(max_examples=150, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(ops=damage_ops())
    def run(ops: list[tuple[str, float, int, int]]) -> None:
        _process_damaged(imu_only_trial_writer, capfd, ops)

    run()
