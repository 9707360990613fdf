"""Whole-chain honesty: every estimate of ``trialproc process``, against the truth, in units of its sigma.

Not a speed benchmark. N synthetic trials (default 12) are drawn at run time
(their seeds and settings printed, so a case can be replayed with
``--seeds``): duration 20 or 60 s, Motion-JPEG or interlaced H.264, a calm or
a rough sea (Hs 0.4-2.5 m, Tp 4-8 s, any heading), either facing, random field
orders, clock rates anywhere within the +-100 ppm the pipeline assumes, three
640x360 cameras. Each is written with :mod:`trialproc.synth`
into ``bench/_work/honesty/`` (reused when present) and processed by the
command a user runs (``python -m trialproc process TRIAL``, a process of its
own); the judge (:func:`trialproc.validation.chain_honesty.judge`) then reads
only files: the trial's ``out/`` and its ``truth/``.

Per quantity (clocks, camera poses, intrinsics, 3-D LED positions, the lean
angles, the identified controller, the CoM height) it prints the error RMS,
the z RMS (z = error / stated sigma; about 1 when the sigmas are honest), the
largest ``|z|``, the share beyond 3 (about 0.3 % for honest Gaussian sigmas),
how many estimates came without a value and how many with a sigma of 0. The
table goes to ``bench/results/honesty.json`` through the harness.

Run: ``python3 dev.py bench honesty [-n 12] [--seeds S ...]`` (about 2 minutes
per 20 s trial and 5 per 60 s trial on 2 cores).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import _harness as h
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

WORK = ROOT / "bench" / "_work" / "honesty"


def settings(seed: int) -> dict[str, Any]:
    """The trial drawn for a seed (the same seed, the same trial)."""
    rng = np.random.default_rng([seed, 2024])
    rough = bool(rng.random() < 0.5)
    return {
        "seed": seed,
        "duration_s": float(rng.choice([20.0, 20.0, 60.0])),
        "video_codec": str(rng.choice(["mjpeg", "h264"])),
        "hs_m": round(float(rng.uniform(1.5, 2.5) if rough else rng.uniform(0.4, 1.0)), 2),
        "tp_s": round(float(rng.uniform(4.0, 8.0)), 2),
        "wave_heading_deg": round(float(rng.uniform(0.0, 360.0)), 1),
        "facing": str(rng.choice(["port", "starboard"])),
        "field_orders": tuple(str(o) for o in rng.choice(["tff", "bff"], size=3)),
        # the Xbus' and the cameras' rate errors over the whole tolerance the pipeline assumes
        # (trialproc.sync.clock.CLOCK_TOLERANCE, 100 ppm)
        "clock_drifts_ppm": tuple(round(float(d), 1) for d in rng.uniform(-100.0, 100.0, size=4)),
    }


def _trial(kw: dict[str, Any]) -> Path:
    from trialproc.synth.scene import SynthConfig
    from trialproc.synth.trial import generate_trial
    from trialproc.synth.write import write_trial

    out = WORK / f"seed{kw['seed']}"
    if not (out / "trial.toml").exists():
        write_trial(generate_trial(SynthConfig(width=640, height=360, calibration_views=12, **kw)), out)
    return out


def main() -> int:
    from trialproc.validation.chain_honesty import judge
    from trialproc.validation.posture_honesty import z_table, z_table_lines

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=12, help="number of trials (default 12)")
    ap.add_argument("--seeds", type=int, nargs="+", help="replay these seeds instead of drawing new ones")
    args = ap.parse_args()
    seeds = args.seeds or [int(s) for s in np.random.SeedSequence().generate_state(args.n) % 1_000_000]
    print("seeds:", " ".join(map(str, seeds)), flush=True)
    rows: list[tuple[str, float | None, float | None]] = []
    failed: list[str] = []
    for seed in seeds:
        kw = settings(seed)
        t0 = time.perf_counter()
        trial = _trial(kw)
        run = subprocess.run([sys.executable, "-m", "trialproc", "--quiet", "process", str(trial)],
                             capture_output=True, text=True)
        tag = " ".join(f"{k}={v}" for k, v in kw.items())
        if run.returncode != 0:
            said = run.stderr.strip().replace(str(WORK) + "/", "").splitlines()[-1:]  # trial folders by name only
            failed.append(f"seed {seed}: exit {run.returncode}: {said}")
            print(f"  FAILED {tag}: {failed[-1]}", flush=True)
            continue
        r = judge(trial)
        rows += r
        worst = max((abs(e / s) for _, e, s in r if e is not None and s), default=float("nan"))
        print(f"  {tag}  max|z| {worst:.1f}  ({time.perf_counter() - t0:.0f} s)", flush=True)
    table = z_table(rows)
    print()
    print("\n".join(z_table_lines(table, name_width=30)))
    for f in failed:
        print("failed:", f)
    rep = h.Report("honesty", f"whole-chain errors against the truth in units of the stated sigma, "
                              f"{len(seeds)} synthetic trials")
    rep.extra.update({"seeds": seeds, "failed": failed, "table": table})
    judged = [k for k, t in table.items() if np.isfinite(t["z_rms"])]
    rep.row(f"honesty of the stated sigmas, {len(seeds) - len(failed)} of {len(seeds)} synthetic trials",
            "z RMS " + ", ".join(f"{k} {table[k]['z_rms']:.2f}" for k in judged),
            "1 when every sigma is honest", "(accuracy)",
            f"python3 dev.py bench honesty --seeds {' '.join(map(str, seeds))}")
    rep.finish()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
