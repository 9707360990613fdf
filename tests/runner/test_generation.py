"""A consistent ``out/``: a run killed anywhere leaves the old complete set or a set marked unfinished.

The runs are subprocesses of a small pipeline of test stages (``t_a`` reads
the trial's one input, ``t_b`` writes two files from it, ``t_c`` reads
everything, like the report). A stage blocks where the environment says
(``BLOCK=<stage>:start|middle``) after touching ``READY``, so the SIGKILL
lands at a known point: at a stage boundary or between two files of a stage.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from trialproc.runner.generation import GENERATION_FILE, check_generation

DRIVER = textwrap.dedent('''
    import json, os, sys, time
    from dataclasses import dataclass
    from pathlib import Path

    from trialproc.io.atomic import write_text_atomic
    from trialproc.manifest import load_manifest
    from trialproc.runner.core import run_pipeline
    from trialproc.runner.pipeline import load_pipeline
    from trialproc.runner.stage import Stage, StageOutput


    def block(stage, where):
        if os.environ.get("BLOCK") == f"{stage}:{where}":
            Path(os.environ["READY"]).write_text(where)
            time.sleep(600)


    def a(ctx):
        block("t_a", "start")
        return StageOutput({"a": write_text_atomic(ctx.out_dir / "a.txt", ctx.manifest.imus[0].file.read_text())})


    def b(ctx):
        block("t_b", "start")
        text = ctx.file("t_a", "a").read_text()
        b1 = write_text_atomic(ctx.out_dir / "b1.txt", text + "-b1")
        block("t_b", "middle")
        b2 = write_text_atomic(ctx.out_dir / "b2.txt", text + "-b2")
        return StageOutput({"b1": b1, "b2": b2}, {"chars": len(text)})


    def c(ctx):
        block("t_c", "start")
        parts = [ctx.file(s, n).read_text() for s, n in (("t_a", "a"), ("t_b", "b1"), ("t_b", "b2"))]
        return StageOutput({"c": write_text_atomic(ctx.out_dir / "c.txt", "+".join(parts))})


    TABLE = {"t_a": Stage("t_a", a, inputs=lambda m: [m.imus[0].file]), "t_b": Stage("t_b", b, needs=("t_a",)),
             "t_c": Stage("t_c", c, needs=("*",))}
    trial = Path(sys.argv[1])
    rep = run_pipeline(load_manifest(trial), load_pipeline(trial / "p.toml"), table=TABLE)
    print(json.dumps(rep.ran))
''')

MANIFEST = '[trial]\nid = "g"\ndate = 2010-06-12\n[subject]\nmass_kg = 70\nheight_m = 1.7\n' \
           '[[imu]]\nid = "ship"\nfile = "ship.txt"\n'


@pytest.fixture
def trial(tmp_path: Path) -> Path:
    t = tmp_path / "trial"
    t.mkdir()
    (t / "trial.toml").write_text(MANIFEST)
    (t / "ship.txt").write_text("old")
    (t / "p.toml").write_text('[pipeline]\nname = "p"\nstages = ["t_a", "t_b", "t_c"]\n')
    (tmp_path / "driver.py").write_text(DRIVER)
    return t


def _run(trial: Path) -> list[str]:
    res = subprocess.run([sys.executable, str(trial.parent / "driver.py"), str(trial)], cwd=trial.parent,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    ran: list[str] = json.loads(res.stdout.strip().splitlines()[-1])
    return ran


def _run_and_kill(trial: Path, where: str) -> None:
    """Start a run that blocks at ``where`` (``stage:start|middle``) and SIGKILL it there."""
    ready = trial.parent / "ready"
    ready.unlink(missing_ok=True)
    env = os.environ | {"BLOCK": where, "READY": str(ready)}
    proc = subprocess.Popen([sys.executable, str(trial.parent / "driver.py"), str(trial)], cwd=trial.parent, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not ready.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    try:
        err = proc.stderr.read() if proc.stderr and proc.poll() is not None else ""
        assert ready.exists(), f"the run did not reach {where}: {err}"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        if proc.stderr:
            proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL


def _text(trial: Path, name: str) -> str:
    return (trial / "out" / name).read_text()


def _generation_doc(trial: Path) -> dict[str, object]:
    doc: dict[str, object] = json.loads(_text(trial, GENERATION_FILE))
    return doc


def _completed_once(trial: Path) -> None:
    assert _run(trial) == ["t_a", "t_b", "t_c"]
    chk = check_generation(trial / "out")
    assert chk.ok and chk.generation == 1 and dict(chk.stages) == {"t_a": 1, "t_b": 1, "t_c": 1}
    assert json.loads(_text(trial, "summary.json"))["_run"]["generation"] == 1
    (trial / "ship.txt").write_text("new")


def _rerun_completes(trial: Path, ran: list[str], *, then_nothing: bool = False) -> None:
    assert _run(trial) == ran
    chk = check_generation(trial / "out")
    assert chk.ok, chk.message
    assert chk.generation == 2  # the interrupted generation, now completed
    assert _text(trial, "c.txt") == "new+new-b1+new-b2"
    assert json.loads(_text(trial, "summary.json"))["_run"]["generation"] == 2
    assert _generation_doc(trial)["complete"] is True
    if then_nothing:
        assert _run(trial) == [] and check_generation(trial / "out").generation == 2


def test_killed_mid_stage_marks_out_unfinished_and_the_next_run_completes_it(trial: Path) -> None:
    _completed_once(trial)
    _run_and_kill(trial, "t_b:middle")
    # t_a finished (new a.txt); t_b wrote one of its two files; t_c and summary.json are the old ones
    assert (_text(trial, "a.txt"), _text(trial, "b1.txt"), _text(trial, "b2.txt")) == ("new", "new-b1", "old-b2")
    assert _text(trial, "c.txt") == "old+old-b1+old-b2"
    assert json.loads(_text(trial, "summary.json"))["_run"]["generation"] == 1
    chk = check_generation(trial / "out")
    assert not chk.ok and not chk.complete and chk.generation == 2
    assert dict(chk.stages) == {"t_a": 2, "t_b": 1, "t_c": 1}
    assert chk.message == (f"{trial / 'out'} holds an interrupted run: stage t_a is from generation 2 (unfinished); "
                           f"stages t_b, t_c from generation 1; rerun 'trialproc process {trial}' to complete it")
    _rerun_completes(trial, ["t_b", "t_c"], then_nothing=True)


def test_killed_at_a_stage_boundary_marks_out_unfinished_and_the_next_run_completes_it(trial: Path) -> None:
    _completed_once(trial)
    _run_and_kill(trial, "t_c:start")
    assert (_text(trial, "b1.txt"), _text(trial, "c.txt")) == ("new-b1", "old+old-b1+old-b2")
    chk = check_generation(trial / "out")
    assert not chk.ok and dict(chk.stages) == {"t_a": 2, "t_b": 2, "t_c": 1}
    assert "stages t_a, t_b are from generation 2 (unfinished); stage t_c from generation 1;" in chk.message
    _rerun_completes(trial, ["t_c"])


def test_killed_before_its_first_stage_finished(trial: Path) -> None:
    _completed_once(trial)
    _run_and_kill(trial, "t_a:start")
    assert _text(trial, "c.txt") == "old+old-b1+old-b2"
    chk = check_generation(trial / "out")
    assert not chk.ok and chk.generation == 2
    assert chk.message.startswith(f"{trial / 'out'} holds an interrupted run: generation 2 was started but none of "
                                  f"its stages finished; stages t_a, t_b, t_c from generation 1;")
    _rerun_completes(trial, ["t_a", "t_b", "t_c"])


def test_killed_in_the_very_first_run(trial: Path) -> None:
    _run_and_kill(trial, "t_b:start")
    chk = check_generation(trial / "out")
    assert not chk.ok and chk.generation == 1 and dict(chk.stages) == {"t_a": 1}
    assert "stage t_a is from generation 1 (unfinished); stages t_b, t_c not yet written;" in chk.message
    assert not (trial / "out" / "summary.json").exists()
    assert _run(trial) == ["t_b", "t_c"] and check_generation(trial / "out").generation == 1


def test_a_file_changed_after_completion_is_reported(trial: Path) -> None:
    assert _run(trial) == ["t_a", "t_b", "t_c"]
    (trial / "out" / "b2.txt").write_text("edited by hand")
    (trial / "out" / "summary.json").unlink()
    chk = check_generation(trial / "out")
    assert chk.complete and not chk.ok and chk.generation == 1
    assert chk.message == (f"{trial / 'out'} is mixed: since generation 1 was completed, b2.txt, summary.json "
                           f"changed; rerun 'trialproc process {trial}'")
    # the rerun redoes t_b (its file is damaged), restores summary.json and completes a new generation
    assert _run(trial) == ["t_b"]
    chk = check_generation(trial / "out")
    assert chk.ok and chk.generation == 2 and dict(chk.stages) == {"t_a": 1, "t_b": 2, "t_c": 1}


def test_out_without_a_generation(tmp_path: Path) -> None:
    out = tmp_path / "t" / "out"
    chk = check_generation(out)
    assert not chk.ok and chk.generation is None
    assert chk.message == f"{out} holds no processed run; rerun 'trialproc process {tmp_path / 't'}'"
    (out / "cache").mkdir(parents=True)
    (out / "cache" / "x.json").write_text('{"stage": "x", "key": "k"}')
    assert check_generation(out).message.startswith(f"{out} holds outputs of a run that did not finish")
    assert dict(check_generation(out).stages) == {"x": 0}
    (out / GENERATION_FILE).write_text("{not json")
    assert check_generation(out).message == f"{out / GENERATION_FILE} is unreadable; rerun 'trialproc process " \
                                            f"{tmp_path / 't'}'"
