"""The cache: a rerun with nothing changed does no work; a change reruns what depends on it."""

from __future__ import annotations

import json
import pickle
import shutil
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

from trialproc.errors import InputError, ManifestError, ProcessingError
from trialproc.io.atomic import write_text_atomic
from trialproc.manifest import Manifest, load_manifest
from trialproc.runner.core import RecordingManifest, RunReport, check_generation, run_pipeline
from trialproc.runner.pipeline import Pipeline, load_pipeline
from trialproc.runner.stage import Stage, StageContext, StageOutput

CALLS: list[str] = []


@dataclass(frozen=True)
class AParams:
    """Parameters of the test stage t_a."""

    scale: int = 1


@dataclass(frozen=True)
class BParams:
    """Parameters of the test stage t_b."""

    fail: bool = False
    x: int = 0


def _a(ctx: StageContext) -> StageOutput:
    CALLS.append("a")
    data = ctx.manifest.imus[0].file.read_text()
    p = write_text_atomic(ctx.out_dir / "a.txt", data.upper() * ctx.params.scale)
    return StageOutput({"a": p}, {"chars": len(data), "scale": ctx.params.scale})


def _b(ctx: StageContext) -> StageOutput:
    CALLS.append("b")
    if ctx.params.fail:
        raise ProcessingError("b exploded")
    text = ctx.file("t_a", "a").read_text()
    p = write_text_atomic(ctx.out_dir / "b.txt", text[::-1])
    return StageOutput({"b": p}, {"n": len(text)})


TABLE = {s.name: s for s in (
    Stage("t_a", _a, params=AParams, inputs=lambda m: [i.file for i in m.imus]),
    Stage("t_b", _b, params=BParams, needs=("t_a",)),
    Stage("t_skip", _b, params=BParams, skip=lambda m: "no cameras in this trial"),
)}

MANIFEST = textwrap.dedent('''
    [trial]
    id = "t1"
    date = 2010-06-12
    [subject]
    mass_kg = 70
    height_m = 1.7
    [[imu]]
    id = "ship"
    file = "ship.txt"
''')


@pytest.fixture
def trial(tmp_path: Path) -> Path:
    (tmp_path / "ship.txt").write_text("abc")
    (tmp_path / "trial.toml").write_text(MANIFEST)
    return tmp_path


def _pipe(tmp_path: Path, extra: str = "") -> Pipeline:
    p = tmp_path / "p.toml"
    p.write_text('[pipeline]\nname = "p"\nstages = ["t_a", "t_skip", "t_b"]\n' + extra)
    return load_pipeline(p)


def _run(trial: Path, extra: str = "", **kw: object) -> RunReport:
    return run_pipeline(load_manifest(trial), _pipe(trial, extra), table=TABLE, **kw)  # type: ignore[arg-type]


def _mtimes(trial: Path) -> dict[str, int]:
    return {str(p.relative_to(trial)): p.stat().st_mtime_ns for p in (trial / "out").rglob("*") if p.is_file()}


def test_rerun_does_no_work_and_changes_rerun_dependants(trial: Path) -> None:
    CALLS.clear()
    r1 = _run(trial)
    assert r1.ran == ["t_a", "t_b"] and CALLS == ["a", "b"]
    mtimes = _mtimes(trial)
    r2 = _run(trial)
    assert r2.ran == [] and r2.cached == ["t_a", "t_b"] and CALLS == ["a", "b"]
    assert _mtimes(trial) == mtimes  # a rerun with nothing to do writes nothing, not even generation.json
    summary = json.loads((trial / "out" / "summary.json").read_text())
    assert summary["t_a"] == {"chars": 3, "scale": 1}
    assert summary["_run"]["stages"]["t_skip"] == {"status": "skipped", "reason": "no cameras in this trial"}
    assert summary["_run"]["stages"]["t_b"] == {"status": "done"}
    # a changed input reruns both; a changed parameter of b reruns only b
    (trial / "ship.txt").write_text("abcd")
    assert _run(trial).ran == ["t_a", "t_b"]
    assert _run(trial, "[params.t_b]\nx = 1\n").ran == ["t_b"]
    assert (trial / "out" / "b.txt").read_text() == "DCBA"
    # a parameter of a: a reruns, writes other content, so b reruns too
    assert _run(trial, "[params.t_a]\nscale = 2\n[params.t_b]\nx = 1\n").ran == ["t_a", "t_b"]
    assert (trial / "out" / "b.txt").read_text() == "DCBADCBA"
    prov = json.loads((trial / "out" / "provenance.json").read_text())
    assert prov["inputs"]["ship.txt"]["bytes"] == 4 and len(prov["inputs"]["ship.txt"]["sha256"]) == 64
    assert prov["pipeline"]["params"] == {"t_a": {"scale": 2}, "t_skip": {"fail": False, "x": 0},
                                          "t_b": {"fail": False, "x": 1}}


def test_manifest_sections_a_stage_read_are_part_of_its_key(trial: Path) -> None:
    assert _run(trial).ran == ["t_a", "t_b"]
    rec = json.loads((trial / "out" / "cache" / "t_a.json").read_text())
    assert sorted(rec["manifest"]) == ["imus"]  # recorded while it ran: t_a read the IMU list only
    assert json.loads((trial / "out" / "cache" / "t_b.json").read_text())["manifest"] == {}
    # a section no stage read: nothing reruns
    (trial / "trial.toml").write_text(MANIFEST.replace("mass_kg = 70", "mass_kg = 71"))
    assert _run(trial).ran == []
    # a value of a section t_a read (the IMU's mounting, not the file): t_a reruns, b stays (same a.txt)
    (trial / "trial.toml").write_text(MANIFEST + "position_m = [1.0, 0.0, 0.5]\n")
    assert _run(trial).ran == ["t_a"]


def test_recording_manifest_notes_reads_is_read_only_and_pickles_as_the_manifest(trial: Path) -> None:
    m = load_manifest(trial)
    view = RecordingManifest(m)
    assert view.subject.mass_kg == 70 and view.out_dir == trial / "out" and view.root == trial
    assert view.input_files() == m.input_files()  # a method runs on the view: what it reads is noted too
    assert {"subject", "imus"} <= view.read and not {"out_dir", "root", "path"} & view.read
    with pytest.raises(AttributeError, match="the manifest is read-only"):
        view.subject = None  # type: ignore[misc]
    # a worker process (ProcessMap, Dask) gets the manifest itself
    again = pickle.loads(pickle.dumps(view))
    assert type(again) is Manifest and again == m


def test_manifest_values_do_not_depend_on_the_process_or_the_trial_location(tmp_path: Path) -> None:
    import numpy as np

    from trialproc.runner.core import _plain

    root = tmp_path / "trial"
    assert _plain({"b": {3, 1, 2}, "a": (root / "imu" / "x.txt", Path("/elsewhere/y"))}, root) == {
        "b": [1, 2, 3], "a": ["imu/x.txt", "/elsewhere/y"]}
    big = np.arange(2000.0)
    assert _plain(big, root) == big.tolist()  # every value (a repr would elide the middle)
    assert _plain(frozenset({"port", "aft"}), root) == ["aft", "port"]


def test_damaged_output_is_redone(trial: Path) -> None:
    _run(trial)
    (trial / "out" / "a.txt").write_text("tampered")
    # a is redone; it writes what it wrote before, so b (which depends on that content) stays cached
    assert _run(trial).ran == ["t_a"]
    assert (trial / "out" / "a.txt").read_text() == "ABC"


def test_failed_stage_keeps_earlier_outputs_and_says_how_to_resume(trial: Path) -> None:
    _run(trial)
    before = (trial / "out" / "b.txt").read_text()
    (trial / "ship.txt").write_text("xyz!")
    with pytest.raises(ProcessingError, match=r"stage t_b failed: b exploded; earlier outputs are intact, resume with "
                                              r"'trialproc process .* --from t_b'"):
        _run(trial, "[params.t_b]\nfail = true\n")
    assert (trial / "out" / "a.txt").read_text() == "XYZ!"
    assert (trial / "out" / "b.txt").read_text() == before
    # out/ now mixes a new a.txt with an old b.txt and summary.json, and says so
    chk = check_generation(trial / "out")
    assert not chk.ok and chk.generation == 2 and dict(chk.stages) == {"t_a": 2, "t_b": 1}
    assert chk.message == (f"{trial / 'out'} holds an interrupted run: stage t_a is from generation 2 (unfinished); "
                           f"stage t_b from generation 1; rerun 'trialproc process {trial}' to complete it")
    assert _run(trial).ran == ["t_b"]
    assert check_generation(trial / "out").ok


def test_force_from_and_only(trial: Path) -> None:
    _run(trial)
    assert _run(trial, force=True).ran == ["t_a", "t_b"]
    assert _run(trial, from_stage="t_b").ran == ["t_b"]
    assert _run(trial, only="t_a").ran == ["t_a"]
    with pytest.raises(ManifestError, match=r"--from: expected a stage of p \(t_a, t_skip, t_b\); got 'nope'"):
        _run(trial, from_stage="nope")
    with pytest.raises(ManifestError, match=r"--only: expected a stage of p \(t_a, t_skip, t_b\); got 'nope'"):
        _run(trial, only="nope")


def test_only_with_out_of_date_earlier_outputs_leaves_out_unfinished(trial: Path) -> None:
    _run(trial)
    (trial / "ship.txt").write_text("new")
    # t_b alone, on the old a.txt: the set is not one run's, and says so
    assert _run(trial, only="t_b").ran == ["t_b"]
    chk = check_generation(trial / "out")
    assert not chk.ok and chk.generation == 2
    assert chk.message == (f"{trial / 'out'} was written by a run of some stages only (--only): stage t_a is out of "
                           f"date (inputs, parameters or code changed since); rerun 'trialproc process {trial}'")
    assert _run(trial).ran == ["t_a", "t_b"]
    assert check_generation(trial / "out").ok and check_generation(trial / "out").generation == 2
    # --only on a current out/ completes a generation of its own
    assert _run(trial, only="t_b").ran == ["t_b"]
    assert check_generation(trial / "out").ok and check_generation(trial / "out").generation == 3


def test_only_needs_earlier_outputs(trial: Path) -> None:
    with pytest.raises(InputError, match=r"^--only t_b: it needs the outputs of stage t_a, and it has not run here "
                                         r"\(out/cache/t_a.json does not exist\); run 'trialproc process .+' without "
                                         r"--only, or first 'trialproc process .+ --only t_a'$"):
        _run(trial, only="t_b")
    assert not (trial / "out" / "b.txt").exists()
    # the fix it names works: the earlier stage alone, then the one asked for
    assert _run(trial, only="t_a").ran == ["t_a"]
    assert _run(trial, only="t_b").ran == ["t_b"]


def test_only_names_an_earlier_output_file_that_is_gone(trial: Path) -> None:
    _run(trial)
    (trial / "out" / "a.txt").unlink()
    with pytest.raises(InputError, match=r"^--only t_b: it needs the outputs of stage t_a, and its output out/a.txt "
                                         r"is missing; run "):
        _run(trial, only="t_b")


def _c(ctx: StageContext) -> StageOutput:
    CALLS.append("c")
    return StageOutput({"c": write_text_atomic(ctx.out_dir / "c.txt", "c")}, {})


def test_only_does_not_need_earlier_stages_it_does_not_read(trial: Path) -> None:
    table = {**TABLE, "t_c": Stage("t_c", _c)}
    (trial / "q.toml").write_text('[pipeline]\nname = "q"\nstages = ["t_a", "t_c", "t_b"]\n')
    pipe = load_pipeline(trial / "q.toml")
    run_pipeline(load_manifest(trial), pipe, table=table, only="t_a")
    # t_b reads t_a only: t_c, never run, is left for a full run and said to be
    rep = run_pipeline(load_manifest(trial), pipe, table=table, only="t_b")
    assert rep.ran == ["t_b"] and [r.reason for r in rep.records if r.name == "t_c"] == ["not run yet (--only t_b)"]
    assert not check_generation(trial / "out").ok


def test_only_without_the_earlier_outputs_is_one_line_and_exit_2(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    from trialproc.cli import main

    sample = Path(__file__).resolve().parents[2] / "sample_data" / "tiny-trial"
    trial_dir = tmp_path / "fresh"
    shutil.copytree(sample, trial_dir, ignore=shutil.ignore_patterns("out"))
    assert main(["process", str(trial_dir), "--only", "sync"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --only sync: it needs the outputs of stage ingest_imu, and it has not run here "
                   f"(out/cache/ingest_imu.json does not exist); run 'trialproc process {trial_dir}' without --only, "
                   f"or first 'trialproc process {trial_dir} --only ingest_imu'"]
    assert not (trial_dir / "out" / "summary.json").exists()


def test_unknown_stage_in_pipeline(trial: Path) -> None:
    p = trial / "bad.toml"
    p.write_text('[pipeline]\nstages = ["t_a", "warp_drive"]\n')
    with pytest.raises(ManifestError, match=r"bad.toml: pipeline.stages: expected known stage names \(t_a, t_b, "
                                            r"t_skip\); got 'warp_drive'"):
        run_pipeline(load_manifest(trial), load_pipeline(p), table=TABLE)


def test_params_of_a_stage_not_in_the_pipeline(trial: Path) -> None:
    with pytest.raises(ManifestError, match=r"p.toml: params.t_c: expected a stage of p \(t_a, t_skip, t_b\)"):
        _run(trial, "[params.t_c]\nx = 1\n")


def test_unknown_or_mistyped_parameter_is_refused_before_anything_runs(trial: Path) -> None:
    CALLS.clear()
    with pytest.raises(ManifestError, match=r"p.toml: params.t_b.y: expected a known parameter \(fail, x\); got 1"):
        _run(trial, "[params.t_b]\ny = 1\n")
    with pytest.raises(ManifestError, match=r"p.toml: params.t_a.scale: expected an integer; got 'big'"):
        _run(trial, '[params.t_a]\nscale = "big"\n')
    assert CALLS == [] and not (trial / "out" / "cache" / "t_a.json").exists()


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]


def _threads_stage(ctx: StageContext) -> StageOutput:
    pieces = ctx.map(_piece_threads, [0, 1])
    p = write_text_atomic(ctx.out_dir / "threads.json", json.dumps({"stage": _blas_threads(), "pieces": pieces}))
    return StageOutput({"threads": p}, {})


def _piece_threads(_: int) -> list[int]:
    return _blas_threads()


def test_a_stage_and_its_pieces_run_their_linear_algebra_on_one_blas_thread(trial: Path) -> None:
    """The same bits whatever the scheduler: a BLAS rounds a product by how it splits it among its threads."""
    from threadpoolctl import threadpool_limits

    from trialproc.runner.campaign import ProcessMap

    table = {"t_threads": Stage("t_threads", _threads_stage)}
    (trial / "p.toml").write_text('[pipeline]\nname = "p"\nstages = ["t_threads"]\n')
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        for map_fn in (None, ProcessMap(2)):
            kw = {} if map_fn is None else {"map_fn": map_fn}
            run_pipeline(load_manifest(trial), load_pipeline(trial / "p.toml"), table=table, force=True, **kw)
            seen = json.loads((trial / "out" / "threads.json").read_text())
            assert seen["stage"] and set(seen["stage"]) == {1}
            assert all(set(p) == {1} for p in seen["pieces"]), seen
        assert _blas_threads() == before  # given back after the stage
