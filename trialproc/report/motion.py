"""Report sections on motion: the ship (thesis Figures 5.31-5.34), measured against simulated sway
(Figures 5.35, 5.36, thesis 5.5.3), and motion induced interruptions.

Each builder takes :class:`~trialproc.report._common.ReportInputs` and returns a
:class:`~trialproc.report.html.Section`, or ``None`` when the trial has nothing
for it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ..types import Stream
from ._common import DEG, ReportInputs, bridged_check, format_value, resample_onto, sample_step, worst_status
from .figures import Line, Panel, panels_svg
from .html import Figure, Section, Table
from .sway import fit_verdict, gains_table, phase_table

__all__ = ["build_ship_section", "build_alpha_section", "build_mii_section", "criteria_rows", "mii_verdict", "psd_unit",
           "MII_OK_PER_MIN", "MII_FAIL_PER_MIN"]

#: MII rate up to which the MII verdict is ``ok``, 1/min: NATO STANAG 4154's personnel limit (Stevens & Parsons
#: 2002, thesis Table 1.4; :data:`trialproc.validation.criteria.PERSONNEL_LIMITS`)
MII_OK_PER_MIN = 1.0
#: MII rate from which the verdict is ``fail``, 1/min: Graham's (1990) "severe" risk level (thesis Table 2.7;
#: :data:`trialproc.validation.criteria.RISK_LEVELS`), "extreme" from 5/min
MII_FAIL_PER_MIN = 3.0

#: lags drawn in the cross-correlation figure, s (the stage's peak search may be narrower)
_XCORR_SPAN_S = 5.0

_SHIP_COLUMNS = (("roll", "deg", DEG), ("pitch", "deg", DEG), ("acc_x", "m/s^2", 1.0), ("acc_y", "m/s^2", 1.0),
                 ("acc_z", "m/s^2", 1.0))


#: longest Welch window of the ship spectra, s (a shorter record is one window)
_PSD_WINDOW_S = 60.0


def _psd_window(n: int, dt: float) -> int:
    """Samples per Welch window: up to :data:`_PSD_WINDOW_S`, at least 64, at most the record."""
    return int(min(n, max(64, round(_PSD_WINDOW_S / dt))))


def _spectrum(x: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Welch PSD with Hann windows of :func:`_psd_window` samples, mean removed."""
    x = x[np.isfinite(x)]
    f, p = signal.welch(x - x.mean(), fs=1 / dt, nperseg=_psd_window(len(x), dt))
    return np.asarray(f, dtype=np.float64), np.asarray(p, dtype=np.float64)


def psd_unit(unit: str) -> str:
    """The unit of a power spectral density of a quantity in ``unit``: ``deg^2/Hz``, ``(m/s^2)^2/Hz``."""
    return f"({unit})^2/Hz" if any(c in unit for c in "/^ *") else f"{unit}^2/Hz"


def _ship_time_figure(s: Stream, raw: Stream | None) -> Figure:
    panels = []
    for col, unit, k in _SHIP_COLUMNS:
        if col not in s.data:
            continue
        lines = []
        if raw is not None and col in raw.data:
            lines.append(Line(raw.t, raw.column(col) * k, "before band-pass"))
        lines.append(Line(s.t, s.column(col) * k, "after band-pass"))
        panels.append(Panel(lines, "trial time [s]", f"{col} [{unit}]"))
    return Figure(panels_svg(panels, columns=2, panel_height_in=2.3),
                  "Deck motion at the subject's feet before and after the band-pass (cf. thesis Figures 5.31-5.34): "
                  "look for spikes, drifts or clipped stretches; the filtered curve should follow the raw one.",
                  "fig-ship-ts")


def _ship_psd_figure(s: Stream, raw: Stream | None, band: Sequence[float] | None) -> Figure | None:
    dt = sample_step(s.t)
    f_max = max(3.0, 1.5 * float(band[1])) if band else 3.0
    panels = []
    windows: set[tuple[float, bool]] = set()
    for col, unit, k in (("roll", "deg", DEG), ("acc_y", "m/s^2", 1.0), ("acc_z", "m/s^2", 1.0)):
        if col not in s.data or len(s) < 16:
            continue
        lines = []
        peak = 0.0
        for lab, st in (("before", raw), ("after", s)):
            if st is None or col not in st.data:
                continue
            x, step = st.column(col) * k, sample_step(st.t)
            f, p = _spectrum(x, step)
            n_ok = int(np.isfinite(x).sum())
            whole = _psd_window(n_ok, step) >= n_ok  # one window: the record is shorter than the longest window
            windows.add((round(_psd_window(n_ok, step) * step, 6), whole))
            keep = (f > 0) & (f <= f_max)
            peak = max(peak, float(p[keep].max()) if keep.any() else 0.0)
            lines.append(Line(f[keep], p[keep], lab))
        if peak <= 0 or not np.isfinite(dt):
            continue
        # an ideal filter leaves ~1e-30 outside the band; clip the log axis at 1e-6 of the peak
        lines = [Line(ln.x, np.maximum(ln.y, peak * 1e-6), ln.label) for ln in lines]
        vl = tuple((float(b), "") for b in band) if band else ()
        panels.append(Panel(lines, "frequency [Hz]", f"PSD {col} [{psd_unit(unit)}]", logy=True, vlines=vl))
    if not panels:
        return None
    longest = format_value(_PSD_WINDOW_S)
    window = " or ".join(f"one Hann window over the whole {format_value(w, 3)} s record, shorter than {longest} s"
                         if whole else f"Hann windows of {format_value(w, 3)} s, half overlapping"
                         for w, whole in sorted(windows))
    return Figure(panels_svg(panels, columns=3, panel_height_in=2.4),
                  f"Spectra (Welch, {window}): the energy should sit at the wave-encounter frequencies, inside the "
                  "band-pass limits (dashed); what the filter removed is the gap between the curves.", "fig-ship-psd")


def _to_page(value: Any, unit: str) -> tuple[str, str]:
    if unit == "rad":
        return format_value(DEG * float(value)), "deg"
    return format_value(value), unit


def criteria_rows(r: ReportInputs) -> list[list[str]]:
    """Rows ``[standard, criterion, limit, measured, unit, verdict]`` of the personnel criteria.

    From ``summary["mii"]["criteria"]``: the stage's
    :class:`~trialproc.validation.criteria.CriterionCheck` records (``standard,
    quantity, measure, value, limit, unit, passed``, SI), STANAG 4154 (thesis
    Table 1.4) and NORDFORSK heavy manual work (Table 1.3). Empty when the
    trial has none (no ``mii`` stage).
    """
    rows = []
    for c in (r.summary.get("mii") or {}).get("criteria") or []:
        lim, unit = _to_page(c.get("limit"), str(c.get("unit", "")))
        val, _ = _to_page(c.get("value"), str(c.get("unit", "")))
        rows.append([str(c.get("standard", "")), f"{c.get('quantity', '')} ({c.get('measure', '')})", lim, val, unit,
                     "pass" if c.get("passed") else "EXCEEDED"])
    return rows


def build_ship_section(r: ReportInputs) -> Section | None:
    """Ship motion at the subject: time series before/after the band-pass, spectra, RMS against criteria.

    Uses the streams ``ship_at_subject`` (filtered), ``ship_at_subject_unfiltered``
    and ``summary["deck_motion"]`` (``band_hz``, ``filter``, RMS at subject and sensor),
    ``summary["mii"]["criteria"]``. The verdict warns when a criterion is exceeded.
    """
    s = r.streams.get("ship_at_subject")
    dm = r.summary.get("deck_motion") or {}
    if s is None and not dm:
        return None
    figs = []
    band = dm.get("band_hz")
    if s is not None and len(s) > 1:
        raw = r.streams.get("ship_at_subject_unfiltered")
        figs.append(_ship_time_figure(s, raw))
        if (f := _ship_psd_figure(s, raw, band)) is not None:
            figs.append(f)
    at = {k: dm.get(k) or {} for k in ("ship_at_subject", "ship_at_sensor")}
    names = [k for k in ("roll", "pitch", "acc_x", "acc_y", "acc_z") if any(k in v for v in at.values())]
    rows = [[k, *(_to_page(v[k], "rad" if k in ("roll", "pitch") else "m/s^2")[0] if k in v else "n/a"
                  for v in at.values()), "deg" if k in ("roll", "pitch") else "m/s^2"] for k in names]
    caption = f"after the {_band_text(band, dm.get('filter', ''), dm.get('filter_order'))}" if band else "unfiltered"
    tables = [Table(["motion", "RMS at subject", "RMS at sensor", "unit"], rows, caption)] if rows else []
    crit = criteria_rows(r)
    if crit:
        tables.append(Table(["standard", "criterion", "limit", "measured", "unit", "verdict"], crit,
                            "Personnel criteria: NORDFORSK 1987 (thesis Tables 1.2, 1.3), NATO STANAG 4154 "
                            "(Table 1.4)."))
    bad = any(c[-1].lower() in ("exceeded", "fail", "failed") for c in crit)
    statuses, paras = ["warn" if bad else ("ok" if crit else "info")], []
    if (bridged := bridged_check(r, "deck_motion")) is not None:
        statuses.append(bridged[0])
        paras.append(bridged[1])
    return Section("Ship motion", paras, tables, figs, status=worst_status(statuses))


def _is_lowpass(band: Sequence[float]) -> bool:
    return float(band[0]) == 0.0


def _band_range(band: Sequence[float]) -> str:
    """``[0.05, 2.0] Hz`` for a band-pass, ``2.0 Hz`` for a low-pass (a band from 0)."""
    return f"{band[1]} Hz" if _is_lowpass(band) else f"{list(band)} Hz"


def _filter_name(method: Any, order: Any) -> str:
    return f"{method}, order {order}" if method == "butterworth" and order is not None else str(method)


def _band_text(band: Sequence[float] | None, method: Any, order: Any) -> str:
    """``band-pass [0.05, 2.0] Hz (ideal filter)``, ``low-pass 2.0 Hz (butterworth filter, order 4)``."""
    if band is None:
        return "no band-pass"
    kind = "low-pass" if _is_lowpass(band) else "band-pass"
    name = f"{method} filter" + (f", order {order}" if method == "butterworth" and order is not None else "")
    return f"{kind} {_band_range(band)} ({name})"


def _alpha_figures(r: ReportInputs, comp: Stream, lag_s: float) -> list[Figure]:
    from ..validation.compare import cross_correlation, transfer_estimate

    t, y, yh = comp.t, comp.column("alpha_measured"), comp.column("alpha_simulated")
    dt = sample_step(t)
    ship = r.streams.get("ship_at_subject")
    top = [Line(t, y * DEG, "alpha measured (MTx)"), Line(t, yh * DEG, "alpha simulated", "--")]
    if "alpha_identified" in comp.data:
        top.append(Line(t, comp.column("alpha_identified") * DEG, "alpha, identified model", ":"))
    panels = []
    if ship is not None and "roll" in ship.data:
        top.append(Line(t, resample_onto(t, ship, "roll") * DEG, "ship roll"))
    panels.append(Panel(top, "trial time [s]", "angle [deg]"))
    if ship is not None and "acc_y" in ship.data:
        panels.append(Panel([Line(t, resample_onto(t, ship, "acc_y"), "deck lateral acceleration")],
                            "trial time [s]", "acc_y [m/s^2]"))
    figs = [Figure(panels_svg(panels, panel_height_in=2.6),
                   "Measured and simulated lean from the vertical with the ship roll and the deck lateral acceleration "
                   "(cf. thesis Figures 5.35, 5.36): the simulated curve should follow the measured one in phase and "
                   "amplitude, in phase opposition with the roll where the subject over-corrects.", "fig-alpha")]
    lags, rho = cross_correlation(y, yh, dt=dt, max_lag_s=_XCORR_SPAN_S)
    figs.append(Figure(panels_svg([Panel([Line(lags, rho, "normalised cross-correlation")], "lag of the model [s]",
                                         "correlation [-]", vlines=((lag_s, f"{lag_s:.2f} s"),))],
                                  panel_height_in=2.2),
                       "Cross-correlation of simulated against measured sway: a sharp peak near zero lag means the "
                       "model is in time; the dashed line marks the lag reported in the table.", "fig-alpha-xcorr"))
    ok = np.isfinite(y) & np.isfinite(yh)
    # at least four Welch segments: with one, the coherence is 1 whatever the signals
    seg_s = float(min(20.0, max(2.0, ok.sum() * dt / 4.0)))
    if ok.sum() >= 32:
        sp = transfer_estimate(y, yh, dt=dt, segment_s=seg_s)
        band = (sp.f_hz > 0.03) & (sp.f_hz < 2.0)
        if band.sum() >= 2:
            f = sp.f_hz[band]
            figs.append(Figure(panels_svg([
                Panel([Line(f, sp.coherence[band], "coherence")], "frequency [Hz]", "coherence [-]"),
                Panel([Line(f, sp.gain[band], "gain")], "frequency [Hz]", "gain sim/meas [-]", hlines=((1.0, "1"),)),
                Panel([Line(f, sp.phase_rad[band] * DEG, "phase")], "frequency [Hz]", "phase sim - meas [deg]",
                      hlines=((0.0, "0"),)),
            ], columns=3, panel_height_in=2.4),
                f"Coherence, gain and phase of the model against the measurement (Welch, {seg_s:.3g} s windows): "
                "where the coherence is high the gain should be near 1 and the phase near 0.", "fig-alpha-freq"))
    return figs


def _ident_table(ident: Mapping[str, Any]) -> Table:
    rows = [[p["name"], format_value(p.get("value")), format_value(p.get("sigma")),
             format_value(100 * p["sigma"] / abs(p["value"]) if p.get("sigma") is not None and p.get("value") else None,
                          3), "yes" if p.get("identifiable", True) else "NO"] for p in ident.get("parameters", [])]
    return Table(["parameter", "value", "sigma", "sigma [%]", "identifiable"], rows,
                 f"Model parameters identified from the measured sway: RMSE {format_value(DEG * ident['rmse'])} deg, "
                 f"fit {format_value(ident.get('fit_percent'), 3)} %" if ident.get("rmse") is not None else
                 "Model parameters identified from the measured sway.")


def _agreement_rows(a: Mapping[str, Any]) -> list[list[str]]:
    return [["RMSE", format_value(DEG * a["rmse"]), "deg"], ["bias (sim - meas)", format_value(DEG * a["bias"]), "deg"],
            ["normalised fit", format_value(a["fit_percent"], 3), "%"], ["R^2", format_value(a["r2"], 3), "-"],
            ["correlation", format_value(a["correlation"], 3), "-"],
            ["lag (model behind)", format_value(a["lag_s"], 3), "s"], ["samples", str(a["n"]), "-"]]


def _comparison_note(settings: Mapping[str, Any]) -> str:
    band = settings.get("band_hz")
    if not band:
        return "The measured alpha is compared as recorded (no band-pass)."
    verb = "low-passed" if _is_lowpass(band) else "band-passed"
    name = _filter_name(settings.get("filter", "ideal"), settings.get("filter_order"))
    return f"The measured alpha is {verb} {_band_range(band)} ({name}) like the deck motion the model is driven by."


def build_alpha_section(r: ReportInputs) -> Section | None:
    """Measured against simulated lean alpha (thesis 5.5.3): overlay, agreement, spectra, identified parameters.

    Shows what the ``posture`` stage computed: ``summary["posture"]["agreement"]`` (its
    :func:`trialproc.validation.compare.compare_signals`), ``["comparison"]`` (the band-pass of the measured
    alpha and the lag window) and ``["identification"]``, drawn from the stage's stream ``alpha_compared``
    (``alpha_measured`` band-passed and ``alpha_simulated``, optionally ``alpha_identified``, on the instants
    the statistics used) with ``ship_at_subject``. Nothing is recomputed: the cross-correlation and the
    spectra are drawings of that stream, the lag marked on them is the stage's.
    """
    posture = r.summary.get("posture") or {}
    comp = r.streams.get("alpha_compared")
    agreement = posture.get("agreement") or (dict(comp.meta).get("agreement") if comp is not None else None)
    if not agreement:
        return None
    settings = posture.get("comparison") or (dict(comp.meta) if comp is not None else {})
    paras = [_comparison_note(settings)]
    figs: list[Figure] = []
    if comp is not None and {"alpha_measured", "alpha_simulated"} <= set(comp.data.columns):
        ok = np.isfinite(comp.column("alpha_measured")) & np.isfinite(comp.column("alpha_simulated"))
        if int(ok.sum()) >= 3:
            figs = _alpha_figures(r, comp, float(agreement["lag_s"]))
    tables = [Table(["statistic", "value", "unit"], _agreement_rows(agreement),
                    "Normalised fit = 100 (1 - |y - y_sim| / |y - mean y|), as MATLAB's compare; the lag is the "
                    f"peak of the cross-correlation within +-{format_value(settings.get('max_lag_s'))} s.")]
    if posture.get("identification"):
        tables.append(_ident_table(posture["identification"]))
    tables += [t for t in (gains_table(r), phase_table(r)) if t is not None]
    status, text = fit_verdict(agreement)
    paras.append(f"Verdict on the designed model: {text}.")
    statuses = [status]
    if (bridged := bridged_check(r, "posture")) is not None:
        statuses.append(bridged[0])
        paras.append(bridged[1])
    return Section("Measured against simulated sway", paras, tables, figs, status=worst_status(statuses))


def mii_verdict(mii: Mapping[str, Any]) -> tuple[str, str]:
    """The verdict on the MII rate of a trial, and the sentence that states it with its thresholds.

    From the ``mii`` stage's ``graham_per_minute`` (Graham's estimators merged) and
    ``graham_risk`` (its Graham 1990 risk level, thesis Table 2.7): ``ok`` up to
    :data:`MII_OK_PER_MIN` (1 MII/min, the NATO STANAG 4154 personnel limit, thesis
    Table 1.4), ``warn`` above it and at the "serious" level, ``fail`` from
    :data:`MII_FAIL_PER_MIN` (3 MII/min, Graham's "severe"; "extreme" from 5).
    ``info`` when the stage gave no rate.

    Parameters
    ----------
    mii : Mapping
        ``summary["mii"]``.

    Returns
    -------
    status : str
        ``ok``, ``warn``, ``fail`` or ``info``.
    text : str
        The rate, its risk level and the thresholds with their sources.
    """
    rate = mii.get("graham_per_minute")
    if rate is None or not np.isfinite(float(rate)):
        return "info", "no MII rate from the mii stage"
    rate = float(rate)
    risk = str(mii.get("graham_risk") or "") or "not rated"
    status = "ok" if rate <= MII_OK_PER_MIN else ("warn" if rate < MII_FAIL_PER_MIN else "fail")
    text = (f"{format_value(rate, 3)} MII/min, Graham (1990) risk level {risk} (thesis Table 2.7); ok up to "
            f"{format_value(MII_OK_PER_MIN)}/min (NATO STANAG 4154, thesis Table 1.4), fail from "
            f"{format_value(MII_FAIL_PER_MIN)}/min (Graham's severe level)")
    return status, text


def build_mii_section(r: ReportInputs) -> Section | None:
    """Motion induced interruptions: each model and estimator's rate and Graham's risk level.

    Uses ``summary["mii"]`` (``table`` of ``{model, estimator, count, per_minute, risk}``,
    ``graham_per_minute``, ``observed``, ``notes``). The bar chart carries Graham's (1990)
    risk thresholds (thesis Table 2.7).
    """
    mii = r.summary.get("mii")
    if not mii or not mii.get("table"):
        return None
    table = mii["table"]
    rows = [[e["model"], e["estimator"], str(e["count"]), format_value(e["per_minute"], 3), e.get("risk", "")]
            for e in table]
    status, verdict = mii_verdict(mii)
    paras = list(mii.get("notes", []))
    if mii.get("graham_per_minute") is not None:
        paras.append(f"Graham's rigid-body estimate: {verdict}.")
    comp = mii.get("comparison") or {}
    obs = comp.get("observed") or {}
    if mii.get("observed") is not None:
        paras.append(f"Interruptions observed in the measured sway ({obs.get('source', 'video')}): {mii['observed']}"
                     + (f" in {format_value(comp.get('duration_s'), 3)} s." if comp.get("duration_s") else "."))
    labels = [f"{e['model']} {e['estimator']}" for e in table]
    rates = [float(e["per_minute"]) for e in table]
    if mii.get("graham_per_minute") is not None:
        labels.append("Graham, any mode")
        rates.append(float(mii["graham_per_minute"]))
    if obs.get("rate_per_min") is not None:
        labels.append("observed")
        rates.append(float(obs["rate_per_min"]))
    models: dict[str, int] = {}
    for e in table:
        models[str(e["model"])] = models.get(str(e["model"]), 0) + 1
    ran = ", ".join(f"{m} ({n} estimator{'s' if n > 1 else ''})" for m, n in models.items())
    tables = [Table(["model", "estimator", "events", "per minute", "risk level"], rows,
                    f"What the mii stage ran: {ran}; risk levels of Graham (1990), thesis Table 2.7.")]
    pred = comp.get("predicted") or {}
    if pred:
        tables.append(Table(["prediction", "events", "per minute", "hits", "misses", "false alarms"],
                            [[k, str(v.get("count", "")), format_value(v.get("rate_per_min"), 3),
                              str(v.get("hits", "")), str(v.get("misses", "")), str(v.get("false_alarms", ""))]
                             for k, v in pred.items()],
                            f"Predicted against observed interruptions, matched within "
                            f"{format_value(comp.get('match_window_s'))} s."))
    figs = [_mii_figure(labels, np.asarray(rates))]
    if obs.get("source") == "alpha" and (lean := _lean_figure(r, comp)) is not None:
        paras.append(f"Observed interruptions: {observed_rule()}")
        figs.append(lean)
    statuses = [status]
    if (bridged := bridged_check(r, "mii")) is not None:
        statuses.append(bridged[0])
        paras.append(bridged[1])
    return Section("Motion Induced Interruptions", paras, tables, figs, status=worst_status(statuses))


def _rule_defaults() -> dict[str, float]:
    """The rule's settings as the mii stage runs it: the defaults of detect_interruptions and compare_mii."""
    import inspect

    from ..validation.mii_compare import compare_mii, detect_interruptions

    out = {k: float(v.default) for k, v in inspect.signature(detect_interruptions).parameters.items()
           if isinstance(v.default, float)}
    out["min_separation_s"] = float(inspect.signature(compare_mii).parameters["min_separation_s"].default)
    return out


def observed_rule() -> str:
    """The rule that finds observed interruptions in the measured lean, in words with its settings."""
    d = _rule_defaults()
    return (f"an interruption starts where |alpha| (the measured lean from the vertical, unfiltered) rises above "
            f"{format_value(DEG * d['alpha_limit_rad'])} deg, or where alpha changes by more than "
            f"{format_value(DEG * d['step_rad'])} deg within {format_value(d['step_window_s'])} s (a corrective "
            f"step or stagger); starts within {format_value(d['min_separation_s'])} s of the previous one are the "
            "same interruption (trialproc.validation.mii_compare.detect_interruptions).")


def _at(t: NDArray[np.float64], y: NDArray[np.float64], times: Sequence[float]) -> NDArray[np.float64]:
    return np.interp(np.asarray(times, dtype=float), t, y) if len(t) else np.zeros(0)


def _lean_figure(r: ReportInputs, comp: Mapping[str, Any]) -> Figure | None:
    """The measured lean with the rule's two tests, the observed and the predicted interruptions marked."""
    a = r.streams.get("alpha_measured")
    if a is None or "alpha" not in a.data or len(a) < 3:
        return None
    d = _rule_defaults()
    t, alpha = a.t, a.column("alpha") * DEG
    obs = list((comp.get("observed") or {}).get("times_s") or [])
    lines = [Line(t, alpha, "alpha measured"), Line(np.asarray(obs), _at(t, alpha, obs), "observed", "v", "#d1495b")]
    for k, (name, pred) in enumerate(sorted((comp.get("predicted") or {}).items())):
        times = list(pred.get("times_s") or [])
        lines.append(Line(np.asarray(times), _at(t, alpha, times), f"predicted, {name}", "x^s"[k % 3], "#2e933c"))
    lim = DEG * d["alpha_limit_rad"]
    j = np.searchsorted(t, t - d["step_window_s"])
    change = np.abs(alpha - alpha[j])
    step = DEG * d["step_rad"]
    panels = [Panel(lines, "trial time [s]", "alpha [deg]", hlines=((lim, f"+{format_value(lim)} deg"),
                                                                    (-lim, f"-{format_value(lim)} deg")),
                    legend_outside=True),
              Panel([Line(t, change, f"|change of alpha over {format_value(d['step_window_s'])} s|")],
                    "trial time [s]", "change [deg]", hlines=((step, f"{format_value(step)} deg"),),
                    legend_outside=True)]
    return Figure(panels_svg(panels, panel_height_in=2.4),
                  "The observed-interruption rule on the measured lean (stream alpha_measured, deg): an interruption "
                  f"where |alpha| crosses {format_value(lim)} deg (top, dotted) or alpha changes by more than "
                  f"{format_value(step)} deg within {format_value(d['step_window_s'])} s (bottom, dotted), starts "
                  f"within {format_value(d['min_separation_s'])} s merged; triangles the interruptions the mii stage "
                  "found, crosses the ones a prediction made (Graham's estimators), drawn on the lean at their "
                  "instants.", "fig-mii-lean")


def _mii_figure(labels: list[str], rates: NDArray[np.float64]) -> Figure:
    from ..validation.criteria import RISK_LEVELS

    top = 1.2 * max(float(rates.max()), 0.5)
    panel = Panel([Line(np.arange(len(rates), dtype=float), rates, "")], "model and estimator", "MII rate [1/min]",
                  bars=True, xticklabels=labels,
                  hlines=tuple((lim, f"{name} ({format_value(lim)}/min)") for _, name, lim in RISK_LEVELS
                               if lim <= top))
    return Figure(panels_svg([panel], width_in=min(10.0, 2.0 + 1.2 * len(rates)), panel_height_in=3.0),
                  "MII rate of each model and estimator against Graham's risk levels (dotted, thesis Table 2.7): "
                  "models that agree with each other and with the observed rate are credible.", "fig-mii")
