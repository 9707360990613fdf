"""Absolute quality gates of a camera calibration.

A calibration is only as good as its views. Each gate compares one measured
figure with a fixed bound (not with the set's own median, which passes a
uniformly bad set):

``rms``
    Reprojection RMS of the views kept <= ``max_rms_px`` (default 0.5 px:
    chessboard corners refined with ``cornerSubPix`` are good to about
    0.1-0.2 px, OpenCV's sample photographs give 0.19 px).
``views``
    Views kept >= ``min_views`` (default 8; Zhang's method needs 3, the
    sigmas and the leave-one-out check need more).
``coverage``
    Share of the cells of a 6 x 8 grid over the image holding at least one
    target point >= ``min_coverage`` (default 0.5): distortion is determined
    only where points were seen, and grows fastest in the corners.
``tilt``
    Largest angle between two views' target normals >= ``min_tilt_deg``
    (default 20 deg): boards all parallel to each other leave the focal
    length and the principal point undetermined (Zhang 2000, section 3.3).
``stability``
    Leaving any one view out moves no adjusted parameter by more than
    ``max_loo_shift`` (default 3) of its sigma. When n views carry equal
    weight a view moves the estimate by about sigma / sqrt(n - 1); a much
    larger move means one view decides the calibration. The default is 3
    sigma, not 1, because OpenCV's formal sigmas are optimistic: on its own
    sample photographs (13 clean views) leaving ``left08.jpg`` out moves cx
    by 2.45 sigma, and typical moves are 0.5-1.5 sigma where independent
    corner errors would give 0.3.
``subpix_window``
    No view had its ``cornerSubPix`` window lowered because the one asked
    for was larger than its squares allow.

:func:`check_gates` returns every gate with its figure; failed ones make
``trialproc calibrate`` refuse to write (``--accept-poor`` writes anyway).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .._check import check_positive


class _Points(Protocol):
    """What the coverage needs of a view (:class:`~.calibrate.TargetView`)."""

    @property
    def image_points(self) -> Any: ...

__all__ = ["GateBounds", "Gate", "check_gates", "coverage_share", "tilt_spread_deg", "loo_shift", "failed_lines"]


@dataclass(frozen=True)
class GateBounds:
    """Bounds of the quality gates (module docstring)."""

    max_rms_px: float = 0.5
    min_views: int = 8
    min_coverage: float = 0.5
    min_tilt_deg: float = 20.0
    max_loo_shift: float = 3.0

    def __post_init__(self) -> None:
        for name in ("max_rms_px", "min_coverage", "min_tilt_deg", "max_loo_shift"):
            check_positive(name, getattr(self, name))
        check_positive("min_views", self.min_views)


@dataclass(frozen=True)
class Gate:
    """One gate: its figure, its bound, and whether it passed."""

    name: str
    value: float
    bound: float
    passed: bool
    text: str


def coverage_share(views: Sequence[_Points], size: tuple[int, int], grid: tuple[int, int] = (6, 8)) -> float:
    """Share of the image cells (``grid`` rows x cols) holding at least one target point."""
    w, h = size
    hit = np.zeros(grid, dtype=bool)
    for v in views:
        gx = np.clip((v.image_points[:, 0] / w * grid[1]).astype(int), 0, grid[1] - 1)
        gy = np.clip((v.image_points[:, 1] / h * grid[0]).astype(int), 0, grid[0] - 1)
        hit[gy, gx] = True
    return float(hit.mean())


def tilt_spread_deg(normals: np.ndarray) -> float:
    """Largest angle between two target normals (rows, unit vectors), deg; 0 for one view."""
    n = np.asarray(normals, dtype=np.float64)
    if len(n) < 2:
        return 0.0
    cos = np.clip(np.abs(n @ n.T), -1.0, 1.0)
    return float(np.degrees(np.arccos(cos.min())))


def loo_shift(params: dict[str, float], sigmas: dict[str, float],
              loo: Sequence[dict[str, float]]) -> tuple[float, str, int]:
    """Largest move of an adjusted parameter, in its sigmas, when one view is left out.

    Parameters
    ----------
    params, sigmas : dict
        The adjustment with every view (only parameters with sigma > 0 are judged).
    loo : sequence of dict
        ``loo[i]``: the parameters without view ``i``.

    Returns
    -------
    (shift, parameter, view index)
    """
    worst, name, at = 0.0, "", -1
    for i, p in enumerate(loo):
        for k, s in sigmas.items():
            if s > 0 and k in p:
                r = abs(p[k] - params[k]) / s
                if r > worst:
                    worst, name, at = r, k, i
    return worst, name, at


def check_gates(*, rms_px: float, n_views: int, coverage: float, tilt_deg: float, loo: tuple[float, str, str],
                clamped: Sequence[str], bounds: GateBounds) -> list[Gate]:
    """Every gate of one calibration (module docstring); ``loo`` is (shift, parameter, view label)."""
    b = bounds
    shift, par, lab = loo
    n_cl = len(clamped)
    return [
        Gate("rms", rms_px, b.max_rms_px, rms_px <= b.max_rms_px,
             f"RMS {rms_px:.3f} px exceeds {b.max_rms_px:g} px (--max-rms)"),
        Gate("views", n_views, b.min_views, n_views >= b.min_views,
             f"{n_views} view(s) kept, fewer than {b.min_views} (--min-views); record the target from more "
             "viewpoints"),
        Gate("coverage", coverage, b.min_coverage, coverage >= b.min_coverage,
             f"target points cover {coverage:.0%} of the image cells, less than {b.min_coverage:.0%}; show the "
             "target in every part of the image, corners included"),
        Gate("tilt", tilt_deg, b.min_tilt_deg, tilt_deg >= b.min_tilt_deg,
             f"views tilt the target by at most {tilt_deg:.1f} deg from each other, less than {b.min_tilt_deg:g} "
             "deg; tilt it towards and away from the camera"),
        Gate("stability", shift, b.max_loo_shift, shift <= b.max_loo_shift,
             f"leaving view {lab} out moves {par} by {shift:.2f} sigma (more than {b.max_loo_shift:g})"),
        Gate("subpix_window", n_cl, 0, n_cl == 0,
             f"the sub-pixel window asked for is larger than the squares allow in {n_cl} view(s) "
             f"({', '.join(clamped[:3])}{', ...' if n_cl > 3 else ''}); it was lowered there - give a smaller "
             "--subpix-window or leave it to be chosen"),
    ]


def failed_lines(gates: Sequence[Gate]) -> list[str]:
    """``"<gate>: <why>"`` for every failed gate."""
    return [f"{g.name}: {g.text}" for g in gates if not g.passed]
