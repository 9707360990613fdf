"""Clock accuracy over several synthetic trials: every clock of the run against the truth it was made from.

Not a speed benchmark: the precision of the sync chain depends on the noise
draw, and one trial (the end-to-end test's) says little about its spread. For
each seed a trial (20 s, ``--duration``) with three 640x360 cameras is written with
trialproc.synth into bench/_work/sync/ (reused when present) and processed;
the errors of out/sync.json are taken at ten instants over the record:

* camera to camera (cam2, cam3 against cam1),
* camera to the person IMU (the Xbus clock the switch hits),
* person IMU to the ship IMU (the trial clock),
* camera to the trial clock;

and the LED switch instants each camera measured (its device clock mapped by
the true clock) against the timeline's: the switch LED and the sync LED, on
and off (the wand and the subject's LED are not switched in view).

Each trial is processed once (a cached result is reused: the outputs do not
depend on the machine); the errors go to ``bench/results/sync_accuracy.json``
through the benchmark harness, with the README rows.

Run: ``python3 dev.py bench sync_accuracy`` (``--seeds 3 5 7 11 13 17 --duration 20``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import _harness as h
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trialproc.cli import main as trialproc_main  # noqa: E402


def _trial(seed: int, work: Path, duration_s: float) -> Path:
    from trialproc.synth.scene import SynthConfig
    from trialproc.synth.trial import generate_trial
    from trialproc.synth.write import write_trial

    out = work / (f"seed{seed}" if duration_s == 20.0 else f"seed{seed}_{duration_s:g}s")
    if not (out / "trial.toml").exists():
        write_trial(generate_trial(SynthConfig(seed=seed, duration_s=duration_s, width=640, height=360,
                                               calibration_views=12)), out)
    return out


def _errors(trial: Path, duration_s: float) -> dict[str, np.ndarray]:
    est = json.loads((trial / "out" / "sync.json").read_text())["clocks"]
    true = json.loads((trial / "truth" / "clocks.json").read_text())["clocks"]
    times = np.linspace(1.0, duration_s - 1.0, 10)

    def err(dev: str) -> np.ndarray:
        d = (times - true[dev]["offset_s"]) / true[dev]["rate"]
        return np.asarray(est[dev]["offset_s"] + est[dev]["rate"] * d - times)

    cams = {c: err(c) for c in ("cam1", "cam2", "cam3")}
    person = err("person")
    return {
        "camera-camera": np.concatenate([cams[c] - cams["cam1"] for c in ("cam2", "cam3")]),
        "camera-person": np.concatenate([v - person for v in cams.values()]),
        "person-ship": person,
        "camera-trial": np.concatenate(list(cams.values())),
    }


def _led_event_errors(trial: Path, duration_s: float) -> np.ndarray:
    from trialproc.io.streams import read_stream
    from trialproc.synth.scene import timeline

    true = json.loads((trial / "truth" / "clocks.json").read_text())["clocks"]
    tl = timeline(duration_s)
    spans = list(tl.switch) + list(tl.sync)
    out = []
    for cam in ("cam1", "cam2", "cam3"):
        s = read_stream(trial / "out" / "streams" / f"led_{cam}_device.parquet")
        c = true[cam]
        for key, k in (("onsets_s", 0), ("offsets_s", 1)):
            got = c["offset_s"] + c["rate"] * np.asarray(s.meta[key], dtype=float)
            for span in spans:
                if got.size:
                    out.append(float(got[np.argmin(np.abs(got - span[k]))] - span[k]))
    return np.asarray(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 5, 7, 11, 13, 17])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per trial")
    args = ap.parse_args()
    work = ROOT / "bench" / "_work" / "sync"
    rows = []
    for seed in args.seeds:
        trial = _trial(seed, work, args.duration)
        if trialproc_main(["--quiet", "process", str(trial)]) != 0:
            print(f"seed {seed}: processing failed", file=sys.stderr)
            return 1
        e = _errors(trial, args.duration)
        e["LED switch instant"] = _led_event_errors(trial, args.duration)
        rows.append(e)
        print(f"seed {seed:3d}: " + "  ".join(f"{k} {1e3 * np.sqrt(np.mean(v**2)):5.2f} ms" for k, v in e.items()))
    rep = h.Report("sync_accuracy" if args.duration == 20.0 else f"sync_accuracy_{args.duration:g}s",
                   f"clock errors against the truth, {len(args.seeds)} synthetic {args.duration:g} s trials")
    rms = {k: 1e3 * float(np.sqrt(np.mean(np.concatenate([r[k] for r in rows]) ** 2))) for k in rows[0]}
    worst = {k: max(1e3 * float(np.sqrt(np.mean(r[k] ** 2))) for r in rows) for k in rows[0]}
    rep.extra.update({"seeds": args.seeds, "rms_ms": rms, "worst_trial_rms_ms": worst})
    rep.row(f"clock accuracy, {len(args.seeds)} synthetic {args.duration:g} s trials (three 640x360 cameras)",
            "RMS " + ", ".join(f"{k} {v:.2f} ms (worst trial {worst[k]:.2f})" for k, v in rms.items()),
            "truth of each trial", "(accuracy)",
            f"python3 dev.py bench sync_accuracy --duration {args.duration:g} --seeds {' '.join(map(str, args.seeds))}")
    rep.finish()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
