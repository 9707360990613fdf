"""Input validation helpers with one phrasing for every public function."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ParameterError

__all__ = ["check_option", "check_shape", "check_finite", "check_positive", "check_increasing"]


def check_option(name: str, value: Any, allowed: Iterable[Any]) -> Any:
    """Return ``value`` if it is one of ``allowed``, else raise :class:`ParameterError`."""
    allowed = list(allowed)
    if value not in allowed:
        opts = ", ".join(repr(a) for a in allowed)
        raise ParameterError(name, f"must be one of {opts}, got {value!r}")
    return value


def check_shape(name: str, arr: Any, shape: Sequence[int | None]) -> NDArray[np.float64]:
    """Return ``arr`` as float64 after checking its shape (``None`` = any size)."""
    a = np.asarray(arr, dtype=np.float64)
    ok = a.ndim == len(shape) and all(s is None or s == d for s, d in zip(shape, a.shape, strict=True))
    if not ok:
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ParameterError(name, f"must have shape {want}, got {a.shape}")
    return a


def check_finite(name: str, arr: Any) -> NDArray[np.float64]:
    """Return ``arr`` as float64 after checking it holds no NaN or inf."""
    a = np.asarray(arr, dtype=np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        first = int(np.flatnonzero(bad.ravel())[0])
        raise ParameterError(name, f"must be finite; {int(bad.sum())} values are NaN or inf "
                                   f"(first at flat index {first})")
    return a


def check_positive(name: str, value: float, *, strict: bool = True) -> float:
    """Return ``value`` as float after checking it is (strictly) positive and finite."""
    v = float(value)
    if not np.isfinite(v) or (v <= 0 if strict else v < 0):
        rel = "> 0" if strict else ">= 0"
        raise ParameterError(name, f"must be finite and {rel}, got {value!r}")
    return v


def check_increasing(name: str, t: Any) -> NDArray[np.float64]:
    """Return ``t`` as float64 after checking it is finite and strictly increasing."""
    a = check_finite(name, t)
    if a.ndim != 1:
        raise ParameterError(name, f"must be one-dimensional, got shape {a.shape}")
    d = np.diff(a)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0])
        raise ParameterError(name, f"must be strictly increasing; sample {i + 1} ({float(a[i + 1])!r}) "
                                   f"follows {float(a[i])!r}")
    return a
