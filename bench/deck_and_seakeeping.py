"""Speed and accuracy of the deck-motion chain and the motion synthesis.

Run: ``python3 dev.py bench deck_and_seakeeping`` (``--minutes 60 --rounds 3``)

Speed, each case alternated with its reference in the same run: the synthesis
(``--minutes`` at 100 Hz, 400 wave components, eta and two derivatives)
against a plain loop that adds one cosine per wave component; the ideal
band-pass against scipy's Butterworth ``sosfiltfilt`` (order 4) on the same 12
columns; ``deck_motion`` on a 90 s trial record, unfiltered and with the ideal
band, against its band-pass step alone. Accuracy: the synthesised record's RMS
against the spectral prediction, and ``deck_motion``'s acceleration at a point
against the truth.
"""

from __future__ import annotations

from typing import Any

import _harness as h
import numpy as np

from trialproc.filters import bandpass
from trialproc.imu.deck import deck_motion
from trialproc.io.rao_table import bundled_rao_path, read_rao_table
from trialproc.seakeeping.motion import imu_readings, point_motion, predict_std, synthesize_motion
from trialproc.seakeeping.spectra import WaveSpectrum, encounter_frequency

CMD = "python3 dev.py bench deck_and_seakeeping"


def _naive(m: Any) -> np.ndarray:
    """Reference synthesis: one cosine per wave component and mode."""
    eta = np.zeros((m.t.size, 6))
    for i in range(m.omega.size):
        ph = m.omega_e[i] * m.t + m.phase_rad[i]
        for j in range(6):
            hh = m.H[i, j] * m.amplitude_m[i]
            eta[:, j] += np.abs(hh) * np.cos(ph + np.angle(hh))
    return eta


def _synthesis(rep: h.Report, a: Any, rao: Any, sea: Any, mu: float) -> Any:
    def synth() -> Any:
        return synthesize_motion(rao, sea, heading_rad=mu, duration_s=60 * a.minutes, fs_hz=100, seed=1,
                                 n_components=400)

    m = synth()
    err = float(np.abs(m.eta - _naive(m)).max())
    rep.add_runs(h.alternate([h.call("synthesize_motion", synth), h.call("per-component cosine loop",
                                                                          lambda: _naive(m))],
                             rounds=a.rounds, warmup=a.warmup), group="synthesis")
    rep.row(f"ship motion synthesis, {a.minutes:g} min at 100 Hz, 400 components",
            h.fmt_s(rep.stats("synthesis: synthesize_motion")),
            f"per-component cosine loop {h.fmt_s(rep.stats('synthesis: per-component cosine loop'))} "
            f"(max difference {err:.1e})",
            h.fmt_ratio(rep.ratio("synthesis: per-component cosine loop", "synthesis: synthesize_motion"),
                        unit="x faster"), CMD)
    pred = predict_std(rao, sea, heading_rad=mu)
    worst = max(abs(m.eta[:, j].std() / pred[d] - 1)
                for j, d in enumerate(("surge", "sway", "heave", "roll", "pitch", "yaw")))
    rep.row(f"synthesised RMS against the spectral prediction, {a.minutes:g} min, worst of 6 modes",
            f"{100 * worst:.2f} %", "`predict_std` (the spectrum)", "(accuracy)", CMD)
    return m


def _filters(rep: h.Report, a: Any, m: Any) -> None:
    long = point_motion(m, [1.0, 2.0, 1.5])
    rep.add_runs(h.alternate([
        h.call("ideal", lambda: bandpass(long, low_hz=0.05, high_hz=2.0, method="ideal")),
        h.call("Butterworth sosfiltfilt", lambda: bandpass(long, low_hz=0.05, high_hz=2.0, method="butterworth",
                                                           order=4)),
    ], rounds=a.rounds, warmup=a.warmup), group="band-pass")
    rep.row(f"band-pass 0.05-2 Hz, {a.minutes:g} min at 100 Hz x 12 columns",
            f"ideal (FFT) {h.fmt_s(rep.stats('band-pass: ideal'), digits=3)}",
            f"scipy `sosfiltfilt` order 4 {h.fmt_s(rep.stats('band-pass: Butterworth sosfiltfilt'), digits=3)}",
            h.fmt_ratio(rep.ratio("band-pass: Butterworth sosfiltfilt", "band-pass: ideal"), unit="x faster"), CMD)


def _deck(rep: h.Report, a: Any, rao: Any, sea: Any, mu: float) -> None:
    m90 = synthesize_motion(rao, sea, heading_rad=mu, duration_s=90, fs_hz=100, seed=2)
    R_ss = np.eye(3)
    imu = imu_readings(m90, position_m=[0.5, 0.3, 1.0], R_ship_from_sensor=R_ss)
    truth = point_motion(m90, [1.0, 2.0, 1.5])
    kw: dict[str, Any] = dict(position_sensor_m=[0.5, 0.3, 1.0], R_ship_from_sensor=R_ss, global_frame="ENU",
                              points={"subject": [1.0, 2.0, 1.5]})
    out = deck_motion(imu, **kw)
    err = float(np.abs(out["subject"].column("acc_y") - truth.column("acc_y"))[2:-2].max())
    base = out["sensor"]
    rep.add_runs(h.alternate([
        h.call("deck_motion unfiltered", lambda: deck_motion(imu, **kw)),
        h.call("deck_motion ideal band 0.05-2 Hz", lambda: deck_motion(imu, band_hz=(0.05, 2.0), **kw)),
        h.call("its band-pass step alone", lambda: bandpass(base, low_hz=0.05, high_hz=2.0)),
    ], rounds=a.rounds, warmup=a.warmup), group="deck 90 s")
    full = rep.stats("deck 90 s: deck_motion ideal band 0.05-2 Hz")
    step = rep.stats("deck 90 s: its band-pass step alone")
    rep.row("deck motion, 90 s at 100 Hz, one point",
            f"unfiltered {h.fmt_s(rep.stats('deck 90 s: deck_motion unfiltered'), digits=3)}, with the ideal band "
            f"{h.fmt_s(full, digits=3)}; max acc_y error {err:.1e} m/s^2",
            f"its band-pass step alone {100 * step.median / full.median:.0f} % of the stage", "(share)", CMD)


def main() -> None:
    ap = h.options(__doc__)
    ap.add_argument("--minutes", type=float, default=60.0, help="length of the synthesised record")
    a = ap.parse_args()
    rao = read_rao_table(bundled_rao_path(), speed_mps=4.0)
    sea = WaveSpectrum("jonswap", hs_m=1.0, tp_s=5.0)
    mu = float(np.radians(150))
    rep = h.Report("deck_and_seakeeping", "ship motion synthesis, band-pass filters and the deck-motion chain")
    m = _synthesis(rep, a, rao, sea, mu)
    _filters(rep, a, m)
    _deck(rep, a, rao, sea, mu)
    we = encounter_frequency(np.array([1.0]), speed_mps=4.0, heading_rad=mu)
    rep.extra["encounter frequency of 1 rad/s at 4 m/s, 150 deg (rad/s)"] = float(we[0])
    rep.finish()


if __name__ == "__main__":
    main()
