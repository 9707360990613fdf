"""The LED stage against ffmpeg's decode-only time, process for process, one camera after another and three at once.

Three 1920x1080 50i H.264 cameras of 30 s and of 90 s are rendered with
trialproc.synth.render (an LED moving, switched on/off twice, each camera on
its own clock) and encoded once into bench/_work/ (reused on later runs).
Then, alternated (A B C D, B C D A, ...):

* ffmpeg decode only: ``ffmpeg -threads 1 -i f -f null -``, one process per file;
* trialproc: ``bench/_led_camera.py``, one process per camera running the
  ``video_leds`` stage's task (:func:`trialproc.runner.stages.video_leds.track_camera`:
  decode with one thread, track the LED, write the LED stream);

each the three cameras one after another and the three at once. Process start
is inside both (a command against a command); wall time runs from the first
start to the last end, CPU is the processes' user + system time, and the peak
RSS is the largest camera process' own (``wait4``): it must not grow with the
video's length. The three camera processes started and ended after their
imports, one after another, are timed too (the start cost inside every
trialproc run); ``--decode-only`` adds the same process iterating the fields
only (the decoding floor of trialproc's reader). After the timing, the tracks
of the last run are synced (``sync_cameras``) and the offsets compared with the
truth, and deinterlacing quality and speed are measured against ffmpeg's yadif
and bwdif on the same raw input.

Run: ``python3 dev.py bench bench_video`` (``--durations 30 90 --rounds 3``).
"""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import _harness as h
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trialproc.io.video import ffmpeg_exe, write_video_h264  # noqa: E402
from trialproc.synth.render import Background, Blob, FieldRenderer, FieldScene, lit_fraction, render_video  # noqa: E402

WORK = ROOT / "bench" / "_work"
H, W = 1080, 1920
CAMS = {"cam1": (0.0, 1.0, "tff"), "cam2": (0.2371, 1 + 40e-6, "tff"), "cam3": (-0.1313, 1 - 25e-6, "bff")}
WORKER = Path(__file__).resolve().parent / "_led_camera.py"


def led_on(duration: float) -> list[tuple[float, float]]:
    """LED switched on at 3 s (switch event), off near the end, blinked once more."""
    return [(3.0137, duration - 9.6071), (duration - 5.5033, duration - 2.2719)]


def scenes(cam: str, duration: float) -> list[FieldScene]:
    offset, rate, _ = CAMS[cam]
    on = led_on(duration)
    k = list(CAMS).index(cam)
    out = []
    for i in range(int(round(duration * 50))):
        t_dev = 0.02 * i
        t = offset + rate * t_dev
        f = lit_fraction(t, on)
        x = 960 + 600 * np.sin(2 * np.pi * 0.05 * t + k) + 80 * np.sin(2 * np.pi * 0.7 * t)
        y = 540 + 300 * np.cos(2 * np.pi * 0.04 * t + k)
        vx = 2 * np.pi * (600 * 0.05 * np.cos(2 * np.pi * 0.05 * t + k) + 80 * 0.7 * np.cos(2 * np.pi * 0.7 * t))
        vy = -300 * 2 * np.pi * 0.04 * np.sin(2 * np.pi * 0.04 * t + k)
        out.append(FieldScene(t_dev, (Blob(x, y, 5.0, 190, exposure=f, vx=vx, vy=vy),) if f > 0 else ()))
    return out


def make_video(args: tuple[str, float]) -> str:
    cam, duration = args
    path = WORK / f"{cam}_{int(duration)}s.mts"
    if path.exists():
        return str(path)
    bg = Background(level=45, gradient=(0.02, 0.015), lights=(Blob(300, 200, 40, 150),), seed=3)
    r = FieldRenderer(H, W, bg, noise_sigma=1.5, seed=list(CAMS).index(cam), noise_pool=4)
    order = CAMS[cam][2]
    write_video_h264(path, render_video(r, scenes(cam, duration), field_order=order), field_order=order, crf=18)
    return str(path)


def ffmpeg_cmd(path: str) -> list[str]:
    return [str(ffmpeg_exe()), "-hide_banner", "-loglevel", "error", "-threads", "1", "-i", path, "-f", "null", "-"]


def out_dir(duration: float, layout: str) -> Path:
    return WORK / "video_out" / f"{duration:g}s" / layout.replace(" ", "_")


def led_cmd(cam: str, path: str, out: Path, *extra: str) -> list[str]:
    return [sys.executable, str(WORKER), cam, path, str(out), *extra]


def videos(durations: list[float]) -> dict[float, dict[str, str]]:
    """The cameras of every duration, rendered once (two at a time)."""
    WORK.mkdir(parents=True, exist_ok=True)
    jobs = [(c, d) for d in durations for c in CAMS]
    with ProcessPoolExecutor(max_workers=2, mp_context=get_context("spawn")) as ex:
        paths = list(ex.map(make_video, jobs))
    out: dict[float, dict[str, str]] = {d: {} for d in durations}
    for (c, d), p in zip(jobs, paths, strict=True):
        out[d][c] = p
    return out


def bench_led(rep: h.Report, duration: float, paths: dict[str, str], a: Any) -> None:
    """ffmpeg against the LED stage's task, both layouts, alternated."""
    for p in paths.values():
        Path(p).read_bytes()  # in the page cache for every case alike
    cases = []
    for layout, concurrent in (("one after another", False), ("three at once", True)):
        out = out_dir(duration, layout)
        cases += [h.commands(f"ffmpeg -threads 1 -f null, {layout}", [ffmpeg_cmd(p) for p in paths.values()],
                             concurrent=concurrent),
                  h.commands(f"trialproc LED stage, {layout}", [led_cmd(c, p, out) for c, p in paths.items()],
                             concurrent=concurrent)]
        if a.decode_only:
            cases.append(h.commands(f"trialproc decode only, {layout}",
                                    [led_cmd(c, p, out, "--decode-only") for c, p in paths.items()],
                                    concurrent=concurrent))
    cases.append(h.commands("trialproc process start and imports, one after another",
                            [led_cmd(c, p, out_dir(duration, "start"), "--start-only") for c, p in paths.items()]))
    group = f"3 x {duration:g} s 1080i H.264"
    rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup), group=group)
    start = rep.stats(f"{group}: trialproc process start and imports, one after another")
    for layout in ("one after another", "three at once"):
        ours, ff = f"{group}: trialproc LED stage, {layout}", f"{group}: ffmpeg -threads 1 -f null, {layout}"
        st, sf = rep.stats(ours), rep.stats(ff)
        rss = rep.stats(ours, "peak_rss_mb")
        rep.row(f"LED stage, 3 cameras 1080i H.264 {duration:g} s, {layout}",
                f"{h.fmt_s(st)}; peak RSS {rss.max:.0f} MB per camera process; the three process starts and "
                f"imports alone {start.median:.1f} s one after another",
                f"ffmpeg `-threads 1 -f null` {h.fmt_s(sf)} (process start on both sides)",
                h.fmt_ratios(rep, ours, ff), "python3 dev.py bench bench_video")


def sync_check(rep: h.Report, duration: float) -> None:
    """The last run's tracks synced, offsets against the truth (mid-video)."""
    from trialproc.io.streams import read_stream
    from trialproc.sync.trial import sync_cameras
    from trialproc.video.led import LedTrack

    out = out_dir(duration, "three at once")
    tracks = {c: LedTrack.from_stream(read_stream(out / "streams" / f"led_{c}_device.parquet")) for c in CAMS}
    maps = sync_cameras(tracks, reference_camera="cam1")
    t0_ref = float(tracks["cam1"].t_device[0])
    errs = {}
    for cam in ("cam2", "cam3"):
        off, rate, _ = CAMS[cam]
        t0_cam = float(tracks[cam].t_device[0])  # MPEG-TS clocks start at 1.48 s
        t = t0_cam + duration / 2
        truth = t0_ref + off + rate * (t - t0_cam)  # cam1's clock is the trial clock here
        errs[cam] = {"offset_error_ms": 1e3 * (float(maps[cam].to_trial(t)) - truth),
                     "rate_error_ppm": 1e6 * (maps[cam].rate - rate), "events": len(maps[cam].events)}
    rep.extra[f"sync {duration:g} s"] = errs
    rep.row(f"clock sync on the {duration:g} s videos",
            ", ".join(f"{c} {e['offset_error_ms']:+.2f} ms, {e['rate_error_ppm']:+.1f} ppm" for c, e in errs.items()),
            "truth of the synthetic videos", "(accuracy)", "python3 dev.py bench bench_video")


def bench_deinterlace(rep: h.Report, a: Any) -> None:
    """PSNR against the progressive truth and speed: trialproc's three methods, ffmpeg's yadif and bwdif."""
    from trialproc.video.deinterlace import deinterlace_ela, deinterlace_linear, deinterlace_motion, psnr

    ht, wd, n = 360, 640, 40
    r = FieldRenderer(ht, wd, Background(level=60, texture=25, texture_scale_px=1.5, seed=7), noise_sigma=0.0)

    def scene(t: float) -> tuple[Blob, ...]:
        return (Blob(80 + 600 * t, 180 + 40 * np.sin(6 * t), 60, 150, vx=600), Blob(400, 60 + 300 * t, 16, 120, vy=300))

    ts = 0.02 * np.arange(2 * n)
    fields = [r.render_field(scene(t), k % 2) for k, t in enumerate(ts)]
    truth = [r.render_progressive(scene(t)) for t in ts]
    inner = range(2, 2 * n - 2)
    methods = {
        "linear": lambda: [deinterlace_linear(fields[k], k % 2) for k in inner],
        "ELA": lambda: [deinterlace_ela(fields[k], k % 2) for k in inner],
        "motion-adaptive": lambda: [deinterlace_motion(fields[k - 1], fields[k], fields[k + 1], k % 2) for k in inner],
    }
    quality = {f"trialproc {m}": float(np.mean([psnr(np.clip(np.rint(img), 0, 255), truth[k])
                                                for k, img in zip(inner, fn(), strict=True)]))
               for m, fn in methods.items()}
    woven = np.empty((n, ht, wd), np.uint8)
    woven[:, 0::2], woven[:, 1::2] = fields[0::2], fields[1::2]
    raw = WORK / "deinterlace_640x360_gray.raw"
    raw.write_bytes(woven.tobytes())
    cases = [h.call(f"trialproc {m}", fn) for m, fn in methods.items()]
    for filt in ("yadif", "bwdif"):
        cmd = [str(ffmpeg_exe()), "-hide_banner", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "gray",
               "-s", f"{wd}x{ht}", "-r", "25", "-i", str(raw), "-vf", f"{filt}=mode=send_field:parity=tff:deint=all"]
        got = subprocess.run([*cmd, "-f", "rawvideo", "-pix_fmt", "gray", "-"], capture_output=True, check=True).stdout
        imgs = np.frombuffer(got, np.uint8).reshape(-1, ht, wd)
        quality[f"ffmpeg {filt}"] = float(np.mean([psnr(imgs[k], truth[k]) for k in inner if k < imgs.shape[0]]))
        cases.append(h.command(f"ffmpeg {filt}", [*cmd, "-f", "null", "-"]))
    rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=1), group="deinterlace 640x360")
    rep.extra["deinterlace PSNR dB"] = quality

    def fps(name: str) -> str:
        return f"{len(inner) / rep.stats(f'deinterlace 640x360: {name}').median:.0f} fields/s"

    rep.row("deinterlacing PSNR, 640x360 moving textured content",
            ", ".join(f"{m} {quality['trialproc ' + m]:.1f} dB ({fps('trialproc ' + m)})" for m in methods),
            ", ".join(f"ffmpeg {f} {quality['ffmpeg ' + f]:.1f} dB ({fps('ffmpeg ' + f)}, process start included)"
                      for f in ("yadif", "bwdif")),
            "(quality)", "python3 dev.py bench bench_video")


def main() -> None:
    ap = h.options(__doc__, warmup=0)
    ap.add_argument("--durations", type=float, nargs="+", default=[30.0, 90.0], help="seconds of video per camera")
    ap.add_argument("--decode-only", action="store_true", help="also time trialproc's decoding alone")
    ap.add_argument("--no-deinterlace", action="store_true")
    ap.add_argument("--prepare", action="store_true", help="only render and encode the videos (cached), no timing")
    a = ap.parse_args()
    if ffmpeg_exe() is None:
        sys.exit("needs the ffmpeg binary of imageio-ffmpeg")
    paths = videos(a.durations)
    if a.prepare:
        return
    rep = h.Report("bench_video", "LED stage against ffmpeg decode-only, process for process (one decoder thread each)")
    for d in a.durations:
        bench_led(rep, d, paths[d], a)
        sync_check(rep, d)
    if not a.no_deinterlace:
        bench_deinterlace(rep, a)
    rep.finish()


if __name__ == "__main__":
    main()
