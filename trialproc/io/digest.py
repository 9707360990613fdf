"""SHA-256 of a file's bytes, read once per process: the stages' cache keys, ``provenance.json`` and the
report's provenance table all name an input by it, and a 90 s trial's videos are half a gigabyte."""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["sha256_file"]

_FILE_CACHE: dict[tuple[str, int, int], str] = {}


def sha256_file(path: str | Path) -> str:
    """SHA-256 of a file's bytes (memoised by path, size and mtime within a process)."""
    p = Path(path)
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    hit = _FILE_CACHE.get(key)
    if hit is not None:
        return hit
    with p.open("rb") as fh:
        digest = hashlib.file_digest(fh, "sha256").hexdigest()
    _FILE_CACHE[key] = digest
    return digest
