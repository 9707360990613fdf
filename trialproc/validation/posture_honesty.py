"""Synthetic lean trials with a known subject, and how honest the identification's sigmas are on them.

A :class:`LeanCase` is what the ``posture`` stage receives on a real trial,
made from a known truth without the video chain:

1. ship motion at the CoG from a JONSWAP sea through the bundled RAO table
   (:func:`trialproc.seakeeping.motion.synthesize_motion`), carried to the
   subject's ankle by rigid-body kinematics (``point_motion``);
2. the subject's sway from the postural model with the case's true poles,
   feed-forward and reaction delay (:func:`trialproc.posture.simulate_posture`,
   from rest 5 s before the record starts), plus unmodelled band-limited sway
   (0.2-1.5 Hz), as :mod:`trialproc.synth.trial` makes it;
3. what the IMUs report: the deck's angles with a slowly varying orientation
   error (first-order Gauss-Markov, 0.15 deg, 20 s, the MTi-G class of
   :mod:`trialproc.synth.sensors`), its rate gyro and accelerations with
   white noise and a constant bias; the lean from the vertical with the MTx's
   orientation error; the deck band-passed as the ``deck_motion`` stage does
   (angles, rates and accelerations, angular accelerations the spectral
   derivative of the filtered rates).

:func:`z_table` turns (error, sigma) pairs into the figures of an honesty
check: error RMS, z RMS, largest ``|z|``, share beyond 3, and how many
estimates came without a value (not identifiable).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..types import Stream

__all__ = ["LeanCase", "TruthModel", "synthetic_lean_case", "z_table", "z_table_lines", "slowest_decay",
           "ANKLE_M"]

Array = NDArray[np.float64]

#: the subject's ankle in the ship frame, m (the synthetic trials' default)
ANKLE_M = (2.0, -0.1, 0.9)
_LEAD_S = 5.0  # the subject's simulation starts this long before the record
_ORIENTATION_SD = 0.0026  # rad, 0.15 deg (thesis 5.4.1)
_ORIENTATION_TAU = 20.0  # s
_GYR_SD, _GYR_BIAS_SD = 0.004, 0.001  # rad/s
_ACC_SD, _ACC_BIAS_SD = 0.015, 0.02  # m/s^2


@dataclass(frozen=True)
class TruthModel:
    """The subject's true controller: closed-loop poles, feed-forward fractions, reaction delay, unmodelled sway."""

    wn: float = 2.3
    zeta: float = 0.95
    ff_kp_frac: float = 0.25
    ff_kd_frac: float = 0.9
    delay_s: float = 0.06
    sway_noise_rad: float = 0.0025
    observer: str = "combined"


@dataclass(frozen=True)
class LeanCase:
    """One synthetic trial as the ``posture`` stage sees it, with its truth.

    Attributes
    ----------
    deck : Stream
        Deck motion at the ankle as measured and band-passed (``deck_motion``'s columns).
    alpha : Stream
        The measured lean from the vertical, column ``alpha`` [rad], unfiltered.
    body : BodyParams
        The subject's true body (what a correct CoM height gives).
    truth : TruthModel
    facing : str
    band_hz : (float, float)
    info : Mapping[str, Any]
        Seed, duration, sea state, the true gains.
    """

    deck: Stream
    alpha: Stream
    body: Any
    truth: TruthModel
    facing: str
    band_hz: tuple[float, float]
    info: Mapping[str, Any] = field(default_factory=dict)


def _gauss_markov(rng: np.random.Generator, n: int, dt: float, sd: float, tau: float) -> Array:
    a = math.exp(-dt / tau)
    w = rng.normal(scale=sd * math.sqrt(1 - a * a), size=n)
    w[0] = rng.normal(scale=sd)
    x = np.empty(n)
    acc = 0.0
    for k in range(n):
        acc = w[k] if k == 0 else a * acc + w[k]
        x[k] = acc
    return x


def _band_noise(rng: np.random.Generator, n: int, dt: float, rms: float) -> Array:
    spec = np.fft.rfft(rng.normal(size=n))
    f = np.fft.rfftfreq(n, dt)
    spec[(f < 0.2) | (f > 1.5)] = 0
    x = np.fft.irfft(spec, n)
    return np.asarray(x * rms / max(float(x.std()), 1e-12), dtype=np.float64)


def _ship_at_ankle(seed: int, duration_s: float, fs_hz: float, hs_m: float, tp_s: float,
                   heading_deg: float) -> Stream:
    from ..io.rao_table import bundled_rao_path, read_rao_table
    from ..seakeeping.motion import point_motion, synthesize_motion
    from ..seakeeping.spectra import WaveSpectrum

    rao = read_rao_table(bundled_rao_path(), speed_mps=4.0)
    motion = synthesize_motion(rao, WaveSpectrum("jonswap", hs_m, tp_s), heading_rad=math.radians(heading_deg),
                               duration_s=duration_s + _LEAD_S + 1.0, fs_hz=fs_hz, seed=seed)
    deck = point_motion(motion, np.asarray(ANKLE_M), name="subject")
    return deck.replace(data=deck.data.set_axis(deck.t - _LEAD_S, axis=0).rename_axis("t"))


def _measured_deck(deck: Stream, rng: np.random.Generator, band_hz: tuple[float, float]) -> Stream:
    from ..filters import bandpass
    from ..imu.derivatives import differentiate

    n = len(deck)
    dt = float(deck.t[1] - deck.t[0])
    cols: dict[str, Array] = {}
    for a in ("roll", "pitch", "yaw"):
        cols[a] = deck.column(a) + _gauss_markov(rng, n, dt, _ORIENTATION_SD, _ORIENTATION_TAU)
        cols[f"{a}_rate"] = deck.column(f"{a}_rate") + rng.normal(scale=_GYR_BIAS_SD) + rng.normal(
            scale=_GYR_SD, size=n)
    for a in "xyz":
        cols[f"acc_{a}"] = deck.column(f"acc_{a}") + rng.normal(scale=_ACC_BIAS_SD) + rng.normal(
            scale=_ACC_SD, size=n)
    raw = Stream.from_arrays(deck.t, cols, {k: deck.units[k] for k in cols}, frame="ship", source="synthetic deck")
    f = bandpass(raw, low_hz=band_hz[0], high_hz=band_hz[1], method="ideal")
    rates = np.column_stack([f.column(f"{a}_rate") for a in ("roll", "pitch", "yaw")])
    acc = differentiate(rates, f.t, method="spectral", band_hz=band_hz)
    out = {k: f.column(k) for k in cols}
    out |= {f"{a}_acc": acc[:, i] for i, a in enumerate(("roll", "pitch", "yaw"))}
    return Stream.from_arrays(f.t, out, {k: deck.units[k] for k in out}, frame="ship", source="synthetic deck")


def slowest_decay(truth: TruthModel, body: Any) -> float:
    """Decay rate of the true closed loop's slowest mode, 1/s (``-max Re(pole)``).

    A long delay with fast poles leaves a loop that is barely stable (a mode
    ringing for a minute): no standing subject, and a record whose start
    transient never dies. Draws of random subjects keep only loops decaying
    faster than a few tenths per second.
    """
    from .. import posture

    observers: dict[str, Callable[[Any], Any]] = {
        "roll": posture.design_roll_observer, "lateral": posture.design_lateral_observer,
        "combined": posture.design_combined_observer, "kalman": posture.design_kalman_observer}
    design = posture.design_controller(body, wn=truth.wn, zeta=truth.zeta, ff_kp_frac=truth.ff_kp_frac,
                                       ff_kd_frac=truth.ff_kd_frac)
    loop = posture.build_closed_loop(body, design, observer=observers[truth.observer](body), delay_s=truth.delay_s)
    return float(-np.max(loop.poles.real))


def synthetic_lean_case(
    seed: int,
    *,
    duration_s: float = 60.0,
    truth: TruthModel | None = None,
    mass_kg: float = 77.3,
    height_m: float = 1.754,
    hs_m: float = 1.0,
    tp_s: float = 5.0,
    heading_deg: float = 110.0,
    facing: str = "port",
    fs_hz: float = 100.0,
    band_hz: tuple[float, float] = (0.083, 2.0),
) -> LeanCase:
    """A synthetic trial's deck motion and measured lean, and the truth they come from (module notes).

    Parameters
    ----------
    seed : int
        Seed of the sea, the sway and every sensor's noise.
    duration_s : float
        Length of the record, s.
    truth : TruthModel, optional
        The subject's controller (default :class:`TruthModel`).
    mass_kg, height_m : float
        The subject (anthropometric body, :func:`trialproc.posture.anthropometry`).
    hs_m, tp_s, heading_deg : float
        Sea state and wave heading (deg from the bow; 110: a quartering beam sea).
    facing : {"port", "starboard", "forward", "aft"}
    fs_hz : float
        IMU rate, Hz.
    band_hz : (float, float)
        Band-pass of the deck motion (the ``[processing]`` default).

    Returns
    -------
    LeanCase
    """
    from ..posture import anthropometry, design_controller, simulate_posture, sway_inputs

    tr = truth or TruthModel()
    rng = np.random.default_rng([seed, 15])
    ship = _ship_at_ankle(seed, duration_s, fs_hz, hs_m, tp_s, heading_deg)
    body = anthropometry(mass_kg, height_m)
    design = design_controller(body, wn=tr.wn, zeta=tr.zeta, ff_kp_frac=tr.ff_kp_frac, ff_kd_frac=tr.ff_kd_frac)
    sim = simulate_posture(sway_inputs(ship, facing=facing), body, design, observer=tr.observer,
                           delay_s=tr.delay_s)
    dt = 1.0 / fs_hz
    gamma = sim.outputs["gamma"] + _band_noise(rng, sim.t.size, dt, tr.sway_noise_rad)
    alpha_true = gamma + sim.outputs["phi"]
    keep = (sim.t >= 0) & (sim.t < duration_s - 1e-9)
    t = sim.t[keep]
    alpha = alpha_true[keep] + _gauss_markov(rng, t.size, dt, _ORIENTATION_SD, _ORIENTATION_TAU)
    deck = _measured_deck(ship.replace(data=ship.data[keep]), rng, band_hz)
    info = {"seed": seed, "duration_s": duration_s, "hs_m": hs_m, "tp_s": tp_s, "heading_deg": heading_deg,
            "gains": {"K_P": design.K_P, "K_D": design.K_D, "K_I": design.K_I}}
    a = Stream.from_arrays(t, {"alpha": alpha}, {"alpha": "rad"}, frame=f"sway:{facing}", source="synthetic MTx")
    return LeanCase(deck, a, body, tr, facing, band_hz, info)


def z_table(rows: Iterable[tuple[str, float | None, float | None]]) -> dict[str, dict[str, float]]:
    """Per quantity: ``n, error_rms, z_rms, max_abs_z, share_beyond_3, share_beyond_3_5, n_without_value,
    n_sigma_zero``.

    ``rows`` holds ``(quantity, error, sigma)``; an error of None is an
    estimate without a value (not identifiable), not counted in the figures;
    a sigma of None an error without a stated uncertainty (no z).
    """
    by: dict[str, list[tuple[float | None, float | None]]] = {}
    for name, err, sig in rows:
        by.setdefault(name, []).append((err, sig))
    out: dict[str, dict[str, float]] = {}
    for name, pairs in by.items():
        e = np.array([p[0] for p in pairs if p[0] is not None], dtype=np.float64)
        s = np.array([np.nan if p[1] is None else p[1] for p in pairs if p[0] is not None], dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = e / s
        zf = z[np.isfinite(z)]
        out[name] = {
            "n": float(e.size),
            "error_rms": float(np.sqrt(np.mean(e**2))) if e.size else float("nan"),
            "z_rms": float(np.sqrt(np.mean(zf**2))) if zf.size else float("nan"),
            "max_abs_z": float(np.max(np.abs(zf))) if zf.size else float("nan"),
            "share_beyond_3": float(np.mean(np.abs(zf) > 3)) if zf.size else float("nan"),
            "share_beyond_3_5": float(np.mean(np.abs(zf) > 3.5)) if zf.size else float("nan"),
            "n_without_value": float(sum(1 for p in pairs if p[0] is None)),
            "n_sigma_zero": float(np.sum(s == 0)),
        }
    return out


def z_table_lines(table: dict[str, dict[str, float]], *, name_width: int = 26) -> list[str]:
    """:func:`z_table` as printed lines (a header, then one per quantity), for the honesty benchmarks."""
    lines = [f"{'quantity':<{name_width}} {'n':>6} {'error RMS':>11} {'z RMS':>7} {'max|z|':>7} {'>3':>6} "
             f"{'>3.5':>6} {'no value':>8} {'sigma 0':>7}"]
    for name, t in table.items():
        lines.append(f"{name:<{name_width}} {t['n']:>6.0f} {t['error_rms']:>11.4g} {t['z_rms']:>7.2f} "
                     f"{t['max_abs_z']:>7.2f} {100 * t['share_beyond_3']:>5.1f}% "
                     f"{100 * t['share_beyond_3_5']:>5.1f}% {t['n_without_value']:>8.0f} {t['n_sigma_zero']:>7.0f}")
    return lines
