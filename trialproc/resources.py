"""Where trialproc finds the files it ships (pipelines, the calibration library) and the user's own library.

Shipped files are package data, found the same way in a source checkout and
in an installed wheel. The user's calibration library is a folder the user
can write: ``$TRIALPROC_CALIBRATION`` if set, else the platform's user data
folder (``~/.local/share/trialproc/calibration`` on Linux).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["pipeline_dir", "shipped_calibration_dir", "user_calibration_dir", "calibration_libraries"]

_ROOT = Path(__file__).resolve().parents[1]


def pipeline_dir() -> Path:
    """The folder of the shipped pipeline files (``*.toml``)."""
    return _ROOT / "pipelines"


def shipped_calibration_dir() -> Path:
    """The calibration library shipped with trialproc (read-only)."""
    return _ROOT / "calibration"


def user_calibration_dir() -> Path:
    """The user's calibration library (``trialproc calibrate`` writes here unless told otherwise)."""
    env = os.environ.get("TRIALPROC_CALIBRATION")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "trialproc" / "calibration"


def calibration_libraries(trial_root: Path | None = None) -> list[Path]:
    """Libraries searched for a camera's calibration, first match wins.

    The trial's own ``calibration/`` folder, then the user's library, then the shipped one.
    """
    roots = [trial_root / "calibration"] if trial_root is not None else []
    return roots + [user_calibration_dir(), shipped_calibration_dir()]
