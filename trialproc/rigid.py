"""Rigid and similarity fits of matched point (or vector) sets: the one Kabsch/Umeyama of the code base.

:func:`fit_similarity` finds ``dst ~ s R src + t`` in the least-squares sense
(Umeyama 1991, IEEE TPAMI 13(4) 376-380; with the scale fixed at 1 it is
Kabsch 1976). :func:`fit_rotation` is the same without the translation, for
vectors sensed in two frames (two IMUs' rates).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError

__all__ = ["fit_similarity", "fit_rotation"]

Array = NDArray[np.float64]


def _rotation_from_cross(H: Array) -> tuple[Array, Array]:
    """The proper rotation R maximising trace(R H) (H = sum dst_k src_k^T), and the sign-corrected D."""
    U, _, Vt = np.linalg.svd(H)
    d = np.ones(H.shape[0])
    d[-1] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    return U @ np.diag(d) @ Vt, d


def fit_rotation(src: ArrayLike, dst: ArrayLike) -> Array:
    """The rotation R (det +1) minimising ``sum |dst_k - R src_k|^2``.

    Parameters
    ----------
    src, dst : array_like, shape (n, d)
        Matched vectors, finite.

    Returns
    -------
    R : ndarray, shape (d, d)
    """
    a, b = np.asarray(src, dtype=np.float64), np.asarray(dst, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ParameterError("src, dst", f"matched (n, d) arrays, got shapes {a.shape} and {b.shape}")
    return _rotation_from_cross(b.T @ a)[0]


def fit_similarity(src: ArrayLike, dst: ArrayLike, *, scale: bool = True) -> tuple[float, Array, Array]:
    """Scale ``s``, rotation ``R`` and translation ``t`` with ``dst ~ s R src + t`` (least squares).

    Parameters
    ----------
    src, dst : array_like, shape (n, d)
        Matched points, finite, ``n >= d`` and not all on one line.
    scale : bool
        Fit the scale (Umeyama); ``False`` holds it at 1 (Kabsch: a rigid motion).

    Returns
    -------
    s : float
    R : ndarray, shape (d, d), det +1
    t : ndarray, shape (d,)
    """
    a, b = np.asarray(src, dtype=np.float64), np.asarray(dst, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ParameterError("src, dst", f"matched (n, d) arrays, got shapes {a.shape} and {b.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ParameterError("src, dst", "finite points")
    mu_a, mu_b = a.mean(0), b.mean(0)
    ca, cb = a - mu_a, b - mu_b
    H = cb.T @ ca / len(a)
    R, d = _rotation_from_cross(H)
    if scale:
        var_a = float((ca**2).sum(1).mean())
        if var_a == 0:
            raise ParameterError("src", "points that are not all the same")
        S = np.linalg.svd(H, compute_uv=False)
        s = float((S * d).sum() / var_a)
    else:
        s = 1.0
    return s, R, mu_b - s * R @ mu_a
