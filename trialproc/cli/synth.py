"""``trialproc synth OUT_DIR``: write a synthetic sea trial with its ground truth."""

from __future__ import annotations

import argparse
import sys

NAME = "synth"
HELP = "write a synthetic trial folder (real file formats) with its ground truth in truth/"


def register(p: argparse.ArgumentParser) -> None:
    from ..synth.scene import SynthConfig

    d = SynthConfig()  # one set of defaults: the config's own
    p.add_argument("out_dir", metavar="OUT_DIR", help="folder to write (must be empty or absent)")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of every random draw (default %(default)s)")
    p.add_argument("--duration", type=float, default=d.duration_s, help="trial length, s, >= 16 (default %(default)s)")
    p.add_argument("--width", type=int, default=d.width, help="video frame width, px (default %(default)s)")
    p.add_argument("--height", type=int, default=d.height, help="video frame height, px, even (default %(default)s)")
    p.add_argument("--hs", type=float, default=d.hs_m, help="significant wave height, m (default %(default)s)")
    p.add_argument("--tp", type=float, default=d.tp_s, help="peak period, s (default %(default)s)")
    p.add_argument("--spectrum", default=d.spectrum, choices=["jonswap", "bretschneider", "pierson-moskowitz"],
                   help="wave spectrum (default %(default)s)")
    p.add_argument("--wave-heading-deg", type=float, default=d.wave_heading_deg,
                   help="wave heading relative to the ship, deg: 0 following, 90 beam from starboard, 180 head seas "
                        "(default %(default)s)")
    p.add_argument("--heading-deg", dest="wave_heading_deg", type=float, help=argparse.SUPPRESS)  # older name
    p.add_argument("--speed", type=float, default=d.speed_mps,
                   help="ship speed, m/s, a speed of the RAO table (default %(default)s)")
    p.add_argument("--facing", default=d.facing, choices=["port", "starboard", "forward", "aft"],
                   help="where the subject faces on deck (default %(default)s)")
    p.add_argument("--ship-format", default=d.ship_format, choices=["ascii", "mtb", "mcap"],
                   help="file format of the ship's MTi-G log (default %(default)s)")
    p.add_argument("--person-format", default=d.person_format, choices=["ascii", "mtb", "mcap"],
                   help="file format of the person's Xbus log (default %(default)s)")
    p.add_argument("--codec", default=d.video_codec, choices=["mjpeg", "h264"],
                   help="video codec of the cameras (default %(default)s)")
    p.add_argument("--field-orders", default=",".join(d.field_orders),
                   help="field order of each camera, comma-separated tff|bff (default %(default)s)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..errors import InputError
    from ..progress import ProgressBar
    from ..synth.scene import SynthConfig
    from ..synth.trial import generate_trial
    from ..synth.write import write_trial

    out = Path(args.out_dir)
    if out.exists() and any(out.iterdir()):
        raise InputError(f"{out}: not empty; synth writes a new trial folder (choose another OUT_DIR)")
    cfg = SynthConfig(seed=args.seed, duration_s=args.duration, width=args.width, height=args.height, hs_m=args.hs,
                      tp_s=args.tp, spectrum=args.spectrum, wave_heading_deg=args.wave_heading_deg,
                      speed_mps=args.speed, facing=args.facing, ship_format=args.ship_format,
                      person_format=args.person_format, video_codec=args.codec,
                      field_orders=tuple(args.field_orders.split(",")))
    bar = ProgressBar(enabled=not args.quiet and sys.stderr.isatty())
    manifest = write_trial(generate_trial(cfg), out, progress=bar)
    if not args.quiet:
        print(f"synthetic trial: {manifest}")
    return 0
