"""End to end on one full-size trial against ffmpeg decoding every media file the trial reads.

A synthetic trial with three 1920x1080 50i H.264 cameras (``--duration`` s, 30
or 90; x264 at rate factor :data:`H264_CRF`) is written once with
trialproc.synth into bench/_work/e2e_<duration>s_crf<crf>/ (reused on later
runs). Then, alternated:

* ffmpeg decode only, ``ffmpeg -threads 1 -i f -f null -``, of every media file
  the trial reads (the three camera videos, the chessboard clips of the
  calibration, the static-capture clips), one process per file, one after
  another; each file's time is kept, so the camera files alone are the
  reference of the LED stage;
* ``trialproc process TRIAL --force --jobs 1`` (every stage, the cameras one
  after another in the one process), as a command: process start on both
  sides; the time of each stage read from its report.

``--jobs 3`` adds ``trialproc process --jobs 3`` (the cameras in three
processes at once) against ffmpeg decoding the three camera files at once and
then the other media one after another. The LED stage's time inside each run
against ffmpeg's time for the camera files alone is the LED stage in that
layout, so one 90 s trial measures the LED stage one camera after another and
three at once, and the whole run against every media file decoded once
(``bench all`` does this; ``bench_video`` measures the 30 s cameras).

Run: ``python3 dev.py bench bench_end_to_end`` (``--duration 90 --jobs 3 --rounds 2``).
"""

from __future__ import annotations

import json
import re
import shutil
import sys
import time
from collections.abc import Mapping
from pathlib import Path

import _harness as h

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

WORK = ROOT / "bench" / "_work"
MEDIA = {".avi", ".mts", ".m2ts", ".mp4", ".mov", ".mkv"}
#: x264's rate factor of the trial's videos: about 13 Mbit/s for the synthetic cameras, a consumer camcorder's
#: AVCHD 1080i rate (12-17 Mbit/s); trialproc.synth's default 14 gives 25 Mbit/s
H264_CRF = 15
#: the stages a long trial should hardly notice beside the LED stage (issue goal: under 15 % of it together)
FIXED = ("static_com", "interior", "report")


def prepare(duration: float) -> Path:
    """Write the full-size trial once (minutes: rendering and encoding 3 x 1080i)."""
    from trialproc.synth.scene import SynthConfig
    from trialproc.synth.trial import generate_trial
    from trialproc.synth.write import write_trial

    out = WORK / f"e2e_{duration:g}s_crf{H264_CRF}"
    stamp = out / ".complete"
    if stamp.exists():
        return out
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    cfg = SynthConfig(seed=1, duration_s=duration, width=1920, height=1080, video_codec="h264", h264_crf=H264_CRF)
    write_trial(generate_trial(cfg), out)
    stamp.write_text(json.dumps({"duration_s": duration, "seconds_to_write": time.perf_counter() - t0}))
    return out


def media_files(trial: Path) -> tuple[list[Path], list[Path]]:
    """The camera videos (from the manifest) and every other media file in the trial folder."""
    from trialproc.manifest import load_manifest

    cams = [Path(c.file).resolve() for c in load_manifest(trial).cameras]
    others = sorted(p.resolve() for p in trial.rglob("*") if p.suffix.lower() in MEDIA
                    and not {"out", "truth"} & set(p.relative_to(trial).parts) and p.resolve() not in cams)
    return cams, others


def stage_times(stdout: str) -> Mapping[str, float]:
    """``{stage: seconds}`` from the run report ``trialproc process`` prints."""
    return {m[1]: float(m[2]) for m in re.finditer(r"^\s+(\w+)\s+ran\s+([\d.]+) s", stdout, re.M)}


def main() -> None:
    from trialproc.io.video import ffmpeg_exe

    ap = h.options(__doc__, warmup=0)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=1, help="also run trialproc with the cameras in N processes (> 1)")
    ap.add_argument("--prepare", action="store_true", help="only write the trial (cached), no timing")
    a = ap.parse_args()
    trial = prepare(a.duration)
    if a.prepare:
        return
    cams, others = media_files(trial)
    for p in (*cams, *others):
        p.read_bytes()  # in the page cache for every case alike
    ff = [str(ffmpeg_exe()), "-hide_banner", "-loglevel", "error", "-threads", "1", "-i"]
    tp = [sys.executable, "-m", "trialproc", "process", str(trial), "--force"]
    cases = [h.commands("ffmpeg decode-only of every media file, one after another",
                        [[*ff, str(p), "-f", "null", "-"] for p in (*cams, *others)],
                        labels=["cameras"] * len(cams) + ["other media"] * len(others)),
             h.command("trialproc process --jobs 1", [*tp, "--jobs", "1"], parse=stage_times)]
    if a.jobs > 1:
        cases += [h.stages(PARALLEL_PEER,
                           [h.commands("cameras", [[*ff, str(p), "-f", "null", "-"] for p in cams], concurrent=True),
                            h.commands("other media", [[*ff, str(p), "-f", "null", "-"] for p in others])]),
                  h.command(f"trialproc process --jobs {a.jobs}", [*tp, "--jobs", str(a.jobs)], parse=stage_times)]
    rep = h.Report(f"bench_end_to_end_{a.duration:g}s",
                   f"one {a.duration:g} s trial, three 1920x1080 50i H.264 cameras, {len(others)} more media files")
    rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup))
    rep.extra["media"] = {"cameras": [p.name for p in cams], "other": [str(p.relative_to(trial.resolve()))
                                                                       for p in others]}
    _rows(rep, a.duration, SERIAL_PEER, "trialproc process --jobs 1", "cameras one after another")
    if a.jobs > 1:
        _rows(rep, a.duration, PARALLEL_PEER, f"trialproc process --jobs {a.jobs}", "cameras three at once")
    rep.finish()


SERIAL_PEER = "ffmpeg decode-only of every media file, one after another"
PARALLEL_PEER = "ffmpeg decode-only of every media file, the cameras at once"


def _rows(rep: h.Report, duration: float, ref: str, ours: str, layout: str) -> None:
    st, sf = rep.stats(ours), rep.stats(ref)
    stages = rep.cases[ours].get("extra", {})
    ff_cams = rep.cases[ref]["extra"]["cameras wall_s"]
    fixed = sum(stages[s]["median"] for s in FIXED if s in stages)
    led = stages.get("video_leds", {"min": float("nan"), "median": float("nan")})
    top = sorted(((v["median"], k) for k, v in stages.items()), reverse=True)[:5]
    rep.extra.setdefault("fixed_cost_share_of_led_stage", {})[layout] = fixed / led["median"]
    jobs = ours.rsplit(" ", 1)[-1]
    cmd = f"python3 dev.py bench bench_end_to_end --duration {duration:g}" + (f" --jobs {jobs}" if jobs != "1" else "")
    rep.row(f"end to end, one {duration:g} s trial (three 1920x1080 50i H.264 cameras), every stage, {layout}",
            f"`{ours.removeprefix('trialproc ')}` {h.fmt_s(st, digits=1)}; stage medians "
            + ", ".join(f"`{k}` {v:.1f} s" for v, k in top),
            f"{ref.removeprefix('ffmpeg ')} ({len(rep.extra['media']['cameras']) + len(rep.extra['media']['other'])} "
            f"files) {h.fmt_s(sf, digits=1)}",
            h.fmt_ratios(rep, ours, ref), cmd)
    rep.row(f"LED stage inside that run ({duration:g} s), {layout}; fixed costs",
            f"`video_leds` {led['min']:.1f} / {led['median']:.1f} s; `static_com` + `interior` + `report` "
            f"{fixed:.1f} s = {100 * fixed / led['median']:.0f} % of it",
            f"ffmpeg decode-only of the three camera files {ff_cams['min']:.1f} / {ff_cams['median']:.1f} s",
            f"{led['min'] / ff_cams['min']:.2f} / {led['median'] / ff_cams['median']:.2f} x wall", cmd)


if __name__ == "__main__":
    main()
