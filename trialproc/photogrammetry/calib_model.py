"""The lens model chosen by the data: which distortion terms a calibration adjusts.

OpenCV's ``calibrateCamera`` adjusts fx, fy, cx, cy and, unless told to hold
them, the Brown-Conrady terms k1, k2, p1, p2, k3. A term the views do not
determine still moves, and drags its correlated neighbours with it (k3 with
k2 above all). So the terms enter one by one, in the order of the usual
lens hierarchy, and stay only when the data ask for them:

1. start from fx, fy, cx, cy with no distortion;
2. try k1, then k2 (only after k1), then the decentring pair p1, p2
   (OpenCV adjusts them together), then k3 (only after k2);
3. a candidate is kept when it lowers Akaike's information criterion of the
   reprojection residuals, ``AIC = N ln(SSR / N) + 2 q`` (N residual
   coordinates, q adjusted parameters): its likelihood-ratio gain
   ``N ln(SSR_without / SSR_with)`` must exceed 2 per added parameter. For one
   term this is the same as ``|value| > sqrt(2) sigma`` (a z-test at about
   16 %) when the residuals are independent; the printed reason gives both
   the gain and ``|value| / sigma``.

4. after the views standing out are dropped, a term chosen this way that one
   view decides is held too, with the terms after it, and the camera adjusted
   again (:func:`~.calibrate.calibrate_camera`): when leaving a view out moves
   a parameter by more than the ``stability`` gate's bound (3 sigma), the
   chosen terms are tried from the top (k3, p1 + p2, k2, k1) and the first
   that no longer lowers the AIC without that view is held.

5. the sigmas a calibration reports are the larger of OpenCV's formal ones
   and the jackknife over the views (:func:`jackknife_sigmas`, from the
   leave-one-out refits the ``stability`` gate makes anyway). The formal
   sigmas treat every corner's error as independent; the corners of one
   view share its blur, lighting and board flatness, so the views scatter
   more than that. On OpenCV's sample photographs (13 views of 54 corners,
   left and right camera) the jackknife sigmas (before their Student's t factor,
   which adds 10 % for 13 views) are 1.4-3.4 times the
   formal ones.

   The choice of terms stays with the formal AIC. Judged by the views, k3
   would be held on both cameras of that pair (0.89 and 1.07 jackknife
   sigmas before their t factor; 0.97 on the right with it) and the
   distortion would no longer agree with OpenCV's published flags-0 result
   for the left camera (k3 0.155); the formal AIC keeps it (1.9 sigma), and
   keeps k3 on the right camera too (2.95 sigma) where Bouguet's published
   calibration holds it. No rule that ranks the
   evidence for k3 agrees with both references, which made opposite
   choices on weaker (left) and stronger (right) evidence; ``fix=["k3"]``
   gives the held model.

6. a term the data leave out is held at 0, not known to be 0, and a term
   kept only just might as well not be there; the kept terms' sigmas,
   computed as if the model were known, contain neither (a lens with a k3
   of a few hundredths moves k1 and k2 by what they absorb of it). So the
   neighbours of the chosen model are adjusted too, each held group the
   hierarchy would try next freed (:func:`held_candidates`) and each
   adjusted group it could hold again held (:func:`droppable_groups`), and
   one the views support within 2 of quasi-AIC (Burnham and Anderson's
   "substantial support"; ``N ln(SSR) / c + 2 q`` with ``c`` the corners'
   overdispersion, the chosen model's median ``(sigma / formal sigma)^2``)
   could as well be the lens: every parameter's variance gains the shift to
   it, squared, and what it adds to the variance
   (:func:`~.calibrate.calibrate_camera`). On 24 sets of 11 exact views with
   0.085 px of noise through a lens with k3 = -0.02 (held on 19), k2's
   errors were 1.94 sigmas RMS with a mean of -1.35, and are 0.48 (k1 1.26
   -> 0.64), as with every term adjusted (k2 0.64, k1 0.76).

A term the user fixes (``fix``) is never tried and stays at 0 (or at the
initial camera's value). ``terms="free"`` adjusts every term, as OpenCV's
flags 0 do.

With ``model="rational"`` the denominator terms k4, k5, k6 of OpenCV's
rational model are one more candidate, tried last and together (after k2:
the denominator's r^2 term alone is k1 again to first order), and kept
only when they lower the AIC by more than 6; ``terms="free"`` then adjusts
all eight (OpenCV's ``CALIB_RATIONAL_MODEL``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError

__all__ = ["DISTORTION_TERMS", "RATIONAL_TERMS", "ALL_TERMS", "LensModel", "term_flags", "check_terms",
           "choose_terms", "model_terms", "MODELS", "jackknife_sigmas",
           "held_candidates", "droppable_groups"]

#: distortion terms of the standard model in the order they are tried
DISTORTION_TERMS = ("k1", "k2", "p1", "p2", "k3")
#: the rational model's denominator terms (tried together, last)
RATIONAL_TERMS = ("k4", "k5", "k6")
#: every term, in OpenCV's order
ALL_TERMS = DISTORTION_TERMS + RATIONAL_TERMS
#: lens models that can be asked for
MODELS = ("standard", "rational")
_GROUPS: tuple[tuple[str, ...], ...] = (("k1",), ("k2",), ("p1", "p2"), ("k3",), RATIONAL_TERMS)
_NEEDS = {"k2": "k1", "k3": "k2", "k4": "k2"}


def model_terms(model: str) -> tuple[str, ...]:
    """The terms a lens model can adjust (:data:`DISTORTION_TERMS`, or :data:`ALL_TERMS` when rational)."""
    return ALL_TERMS if model == "rational" else DISTORTION_TERMS


@dataclass(frozen=True)
class LensModel:
    """The distortion terms adjusted and why.

    Attributes
    ----------
    free : tuple of str
        Adjusted distortion terms (:data:`DISTORTION_TERMS` order).
    fixed : tuple of str
        Terms held (at 0 or the initial camera's value).
    reason : str
        One line: how the terms were chosen.
    steps : list of dict
        Every candidate tried: ``term``, ``gain`` (likelihood-ratio gain), ``needed`` (2 per parameter),
        ``t`` (|value| / sigma), ``kept``.
    """

    free: tuple[str, ...]
    fixed: tuple[str, ...]
    reason: str
    steps: list[dict[str, object]] = field(default_factory=list)


def term_flags(free: Sequence[str], model: str = "standard") -> int:
    """OpenCV calibration flags holding every distortion term not in ``free`` (and the rational model's bit)."""
    import cv2

    held = {"k1": cv2.CALIB_FIX_K1, "k2": cv2.CALIB_FIX_K2, "k3": cv2.CALIB_FIX_K3}
    flags = 0
    if model == "rational":
        flags |= cv2.CALIB_RATIONAL_MODEL
        held.update({"k4": cv2.CALIB_FIX_K4, "k5": cv2.CALIB_FIX_K5, "k6": cv2.CALIB_FIX_K6})
    for name, bit in held.items():
        if name not in free:
            flags |= bit
    if "p1" not in free or "p2" not in free:
        flags |= cv2.CALIB_FIX_TANGENT_DIST
    return int(flags)


def check_terms(fix: Sequence[str], model: str) -> tuple[str, ...]:
    """The fixed terms, validated; p1 and p2 go together (OpenCV holds the pair), and so do k4, k5, k6."""
    if model not in MODELS:
        raise ParameterError("model", f"must be one of {', '.join(MODELS)}, got {model!r}")
    known = model_terms(model)
    bad = [t for t in fix if t not in known]
    if bad:
        more = "; k4 k5 k6 need --model rational" if any(t in RATIONAL_TERMS for t in bad) else ""
        raise ParameterError("fix", f"unknown term(s) {bad}; known: {' '.join(known)}{more}")
    out = set(fix)
    if out & {"p1", "p2"}:
        out |= {"p1", "p2"}
    if out & set(RATIONAL_TERMS):
        out |= set(RATIONAL_TERMS)
    return tuple(t for t in known if t in out)


#: one adjustment: free terms -> (rms px, number of points, values and sigmas by name)
Fit = Callable[[tuple[str, ...]], tuple[float, int, dict[str, float], dict[str, float]]]


def choose_terms(fit: Fit, fix: Sequence[str] = (), model: str = "standard") -> LensModel:
    """Forward selection of the distortion terms by AIC (module docstring).

    Parameters
    ----------
    fit : callable
        ``fit(free_terms) -> (rms_px, n_points, values, sigmas)``.
    fix : sequence of str
        Terms never tried.
    model : {"standard", "rational"}
        The rational model adds k4 + k5 + k6 as the last candidate.
    """
    known = model_terms(model)
    free: tuple[str, ...] = ()
    rms, n_pts, _, _ = fit(free)
    steps: list[dict[str, object]] = []
    for group in _GROUPS:
        if group[0] not in known:
            continue
        if any(t in fix for t in group) or (group[0] in _NEEDS and _NEEDS[group[0]] not in free):
            continue
        trial = tuple(t for t in known if t in free or t in group)
        rms_t, _, values, sigmas = fit(trial)
        n = 2 * n_pts
        gain = float(n * np.log(max(rms, 1e-12) ** 2 / max(rms_t, 1e-12) ** 2))
        t = max(abs(values[g]) / sigmas[g] if sigmas.get(g, 0) > 0 else np.inf for g in group)
        kept = gain > 2.0 * len(group)
        steps.append({"term": "+".join(group), "gain": round(gain, 2), "needed": 2 * len(group),
                      "t": round(float(t), 2), "kept": kept})
        if kept:
            free, rms = trial, rms_t
    fixed = tuple(t for t in known if t not in free)
    said = ", ".join(f"{s['term']} {'kept' if s['kept'] else 'held'} (AIC gain {s['gain']} vs {s['needed']}, "
                     f"|value|/sigma {s['t']})" for s in steps)
    user = f"; fixed by the user: {' '.join(fix)}" if fix else ""
    reason = f"terms chosen by AIC: {said or 'none tried'}{user}"
    return LensModel(free, fixed, reason, steps)


def held_candidates(lens: LensModel, model: str = "standard", fix: Sequence[str] = ()) -> list[tuple[str, ...]]:
    """The held groups the hierarchy would try next: every term held, none fixed by the user, the term it
    needs adjusted (k2 after k1, k3 and k4-k6 after k2, p1 + p2 any time)."""
    known = model_terms(model)
    return [g for g in _GROUPS if all(t in known and t in lens.fixed and t not in fix for t in g)
            and (g[0] not in _NEEDS or _NEEDS[g[0]] in lens.free)]


def droppable_groups(lens: LensModel, model: str = "standard") -> list[tuple[str, ...]]:
    """The adjusted groups the hierarchy could hold again: no other adjusted term needs them (k1 only without
    k2, k2 only without k3 and k4-k6)."""
    known = model_terms(model)
    needed = {_NEEDS[g[0]] for g in _GROUPS if g[0] in _NEEDS and g[0] in lens.free}
    return [g for g in _GROUPS if all(t in known and t in lens.free for t in g) and g[0] not in needed]


def jackknife_sigmas(loo: Sequence[Mapping[str, float]], names: Sequence[str]) -> dict[str, float]:
    """Jackknife sigmas over the views, widened for the few views they come from.

    ``s = sqrt((n - 1) / n * sum (p_i - mean p)^2)`` for each name is the
    jackknife's standard error; it is estimated from the ``n`` views, with
    ``n - 1`` degrees of freedom, so an error divided by it follows Student's
    t, whose RMS is ``sqrt((n - 1) / (n - 3))`` (1.12 for 11 views): the
    sigma returned is ``s`` times that, so that errors in units of it have an
    RMS of 1 (needs 4 views or more; with fewer, ``s`` itself).

    Parameters
    ----------
    loo : sequence of mapping
        ``loo[i]``: the parameters adjusted without view ``i`` (fewer than 2 gives an empty dict).
    names : sequence of str
        The parameters wanted (each in every ``loo[i]``).
    """
    n = len(loo)
    if n < 2:
        return {}
    a = np.array([[p[k] for k in names] for p in loo], dtype=np.float64).reshape(n, len(names))
    sd = np.sqrt((n - 1) / n * np.sum((a - a.mean(axis=0)) ** 2, axis=0))
    if n >= 4:
        sd = sd * np.sqrt((n - 1) / (n - 3))
    return {k: float(x) for k, x in zip(names, sd, strict=True)}
