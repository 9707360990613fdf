"""Atomic writes: a file appears whole or not at all.

Write to a temporary file in the same folder, flush and fsync, then
``os.replace`` onto the target. An interrupted run leaves the previous output.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from ..errors import InputError

__all__ = ["atomic_path", "ensure_writable_dir", "write_bytes_atomic", "write_text_atomic", "write_json_atomic"]


@contextmanager
def atomic_path(target: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success move it onto ``target``.

    For libraries that want a file name (pyarrow, mcap, OpenCV). On an
    exception the temporary file is removed and ``target`` is untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or ".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        # mkstemp makes the file private (0600); give it the permissions a plain open() would have
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def ensure_writable_dir(folder: str | Path) -> Path:
    """Create ``folder`` if need be and check that a file can be made in it.

    Parameters
    ----------
    folder : path-like
        An output folder (a trial's ``out/``).

    Returns
    -------
    Path
        ``folder``.

    Raises
    ------
    InputError
        ``folder`` (or a folder above it) is a file, or no file can be
        written in it (permission, read-only file system, ...): one line
        naming the folder and what would fix it.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".write-test.", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except (FileExistsError, NotADirectoryError) as err:
        what = "is a file, not a folder" if folder.is_file() else "has a file where a folder should be"
        raise InputError(f"{folder}: {what}; trialproc writes its outputs there (move or rename the file)") from err
    except PermissionError as err:
        raise InputError(f"{folder}: cannot write there (permission denied); make it writable, or process a copy "
                         "of the trial in a folder you can write") from err
    except OSError as err:
        raise InputError(f"{folder}: cannot write there ({err.strerror or err})") from err
    return folder


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write(target: str | Path, mode: str, writer: Callable[[IO[Any]], object]) -> Path:
    target = Path(target)
    with atomic_path(target) as tmp, open(tmp, mode, encoding=None if "b" in mode else "utf-8") as fh:
        writer(fh)
    return target


def write_bytes_atomic(target: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``target`` atomically."""
    return _write(target, "wb", lambda fh: fh.write(data))


def write_text_atomic(target: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``target`` atomically."""
    return _write(target, "w", lambda fh: fh.write(text))


def write_json_atomic(target: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented, key-sorted JSON atomically (NaN refused)."""
    text = json.dumps(obj, indent=2, sort_keys=True, allow_nan=False, default=_json_default) + "\n"
    return write_text_atomic(target, text)


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")
