"""The trialproc exception tree.

Every error a user can cause or meet is one of these types. Messages are built
in ``__init__`` from structured fields, so tests match the text and the CLI
prints one line (``error: <message>``).

Exit codes used by the CLI: :class:`InputError` -> 2, :class:`ProcessingError` -> 1.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = [
    "TrialprocError",
    "InputError",
    "ManifestError",
    "FormatError",
    "MissingInputError",
    "ParameterError",
    "ProcessingError",
    "SyncError",
    "CalibrationError",
    "ConvergenceError",
]


class TrialprocError(Exception):
    """Base class of every error trialproc raises on purpose.

    Pickled (an error in a worker process reaches the caller so), it comes back as the same type with the same
    message and attributes, whatever its ``__init__`` takes.
    """

    def __reduce__(self) -> tuple[Any, ...]:
        return _rebuild, (type(self), self.args, dict(self.__dict__))


def _rebuild(cls: type[TrialprocError], args: tuple[Any, ...], state: dict[str, Any]) -> TrialprocError:
    # made as its built-in base lays it out (OSError's differs from the other exceptions'), without its __init__
    err = (OSError if issubclass(cls, OSError) else Exception).__new__(cls)
    err.args = args
    err.__dict__.update(state)
    return err


class InputError(TrialprocError, ValueError):
    """Something the user gave us (a file, a manifest, a parameter) is wrong."""


class ManifestError(InputError):
    """A key of ``trial.toml`` is missing, unknown or has an impossible value.

    Parameters
    ----------
    key : str
        Dotted key, e.g. ``"subject.mass_kg"`` or ``"imu[1].file"``.
    expected : str
        What would be accepted, in words.
    got : object
        What was found (``None`` when the key is missing).
    path : path-like, optional
        The manifest file.
    line : int, optional
        1-based line of the key (or of its table) in the file, shown as
        ``trial.toml:12: subject.mass_kg: ...``.
    """

    def __init__(self, key: str, expected: str, got: Any = None, path: str | Path | None = None,
                 line: int | None = None) -> None:
        self.key = key
        self.expected = expected
        self.got = got
        self.path = None if path is None else Path(path)
        self.line = line
        name = self.path.name if self.path is not None else "trial.toml"
        where = f"{name}: " if line is None else f"{name}:{line}: "
        got_txt = "it is missing" if got is None else f"got {got!r}"
        super().__init__(f"{where}{key}: expected {expected}; {got_txt}")


class FormatError(InputError):
    """A file does not follow its format.

    Parameters
    ----------
    path : path-like
        The file.
    offset : int or None
        Byte offset (binary files) or 1-based line number (text files).
    what : str
        What is wrong.
    hint : str, optional
        What would fix it.
    unit : {"byte", "line"}
        How to read ``offset``.
    """

    def __init__(
        self,
        path: str | Path,
        offset: int | None,
        what: str,
        hint: str = "",
        *,
        unit: str = "byte",
    ) -> None:
        self.path = Path(path)
        self.offset = offset
        self.what = what
        self.hint = hint
        self.unit = unit
        loc = ""
        if offset is not None:
            loc = f" at line {offset}" if unit == "line" else f" at byte {offset}"
        msg = f"{self.path}{loc}: {what}"
        if hint:
            msg += f" ({hint})"
        super().__init__(msg)


class MissingInputError(InputError, FileNotFoundError):
    """A file named by the manifest (or the command line) does not exist."""

    def __init__(self, path: str | Path, key: str = "") -> None:
        self.path = Path(path)
        self.key = key
        by = f" (named by {key})" if key else ""
        # readers refuse whatever is not a file; a folder given for a file is told as such
        what = "is a folder, not a file" if self.path.is_dir() else "no such file"
        super().__init__(f"{self.path}: {what}{by}")


class ParameterError(InputError):
    """A parameter of a computation is non-physical or out of range.

    Parameters
    ----------
    name : str
        Parameter name as the user knows it (``"mass_kg"``, ``"K_P"``).
    why : str
        Why the value is refused, in words, including what is accepted.
    """

    def __init__(self, name: str, why: str) -> None:
        self.name = name
        self.why = why
        super().__init__(f"{name}: {why}")


class ProcessingError(TrialprocError, RuntimeError):
    """A computation on sound input could not produce a trustworthy result."""


class SyncError(ProcessingError):
    """Clocks could not be synchronised (missing or ambiguous events)."""


class CalibrationError(ProcessingError):
    """Camera calibration or orientation failed or is not trustworthy."""


class ConvergenceError(ProcessingError):
    """An iterative solver did not converge; ``result`` holds its last state."""

    def __init__(self, what: str, result: Any = None) -> None:
        self.result = result
        super().__init__(what)
