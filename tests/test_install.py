"""Installed as a wheel, trialproc runs: the pipelines and the calibration library ship as package data.

The wheel is built from a clean copy of the sources with the test
environment's setuptools (nothing is downloaded) and installed into a new,
empty environment that borrows the test environment's dependencies through a
``.pth`` file (every package but trialproc itself). From another working
directory, the installed ``trialproc`` then processes a copy of the sample
trial end to end: the whole pipeline, because its stages import much of the
package lazily (a subset would not show that every module and data file was
packaged), and the report is the last stage.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

from trialproc.runner.generation import check_generation

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "setup.py", "README.md", "trialproc", "pipelines", "calibration")


def _build_wheel(tmp: Path) -> Path:
    src = tmp / "src"
    src.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(ROOT / name, src / name)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                          "--disable-pip-version-check", "-q", "-w", str(tmp / "wheels"), str(src)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    (wheel,) = (tmp / "wheels").glob("trialproc-*.whl")
    return wheel


def _environment(tmp: Path, wheel: Path) -> Path:
    """A new environment holding the wheel; its dependencies are the test environment's (linked, not copied)."""
    env_dir = tmp / "env"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    deps = tmp / "deps"
    deps.mkdir()
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        if not entry.name.lower().startswith(("trialproc", "__editable__", "_trialproc")) \
                and entry.suffix != ".pth":
            (deps / entry.name).symlink_to(entry)
    (site / "test-env-dependencies.pth").write_text(f"{deps}\n")
    res = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index",
                          "--disable-pip-version-check", "-q", str(wheel)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    return env_dir


def test_the_wheel_processes_the_sample_trial_from_another_folder(tmp_path: Path) -> None:
    env_dir = _environment(tmp_path, _build_wheel(tmp_path))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in {"PYTHONPATH", "PYTHONHOME"}}
    env["TRIALPROC_CALIBRATION"] = str(tmp_path / "user-calibration")
    probe = subprocess.run(
        [str(env_dir / "bin" / "python"), "-c",
         "import trialproc, trialproc.resources as r; print(trialproc.__file__); print(r.pipeline_dir()); "
         "print(r.shipped_calibration_dir()); print(r.user_calibration_dir())"],
        cwd=elsewhere, env=env, capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr
    package, pipelines, calibration, user = (Path(x) for x in probe.stdout.split())
    site = env_dir.resolve()
    assert package.resolve().is_relative_to(site) and not package.resolve().is_relative_to(ROOT)
    assert pipelines == package.parent / "pipelines" and calibration == package.parent / "calibration"
    shipped = sorted(p.name for p in (ROOT / "pipelines").glob("*.toml"))
    assert shipped and sorted(p.name for p in pipelines.glob("*.toml")) == shipped
    assert (calibration / "opencv-left-sample" / "2026-12-14.toml").is_file()
    assert user == tmp_path / "user-calibration"

    trial = tmp_path / "trial"
    shutil.copytree(ROOT / "sample_data" / "tiny-trial", trial, ignore=shutil.ignore_patterns("out"))
    res = subprocess.run([str(env_dir / "bin" / "trialproc"), "process", str(trial), "--quiet"], cwd=elsewhere,
                         env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    assert (trial / "out" / "report.html").stat().st_size > 10_000
    chk = check_generation(trial / "out")
    assert chk.ok and chk.generation == 1, chk.message
    assert list(elsewhere.iterdir()) == []  # nothing written where it ran
