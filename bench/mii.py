"""MII benchmark: time-domain counts against Rice's frequency-domain rate, and counting speed.

Run: ``python3 dev.py bench mii`` (``--records 24 --rounds 3``)

1. Accuracy. For 24 (``--records``) independent one-hour records of Gaussian deck motion (sum
   of random-phase sinusoids from a Pierson-Moskowitz sea through fixed
   transfer functions), the z-score (counted - predicted) / sqrt(predicted)
   of each estimator's up-crossings: a correct pair of implementations gives
   mean ~0 and spread ~1 (a little more for clustered narrow-band crossings).
2. Speed. ``count_mii`` (all 12 estimators) on one hour at 50 Hz, alternated
   with a plain per-sample Python loop doing the same arithmetic on a 2-min
   excerpt (its time scaled by 30 to the hour; it counts the same events);
   and ``predict_rates`` for one sea state.
"""

from __future__ import annotations

import math
from typing import Any

import _harness as h
import numpy as np

from trialproc.types import Stream
from trialproc.validation import mii

NAMES = ("tipping_port", "tipping_starboard", "tipping_forward", "sliding_starboard")


def _raos(w: np.ndarray) -> dict[str, np.ndarray]:
    roll = 0.08 * w**2 / (1.1**2 - w**2 + 2j * 0.08 * 1.1 * w)
    pitch = 0.04 / (1 - (w / 1.4) ** 2 + 2j * 0.3 * w / 1.4)
    heave = 1.0 / (1 - (w / 1.6) ** 2 + 2j * 0.25 * w / 1.6)
    sway = 0.35 * np.exp(0.6j) / (1 + 0.5j * w)
    surge = 0.15 * np.exp(-0.4j) * np.ones_like(w)
    return {"roll": roll, "pitch": pitch, "acc_x": -(w**2) * surge, "acc_y": -(w**2) * sway, "acc_z": -(w**2) * heave}


def _sea(rng: np.random.Generator, duration_s: float, fs: float) -> tuple[Stream, np.ndarray, np.ndarray, dict]:
    n = int(duration_s * fs)
    w = np.arange(n // 2 + 1) * 2 * np.pi / (n / fs)
    wp = 2 * np.pi / 6.5
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        S = np.where(w > 0, 5 / 16 * 2.0**2 * wp**4 / w**5 * np.exp(-1.25 * (wp / w) ** 4), 0.0)
    S = np.nan_to_num(S)
    S[w > 4 * np.pi] = 0.0
    zeta = np.sqrt(2 * S * w[1]) * np.exp(1j * rng.uniform(0, 2 * np.pi, len(w)))
    raos = _raos(w)
    cols = {k: np.fft.irfft(zeta * h * n / 2, n=n) for k, h in raos.items()}
    for a in ("roll", "pitch"):
        cols[f"{a}_acc"] = np.fft.irfft(zeta * -(w**2) * raos[a] * n / 2, n=n)
    cols["yaw"] = np.zeros(n)
    units = {k: "m/s^2" for k in cols} | {"roll": "rad", "pitch": "rad", "yaw": "rad", "roll_acc": "rad/s^2",
                                         "pitch_acc": "rad/s^2"}  # fmt: skip
    return Stream.from_arrays(np.arange(n) / fs, cols, units, frame="ship", source="bench"), w, S, raos


def _naive_count(motion: Stream, params: mii.MIIParameters) -> dict[str, int]:
    """Reference: the same estimators and up-crossings, one sample at a time in Python."""
    coefs = {n: mii.estimator_coefficients(n, params) for n in mii.ESTIMATORS}
    thr = mii.estimator_thresholds(params)
    cols = {c: motion.column(c).tolist() for c in mii.CHANNELS}
    counts = dict.fromkeys(mii.ESTIMATORS, 0)
    prev = dict.fromkeys(mii.ESTIMATORS, math.inf)
    for i in range(len(motion)):
        for n, co in coefs.items():
            v = sum(k * cols[c][i] for c, k in co.items() if k)
            if prev[n] <= thr[n] < v:
                counts[n] += 1
            prev[n] = v
    return counts


def _accuracy(rep: h.Report, records: int) -> None:
    params = mii.MIIParameters(height_m=1.0)
    z: dict[str, list[float]] = {n: [] for n in NAMES}
    for seed in range(records):
        motion, w, S, raos = _sea(np.random.default_rng(seed), 3600.0, 10.0)
        for n in NAMES:
            p = params if n.startswith("tipping") else mii.MIIParameters(height_m=1.0, mu_s=0.45)
            got = mii.count_mii(motion, params=p, names=(n,), min_separation_s=0.0).estimators[n]
            pred = mii.rate_from_spectrum(w, mii.estimator_spectrum_from_raos(n, w, raos, S, params=p), got.threshold)
            expected = pred * 3600.0
            z[n].append((got.count - expected) / math.sqrt(expected))
    stats = {n: {"mean_z": float(np.mean(v)), "std_z": float(np.std(v, ddof=1)),
                 "share_abs_z_below_3": float(np.mean(np.abs(v) < 3))} for n, v in z.items()}
    rep.extra["accuracy z (counted - Rice) / sqrt(Rice)"] = stats
    rep.row(f"MII counts against Rice's rate, {records} one-hour records",
            "; ".join(f"{n} z {v['mean_z']:+.2f} +- {v['std_z']:.2f}" for n, v in stats.items()),
            "Rice's up-crossing rate from the spectrum (z mean 0, spread about 1 if both are right)", "(accuracy)",
            "python3 dev.py bench mii")


def _speed(rep: h.Report, a: Any) -> None:
    params = mii.MIIParameters(height_m=1.0)
    motion, w, S, raos = _sea(np.random.default_rng(99), 3600.0, 50.0)
    short = motion.replace(data=motion.data.iloc[: 50 * 120])  # 2 min for the slow reference
    ref = _naive_count(short, params)
    ours_short = mii.count_mii(short, params=params, min_separation_s=0.0)
    same = all(ref[n] == ours_short.estimators[n].count for n in mii.ESTIMATORS)
    H = np.zeros((len(w), 6), dtype=complex)
    cases = [h.call("count_mii, 1 h", lambda: mii.count_mii(motion, params=params, min_separation_s=0.0)),
             h.call("per-sample Python loop, 2 min", lambda: _naive_count(short, params)),
             h.call("predict_rates, 4000 frequencies", lambda: mii.predict_rates(
                 w[1:4000], H[1:4000] + 0.1, S[1:4000], params=params, position_m=[0, 0, 0]))]
    rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup))
    ours, loop = rep.stats("count_mii, 1 h"), rep.stats("per-sample Python loop, 2 min")
    rep.extra["reference counts identical on the 2-min excerpt"] = same
    rep.row("MII counting, 1 h at 50 Hz, 12 estimators", h.fmt_s(ours, digits=3),
            f"per-sample Python loop {30 * loop.median:.1f} s for the hour (2 min timed, x 30; same counts: {same})",
            f"{30 * loop.min / ours.min:.0f} / {30 * loop.median / ours.median:.0f} x faster",
            "python3 dev.py bench mii")


def main() -> None:
    ap = h.options(__doc__)
    ap.add_argument("--records", type=int, default=24, help="one-hour records for the accuracy test")
    a = ap.parse_args()
    rep = h.Report("mii", "MII counting: accuracy against Rice's rate, speed against a per-sample loop")
    _accuracy(rep, a.records)
    _speed(rep, a)
    rep.finish()


if __name__ == "__main__":
    main()
