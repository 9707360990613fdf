"""``trialproc model design|simulate``: the postural control model on its own.

``design`` prints the anthropometry, gains and poles of a subject;
``simulate`` runs one case (a TOML file and/or flags) from a deck-motion file
(Parquet stream or CSV with columns ``t, roll, acc_y, acc_z`` and optionally
``pitch, yaw, acc_x``) or a synthetic step/sine, and writes the result as a
Parquet stream.

A case file looks like::

    [subject]
    mass_kg = 77.3
    height_m = 1.754
    facing = "port"
    [controller]
    wn = 2.02
    zeta = 1.06
    ff_kp_frac = 0.18
    ff_kd_frac = 0.06
    [observer]
    kind = "combined"            # roll | lateral | combined | kalman | none
    poles = [-3, -3.31, -7.15, -10, -25, -30]
    [simulation]
    alpha_ref = "zero"           # zero | minus_phi
    nonlinear = false
    delay_s = 0.0
    [input]
    kind = "step"                # step | sine | file
    phi_deg = 5.0
    a_lat = 0.196
    duration_s = 40
    rate_hz = 100
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: foot length / body height (Drillis & Contini 1966, in Winter's segment table): the centre of pressure of a
#: person standing on their feet lies no farther than this from the ankle
FOOT_LENGTH_FRACTION = 0.152

NAME = "model"
HELP = "the postural control model: design gains and poles, or simulate one case"

_SECTIONS: dict[str, set[str]] = {
    "subject": {"mass_kg", "height_m", "com_height_m", "facing"},
    "controller": {"wn", "zeta", "third_pole", "ff_kp_frac", "ff_kd_frac"},
    "observer": {"kind", "poles"},
    "simulation": {"alpha_ref", "nonlinear", "delay_s", "resample"},
    "input": {"kind", "file", "phi_deg", "a_lat", "omega", "duration_s", "rate_hz", "t_step_s", "reference_deg"},
}


def _design_args(p: argparse.ArgumentParser, *, required: bool) -> None:
    std = "" if required else " (default: the thesis' standard subject, 77.3 kg and 1.754 m)"
    p.add_argument("--mass", type=float, required=required, metavar="KG", help="body mass, kg" + std)
    p.add_argument("--height", type=float, required=required, metavar="M", help="body height, m" + std)
    p.add_argument("--com-height", type=float, default=None, metavar="M", help="measured CoM height above the sole, m")
    p.add_argument("--wn", type=float, default=None, help="natural frequency of the dominant poles, rad/s (2.02)")
    p.add_argument("--zeta", type=float, default=None, help="damping ratio of the dominant poles (1.06)")
    p.add_argument("--third-pole", type=float, default=None, help="third closed-loop pole, rad/s (thesis rule)")
    p.add_argument("--ff-kp-frac", type=float, default=None, help="K_Pff as a fraction of K_P (0.30)")
    p.add_argument("--ff-kd-frac", type=float, default=None, help="K_Dff as a fraction of K_D (0.95)")


def register(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="model_command", metavar="{design,simulate}", required=True)
    d = sub.add_parser("design", help="anthropometry, gains and poles of a subject")
    _design_args(d, required=True)
    d.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    s = sub.add_parser("simulate", help="simulate one case and write a Parquet stream")
    s.add_argument("config", nargs="?", default=None, help="case file (TOML); flags override it")
    _design_args(s, required=False)
    s.add_argument("--facing", choices=["port", "starboard", "forward", "aft"], default=None)
    s.add_argument("--input", dest="input_file", default=None, help="deck motion: .parquet stream or .csv")
    s.add_argument("--step-deg", type=float, default=None, help="synthetic deck-tilt step, deg")
    s.add_argument("--sine-deg", type=float, default=None, help="synthetic deck-tilt sinusoid amplitude, deg")
    s.add_argument("--omega", type=float, default=None, help="sinusoid angular frequency, rad/s")
    s.add_argument("--a-lat", type=float, default=None, help="synthetic lateral acceleration (step or sine), m/s^2")
    s.add_argument("--duration", type=float, default=None, help="synthetic input length, s (40)")
    s.add_argument("--rate", type=float, default=None, help="synthetic input rate, Hz (100)")
    s.add_argument("--observer", choices=["roll", "lateral", "combined", "kalman", "none"], default=None)
    s.add_argument("--alpha-ref", choices=["zero", "minus_phi"], default=None)
    s.add_argument("--delay", type=float, default=None, help="sensorimotor delay, s")
    s.add_argument("--nonlinear", action="store_true", default=None, help="nonlinear plant (4.11)")
    s.add_argument("--resample", action="store_true", default=None, help="resample uneven input time steps")
    s.add_argument("--out", required=True, help="output Parquet file")


def run(args: argparse.Namespace) -> int:
    if args.model_command == "design":
        return _run_design(args)
    return _run_simulate(args)


def _body_design(cfg: dict[str, dict[str, Any]]) -> tuple[Any, Any]:
    from ..errors import ParameterError
    from ..posture import anthropometry, design_controller
    from ..posture.anthropometry import THESIS_SUBJECT

    subj, ctl = cfg.get("subject", {}), cfg.get("controller", {})
    if ("mass_kg" in subj) != ("height_m" in subj):
        raise ParameterError(
            "subject", "give the subject's mass and height together (--mass KG --height M or [subject] in the case "
            f"file), or neither for the thesis' standard subject {THESIS_SUBJECT[0]} kg, {THESIS_SUBJECT[1]} m"
        )
    if "mass_kg" not in subj:
        subj = {**subj, "mass_kg": THESIS_SUBJECT[0], "height_m": THESIS_SUBJECT[1]}
        log.warning("no subject given: the thesis' standard subject (mid-size man, Moss et al. 2000), "
                    "%.1f kg, %.3f m", *THESIS_SUBJECT)
    body = anthropometry(subj["mass_kg"], subj["height_m"], com_height_m=subj.get("com_height_m"))
    kw = {k: ctl[k] for k in ("wn", "zeta", "third_pole", "ff_kp_frac", "ff_kd_frac") if ctl.get(k) is not None}
    return body, design_controller(body, **kw)


def _flags_to_cfg(args: argparse.Namespace, cfg: dict[str, dict[str, Any]]) -> None:
    pairs = {
        ("subject", "mass_kg"): args.mass,
        ("subject", "height_m"): args.height,
        ("subject", "com_height_m"): args.com_height,
        ("controller", "wn"): args.wn,
        ("controller", "zeta"): args.zeta,
        ("controller", "third_pole"): args.third_pole,
        ("controller", "ff_kp_frac"): args.ff_kp_frac,
        ("controller", "ff_kd_frac"): args.ff_kd_frac,
    }
    for (sec, key), val in pairs.items():
        if val is not None:
            cfg.setdefault(sec, {})[key] = val


def _run_design(args: argparse.Namespace) -> int:
    cfg: dict[str, dict[str, Any]] = {}
    _flags_to_cfg(args, cfg)
    body, design = _body_design(cfg)
    out = design.to_dict()
    out["body"] = body.to_dict()
    if args.json:
        print(json.dumps(out, sort_keys=True))
        return 0
    b = body
    print(f"subject: m = {b.m:.2f} kg, H = {b.height:.3f} m, g = {b.g:.5f} m/s^2")
    print(
        f"  CoM height {b.com_height:.3f} m, ankle {b.ankle_height:.3f} m, h = {b.h:.3f} m, "
        f"otolith h_ot = {b.h_ot:.3f} m"
    )
    print(f"  J_COM = {b.J_COM:.2f} kg m^2, J_A = {b.J_A:.2f} kg m^2, open-loop poles +-{b.open_loop_pole:.3f} rad/s")
    print(
        f"gains: K_P = {design.K_P:.2f} N m/rad, K_D = {design.K_D:.2f} N m s/rad, K_I = {design.K_I:.2f} N m/(rad s)"
    )
    print(f"  feed-forward: K_Pff = {design.K_Pff:.2f} N m/rad, K_Dff = {design.K_Dff:.2f} N m s/rad")
    print(
        "poles: "
        + ", ".join(f"{p.real:.4f}" + (f"{p.imag:+.4f}j" if abs(p.imag) > 1e-9 else "") for p in design.poles())
    )
    return 0


def _run_simulate(args: argparse.Namespace) -> int:
    from ..io.streams import write_stream
    from ..posture import simulate_posture

    cfg = _read_case(args.config) if args.config else {}
    _flags_to_cfg(args, cfg)
    body, design = _body_design(cfg)
    sim_cfg, obs_cfg = cfg.get("simulation", {}), cfg.get("observer", {})
    inputs = _inputs(args, cfg, Path(args.config).parent if args.config else Path.cwd())
    observer = _observer(body, args.observer or obs_cfg.get("kind", "combined"), obs_cfg.get("poles"))
    res = simulate_posture(
        inputs,
        body,
        design,
        observer=observer,
        nonlinear=bool(args.nonlinear if args.nonlinear is not None else sim_cfg.get("nonlinear", False)),
        alpha_ref=args.alpha_ref or sim_cfg.get("alpha_ref", "zero"),
        delay_s=float(args.delay if args.delay is not None else sim_cfg.get("delay_s", 0.0)),
        resample=bool(args.resample if args.resample is not None else sim_cfg.get("resample", False)),
    )
    path = write_stream(res.to_stream(), args.out)
    _warn_cop(res.outputs["cop_m"], body)
    if not args.quiet:
        a = res.outputs["alpha"]
        print(f"{len(res.t)} samples, max |alpha| = {math.degrees(float(abs(a).max())):.2f} deg -> {path}")
    return 0


def _warn_cop(cop_m: Any, body: Any) -> None:
    """Warn when the centre of pressure leaves the feet: the person would step or fall, the model does neither."""
    import numpy as np

    reach = float(np.nanmax(np.abs(cop_m))) if len(cop_m) else 0.0
    foot = FOOT_LENGTH_FRACTION * body.height
    if reach > foot:
        log.warning("the centre of pressure reaches %.2f m from the ankle, outside the feet (foot length %.2f m = "
                    "%.3f x height): the input is too large for a person standing still (a smaller --step-deg?)",
                    reach, foot, FOOT_LENGTH_FRACTION)


def _observer(body: Any, kind: str, poles: Any) -> Any:
    from .. import posture

    if kind == "none":
        return None
    if kind == "kalman" or poles is None:
        return kind
    fn = {
        "roll": posture.design_roll_observer,
        "lateral": posture.design_lateral_observer,
        "combined": posture.design_combined_observer,
    }[kind]
    return fn(body, poles=poles)


def _inputs(args: argparse.Namespace, cfg: dict[str, dict[str, Any]], base: Path) -> Any:
    from ..errors import ParameterError
    from ..posture import sine_input, step_input, sway_inputs

    inp = dict(cfg.get("input", {}))
    facing = args.facing or cfg.get("subject", {}).get("facing", "port")
    if args.input_file:
        inp = {"kind": "file", "file": args.input_file}
    elif args.step_deg is not None or args.sine_deg is not None:
        inp = {
            "kind": "step" if args.step_deg is not None else "sine",
            "phi_deg": args.step_deg if args.step_deg is not None else args.sine_deg,
        }
    for key, val in (
        ("a_lat", args.a_lat),
        ("omega", args.omega),
        ("duration_s", args.duration),
        ("rate_hz", args.rate),
    ):
        if val is not None:
            inp[key] = val
    kind = inp.get("kind")
    if kind == "file":
        path = Path(inp["file"])
        return sway_inputs(_read_deck(path if path.is_absolute() else base / path), facing=facing)
    common = {
        "duration_s": inp.get("duration_s", 40.0),
        "sample_rate_hz": inp.get("rate_hz", 100.0),
        "phi_rad": math.radians(inp.get("phi_deg", 0.0)),
        "a_lat": inp.get("a_lat", 0.0),
        "reference_rad": math.radians(inp.get("reference_deg", 0.0)),
    }
    if kind == "step":
        return step_input(**common, t_step_s=inp.get("t_step_s", 1.0))
    if kind == "sine":
        if "omega" not in inp:
            raise ParameterError("omega", "a sinusoidal input needs --omega RAD_PER_S (or input.omega)")
        return sine_input(**common, omega=inp["omega"])
    raise ParameterError(
        "input", "give --input FILE, --step-deg, --sine-deg or an [input] section with kind step|sine|file"
    )


def _read_case(path_str: str) -> dict[str, dict[str, Any]]:
    import tomllib

    from ..errors import FormatError, ManifestError, MissingInputError

    path = Path(path_str)
    if not path.is_file():
        raise MissingInputError(path, "model simulate CONFIG")
    try:
        cfg = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise FormatError(path, getattr(err, "lineno", None), f"not valid TOML: {err}", unit="line") from err
    for sec, val in cfg.items():
        if sec not in _SECTIONS or not isinstance(val, dict):
            raise ManifestError(sec, f"one of the sections {sorted(_SECTIONS)}", val, path)
        for key in val:
            if key not in _SECTIONS[sec]:
                raise ManifestError(f"{sec}.{key}", f"one of {sorted(_SECTIONS[sec])}", val[key], path)
    return cfg


def _read_deck(path: Path) -> Any:
    """Deck motion from a Parquet stream or a CSV (``t, roll, acc_y, acc_z`` [, ``pitch, yaw, acc_x``])."""
    import csv

    import numpy as np

    from ..errors import FormatError, MissingInputError
    from ..io.streams import read_stream
    from ..types import Stream

    if not path.is_file():
        raise MissingInputError(path, "--input")
    if path.suffix.lower() == ".parquet":
        return read_stream(path)
    rows = list(csv.reader(path.read_text(encoding="utf-8-sig").splitlines()))
    if not rows:
        raise FormatError(path, 1, "empty file", "a header row t,roll,acc_y,acc_z is expected", unit="line")
    head = [h.strip() for h in rows[0]]
    missing = [c for c in ("t", "roll", "acc_y", "acc_z") if c not in head]
    if missing:
        raise FormatError(
            path, 1, f"missing column(s) {missing}", "the header needs t, roll, acc_y, acc_z", unit="line"
        )
    data: dict[str, list[float]] = {h: [] for h in head}
    for i, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(head):
            raise FormatError(path, i, f"{len(row)} fields, the header has {len(head)}", unit="line")
        try:
            for h, v in zip(head, row, strict=True):
                data[h].append(float(v))
        except ValueError as err:
            raise FormatError(path, i, f"not a number: {err}", unit="line") from err
    cols = {
        c: np.asarray(data[c]) if c in data else np.zeros(len(data["t"]))
        for c in ("roll", "pitch", "yaw", "acc_x", "acc_y", "acc_z")
    }
    units = {c: ("rad" if c in ("roll", "pitch", "yaw") else "m/s^2") for c in cols}
    return Stream.from_arrays(data["t"], cols, units, frame="ship", source=path.name)
