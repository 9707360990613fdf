"""A cache that cannot go stale: code and manifest values a stage depends on rerun it, nothing else does.

The code test runs a copy of the package's source in fresh processes (as a
user would after editing or upgrading it), edits one module of the copy at a
time and looks at which stages rerun. The stages are the sample trial's IMU
stages, the quick part of the pipeline; what they depend on is derived from
their imports, so the test names the modules, not the mechanism.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from trialproc.manifest import load_manifest
from trialproc.runner.core import run_pipeline
from trialproc.runner.pipeline import load_pipeline

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data" / "tiny-trial"

DRIVER = textwrap.dedent("""
    import json, sys
    import trialproc
    from trialproc.manifest import load_manifest
    from trialproc.runner.core import run_pipeline
    from trialproc.runner.pipeline import load_pipeline
    rep = run_pipeline(load_manifest(sys.argv[1]), load_pipeline(sys.argv[2]))
    print(json.dumps({"ran": rep.ran, "cached": rep.cached, "package": trialproc.__file__}))
""")


def _trial_copy(dst: Path) -> Path:
    shutil.copytree(SAMPLE, dst, ignore=shutil.ignore_patterns("out"))
    return dst


def _pipeline(path: Path, stages: list[str]) -> Path:
    path.write_text(f'[pipeline]\nname = "{path.stem}"\nstages = {json.dumps(stages)}\n')
    return path


@pytest.fixture(scope="module")
def source_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding a copy of the ``trialproc`` package's source (no byte code)."""
    src = tmp_path_factory.mktemp("source")
    shutil.copytree(ROOT / "trialproc", src / "trialproc", ignore=shutil.ignore_patterns("__pycache__"))
    return src


def _run_copy(src: Path, trial: Path, pipeline: Path) -> dict[str, list[str]]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(src)}
    res = subprocess.run([sys.executable, "-c", DRIVER, str(trial), str(pipeline)], cwd=src.parent, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert Path(out["package"]).resolve().is_relative_to(src.resolve())  # the copy ran, not the checkout
    return out


def _touch_comment(module: Path) -> None:
    with module.open("a", encoding="utf-8") as fh:
        fh.write("\n# a comment: the code's text changed, what it computes did not\n")


def test_editing_a_module_reruns_exactly_the_stages_that_import_it(source_copy: Path, tmp_path: Path) -> None:
    trial = _trial_copy(tmp_path / "trial")
    pipe = _pipeline(tmp_path / "imu_only.toml", ["ingest_imu", "deck_motion"])
    assert _run_copy(source_copy, trial, pipe)["ran"] == ["ingest_imu", "deck_motion"]
    # the binary MTData2 decoder: only the reader stage imports it (through io/); deck_motion gets byte-identical
    # streams from the redo, so it stays cached
    _touch_comment(source_copy / "trialproc" / "io" / "_mtdata2.py")
    assert _run_copy(source_copy, trial, pipe) == {"ran": ["ingest_imu"], "cached": ["deck_motion"],
                                                   "package": str(source_copy / "trialproc" / "__init__.py")}
    # the deck kinematics (gravity, lever arm): deck_motion only
    _touch_comment(source_copy / "trialproc" / "imu" / "deck.py")
    assert _run_copy(source_copy, trial, pipe)["ran"] == ["deck_motion"]
    # the bundle adjustment: neither stage imports it
    _touch_comment(source_copy / "trialproc" / "photogrammetry" / "bundle.py")
    assert _run_copy(source_copy, trial, pipe)["ran"] == []


def test_a_manifest_value_a_stage_read_reruns_it_and_one_it_did_not_read_does_not(tmp_path: Path) -> None:
    trial = _trial_copy(tmp_path / "trial")
    pipe = load_pipeline(_pipeline(tmp_path / "p.toml", ["ingest_imu", "deck_motion", "export_mcap"]))
    manifest = trial / "trial.toml"
    text = manifest.read_text()

    def run(new_text: str) -> list[str]:
        manifest.write_text(new_text)
        return run_pipeline(load_manifest(trial), pipe).ran

    assert run(text) == ["ingest_imu", "deck_motion", "export_mcap"]
    reads = {n: sorted(json.loads((trial / "out" / "cache" / f"{n}.json").read_text())["manifest"])
             for n in pipe.stages}
    assert "processing" in reads["deck_motion"] and "processing" not in reads["ingest_imu"]
    assert "trial" in reads["export_mcap"] and "trial" not in reads["deck_motion"] + reads["ingest_imu"]
    assert all("mii" not in r for r in reads.values())
    # [processing] (the band-pass) is read by deck_motion; its streams change, so the export follows
    text = text.replace("band_hz = [0.083, 2.0]", "band_hz = [0.1, 2.0]")
    assert run(text) == ["deck_motion", "export_mcap"]
    # [trial].date is read by the export only (the MCAP's time base)
    text = text.replace("date = 2010-06-12", "date = 2010-06-13")
    assert run(text) == ["export_mcap"]
    # [mii] is read by none of these stages
    assert run(text.replace("mu = 0.7", "mu = 0.6")) == []
