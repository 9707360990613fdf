"""Video benchmark: LED measurement on fields + sync against ffmpeg's decode-only time.

Three 1920x1080 50i H.264 cameras of 90 s are rendered with
trialproc.synth.render (an LED moving, switched on/off twice, each camera on
its own clock) and encoded once into bench/_work/ (reused on later runs).
Then, in the same run:

* ffmpeg decode only: ``ffmpeg -threads N -i f -f null -`` per file, one after
  the other and the three at once (the reference);
* trialproc decode only: iter_fields(threads=N) over every field, nothing else;
* trialproc end to end: iter_fields -> track_leds (ROI around the predicted
  position while tracking) in one process per camera, then sync_cameras;
  wall time, fields/s, peak RSS per camera process (30 s and 90 s: memory
  must not grow with the video's length), offset errors against the truth;
* deinterlacing quality (PSNR against the progressive truth, 640x360 moving
  textured content) and speed: trialproc linear / ELA / motion-adaptive
  against ffmpeg's yadif and bwdif on the same raw input.

Both sides get the same decoder thread count N (``--threads``, default 1: one
process per camera is the pipeline's parallelism). Every row gives the wall
time and the CPU time (user + system of every process and thread involved,
process start included); on a machine shared with other jobs the wall time
follows the load, while the CPU time is the work done, so both ratios are
printed.

Run: ``.venv/bin/python bench/bench_video.py`` (``--quick`` for 20-s videos).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from itertools import islice
from multiprocessing import get_context
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trialproc.io.video import ffmpeg_exe, iter_fields, write_video_h264  # noqa: E402
from trialproc.synth.render import Background, Blob, FieldRenderer, FieldScene, lit_fraction, render_video  # noqa: E402

WORK = ROOT / "bench" / "_work"
H, W = 1080, 1920
CAMS = {"cam1": (0.0, 1.0, "tff"), "cam2": (0.2371, 1 + 40e-6, "tff"), "cam3": (-0.1313, 1 - 25e-6, "bff")}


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


THREADS = 1  # decoder threads, the same for ffmpeg and trialproc (set by --threads)


def cpu_s(who: int = resource.RUSAGE_SELF) -> float:
    """User + system CPU seconds of this process (all threads) or of its waited-for children."""
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def decode_only(path: str, n_fields: int | None = None) -> tuple[float, float, int]:
    c0, t0 = cpu_s(), time.perf_counter()
    n = sum(1 for _ in islice(iter_fields(path, field_order="auto", threads=THREADS), n_fields))
    return time.perf_counter() - t0, cpu_s() - c0, n


def measure(args: tuple[str, str, int | None, int]) -> dict[str, object]:
    from trialproc.video.led import track_leds

    cam, path, n_fields, threads = args
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    c0, t0 = cpu_s(), time.perf_counter()
    fields = islice(iter_fields(path, field_order="auto", threads=threads), n_fields)
    track, dmg = track_leds(fields, coarse_step=(2, 4), search_radius_px=40, source=cam)
    wall, cpu = time.perf_counter() - t0, cpu_s() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"cam": cam, "wall": wall, "cpu": cpu, "n": len(track), "rss_mb": rss / 1024, "rss0_mb": rss0 / 1024,
            "track": track, "no_led": dmg.count("no_led")}  # fmt: skip


def wall_cpu(r: dict[str, object]) -> tuple[float, float]:
    return float(r["wall"]), float(r["cpu"])  # type: ignore[arg-type]


def ffmpeg_cmd(path: str, n_frames: int | None = None) -> list[str]:
    head = [] if n_frames is None else ["-frames:v", str(n_frames)]
    return [str(ffmpeg_exe()), "-hide_banner", "-loglevel", "error", "-threads", str(THREADS), "-i", path,
            *head, "-f", "null", "-"]  # fmt: skip


def ffmpeg_decode(paths: list[str], *, concurrent: bool) -> tuple[float, float]:
    """Wall and CPU seconds (children's user + system) of ffmpeg decoding the files."""
    c0, t0 = cpu_s(resource.RUSAGE_CHILDREN), time.perf_counter()
    if concurrent:
        procs = [subprocess.Popen(ffmpeg_cmd(p)) for p in paths]
        for pr in procs:
            pr.wait()
    else:
        for p in paths:
            subprocess.run(ffmpeg_cmd(p), check=True)
    return time.perf_counter() - t0, cpu_s(resource.RUSAGE_CHILDREN) - c0


def bench_interleaved(duration: float, seconds: float, reps: int) -> None:
    """Per camera, alternate ffmpeg decode-only, trialproc decode-only and trialproc LED on the first seconds.

    On a shared, loaded machine the load drifts over minutes; alternating the
    three on the same stretch and keeping each one's best of ``reps`` (wall and
    CPU separately) makes the ratios fair.
    """
    n = int(seconds * 50)
    best = {k: [0.0, 0.0] for k in ("ffmpeg", "decode", "led")}
    for cam in CAMS:
        path = str(WORK / f"{cam}_{int(duration)}s.mts")
        t: dict[str, list[tuple[float, float]]] = {k: [] for k in best}
        for _ in range(reps):
            c0, t0 = cpu_s(resource.RUSAGE_CHILDREN), time.perf_counter()
            subprocess.run(ffmpeg_cmd(path, n // 2), check=True)
            t["ffmpeg"].append((time.perf_counter() - t0, cpu_s(resource.RUSAGE_CHILDREN) - c0))
            t["decode"].append(decode_only(path, n)[:2])
            t["led"].append(wall_cpu(measure((cam, path, n, THREADS))))
        for k in best:
            best[k][0] += min(w for w, _ in t[k])
            best[k][1] += min(c for _, c in t[k])
    print(f"\ninterleaved, first {seconds:.0f} s of each camera ({3 * n} fields), best of {reps}, one process, "
          f"{THREADS} decoder thread(s)")  # fmt: skip
    print(f"{'pipeline':<50}{'wall s':>8}{'x ffmpeg':>9}{'cpu s':>8}{'x ffmpeg':>9}")
    rows = [
        (f"ffmpeg -threads {THREADS} decode-only", "ffmpeg"),
        ("trialproc decode-only (PyAV luma fields)", "decode"),
        ("trialproc LED on fields (decode + track)", "led"),
    ]
    fw, fc = best["ffmpeg"]
    for name, key in rows:
        w, c = best[key]
        print(f"{name:<50}{w:8.2f}{w / fw:9.2f}{c:8.2f}{c / fc:9.2f}")


def pool(n: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"), max_tasks_per_child=1)


def bench_sync(duration: float, reps: int) -> None:
    from trialproc.sync.trial import sync_cameras

    WORK.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with pool(2) as ex:
        paths = dict(zip(CAMS, ex.map(make_video, [(c, duration) for c in CAMS]), strict=True))
    print(f"videos ready in {time.perf_counter() - t0:.1f} s ({', '.join(Path(p).name for p in paths.values())})")
    plist = list(paths.values())
    # the load of a shared machine drifts over minutes: alternate the pipelines file by file (one after
    # another) and run by run (three at once), and keep each one's best of `reps`
    ff_seq, dec_seq, ours_seq = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
    for c, p in paths.items():
        for acc, (wall, cpu) in (
            (ff_seq, ffmpeg_decode([p], concurrent=False)),
            (dec_seq, decode_only(p)[:2]),
            (ours_seq, wall_cpu(measure((c, p, None, THREADS)))),
        ):
            acc[0] += wall
            acc[1] += cpu
    ff_runs: list[tuple[float, float]] = []
    our_runs: list[tuple[float, float]] = []
    for _ in range(reps):
        ff_runs.append(ffmpeg_decode(plist, concurrent=True))
        c0, t0 = cpu_s() + cpu_s(resource.RUSAGE_CHILDREN), time.perf_counter()
        with pool(3) as ex:
            res_par = list(ex.map(measure, [(c, p, None, THREADS) for c, p in paths.items()]))
        tracks = {r["cam"]: r["track"] for r in res_par}
        maps = sync_cameras(tracks, reference_camera="cam1")  # type: ignore[arg-type]
        our_runs.append((time.perf_counter() - t0, cpu_s() + cpu_s(resource.RUSAGE_CHILDREN) - c0))
    ff_par = (min(w for w, _ in ff_runs), min(c for _, c in ff_runs))
    ours_par = (min(w for w, _ in our_runs), min(c for _, c in our_runs))
    n_fields = sum(int(r["n"]) for r in res_par)  # type: ignore[call-overload]
    with pool(1) as ex:
        short = list(ex.map(measure, [("cam1", paths["cam1"], int(duration * 50 / 3), THREADS)]))[0]

    print(f"\n3 cameras x {duration:.0f} s 1920x1080 50i H.264 ({n_fields} fields), 2 cores, "
          f"{THREADS} decoder thread(s) on both sides; alternated, 3 at once best of {reps}")  # fmt: skip
    print(f"{'pipeline':<58}{'wall s':>8}{'fields/s':>9}{'x ffmpeg':>9}{'cpu s':>8}{'x ffmpeg':>9}")
    rows = [
        ("ffmpeg decode-only, one file after another", ff_seq, ff_seq),
        ("trialproc decode-only (PyAV luma fields), one after another", dec_seq, ff_seq),
        ("trialproc LED on fields, one after another", ours_seq, ff_seq),
        ("ffmpeg decode-only, 3 processes at once", ff_par, ff_par),
        ("trialproc LED + sync, one process per camera, 3 at once", ours_par, ff_par),
    ]
    for name, (wall, cpu), (rw, rc) in rows:
        print(f"{name:<58}{wall:8.2f}{n_fields / wall:9.0f}{wall / rw:9.2f}{cpu:8.2f}{cpu / rc:9.2f}")
    print(
        f"\npeak RSS per camera process: {max(r['rss_mb'] for r in res_par):.0f} MB for {duration:.0f} s, "  # type: ignore[type-var]
        f"{short['rss_mb']:.0f} MB for {duration / 3:.0f} s (after imports: {short['rss0_mb']:.0f} MB)"
    )
    print("\nsync against truth (camera -> cam1 clock, evaluated mid-video):")
    t0_ref = float(tracks["cam1"].t_device[0])  # type: ignore[attr-defined]
    for cam in ("cam2", "cam3"):
        off, rate, _ = CAMS[cam]
        t0_cam = float(tracks[cam].t_device[0])  # type: ignore[attr-defined]  # MPEG-TS clocks start at 1.48 s
        t = t0_cam + duration / 2
        truth = t0_ref + off + rate * (t - t0_cam)  # cam1's clock is the trial clock here
        err = float(maps[cam].to_trial(t)) - truth
        print(f"  {cam}: error {err * 1e3:+.3f} ms (sigma {maps[cam].offset_sigma_s * 1e3:.3f} ms), "
              f"rate error {(maps[cam].rate - rate) * 1e6:+.2f} ppm, events {len(maps[cam].events)}")  # fmt: skip
    for r in res_par:
        print(f"  {r['cam']}: {r['n']} fields, no_led {r['no_led']}")


def bench_deinterlace() -> None:
    from trialproc.video.deinterlace import deinterlace_ela, deinterlace_linear, deinterlace_motion, psnr

    h, w, n = 360, 640, 40
    r = FieldRenderer(h, w, Background(level=60, texture=25, texture_scale_px=1.5, seed=7), noise_sigma=0.0)

    def scene(t: float) -> tuple[Blob, ...]:
        return (Blob(80 + 600 * t, 180 + 40 * np.sin(6 * t), 60, 150, vx=600), Blob(400, 60 + 300 * t, 16, 120, vy=300))

    ts = 0.02 * np.arange(2 * n)
    fields = [r.render_field(scene(t), k % 2) for k, t in enumerate(ts)]
    truth = [r.render_progressive(scene(t)) for t in ts]
    woven = []
    for k in range(n):
        f = np.empty((h, w), np.uint8)
        f[0::2], f[1::2] = fields[2 * k], fields[2 * k + 1]
        woven.append(f)
    out: dict[str, tuple[float, float]] = {}
    inner = range(2, 2 * n - 2)
    for name in ("linear", "ela", "motion"):
        t0 = time.perf_counter()
        res = []
        for k in inner:
            if name == "linear":
                img = deinterlace_linear(fields[k], k % 2)
            elif name == "ela":
                img = deinterlace_ela(fields[k], k % 2)
            else:
                img = deinterlace_motion(fields[k - 1], fields[k], fields[k + 1], k % 2)
            res.append(psnr(np.clip(np.rint(img), 0, 255), truth[k]))
        out[f"trialproc {name}"] = (float(np.mean(res)), len(inner) / (time.perf_counter() - t0))
    exe = ffmpeg_exe()
    raw = b"".join(f.tobytes() for f in woven)
    for filt in ("yadif=mode=send_field:parity=tff:deint=all", "bwdif=mode=send_field:parity=tff:deint=all"):
        cmd = [exe, "-hide_banner", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "gray", "-s", f"{w}x{h}",
               "-r", "25", "-i", "-", "-vf", filt, "-f", "rawvideo", "-pix_fmt", "gray", "-"]  # fmt: skip
        t0 = time.perf_counter()
        got = subprocess.run(cmd, input=raw, capture_output=True, check=True).stdout
        el = time.perf_counter() - t0
        imgs = np.frombuffer(got, np.uint8).reshape(-1, h, w)
        res = [psnr(imgs[k], truth[k]) for k in inner if k < imgs.shape[0]]
        out[f"ffmpeg {filt.split('=')[0]}"] = (float(np.mean(res)), imgs.shape[0] / el)
    print(f"\ndeinterlacing {w}x{h}, moving textured content, PSNR against the progressive truth ({len(inner)} fields)")
    print(f"{'method':<22}{'PSNR dB':>10}{'fields/s':>10}")
    for name, (p, fps) in out.items():
        print(f"{name:<22}{p:10.2f}{fps:10.0f}")
    print("(ffmpeg's speed includes process start and piping; its filters run in C)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20-s videos instead of 90 s")
    ap.add_argument("--skip-sync", action="store_true")
    ap.add_argument("--interleaved", type=float, default=20.0, help="seconds per camera for the interleaved timing")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1, help="decoder threads for ffmpeg and trialproc alike")
    a = ap.parse_args()
    global THREADS
    THREADS = a.threads
    if ffmpeg_exe() is None:
        sys.exit("needs the ffmpeg binary of imageio-ffmpeg")
    duration = 20.0 if a.quick else 90.0
    if not a.skip_sync:
        bench_sync(duration, a.reps)
    if a.interleaved > 0:
        for cam in CAMS:
            make_video((cam, duration))
        bench_interleaved(duration, min(a.interleaved, duration), a.reps)
    bench_deinterlace()


if __name__ == "__main__":
    main()
