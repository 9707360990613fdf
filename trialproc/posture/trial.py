"""The postural model on one trial: simulated on the measured deck motion, compared with the measured lean, fitted.

Thesis 5.5.3: the model of Chapter 4 is driven by the deck motion at the
subject's ankle (band-passed like every deck stream); the lean from the
vertical the MTx measured is band-passed the same way, so both hold the same
frequencies, and compared with the simulated lean on the simulation's instants
(:func:`trialproc.validation.compare.compare_signals`); optionally the model's
poles and feed-forward are then fitted to it
(:func:`~trialproc.posture.identify.identify_posture`).

What is compared is kept as a stream (:attr:`PostureAnalysis.compared`), so a
report draws exactly the numbers the statistics came from.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .._check import check_option
from ..errors import ParameterError
from ..types import Stream
from ..validation.compare import Agreement, compare_signals
from .anthropometry import BodyParams
from .design import ControllerDesign, design_controller
from .identify import IdentificationResult, identify_posture
from .inputs import sway_inputs
from .simulate import SimulationResult, simulate_posture

__all__ = ["ModelSettings", "PostureAnalysis", "analyse_posture", "COMPARED_UNITS"]

Array = NDArray[np.float64]

#: columns of :attr:`PostureAnalysis.compared` and their units
COMPARED_UNITS = {"alpha_measured": "rad", "alpha_simulated": "rad", "alpha_identified": "rad"}
_DECK_COLUMNS = ["roll", "pitch", "acc_x", "acc_y", "acc_z"]


class ModelSettings(Protocol):
    """The model's settings as ``trial.toml`` ``[model]`` gives them (:class:`trialproc.manifest.ModelInfo`)."""

    @property
    def wn(self) -> float: ...
    @property
    def zeta(self) -> float: ...
    @property
    def third_pole(self) -> float | None: ...
    @property
    def ff_kp_frac(self) -> float: ...
    @property
    def ff_kd_frac(self) -> float: ...
    @property
    def observer(self) -> str: ...
    @property
    def alpha_ref(self) -> str: ...
    @property
    def identify(self) -> bool: ...
    @property
    def delay_s(self) -> float: ...


@dataclass(frozen=True)
class PostureAnalysis:
    """Result of :func:`analyse_posture`.

    Attributes
    ----------
    body : BodyParams
    design : ControllerDesign
        The controller of the ``[model]`` settings.
    observer : str
        The observer kind (``"none"`` for no compensation).
    simulation : SimulationResult
        The designed model on the measured deck motion.
    compared : Stream or None
        On the simulation's instants: ``alpha_measured`` (band-passed, NaN
        outside its record), ``alpha_simulated`` and, after a fit,
        ``alpha_identified`` (rad); ``meta`` holds the agreement and the
        settings of the comparison. None without a measured lean.
    agreement : Agreement or None
        :func:`~trialproc.validation.compare.compare_signals` of ``alpha_measured``
        and ``alpha_simulated``.
    identification : IdentificationResult or None
        The fit (``[model].identify``).
    band_hz : (float, float) or None
        Band-pass of the measured lean (None: compared as recorded).
    filter : str
    filter_order : int
    max_lag_s : float
        Largest lag searched for the cross-correlation peak, s.
    """

    body: BodyParams
    design: ControllerDesign
    observer: str
    simulation: SimulationResult
    compared: Stream | None = None
    agreement: Agreement | None = None
    identification: IdentificationResult | None = None
    band_hz: tuple[float, float] | None = None
    filter: str = "ideal"
    filter_order: int = 4
    max_lag_s: float = 2.0

    def comparison_settings(self) -> dict[str, Any]:
        """How the lean was compared: band, filter, order and the lag window."""
        band = None if self.band_hz is None else [float(self.band_hz[0]), float(self.band_hz[1])]
        return {"band_hz": band, "filter": self.filter, "filter_order": self.filter_order,
                "max_lag_s": self.max_lag_s}

    def summary(self) -> dict[str, Any]:
        """Key figures for ``summary.json``: body, gains, observer, agreement and identified parameters."""
        d = self.design
        out: dict[str, Any] = {"body": self.body.to_dict(),
                               "gains": {"K_P": d.K_P, "K_D": d.K_D, "K_I": d.K_I, "K_Pff": d.K_Pff,
                                         "K_Dff": d.K_Dff},
                               "observer": self.observer}
        if self.agreement is not None:
            out["agreement"] = self.agreement.to_dict()
            out["comparison"] = self.comparison_settings()
        ident = self.identification
        if ident is not None:
            out["identification"] = {
                "parameters": [{"name": k, "value": float(v), "sigma": float(ident.std.get(k, float("nan"))),
                                "identifiable": k not in ident.not_identifiable} for k, v in ident.params.items()],
                "rmse": float(ident.rmse), "fit_percent": float(ident.fit_percent), "success": bool(ident.success),
                "not_identifiable": list(ident.not_identifiable)}
        return out


def _design(body: BodyParams, model: ModelSettings) -> ControllerDesign:
    # [model].third_pole is the pole's magnitude (docs/manifest.md); the design takes the pole itself
    pole = None if model.third_pole is None else -float(model.third_pole)
    return design_controller(body, wn=model.wn, zeta=model.zeta, third_pole=pole, ff_kp_frac=model.ff_kp_frac,
                             ff_kd_frac=model.ff_kd_frac)


def _fit_settings(model: ModelSettings) -> tuple[dict[str, float], dict[str, float]]:
    """Starting values and held values of the fit: the ``[model]`` settings, so the fit starts from the design."""
    initial = {"wn": float(model.wn), "zeta": float(model.zeta), "ff_kp_frac": float(model.ff_kp_frac),
               "ff_kd_frac": float(model.ff_kd_frac)}
    fixed: dict[str, float] = {}
    if model.third_pole is not None:
        fixed["third_pole"] = -float(model.third_pole)
    if model.delay_s > 0:
        fixed["delay_s"] = float(model.delay_s)
    return initial, fixed


def _measured_on(t: Array, alpha: Stream, band_hz: tuple[float, float] | None, filter: str,
                 filter_order: int) -> Array:
    """The measured lean band-passed like the deck motion, at the instants ``t`` (NaN outside its record)."""
    from ..filters import bandpass

    meas = alpha.select(["alpha"])
    if band_hz is not None:
        meas = bandpass(meas, low_hz=float(band_hz[0]), high_hz=float(band_hz[1]), method=filter,
                        order=filter_order)
    return np.asarray(np.interp(t, meas.t, meas.column("alpha"), left=np.nan, right=np.nan), dtype=np.float64)


def analyse_posture(
    deck: Stream,
    body: BodyParams,
    *,
    facing: str,
    model: ModelSettings,
    measured_alpha: Stream | None = None,
    band_hz: tuple[float, float] | None = None,
    filter: str = "ideal",
    filter_order: int = 4,
    max_lag_s: float = 2.0,
) -> PostureAnalysis:
    """Simulate the model on a trial's deck motion; compare it with (and fit it to) the measured lean.

    Parameters
    ----------
    deck : Stream
        Deck motion at the ankle (:func:`trialproc.imu.deck.deck_motion`,
        band-passed): ``roll``, ``pitch`` [rad], ``acc_x``, ``acc_y``, ``acc_z``
        [m/s^2]; rows with a missing value are left out.
    body : BodyParams
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces (the sway plane).
    model : ModelSettings
        ``[model]``: poles (``third_pole`` as a magnitude, > 0), feed-forward
        fractions, observer (``"none"``: no compensation), reference, delay,
        whether to fit.
    measured_alpha : Stream, optional
        Column ``alpha`` [rad]: the lean from the vertical of the MTx.
    band_hz : (float, float), optional
        Band-pass of the measured lean (the deck's band; a low edge of 0 is a
        low-pass); None compares it as recorded.
    filter : {"ideal", "butterworth"}
    filter_order : int
        :func:`trialproc.filters.bandpass` method and Butterworth order.
    max_lag_s : float
        Lag window of the cross-correlation peak, s.

    Returns
    -------
    PostureAnalysis

    Raises
    ------
    ParameterError
        Bad settings, an unstable loop, or a measured lean with no sample inside the simulation.
    ConvergenceError
        The fit failed.
    """
    check_option("observer", model.observer, ("none", "roll", "lateral", "combined", "kalman"))
    ok = np.isfinite(deck.data[_DECK_COLUMNS].to_numpy()).all(1)
    inputs = sway_inputs(deck.replace(data=deck.data[ok]), facing=facing)
    design = _design(body, model)
    observer = None if model.observer == "none" else model.observer
    sim = simulate_posture(inputs, body, design, observer=observer, alpha_ref=model.alpha_ref,
                           delay_s=model.delay_s)
    band = None if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
    result = PostureAnalysis(body, design, model.observer, sim, band_hz=band, filter=filter,
                             filter_order=filter_order, max_lag_s=max_lag_s)
    if measured_alpha is None:
        return result
    t = sim.t
    y = _measured_on(t, measured_alpha, band, filter, filter_order)
    if int(np.isfinite(y).sum()) < 3:
        raise ParameterError("measured_alpha", "has fewer than 3 samples inside the simulated record")
    dt = float(np.median(np.diff(t)))
    agreement = compare_signals(y, sim.outputs["alpha"], dt=dt, max_lag_s=max_lag_s)
    cols = {"alpha_measured": y, "alpha_simulated": sim.outputs["alpha"]}
    ident = None
    if model.identify:
        keep = np.isfinite(y)
        target = Stream.from_arrays(t[keep], {"alpha": y[keep]}, {"alpha": "rad"}, frame=inputs.frame,
                                    source="alpha band-passed")
        initial, fixed = _fit_settings(model)
        ident = identify_posture(target, inputs, body, observer=observer, alpha_ref=model.alpha_ref,
                                 initial=initial, fixed=fixed)
        cols["alpha_identified"] = ident.simulation.outputs["alpha"]
    compared = Stream.from_arrays(t, cols, {k: COMPARED_UNITS[k] for k in cols}, frame=inputs.frame,
                                  source="posture:compared",
                                  meta={"agreement": agreement.to_dict(), **result.comparison_settings()})
    return replace(result, compared=compared, agreement=agreement, identification=ident)
