"""Parts of the sway section that the thesis' 5.5.3 reads off its figures, quantified: the phase of the lean alpha
against the ship roll and the deck lateral acceleration, the designed against the identified gains, and the
verdict on the model fit.

The phase is a cross-spectral estimate at the sway's dominant frequency with
its standard deviation from the coherence (Bendat & Piersol, *Random Data*,
4th ed. 2010, eq. 9.52); the identified gains are the pole placement of
:func:`trialproc.posture.design.design_controller` at the identified ``wn`` and
``zeta``, as the posture stage designs the ``[model]`` ones.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ._common import DEG, ReportInputs, format_value, resample_onto, sample_step
from .html import Table

__all__ = ["PhaseEstimate", "cross_phase", "phase_reading", "phase_table", "gains_table", "fit_verdict",
           "FIT_OK_PERCENT", "IN_PHASE_DEG", "OPPOSITION_DEG", "PHASE_BAND_HZ"]

#: normalised fit from which the model's agreement with the measured sway is ``ok``, % (a project threshold:
#: the model explains at least half of the measured sway's deviation from its mean)
FIT_OK_PERCENT = 50.0
#: phase differences read as "in phase" up to this, deg, and as "opposition" from :data:`OPPOSITION_DEG`
IN_PHASE_DEG = 45.0
OPPOSITION_DEG = 135.0
#: where the dominant sway frequency is looked for, Hz (the sway section's spectra show the same range)
PHASE_BAND_HZ = (0.03, 2.0)


@dataclass(frozen=True)
class PhaseEstimate:
    """The phase of ``y`` against ``x`` at one frequency: ``phase(Y) - phase(X)``, positive when ``y`` leads."""

    f_hz: float
    phase_rad: float
    sigma_rad: float
    coherence: float
    n_averages: float


def cross_phase(x: NDArray[np.float64], y: NDArray[np.float64], *, dt: float, segment_s: float,
                f_hz: float | None = None) -> PhaseEstimate | None:
    """Cross-spectral phase of ``y`` against ``x`` (Welch, Hann windows of ``segment_s``, 50 % overlap).

    Parameters
    ----------
    x, y : ndarray, shape (n,)
        The two records on the same instants (NaN samples dropped in pairs).
    dt : float
        Sample step, s.
    segment_s : float
        Welch window, s.
    f_hz : float, optional
        Frequency to read the phase at; default the peak of ``y``'s spectrum inside :data:`PHASE_BAND_HZ`.

    Returns
    -------
    PhaseEstimate or None
        None for fewer than 32 common samples or no frequency in the band. ``sigma_rad`` is
        ``sqrt(1 - g2) / (sqrt(g2) sqrt(2 n_d))`` with the coherence ``g2`` and ``n_d`` the record length over
        the window (the independent averages, overlap not counted).
    """
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 32:
        return None
    a, b = x[ok] - np.mean(x[ok]), y[ok] - np.mean(y[ok])
    nper = int(min(len(a), max(16, round(segment_s / dt))))
    f, pxy = signal.csd(a, b, fs=1 / dt, nperseg=nper)
    _, pyy = signal.welch(b, fs=1 / dt, nperseg=nper)
    _, coh = signal.coherence(a, b, fs=1 / dt, nperseg=nper)
    band = (f >= PHASE_BAND_HZ[0]) & (f <= PHASE_BAND_HZ[1])
    if not band.any():
        return None
    k = int(np.argmin(np.abs(f - f_hz))) if f_hz is not None else int(np.flatnonzero(band)[np.argmax(pyy[band])])
    g2 = float(np.clip(coh[k], 1e-12, 1.0))
    n_d = len(a) / nper
    sigma = math.sqrt(1.0 - g2) / (math.sqrt(g2) * math.sqrt(2.0 * n_d))
    return PhaseEstimate(float(f[k]), float(np.angle(pxy[k])), sigma, g2, n_d)


def phase_reading(p: PhaseEstimate) -> str:
    """``in phase``, ``opposition``, or ``leads by 80 deg`` / ``lags by 80 deg`` in between.

    Thresholds :data:`IN_PHASE_DEG` and :data:`OPPOSITION_DEG`.
    """
    deg = DEG * p.phase_rad
    if abs(deg) <= IN_PHASE_DEG:
        return "in phase"
    if abs(deg) >= OPPOSITION_DEG:
        return "opposition"
    return f"{'leads' if deg > 0 else 'lags'} by {format_value(abs(deg), 2)} deg"


def _segment_s(n: int, dt: float) -> float:
    """At least four Welch windows (one gives a coherence of 1 whatever the signals), at most 20 s each."""
    return float(min(20.0, max(2.0, n * dt / 4.0)))


def phase_table(r: ReportInputs) -> Table | None:
    """The phase of alpha (measured, simulated) against the roll and the deck lateral acceleration, as a table.

    From the streams ``alpha_compared`` (``alpha_measured`` band-passed, ``alpha_simulated``) and
    ``ship_at_subject`` (``roll``, ``acc_y``) resampled onto its instants; read at the dominant frequency of the
    measured alpha. None without those streams.
    """
    comp, ship = r.streams.get("alpha_compared"), r.streams.get("ship_at_subject")
    if comp is None or ship is None or "alpha_measured" not in comp.data or len(comp) < 32:
        return None
    t, dt = comp.t, sample_step(comp.t)
    seg = _segment_s(int(np.isfinite(comp.column("alpha_measured")).sum()), dt)
    dom = cross_phase(comp.column("alpha_measured"), comp.column("alpha_measured"), dt=dt, segment_s=seg)
    if dom is None:
        return None
    refs = [(name, resample_onto(t, ship, col)) for col, name in (("roll", "ship roll"),
                                                                  ("acc_y", "deck lateral acceleration"))
            if col in ship.data]
    rows = []
    for col, who in (("alpha_measured", "alpha measured"), ("alpha_simulated", "alpha simulated")):
        if col not in comp.data:
            continue
        for name, ref in refs:
            p = cross_phase(ref, comp.column(col), dt=dt, segment_s=seg, f_hz=dom.f_hz)
            if p is not None:
                rows.append([f"{who} against {name}", format_value(p.f_hz, 3), format_value(DEG * p.phase_rad, 3),
                             format_value(DEG * p.sigma_rad, 2), format_value(p.coherence, 3), phase_reading(p)])
    if not rows:
        return None
    return Table(["pair", "frequency [Hz]", "phase [deg]", "sigma [deg]", "coherence [-]", "reading"], rows,
                 "Thesis 5.5.3 quantified: the cross-spectral phase of alpha minus that of the ship roll or the deck "
                 "lateral acceleration (positive: alpha leads; signs as the streams store them, the thesis' 4.2 "
                 "conventions), at the dominant frequency of the measured alpha "
                 f"(Welch, Hann windows of {format_value(seg, 3)} s, 50 % overlap). sigma from the coherence, "
                 "Bendat & Piersol (2010) eq. 9.52. Read as in phase up to "
                 f"{format_value(IN_PHASE_DEG)} deg, in opposition from {format_value(OPPOSITION_DEG)} deg.")


_GAINS = (("K_P", "N m/rad"), ("K_D", "N m s/rad"), ("K_I", "N m/(rad s)"), ("K_Pff", "N m/rad"),
          ("K_Dff", "N m s/rad"))


def _identified_gains(r: ReportInputs, params: Mapping[str, float]) -> dict[str, float] | None:
    """Pole placement at the identified wn and zeta (feed-forward fractions identified or as designed)."""
    from ..posture.anthropometry import BodyParams
    from ..posture.design import design_controller

    body = (r.summary.get("posture") or {}).get("body") or {}
    model = r.manifest.get("model") or {}
    if "wn" not in params or "zeta" not in params:
        return None
    try:
        bp = BodyParams(**{k: float(body[k]) for k in BodyParams.__dataclass_fields__})
    except (KeyError, TypeError, ValueError):
        return None
    third = model.get("third_pole")
    d = design_controller(bp, wn=params["wn"], zeta=params["zeta"],
                          third_pole=None if third is None else -float(third),
                          ff_kp_frac=params.get("ff_kp_frac", float(model.get("ff_kp_frac", 0.30))),
                          ff_kd_frac=params.get("ff_kd_frac", float(model.get("ff_kd_frac", 0.95))))
    return {"K_P": d.K_P, "K_D": d.K_D, "K_I": d.K_I, "K_Pff": d.K_Pff, "K_Dff": d.K_Dff}


def gains_table(r: ReportInputs) -> Table | None:
    """Designed gains (``summary["posture"]["gains"]``, the ``[model]`` poles) beside the identified ones."""
    posture = r.summary.get("posture") or {}
    designed = posture.get("gains") or {}
    if not designed:
        return None
    ident = posture.get("identification") or {}
    params = {str(p["name"]): float(p["value"]) for p in ident.get("parameters", []) if p.get("value") is not None}
    found = _identified_gains(r, params) if params else None
    model = r.manifest.get("model") or {}
    rows = [["wn [rad/s]", format_value(model.get("wn")), format_value(params.get("wn"))],
            ["zeta [-]", format_value(model.get("zeta")), format_value(params.get("zeta"))]]
    for k, unit in _GAINS:
        rows.append([f"{k} [{unit}]", format_value(designed.get(k)),
                     format_value(found.get(k)) if found is not None else "n/a"])
    return Table(["parameter", "designed", "identified"], rows,
                 "Gains by pole placement (thesis 4.4.1-4.4.3): designed from the manifest's [model] poles, "
                 "identified from the poles fitted to the measured sway (the same placement at the fitted wn and "
                 "zeta; feed-forward fractions fitted when identifiable, else as designed).")


def fit_verdict(agreement: Mapping[str, Any]) -> tuple[str, str]:
    """The verdict on the designed model's normalised fit to the measured sway, and its sentence.

    ``ok`` from :data:`FIT_OK_PERCENT` (50 %), ``warn`` from 0 % (the fit's own zero: a model no better than the
    measured mean, MATLAB ``compare``'s definition), ``fail`` below; ``info`` without a fit.
    """
    fit = agreement.get("fit_percent")
    if fit is None or not math.isfinite(float(fit)):
        return "info", "no fit"
    v = float(fit)
    status = "ok" if v >= FIT_OK_PERCENT else ("warn" if v >= 0.0 else "fail")
    return status, (f"normalised fit {format_value(v, 3)} %: ok from {format_value(FIT_OK_PERCENT)} % (a project "
                    "threshold: the model explains half of the measured sway's deviation from its mean), fail below "
                    "0 % (no better than the mean; the fit's definition, as MATLAB's compare)")
