"""Campaign throughput: the same synthetic trials serially, in 1 and 2 local processes, on 1 and 2 Dask workers.

The trials are written once with trialproc.synth into bench/_work/campaign/
(reused on later runs with the same settings). Every measured run uses
``force=True``, so every stage of every trial runs again; the serial run in
this process is the reference of the speed ratios. First every mode runs once
untimed (the warm-up: imports done, Dask workers started and trialproc
imported in them, as on a long-lived cluster) and its outputs are compared by
content hash with the serial run's (streams/*.parquet and out/*.json, the run
records generation.json and provenance.json left out, and the summary's
generation number); then
the modes are timed alternated.

Run: ``python3 dev.py bench bench_campaign`` (``--trials 4 --duration 20 --rounds 3``;
``--all-modes`` adds one local process and one Dask worker; ``--cameras`` for
trials with three small 320x240 cameras).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import _harness as h

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trialproc.runner.campaign import find_trials, run_campaign  # noqa: E402

WORK = ROOT / "bench" / "_work" / "campaign"


def make_trial(args: tuple[int, float, bool, str]) -> str:
    """Write one synthetic trial (IMU-only unless ``cameras``)."""
    from trialproc.synth.scene import SynthConfig
    from trialproc.synth.trial import generate_trial
    from trialproc.synth.write import write_trial

    seed, duration, cameras, out = args
    rig = {} if cameras else {"camera_rig": (), "field_orders": ()}
    cfg = SynthConfig(seed=seed, duration_s=duration, width=320, height=240, calibration_views=4, **rig)
    write_trial(generate_trial(cfg), Path(out))
    return out


def prepare(n: int, duration: float, cameras: bool) -> Path:
    """The campaign folder, written once per setting."""
    tag = f"n{n}_d{duration:g}_{'cams' if cameras else 'imu'}"
    root = WORK / tag
    stamp = root / ".complete"
    if stamp.exists():
        return root
    shutil.rmtree(root, ignore_errors=True)
    jobs = [(100 + k, duration, cameras, str(root / f"ship{k % 3}" / f"trial-{k:02d}")) for k in range(n)]
    with ProcessPoolExecutor(2, mp_context=get_context("forkserver")) as ex:
        list(ex.map(make_trial, jobs))
    stamp.write_text(json.dumps({"n": n, "duration_s": duration, "cameras": cameras}))
    return root


#: the records of a run, not its results: which generation it wrote, when, with what (they differ by design)
RUN_RECORDS = ("generation.json", "provenance.json")


def fingerprint(root: Path) -> dict[str, str]:
    """sha256 of every trial's results: out/streams/*.parquet and out/*.json but the run records.

    ``summary.json`` is hashed without ``_run.generation`` (each run is one generation more).
    """
    out = {}
    for trial in find_trials(root):
        for f in sorted((trial / "out").glob("streams/*.parquet")) + sorted((trial / "out").glob("*.json")):
            if f.name in RUN_RECORDS:
                continue
            data = f.read_bytes()
            if f.name == "summary.json":
                doc = json.loads(data)
                doc.get("_run", {}).pop("generation", None)
                data = json.dumps(doc, sort_keys=True).encode()
            out[str(f.relative_to(root))] = hashlib.sha256(data).hexdigest()
    return out


def run(root: Path, kw: dict[str, Any]) -> None:
    """One campaign, every stage forced; a failed trial stops the benchmark."""
    bad = [o.error for o in run_campaign(find_trials(root), force=True, **kw) if not o.ok]
    if bad:
        raise SystemExit(f"campaign failed: {bad}")


def main() -> None:
    ap = h.options(__doc__, warmup=0)
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of each trial (>= 20)")
    ap.add_argument("--cameras", action="store_true", help="three 320x240 cameras per trial")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--all-modes", action="store_true", help="also one local process and one Dask worker")
    a = ap.parse_args()
    root = prepare(a.trials, a.duration, a.cameras)
    modes: dict[str, dict[str, Any]] = {"serial (this process)": {"mode": "serial", "camera_jobs": 1}}
    for w in (1, 2) if a.all_modes else (2,):
        modes[f"local processes x{w}"] = {"mode": "processes", "jobs": w}
    clusters = []
    if not a.no_dask:
        from distributed import LocalCluster

        for w in (1, 2) if a.all_modes else (2,):
            c = LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=":0",
                             silence_logs=40)
            clusters.append(c)
            modes[f"Dask LocalCluster x{w}"] = {"mode": "dask", "scheduler": c.scheduler_address}
    same: dict[str, bool] = {}
    differ: dict[str, list[str]] = {}
    ref: dict[str, str] = {}
    for label, kw in modes.items():  # the warm-up, and the check that every mode writes the same outputs
        run(root, kw)
        ref = ref or fingerprint(root)
        now = fingerprint(root)
        diff = sorted(k for k in set(now) | set(ref) if now.get(k) != ref.get(k))
        same[label] = not diff
        if diff:
            print(f"{label}: outputs differ from the serial run's: {diff[:5]}", file=sys.stderr)
            differ[label] = diff[:20]
    cases = [h.call(label, lambda kw=kw: run(root, kw)) for label, kw in modes.items()]
    kind = "with three 320x240 cameras" if a.cameras else "IMU-only"
    rep = h.Report("bench_campaign", f"campaign of {a.trials} synthetic {a.duration:g} s trials ({kind}), every "
                                     "stage rerun")
    rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup))
    for c in clusters:
        c.close()
    rep.extra["same outputs as the serial run"] = same
    rep.extra["files that differ"] = differ
    serial = "serial (this process)"
    others = [k for k in modes if k != serial]
    rep.row(f"campaign of {a.trials} {kind} {a.duration:g} s trials, every stage",
            "; ".join(f"{k} {h.fmt_s(rep.stats(k), digits=1)} ({h.fmt_ratio(rep.ratio(serial, k), unit='x faster')})"
                      for k in others) + f"; outputs identical in every mode: {all(same.values())}",
            f"serial in-process run {h.fmt_s(rep.stats(serial), digits=1)}", "(see trialproc column)",
            f"python3 dev.py bench bench_campaign --trials {a.trials} --duration {a.duration:g}")
    rep.finish()


if __name__ == "__main__":
    main()
