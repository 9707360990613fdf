"""Write a :class:`~trialproc.synth.trial.SynthTrial` as a trial folder, with its truth beside it.

```
<out>/trial.toml              manifest naming every file (a valid example of every key)
<out>/imu/ship_mtig_<id>.txt  ship MTi-G, ASCII export (or .mtb / .mcap, per config)
<out>/imu/person_xbus.mtb     Xbus Master log with two MTx (legacy MTData, NWU)
<out>/video/camN.avi          interlaced video per camera (Motion-JPEG AVI or H.264)
<out>/calib/camN_chessboard.avi  test field moved in front of each camera
<out>/static/camN.avi         the 21-marker static capture (subject standing still)
<out>/truth/                  clocks.json, cameras.json (same shapes as out/sync.json and
                              out/orientation.json), model.json, config.json, and streams
```

Every file goes through trialproc's own writers (atomic); the truth comes
from the simulation state of :func:`~trialproc.synth.trial.generate_trial`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..io.atomic import write_json_atomic, write_text_atomic
from ..io.streams import write_stream
from ..photogrammetry.camera import CameraModel, describe_model
from ..progress import ProgressFn, report
from ..types import Stream
from .render import Background, FieldRenderer, render_video
from .scene import SynthConfig, wand_home
from .trial import CameraTruth, SynthTrial, camera_scenes

__all__ = ["write_trial", "chessboard_views"]

_BOARD: dict[str, Any] = {"cols": 10, "rows": 7, "square_m": 0.05}  # 9 x 6 inner corners, like OpenCV's sample


def _toml_vec(v: Any) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


#: what the manifest says of the survey on board: fixed LEDs by tape and level, the known distance by rule, m
SURVEY_SIGMA_M = 0.003
DISTANCE_SIGMA_M = 0.0005


def surveyed(c: SynthConfig) -> dict[str, Any]:
    """The fixed LEDs' positions and their known distance as measured on board: the truth plus errors drawn with
    the sigmas the manifest states (:data:`SURVEY_SIGMA_M`, :data:`DISTANCE_SIGMA_M`; a stream of the seed's own,
    so the rest of the trial does not change with them). The truth stays in ``truth/config.json``."""
    rng = np.random.default_rng([c.seed, 11])
    true = {"switch": np.asarray(c.switch_led_m, float), "sync": np.asarray(c.sync_led_m, float),
            "wand_home": np.round(wand_home(c), 6)}
    out: dict[str, Any] = {k: np.round(v + rng.normal(scale=SURVEY_SIGMA_M, size=3), 6) for k, v in true.items()}
    out["sync_switch_m"] = round(float(np.linalg.norm(true["sync"] - true["switch"]))
                                 + float(rng.normal(scale=DISTANCE_SIGMA_M)), 6)
    return out


def _manifest(trial: SynthTrial, files: dict[str, Any]) -> str:
    c = trial.config
    g = trial.geometry
    m = surveyed(c)
    lines = [
        "# Synthetic sea trial written by trialproc synth; its truth is in truth/.",
        "[trial]",
        f'id = "synth-seed{c.seed}"',
        "date = 2010-06-12",
        f'notes = "synthetic: Hs {c.hs_m} m, Tp {c.tp_s} s, {c.spectrum}, waves at {c.wave_heading_deg} deg, '
        f'{c.speed_mps} m/s"',
        'pipeline = "onboard_trial"',
        "",
        "[subject]",
        f"mass_kg = {c.subject_mass_kg}",
        f"height_m = {c.subject_height_m}",
        f'facing = "{c.facing}"',
        f"ankle_position_m = {_toml_vec(c.ankle_position_m)}",
        "",
        "[ship]",
        'name = "San Gaetano (synthetic)"',
        "length_m = 16.3",
        "",
        "[[imu]]",
        'id = "ship"',
        f'file = "{files["ship"]}"',
        f"position_m = {_toml_vec(c.ship_imu_position_m)}",
        "R_ship_from_sensor = [" + ", ".join(_toml_vec(r) for r in g["R_ship_from_mtig"]) + "]",
        'global_frame = "auto"',
        "",
        "[[imu]]",
        'id = "person"',
        f'file = "{files["person"]}"',
        f'device = "{trial.imu_devices["person"]}"',
        "R_ship_from_sensor = [" + ", ".join(_toml_vec(r) for r in g["R_body_from_mtx"]) + "]",
    ]
    for cam in trial.cameras:
        lines += ["", "[[camera]]", f'id = "{cam.id}"', f'file = "{files[cam.id]}"',
                  f'calibration = "synth-{cam.id}"', 'field_order = "auto"',
                  f'calibration_media = "{files[cam.id + "_calib"]}"']
    lines += ["", "[sync]", 'reference = "ship"', 'led_events = "auto"', 'switch_event = "auto"', "",
              "[orientation]",
              "# measured on board: the distance by rule, the fixed LEDs by tape and level (truth/ has the true ones)",
              "known_distances = [{ between = [\"sync\", \"switch\"], m = "
              f"{m['sync_switch_m']:.6f}, sigma_m = {DISTANCE_SIGMA_M} }}]",
              "# t_s: a moment when each fixed LED is lit and still",
              "reference_points = [",
              f'  {{ name = "switch", position_m = {_toml_vec(m["switch"])}, sigma_m = {SURVEY_SIGMA_M}, '
              f"t_s = {trial.timeline.switch[0][0] + 0.15} }},",
              f'  {{ name = "sync", position_m = {_toml_vec(m["sync"])}, sigma_m = {SURVEY_SIGMA_M}, '
              f"t_s = {trial.timeline.sync[0][0] + 0.25} }},",
              f'  {{ name = "wand_home", position_m = {_toml_vec(m["wand_home"])}, sigma_m = {SURVEY_SIGMA_M}, '
              f"t_s = {trial.timeline.wand[0] + 0.5} }},",
              "]",
              "", "[processing]", f"band_hz = [{max(0.05, round(2.0 / c.duration_s, 3))}, 2.0]", 'filter = "ideal"',
              "filter_order = 4", "",
              "[model]", "wn = 2.02", "zeta = 1.06", "ff_kp_frac = 0.30", "ff_kd_frac = 0.95",
              'observer = "combined"', 'alpha_ref = "zero"', "identify = true", "delay_s = 0.0", "",
              "[mii]", "mu = 0.7", "b_over_h = 0.25", "d_over_h = 0.17", "",
              "[static]", "videos = { " + ", ".join(f'{k} = "{v}"' for k, v in files["static_videos"].items()) + " }",
              "",
              "[calibration_target]", 'pattern = "chessboard"', f"rows = {_BOARD['rows'] - 1}",
              f"cols = {_BOARD['cols'] - 1}", f"square_m = {_BOARD['square_m']}", "subpix_window = 5", ""]
    return "\n".join(lines)


def _write_imu(trial: SynthTrial, out: Path) -> dict[str, str]:
    from ..io.mcap_bag import write_ros2_imu_mcap
    from ..io.xsens_ascii import write_xsens_ascii
    from ..io.xsens_mtb import write_xsens_mtb

    c = trial.config
    files: dict[str, Any] = {}
    for log_id, fmt in (("ship", c.ship_format), ("person", c.person_format)):
        devs = dict(trial.imu_logs[log_id])
        name = "ship_mtig" if log_id == "ship" else "person_xbus"
        if fmt == "ascii":
            dev = trial.imu_devices[log_id]
            rel = f"imu/{name}_{dev}.txt"
            flavour = "mt-software-2009" if len(devs) == 1 else "mtm2022"
            write_xsens_ascii(devs[dev] if len(devs) == 1 else _as_log(devs), out / rel, flavour=flavour)
        elif fmt == "mtb":
            rel = f"imu/{name}.mtb"
            frame = next(iter(devs.values())).meta.get("global_frame", "ENU")
            legacy = frame != "ENU"
            write_xsens_mtb(devs, out / rel, message="mtdata" if legacy else "mtdata2", global_frame=frame,
                            rate_hz=c.imu_rate_hz, master_id="00200A01" if legacy and len(devs) > 1 else None)
        else:
            rel = f"imu/{name}.mcap"
            write_ros2_imu_mcap(out / rel, devs[trial.imu_devices[log_id]])
        files[log_id] = rel
    return files


def _as_log(devs: dict[str, Stream]) -> Any:
    from ..io.xsens_log import XsensLog

    return XsensLog(Path("synthetic"), "synthetic", devs, {})


def _renderer(cfg: Any, cam: CameraTruth, k: int) -> FieldRenderer:
    w, h = cfg.width, cfg.height
    bg = Background(level=32.0 + 4 * k, gradient=(6.0 / w, 10.0 / h), texture=3.0, texture_scale_px=4.0,
                    seed=cfg.seed * 10 + k)
    return FieldRenderer(h, w, bg, noise_sigma=cfg.pixel_noise, exposure_s=cam.field_period_s,
                         seed=cfg.seed * 100 + k, noise_pool=16)


def _frames_with_truth(trial: SynthTrial, cam: CameraTruth, k: int, sink: list[tuple[float, str, float, float,
                                                                                     float]],
                       progress: ProgressFn | None) -> Iterator[NDArray[np.uint8]]:
    def scenes() -> Iterator[Any]:
        for i, (scene, truth) in enumerate(camera_scenes(trial, cam)):
            for name, (x, y, e) in truth.items():
                sink.append((scene.t, name, x, y, e))
            if i % 50 == 0:
                report(progress, i, 2 * cam.n_frames, f"render {cam.id}")
            yield scene

    yield from render_video(_renderer(trial.config, cam, k), scenes(), field_order=cam.field_order)


def chessboard_views(model: CameraModel, n_views: int, seed: int) -> list[NDArray[np.float64]]:
    """Board poses (R_camera_from_board 3x3 | t, as 3x4 [R|t] in metres) spread over the image, 0.8-1.5 m away."""
    rng = np.random.default_rng([seed, 11])
    poses = []
    s = _BOARD["square_m"]
    half = np.array([_BOARD["cols"] * s / 2, _BOARD["rows"] * s / 2, 0.0])
    for i in range(n_views):
        z = rng.uniform(0.8, 1.5)
        # aim the board centre at a point spread over the picture (grid plus jitter)
        gx, gy = (i % 4 + 0.5) / 4, ((i // 4) % 3 + 0.5) / 3
        u = model.width * (0.15 + 0.7 * gx) + rng.uniform(-0.04, 0.04) * model.width
        v = model.height * (0.15 + 0.7 * gy) + rng.uniform(-0.04, 0.04) * model.height
        x, y = (u - model.cx) / model.fx * z, (v - model.cy) / model.fy * z
        ax, ay, az = rng.uniform(-0.55, 0.55), rng.uniform(-0.55, 0.55), rng.uniform(-0.3, 0.3)
        cx_, sx = math.cos(ax), math.sin(ax)
        cy_, sy = math.cos(ay), math.sin(ay)
        cz, sz = math.cos(az), math.sin(az)
        R = (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[cy_, 0, sy], [0, 1, 0], [-sy, 0, cy_]])
             @ np.array([[1, 0, 0], [0, cx_, -sx], [0, sx, cx_]]))
        t = np.array([x, y, z]) - R @ half
        poses.append(np.column_stack([R, t]))
    return poses


def _chessboard_frames(trial: SynthTrial, cam: CameraTruth) -> Iterator[NDArray[np.uint8]]:
    """The calibration clip: the board at each of :func:`chessboard_views`, held still for three frames.

    Drawn by :class:`~trialproc.synth.calibration_media.CalibrationRenderer`: every sub-pixel's ray
    undistorted exactly, so a corner is where the camera's own model puts it. (Drawn as a pinhole picture
    quantised to 8 bits and then warped, the corners had moved by a few hundredths of a pixel with the
    radius, enough for calibrations to keep a k3 five times the true one, 2-3 sigmas off.)
    """
    from .calibration_media import CalibrationRenderer

    m = cam.model
    renderer = CalibrationRenderer(m)
    s = _BOARD["square_m"]
    rng = np.random.default_rng([trial.config.seed, 13])
    for P in chessboard_views(m, trial.config.calibration_views, trial.config.seed + len(cam.id)):
        # the renderer's board starts at the first inner corner, one square in from the outer one
        R, t = P[:, :3], P[:, 3] + P[:, :3] @ np.array([s, s, 0.0])
        img = renderer.chessboard(R, t, n_cols=_BOARD["cols"], n_rows=_BOARD["rows"], square_m=s)
        for _ in range(3):  # the board is held still for a few frames
            noisy = img + rng.normal(scale=trial.config.pixel_noise, size=img.shape)
            yield np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def _write_video(path: Path, frames: Iterator[NDArray[np.uint8]], cfg: Any, cam: CameraTruth) -> None:
    """One camera's file at its frame rate; H.264 flagged with the camera's true field order."""
    from ..io.video import write_video_h264, write_video_mjpeg

    if cfg.video_codec == "h264":
        write_video_h264(path, frames, fps=cam.frame_rate, field_order=cam.field_order, crf=cfg.h264_crf)
    else:
        write_video_mjpeg(path, frames, fps=cam.frame_rate, quality=cfg.jpeg_quality)


def write_trial(trial: SynthTrial, out: str | Path, *, progress: ProgressFn | None = None) -> Path:
    """Write the trial folder (inputs and ``truth/``); returns the manifest path."""
    out = Path(out)
    cfg = trial.config
    files = _write_imu(trial, out)
    ext = "mp4" if cfg.video_codec == "h264" else "avi"
    cams_truth: dict[str, Any] = {}
    clocks = dict(trial.clocks)
    for k, cam in enumerate(trial.cameras):
        rel = f"video/{cam.id}.{ext}"
        sink: list[tuple[float, str, float, float, float]] = []
        _write_video(out / rel, _frames_with_truth(trial, cam, k, sink, progress), cfg, cam)
        files[cam.id] = rel
        scale = _file_clock_scale(out / rel, cam)
        if scale != 1.0:  # the file's clock is what the pipeline reads: the truth is stated on it
            sink = [(t * scale, *rest) for t, *rest in sink]  # type: ignore[misc]
            c = clocks[cam.id]
            clocks[cam.id] = dataclasses.replace(c, rate=c.rate / scale)
        rel_c = f"calib/{cam.id}_chessboard.{ext}"
        _write_video(out / rel_c, _chessboard_frames(trial, cam), cfg, cam)
        files[cam.id + "_calib"] = rel_c
        write_stream(_led_truth(sink, cam.id), out / "truth" / f"led_image_{cam.id}.parquet")
        cams_truth[cam.id] = {"R_ship_from_camera": cam.pose.R_ship_from_camera.tolist(),
                              "position_m": cam.pose.position_m.tolist(), "position_sigma_m": [0.0] * 3,
                              "rotation_sigma_rad": [0.0] * 3, "intrinsics": describe_model(cam.model),
                              "field_order": cam.field_order, "n_frames": cam.n_frames,
                              "field_rate_hz": 1.0 / cam.field_period_s}
        report(progress, k + 1, len(trial.cameras), "cameras")
    from .static import write_static_capture

    files["static_videos"] = write_static_capture(trial, out, seed=cfg.seed)["videos"]
    for name, s in trial.truth.items():
        write_stream(s, out / "truth" / f"{name}.parquet")
    write_json_atomic(out / "truth" / "clocks.json", {
        "reference": "ship",
        "clocks": {("person" if k == "xbus" else k): v.to_dict() for k, v in clocks.items()},
    })
    write_json_atomic(out / "truth" / "cameras.json", {"sigma0_px": 0.0, "reprojection_rms_px": 0.0,
                                                       "n_points": 0, "n_outliers": 0, "cameras": cams_truth})
    write_json_atomic(out / "truth" / "model.json", dict(trial.model))
    write_json_atomic(out / "truth" / "config.json", {**{k: (list(v) if isinstance(v, tuple) else v)
                                                         for k, v in dataclasses.asdict(cfg).items()},
                                                      "field_rate_hz": trial.field_rate_hz})
    write_json_atomic(out / "truth" / "events.json", {"sync_led_on_off_s": [list(x) for x in trial.timeline.sync],
                                                      "switch_hit_s": list(trial.timeline.switch_hit_s),
                                                      "wand_s": list(trial.timeline.wand),
                                                      "subject_led_s": list(trial.timeline.subject)})
    return write_text_atomic(out / "trial.toml", _manifest(trial, files))


def _file_clock_scale(path: Path, cam: CameraTruth) -> float:
    """The file's field period over the camera's: 1 unless the writer rounded the frame rate.

    OpenCV's AVI writer keeps a rate to a hundredth of a frame per second
    (29.97 for NTSC's 30000/1001, 1 ppm off): the file's timestamps, the
    clock the pipeline reads, then run 1 ppm apart from the camera's, and the
    truth is re-stated on the file's clock (the camera's clock rate and the
    LED truth's instants).
    """
    from ..io.video import probe_video

    file_s = 0.5 / probe_video(path).frame_rate
    scale = file_s / cam.field_period_s
    return 1.0 if abs(scale - 1.0) < 1e-12 else scale


def _led_truth(rows: list[tuple[float, str, float, float, float]], cam_id: str) -> Stream:
    """Per field instant (device clock), the true image position and exposure of each LED (NaN when unlit)."""
    names = sorted({r[1] for r in rows})
    times = sorted({r[0] for r in rows})
    idx = {t: i for i, t in enumerate(times)}
    cols: dict[str, NDArray[np.float64]] = {}
    units: dict[str, str] = {}
    for nm in names:
        for q, u in (("x", "px"), ("y", "px"), ("exposure", "1")):
            cols[f"{nm}_{q}"] = np.full(len(times), np.nan)
            units[f"{nm}_{q}"] = u
    for t, nm, x, y, e in rows:
        i = idx[t]
        cols[f"{nm}_x"][i], cols[f"{nm}_y"][i], cols[f"{nm}_exposure"][i] = x, y, e
    return Stream.from_arrays(times, cols, units, frame=f"image:{cam_id}", source=f"truth:{cam_id}")


Progress = Callable[[int, int, str], None]
