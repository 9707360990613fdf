"""``trialproc mii MOTION.csv --h M``: MII counts, rates and risk level of a deck-motion record."""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..types import Stream
    from ..validation.mii import MIIParameters

#: the facings of trial.toml's [subject].facing (their angles: trialproc.validation.mii.FACING_RAD)
FACING_NAMES = ("forward", "port", "aft", "starboard")
#: accepted units of the CSV's accelerations -> factor to m/s^2
_ACC_UNITS = {"m/s^2": 1.0, "g": 9.80665, "mm/s^2": 1e-3}

NAME = "mii"
HELP = "count Motion Induced Interruptions (sliding, tipping) in a deck-motion CSV and rate the risk"


def _defaults() -> tuple[str, float, float, float]:
    """The manifest's defaults (``[subject].facing``, ``[mii]``): one set for the CLI and trial.toml."""
    import dataclasses

    from ..manifest import MiiInfo, SubjectInfo

    facing = next(f.default for f in dataclasses.fields(SubjectInfo) if f.name == "facing")
    m = MiiInfo()
    return str(facing), m.mu, m.b_over_h, m.d_over_h


def register(p: argparse.ArgumentParser) -> None:
    facing, mu, b_over_h, d_over_h = _defaults()
    p.add_argument(
        "motion", metavar="MOTION.csv", help="t,roll,pitch,yaw,acc_x,acc_y,acc_z (s, rad, m/s^2, ship frame)"
    )
    p.add_argument(
        "--h", dest="height_m", type=float, required=True, metavar="M", help="height of the subject's CoM, m"
    )
    p.add_argument("--b-over-h", type=float, default=b_over_h,
                   help="lateral tipping coefficient (default %(default)s, as [mii].b_over_h)")  # fmt: skip
    p.add_argument("--d-over-h", type=float, default=d_over_h,
                   help="longitudinal tipping coefficient (default %(default)s, as [mii].d_over_h)")  # fmt: skip
    p.add_argument("--mu", type=float, default=mu,
                   help="static friction coefficient (default %(default)s, dry deck, as [mii].mu)")  # fmt: skip
    p.add_argument("--facing", choices=sorted(FACING_NAMES), default=facing,
                   help="where the subject faces on deck (default %(default)s, as [subject].facing)")  # fmt: skip
    p.add_argument("--facing-deg", type=float, default=None,
                   help="facing as an angle instead, deg from the bow towards port (forward 0, port 90)")  # fmt: skip
    p.add_argument("--min-separation-s", type=float, default=0.5, help="merge crossings closer than this (default 0.5)")
    p.add_argument("--angle-unit", choices=["rad", "deg"], default="rad",
                   help="unit of roll, pitch, yaw in the CSV (default rad; *_deg columns are always deg)")  # fmt: skip
    p.add_argument("--acc-unit", choices=sorted(_ACC_UNITS), default="m/s^2",
                   help="unit of acc_x, acc_y, acc_z in the CSV, gravity excluded (default m/s^2)")  # fmt: skip
    p.add_argument("--time-unit", choices=["s", "ms"], default="s", help="unit of t in the CSV (default s)")
    p.add_argument(
        "--spectra",
        metavar="CSV",
        help="estimator spectra (omega + one column per estimator) for frequency-domain rates",
    )
    p.add_argument("--welch", action="store_true",
                   help="also the rates from the record's own spectra (Welch + Rice)")  # fmt: skip
    p.add_argument(
        "--heel-deg", type=float, default=0.0, help="steady heel for the --spectra rates, deg, starboard down"
    )
    p.add_argument(
        "--sea-state", nargs=2, type=float, metavar=("HS_M", "TP_S"),
        help="also predict rates for a JONSWAP sea (Hs, Tp) on the bundled 16 m purse seiner RAOs",
    )  # fmt: skip
    p.add_argument("--wave-heading-deg", type=float, default=90.0,
                   help="wave heading for --sea-state, deg (0 following, 90 beam from starboard, 180 head)")
    p.add_argument("--heading-deg", dest="wave_heading_deg", type=float, help=argparse.SUPPRESS)  # the older name
    p.add_argument("--speed-mps", type=float, default=0.0, help="ship speed for --sea-state, m/s")
    p.add_argument("--position-m", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("X", "Y", "Z"),
                   help="subject relative to the CoG for --sea-state, ship frame, m")  # fmt: skip
    p.add_argument("--standard", choices=["stanag4154", "uscg"], default="stanag4154",
                   help="personnel criteria to check the record against (RMS motions, MII rate, MSI)")  # fmt: skip
    p.add_argument("--strict", action="store_true", help="refuse a CSV with bad rows instead of skipping them")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    from ..errors import ParameterError
    from ..io.motion_csv import read_motion_csv, read_spectra_csv
    from ..validation.criteria import check_record, mii_risk_level
    from ..validation.mii import (
        FACING_RAD,
        GRAHAM_SET,
        MIIParameters,
        compute_estimators,
        count_mii,
        estimate_spectrum,
        estimator_thresholds,
        rate_from_spectrum,
    )

    given = [o for o, v in (("--spectra", args.spectra), ("--sea-state", args.sea_state), ("--welch", args.welch)) if v]
    if len(given) > 1:
        raise ParameterError(" and ".join(given), "give only one of --spectra, --sea-state or --welch")
    facing_rad = math.radians(args.facing_deg) if args.facing_deg is not None else FACING_RAD[args.facing]
    params = MIIParameters(
        height_m=args.height_m,
        mu_s=args.mu,
        b_over_h=args.b_over_h,
        d_over_h=args.d_over_h,
        facing_rad=facing_rad,
    )
    motion, damage = read_motion_csv(args.motion, strict=args.strict)
    motion = _in_si(motion, args)
    result = count_mii(motion, params=params, min_separation_s=args.min_separation_s)
    merged = result.merged(GRAHAM_SET, min_separation_s=max(args.min_separation_s, 2.0))
    rate = 60.0 * len(merged) / result.duration_s
    risk = mii_risk_level(rate)
    checks = check_record(motion, standard=args.standard, mii_per_min=rate)
    fd: dict[str, float] = {}
    fd_label = "freq. dom."
    if args.spectra:
        omega, spectra = read_spectra_csv(args.spectra)
        thr = estimator_thresholds(params, heel_rad=math.radians(args.heel_deg))
        fd = {n: 60.0 * rate_from_spectrum(omega, s, thr[n]) for n, s in spectra.items()}
    if args.sea_state:
        fd_label = "sea state"
        fd = _sea_state_rates(args, params)
    if args.welch:
        fd_label = "Welch+Rice"
        est = compute_estimators(motion, params=params)
        for n, e in result.estimators.items():
            w, S, mean = estimate_spectrum(est.t, est.column(n))
            fd[n] = 60.0 * rate_from_spectrum(w, S, e.threshold, mean=mean)
    if args.json:
        out = result.to_dict()
        out.update(
            {
                "mii": {"count": len(merged), "rate_per_min": rate, "risk": risk.to_dict()},
                "frequency_domain_rate_per_min": fd,
                "frequency_domain_source": fd_label if fd else None,
                "damage": damage.to_dict(),
                "criteria": [c.to_dict() for c in checks],
            }
        )
        print(json.dumps(out, indent=2))
        return 0
    facing = f"{args.facing_deg:g} deg" if args.facing_deg is not None else args.facing
    print(f"{args.motion}: {result.duration_s:.1f} s, h = {params.height_m:.3f} m, facing {facing}")
    print(f"{'estimator':<20}{'threshold m/s2':>15}{'count':>8}{'per min':>10}" + (f"{fd_label:>12}" if fd else ""))
    for n, e in result.estimators.items():
        extra = f"{fd[n]:>12.3f}" if n in fd else ""
        print(f"{n:<20}{e.threshold:>15.3f}{e.count:>8d}{e.rate_per_min:>10.3f}{extra}")
    print(
        f"MII (any of {', '.join(GRAHAM_SET)}): {len(merged)} = {rate:.3f}/min, risk level {risk.level} ({risk.name})"
    )
    for c in checks:
        shown = math.degrees(c.value) if c.unit == "rad" else c.value
        limit = math.degrees(c.limit) if c.unit == "rad" else c.limit
        unit = "deg" if c.unit == "rad" else c.unit
        verdict = "ok" if c.passed else "EXCEEDED"
        print(f"{c.standard} {c.quantity} ({c.measure}): {shown:.3g} {unit}, limit {limit:.3g} {unit}: {verdict}")
    if damage.total:
        print(f"damage: {damage.summary()}")
    return 0


def _sea_state_rates(args: argparse.Namespace, params: MIIParameters) -> dict[str, float]:
    """Per-minute rates of every estimator in a JONSWAP sea on the bundled purse-seiner RAOs."""
    import numpy as np

    from ..seakeeping.rao import parametric_rao
    from ..seakeeping.spectra import WaveSpectrum, encounter_frequency
    from ..validation.mii import predict_rates

    hs, tp = args.sea_state
    mu = math.radians(args.wave_heading_deg)
    w = np.linspace(0.05, 4.0, 800)
    table = parametric_rao(w, [mu], speed_mps=args.speed_mps)
    we = encounter_frequency(w, speed_mps=args.speed_mps, heading_rad=mu)
    rates = predict_rates(w, table.H[0], WaveSpectrum("jonswap", hs, tp)(w), params=params,
                          position_m=args.position_m, omega_e=we, heel_rad=math.radians(args.heel_deg))  # fmt: skip
    return {n: 60.0 * r for n, r in rates.items()}


#: beyond these the CSV is almost surely in another unit (a deck that rolls past 60 deg has capsized; 5 g of deck
#: acceleration, gravity excluded, throws anyone off their feet; wave motion needs more than one sample a second)
_MAX_TILT_RAD = math.pi / 3
_MAX_ACC = 50.0
_MAX_STEP_S = 1.0


def _in_si(motion: Stream, args: argparse.Namespace) -> Stream:
    """The record in SI units (``--angle-unit``, ``--acc-unit``, ``--time-unit``), refused when it cannot be.

    Raises
    ------
    ParameterError
        Values out of range for the unit given, naming the likely unit and the option that says so.
    """
    import numpy as np
    import pandas as pd

    from ..errors import ParameterError
    from ..types import Stream

    df = motion.data.copy()
    ang = [c for c in ("roll", "pitch", "yaw") if c in df]
    if args.angle_unit == "deg":
        df[ang] = np.deg2rad(df[ang])
    acc = [c for c in ("acc_x", "acc_y", "acc_z") if c in df]
    df[acc] = df[acc] * _ACC_UNITS[args.acc_unit]
    t = motion.t * (1e-3 if args.time_unit == "ms" else 1.0)
    for c in ("roll", "pitch"):
        peak = float(np.nanmax(np.abs(df[c])))
        if peak > _MAX_TILT_RAD:
            raise ParameterError("--angle-unit", f"{c} reaches {peak:.3g} rad ({math.degrees(peak):.0f} deg), more "
                                 f"than a deck tilts: the CSV is likely in degrees; give --angle-unit deg")
    for c in acc:
        peak = float(np.nanmax(np.abs(df[c])))
        if peak > _MAX_ACC:
            raise ParameterError("--acc-unit", f"{c} reaches {peak:.4g} m/s^2, more than a deck moves: the CSV is "
                                 f"likely in mm/s^2; give --acc-unit mm/s^2")
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    if step > _MAX_STEP_S:
        raise ParameterError("--time-unit", f"t advances {step:g} s per sample, too slow for wave motion: the CSV "
                             f"is likely in milliseconds; give --time-unit ms")
    lift = float(np.nanmedian(df["acc_z"]))
    if abs(lift - 9.80665) < 1.0:
        raise ParameterError("acc_z", f"averages {lift:.3g} m/s^2: gravity is included, MOTION.csv holds the "
                             f"motion without it (subtract 9.81 m/s^2 from acc_z)")
    df.index = pd.Index(np.asarray(t, dtype=np.float64), name="t")
    return Stream(df, motion.units, motion.frame, motion.source, motion.meta)
