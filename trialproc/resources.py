"""Where trialproc finds the files it ships (pipelines, the calibration library) and the user's own library.

The shipped files live at the top of the source repository (``pipelines/``,
``calibration/``) and are package data of an installed wheel
(``trialproc/pipelines/``, ``trialproc/calibration/``: ``pyproject.toml``
maps them); the functions here find them the same way in both. The user's
calibration library is a folder the user can write:
``$TRIALPROC_CALIBRATION`` if set, else ``$XDG_DATA_HOME/trialproc/calibration``
(``~/.local/share/trialproc/calibration`` when ``XDG_DATA_HOME`` is unset).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["pipeline_dir", "shipped_calibration_dir", "user_calibration_dir", "calibration_libraries"]

#: the installed package's own folder (``site-packages/trialproc`` or the checkout's ``trialproc/``)
_PACKAGE = Path(__file__).resolve().parent


def _shipped(name: str) -> Path:
    """``trialproc/<name>`` in an installed wheel, else ``<checkout>/<name>``."""
    inside = _PACKAGE / name
    return inside if inside.is_dir() else _PACKAGE.parent / name


def pipeline_dir() -> Path:
    """The folder of the shipped pipeline files (``*.toml``)."""
    return _shipped("pipelines")


def shipped_calibration_dir() -> Path:
    """The calibration library shipped with trialproc (read-only)."""
    return _shipped("calibration")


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
