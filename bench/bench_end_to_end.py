"""End to end on one full-size trial against the decode-only time of its videos.

A synthetic trial of 90 s with three 1920x1080 50i H.264 cameras is written
once with trialproc.synth into bench/_work/e2e_<duration>s/ (reused on later
runs). Then, in the same run:

* reference: ffmpeg (imageio_ffmpeg.get_ffmpeg_exe()) decoding the three
  camera files to nothing, ``ffmpeg -threads 1 -i f -f null -``, one after the
  other and the three at once;
* trialproc process, every stage forced, with the per-camera pieces of the
  video stage one after the other in this process (``serial_map``) and in
  three processes (``ProcessMap(3)``), with the time of each stage.

Run: ``.venv/bin/python bench/bench_end_to_end.py`` (``--duration 30`` for a shorter trial).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trialproc.manifest import load_manifest  # noqa: E402
from trialproc.runner.campaign import ProcessMap  # noqa: E402
from trialproc.runner.core import run_pipeline, serial_map  # noqa: E402
from trialproc.runner.pipeline import load_pipeline  # noqa: E402

WORK = ROOT / "bench" / "_work"


def prepare(duration: float) -> Path:
    """Write the full-size trial once (several minutes: rendering and encoding 3 x 1080i)."""
    from trialproc.synth.scene import SynthConfig
    from trialproc.synth.trial import generate_trial
    from trialproc.synth.write import write_trial

    out = WORK / f"e2e_{duration:g}s"
    stamp = out / ".complete"
    if stamp.exists():
        return out
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    cfg = SynthConfig(seed=1, duration_s=duration, width=1920, height=1080, video_codec="h264")
    write_trial(generate_trial(cfg), out)
    stamp.write_text(json.dumps({"duration_s": duration, "seconds_to_write": time.perf_counter() - t0}))
    return out


def ffmpeg_decode(files: list[Path], *, parallel: bool) -> float:
    """Wall time of ffmpeg decoding ``files`` to nothing (one thread each)."""
    import imageio_ffmpeg

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    cmds = [[exe, "-v", "error", "-threads", "1", "-i", str(f), "-f", "null", "-"] for f in files]
    t0 = time.perf_counter()
    if parallel:
        procs = [subprocess.Popen(c) for c in cmds]
        codes = [p.wait() for p in procs]
    else:
        codes = [subprocess.run(c, check=False).returncode for c in cmds]
    if any(codes):
        raise SystemExit(f"ffmpeg failed: {codes}")
    return time.perf_counter() - t0


def process(trial: Path, map_fn: object) -> tuple[float, dict[str, float], str]:
    """Every stage forced; wall time, time per stage (from the runner's announcements), the error if one failed."""
    from trialproc.errors import TrialprocError

    m = load_manifest(trial)
    pipe = load_pipeline(m.trial.pipeline)
    marks: list[tuple[str, float]] = []
    t0 = time.perf_counter()
    error = ""
    try:
        run_pipeline(m, pipe, force=True, map_fn=map_fn,  # type: ignore[arg-type]
                     announce=lambda s: marks.append((s.split()[1], time.perf_counter())))
    except TrialprocError as err:
        error = str(err).split(";")[0]
    end = time.perf_counter()
    stages = {name: (marks[k + 1][1] if k + 1 < len(marks) else end) - t for k, (name, t) in enumerate(marks)}
    return end - t0, stages, error


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=90.0)
    a = ap.parse_args()
    trial = prepare(a.duration)
    m = load_manifest(trial)
    videos = [c.file for c in m.cameras]
    load0 = os.getloadavg()[0]
    dec_seq = ffmpeg_decode(videos, parallel=False)
    dec_par = ffmpeg_decode(videos, parallel=True)
    runs = {}
    for label, fn in (("cameras one after the other", serial_map), ("cameras in 3 processes", ProcessMap(3))):
        runs[label] = process(trial, fn)
    load1 = os.getloadavg()[0]
    n_fields = 2 * int(round(a.duration * 25))
    print(f"\none trial: {a.duration:g} s, three 1920x1080 50i H.264 cameras ({n_fields} fields each); "
          f"{os.cpu_count()} cores; load average {load0:.1f} at start, {load1:.1f} at end")
    print(f"{'what':<48}{'wall s':>9}{'vs decode-only':>16}")
    print(f"{'ffmpeg decode only, files one after the other':<48}{dec_seq:>9.1f}{1.0:>15.2f}x")
    print(f"{'ffmpeg decode only, three files at once':<48}{dec_par:>9.1f}{dec_par / dec_seq:>15.2f}x")
    for label, (wall, _stages, _err) in runs.items():
        print(f"{'trialproc process, ' + label:<48}{wall:>9.1f}{wall / dec_seq:>15.2f}x")
    (w_s, st_s, err_s), (w_p, st_p, err_p) = runs.values()
    print("\nstage times [s] (cameras one after the other / in 3 processes):")
    for name in st_s:
        print(f"  {name:<14}{st_s[name]:>8.1f}{st_p.get(name, float('nan')):>8.1f}")
    for e in dict.fromkeys(x for x in (err_s, err_p) if x):
        print(f"  stopped: {e} (the times above end there)")
    vs = st_s.get("video_leds", float("nan")) / st_p.get("video_leds", float("nan"))
    print(f"\ngain of parallel cameras: whole run {w_s / w_p:.2f}x, video stage {vs:.2f}x; video stage against "
          f"ffmpeg decode-only (files one after the other): {st_p.get('video_leds', float('nan')) / dec_seq:.2f}x")


if __name__ == "__main__":
    main()
