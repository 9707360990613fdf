"""A complete synthetic sea trial with ground truth (the thesis' SIPMO chain, closed on the subject).

:func:`generate_trial` makes everything as arrays and objects (no files):

1. ship motion at the centre of gravity from a wave spectrum through the RAO
   table (:mod:`trialproc.seakeeping.motion`), and at every sensor and at
   the subject's ankle by rigid-body kinematics;
2. the subject's sway from the postural model (:mod:`trialproc.posture`)
   driven by the deck motion at the ankle, with "true" parameters that
   differ from the defaults, a sensorimotor delay and unmodelled sway noise;
3. what the ship MTi-G and the Xbus MTx trackers read, each on its own clock
   (offset and rate error), with noise and bias (:mod:`trialproc.synth.sensors`);
4. the cameras (intrinsics with lens distortion, poses on the cabin walls)
   and, per field instant of each camera's own clock, the image position
   and exposure of every lit LED, ready for :mod:`trialproc.synth.render`.

:mod:`trialproc.synth.write` turns a :class:`SynthTrial` into a trial folder.
The truth is taken from this simulation state, never from anything the
pipeline estimates.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from ..imu.kinematics import (
    R_enu_from_global,
    euler_rates_to_body_rates,
    euler_to_matrix,
    matrix_to_quat,
    quat_to_matrix,
)
from ..photogrammetry.camera import CameraModel, CameraPose, project
from ..types import ClockMap, Stream
from .render import Blob, FieldScene, lit_fraction
from .scene import WAND_HALF_EXTENT_M, SynthConfig, Timeline, timeline, wand_centre, wand_path
from .sensors import MTI_G, MTX, axis_rotation, imu_readings, pendulum_point_motion

__all__ = ["SynthTrial", "CameraTruth", "generate_trial", "camera_scenes", "field_rate", "TRUE_MODEL", "LED_RADIUS_M",
           "FIELD_RATE_PAL_HZ", "FIELD_RATE_NTSC_HZ"]

Array = NDArray[np.float64]

#: the subject's "true" postural parameters (differ from the defaults on purpose)
TRUE_MODEL: Mapping[str, Any] = {"wn": 2.3, "zeta": 0.95, "ff_kp_frac": 0.25, "ff_kd_frac": 0.9,
                                 "observer": "combined", "delay_s": 0.06, "sway_noise_rad": 0.0025}
#: radius of the LED lens, m (what sets its image size)
LED_RADIUS_M = 0.006
_COURSE_RAD = math.radians(35.0)  # ship's course, anticlockwise from east
_MARGIN_S = 2.0  # motion is synthesised this long before and after the trial
#: field rate of a PAL/50i camcorder, fields/s (the thesis' cameras)
FIELD_RATE_PAL_HZ = 50.0
#: field rate of an NTSC/59.94i camcorder, fields/s: exactly 60000/1001
FIELD_RATE_NTSC_HZ = 60000 / 1001
_SPIKE = {"amplitude": 60.0, "rise_s": 0.002, "decay_s": 0.015}  # the switch's knock on the MTx (sensor x)


@dataclass(frozen=True)
class CameraTruth:
    """One camera as it really is: interior, exterior, clock, field order, field period.

    ``field_period_s`` is the time between two fields on the camera's own
    clock (1/50 s at 50i, 1001/60000 s at 59.94i); a field's exposure lasts
    as long (the auto shutter), and a frame two field periods.
    """

    id: str
    model: CameraModel
    pose: CameraPose
    clock: ClockMap
    field_order: str
    n_frames: int
    field_period_s: float = 1 / FIELD_RATE_PAL_HZ

    @property
    def frame_rate(self) -> float:
        """Frames per second of the camera's file (half the field rate)."""
        return 0.5 / self.field_period_s


@dataclass(frozen=True)
class SynthTrial:
    """Everything a synthetic trial is, before it is written to files.

    ``imu_logs`` maps a log name to its devices' streams (device clock);
    ``truth`` holds streams on the trial clock; ``clocks`` the true mapping
    of every device clock onto the trial clock; ``field_rate_hz`` the
    cameras' field rate (:func:`generate_trial`).
    """

    config: SynthConfig
    timeline: Timeline
    imu_logs: Mapping[str, Mapping[str, Stream]]
    imu_devices: Mapping[str, str]  # manifest imu id -> device id
    truth: Mapping[str, Stream]
    clocks: Mapping[str, ClockMap]
    cameras: tuple[CameraTruth, ...]
    model: Mapping[str, Any]
    geometry: Mapping[str, Any] = field(default_factory=dict)
    gamma_spline: Any = None
    field_rate_hz: float = FIELD_RATE_PAL_HZ


def _sway_axis(facing: str) -> Array:
    from ..posture.inputs import FACINGS

    f = np.array(FACINGS[facing], dtype=np.float64)
    return np.cross(f, [0.0, 0.0, 1.0])


class _ShipEval:
    """The synthesised CoG motion, evaluable at any trial time (cubic splines of eta and its derivatives)."""

    def __init__(self, motion: Any) -> None:
        t = motion.t - _MARGIN_S
        self.eta = CubicSpline(t, motion.eta)
        self.eta_dot = CubicSpline(t, motion.eta_dot)
        self.eta_ddot = CubicSpline(t, motion.eta_ddot)
        self.R_enu_from_eq = euler_to_matrix(0.0, 0.0, _COURSE_RAD)[0]

    def at(self, t: Array) -> tuple[Array, Array, Array, Array]:
        """R_enu_from_ship, body rates, body angular accelerations, CoG acceleration (ENU)."""
        e, ed, edd = self.eta(t), self.eta_dot(t), self.eta_ddot(t)
        R = self.R_enu_from_eq[None] @ euler_to_matrix(e[:, 3], e[:, 4], e[:, 5])
        om, omd = euler_rates_to_body_rates(e[:, 3:], ed[:, 3:], edd[:, 3:])
        a_cg = edd[:, :3] @ self.R_enu_from_eq.T
        return R, om, omd, a_cg  # type: ignore[return-value]


def _ship_motion(cfg: SynthConfig) -> Any:
    from ..io.rao_table import bundled_rao_path, read_rao_table
    from ..seakeeping.motion import synthesize_motion
    from ..seakeeping.spectra import WaveSpectrum

    rao = read_rao_table(bundled_rao_path(), speed_mps=cfg.speed_mps)
    spec = WaveSpectrum(cfg.spectrum, cfg.hs_m, cfg.tp_s)
    return rao, synthesize_motion(rao, spec, heading_rad=cfg.wave_heading_rad,
                                  duration_s=cfg.duration_s + 2 * _MARGIN_S, fs_hz=cfg.imu_rate_hz, seed=cfg.seed)


def _subject(cfg: SynthConfig, motion: Any, rng: np.random.Generator) -> tuple[Any, Any, Stream, Stream, CubicSpline]:
    """Deck truth at the ankle, the true body, and the simulated sway (with unmodelled noise)."""
    from ..posture import anthropometry, design_controller, simulate_posture, sway_inputs
    from ..seakeeping.motion import point_motion

    deck = point_motion(motion, np.asarray(cfg.ankle_position_m), name="subject")
    deck = deck.replace(data=deck.data.set_axis(deck.t - _MARGIN_S, axis=0).rename_axis("t"), source="truth:subject")
    # the subject sways with the CoM its markers give (Winter's model of the standing template, what a
    # perfect static capture of it measures), not with a regression of its height that the capture never sees
    body = anthropometry(cfg.subject_mass_kg, cfg.subject_height_m,
                         com_above_ankle_m=template_com_above_ankle(cfg.subject_height_m))
    design = design_controller(body, wn=TRUE_MODEL["wn"], zeta=TRUE_MODEL["zeta"],
                               ff_kp_frac=TRUE_MODEL["ff_kp_frac"], ff_kd_frac=TRUE_MODEL["ff_kd_frac"])
    inputs = sway_inputs(deck, facing=cfg.facing)
    sim = simulate_posture(inputs, body, design, observer=TRUE_MODEL["observer"], delay_s=TRUE_MODEL["delay_s"])
    # unmodelled sway: band-limited noise (0.2-1.5 Hz), the "rest" a model never explains
    t = sim.t
    white = rng.normal(size=t.size)
    spec = np.fft.rfft(white)
    f = np.fft.rfftfreq(t.size, t[1] - t[0])
    spec[(f < 0.2) | (f > 1.5)] = 0
    noise = np.fft.irfft(spec, t.size)
    noise *= TRUE_MODEL["sway_noise_rad"] / max(float(noise.std()), 1e-12)
    gamma = sim.outputs["gamma"] + noise
    phi = sim.outputs["phi"]
    sway = Stream.from_arrays(t, {"gamma": gamma, "alpha": gamma + phi, "phi": phi,
                                  "gamma_model": sim.outputs["gamma"]},
                              {"gamma": "rad", "alpha": "rad", "phi": "rad", "gamma_model": "rad"},
                              frame=f"sway:{cfg.facing}", source="truth:sway")
    return body, design, deck, sway, CubicSpline(t, gamma)


def template_com_above_ankle(height_m: float) -> float:
    """CoM height above the ankle markers of :func:`~trialproc.biomech.static_capture.standing_template`
    (Winter's 14 segments, :func:`~trialproc.biomech.com.estimate_com`), m: 0.549 of the height."""
    from ..biomech.com import estimate_com, summarise_static_com
    from ..biomech.static_capture import standing_template

    m = standing_template(height_m)[None]
    return summarise_static_com(estimate_com(m), m).height_m


def _clocks(cfg: SynthConfig, rng: np.random.Generator) -> dict[str, ClockMap]:
    """True clock of every device: trial = offset + rate * device (the ship IMU is the reference)."""
    c = {"ship": ClockMap(0.0, 1.0)}
    c["xbus"] = ClockMap(-1.3 + float(rng.uniform(-0.2, 0.2)), 1.0 + float(rng.uniform(20e-6, 45e-6)))
    for i in range(cfg.n_cameras):
        c[f"cam{i + 1}"] = ClockMap(-0.3 - 0.25 * i - float(rng.uniform(0.0, 0.2)),
                                    1.0 + float(rng.uniform(-40e-6, 40e-6)))
    if cfg.clock_drifts_ppm is not None:  # drawn above all the same: the rest of the trial does not move
        for dev, ppm in zip(["xbus"] + [f"cam{i + 1}" for i in range(cfg.n_cameras)], cfg.clock_drifts_ppm,
                            strict=True):
            c[dev] = ClockMap(c[dev].offset_s, 1.0 + 1e-6 * float(ppm))
    return c


def _gnss(t: Array, ship: _ShipEval, rng: np.random.Generator, cfg: SynthConfig) -> dict[str, Array]:
    """MTi-G position output (filtered GPS/INS, every sample) and barometric pressure."""
    lat0, lon0 = math.radians(40.63), math.radians(14.38)  # Gulf of Naples
    dist = cfg.speed_mps * t
    north = dist * math.sin(_COURSE_RAD) + ship.eta(t)[:, 0] * 0.0
    east = dist * math.cos(_COURSE_RAD)
    r_earth = 6_371_000.0
    alt = ship.eta(t)[:, 2] + 1.5 + rng.normal(scale=0.3, size=t.size)
    return {"lat": lat0 + north / r_earth, "lon": lon0 + east / (r_earth * math.cos(lat0)), "alt": alt,
            "pressure": 101_325.0 * (1 - 2.25577e-5 * alt) ** 5.25588 + rng.normal(scale=2.0, size=t.size)}


def _imu_stream(t_dev: Array, cols: Mapping[str, Array], device: str, global_frame: str, rate_hz: float) -> Stream:
    from ..io.xsens_log import CANONICAL_UNITS

    n = t_dev.size
    c = {"packet_counter": np.arange(n, dtype=np.float64) % 65536, **cols}
    return Stream.from_arrays(t_dev, c, {k: CANONICAL_UNITS[k] for k in c}, frame=f"sensor:{device}", source=device,
                              meta={"device_id": device, "global_frame": global_frame, "rate_hz": rate_hz})


def _to_frame(cols: dict[str, Array], global_frame: str) -> dict[str, Array]:
    """Re-express the orientation columns (ENU) in another Xsens global frame."""
    if global_frame == "ENU":
        return cols
    q = np.c_[cols["q_w"], cols["q_x"], cols["q_y"], cols["q_z"]]
    q2 = matrix_to_quat(R_enu_from_global(global_frame).T @ quat_to_matrix(q))
    return {**cols, **{f"q_{a}": q2[:, i] for i, a in enumerate("wxyz")}}


def field_rate(hz: float) -> float:
    """The cameras' field rate, fields/s: 50 (PAL, 50i) or 59.94 (NTSC, 59.94i, taken as exactly 60000/1001).

    Raises
    ------
    ParameterError
        Any other rate.
    """
    from ..errors import ParameterError

    if abs(float(hz) - FIELD_RATE_PAL_HZ) < 1e-9:
        return FIELD_RATE_PAL_HZ
    if abs(float(hz) - FIELD_RATE_NTSC_HZ) < 0.006:  # 59.94, 59.94006, 60000/1001
        return FIELD_RATE_NTSC_HZ
    raise ParameterError("field_rate_hz", f"must be 50 (50i) or 59.94 (59.94i, NTSC 60000/1001), got {hz}")


def generate_trial(cfg: SynthConfig, *, field_rate_hz: float = FIELD_RATE_PAL_HZ) -> SynthTrial:
    """Make the whole synthetic trial (deterministic for a config, its seed and the field rate).

    ``field_rate_hz`` is the interlaced cameras' field rate: 50 (50i, the
    thesis' camcorders) or 59.94 (59.94i, NTSC; exactly 60000/1001), see
    :func:`field_rate`. Each field is exposed for one field period.
    """
    rate = field_rate(field_rate_hz)
    _camera_geometry(cfg)  # refuse a rig that cannot see the volume before any work
    rng = np.random.default_rng([cfg.seed, 7])
    rao, motion = _ship_motion(cfg)
    ship = _ShipEval(motion)
    body, design, deck_subject, sway, g_spline = _subject(cfg, motion, rng)
    clocks = _clocks(cfg, rng)
    tl = timeline(cfg.duration_s)
    fs = cfg.imu_rate_hz
    n_axis = _sway_axis(cfg.facing)
    # exact quarter turns (no 6e-17 residues): MTi-G bolted with its x to port; MTx turned about its x
    R_mount_ship = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    R_body_from_mtx = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    r_ship_imu = np.asarray(cfg.ship_imu_position_m)
    r_ankle = np.asarray(cfg.ankle_position_m)

    # ship MTi-G: its clock is the trial clock
    t_ship = np.arange(int(round(cfg.duration_s * fs))) / fs
    R, om, omd, a_cg = ship.at(t_ship)
    R_ss = R @ R_mount_ship
    _, om_p, a_p = pendulum_point_motion(R_enu_from_ship=R, omega_ship=om, omega_dot_ship=omd, a_ref_enu=a_cg,
                                         r_ankle_ship=r_ship_imu, axis_ship=n_axis, gamma=np.zeros_like(t_ship),
                                         gamma_dot=np.zeros_like(t_ship), gamma_ddot=np.zeros_like(t_ship),
                                         height_m=0.0)
    ship_cols = imu_readings(R_enu_from_sensor=R_ss, omega_sensor=om_p @ R_mount_ship, a_enu=a_p, dt=1 / fs,
                             rng=rng, noise=MTI_G)
    ship_cols |= _gnss(t_ship, ship, rng, cfg)
    ship_dev = "00500A1B"
    ship_frame = "ENU"

    # Xbus Master: MTx on the subject at CoM height, and a second MTx on the deck beside the subject
    cx = clocks["xbus"]
    n_x = int(math.floor((cfg.duration_s + 1.0 - cx.offset_s) / cx.rate * fs))
    t_xdev = np.arange(n_x) / fs
    t_x = cx.to_trial(t_xdev)
    R, om, omd, a_cg = ship.at(t_x)
    inside = (t_x >= sway.t[0]) & (t_x <= sway.t[-1])
    tc = np.clip(t_x, sway.t[0], sway.t[-1])
    g, gd, gdd = (np.where(inside, g_spline(tc, k), 0.0) for k in (0, 1, 2))
    R_b, om_b, a_b = pendulum_point_motion(R_enu_from_ship=R, omega_ship=om, omega_dot_ship=omd, a_ref_enu=a_cg,
                                           r_ankle_ship=r_ankle, axis_ship=n_axis, gamma=g, gamma_dot=gd,
                                           gamma_ddot=gdd, height_m=body.h)
    person_cols = imu_readings(R_enu_from_sensor=R_b @ R_body_from_mtx, omega_sensor=om_b @ R_body_from_mtx,
                               a_enu=a_b, dt=1 / fs, rng=rng, noise=MTX)
    for hit in tl.switch_hit_s:
        # a knock: a linear rise from the instant of contact, then an exponential decay
        dt_hit = t_xdev - (hit - cx.offset_s) / cx.rate
        rise, decay = _SPIKE["rise_s"], _SPIKE["decay_s"]
        pulse = np.where(dt_hit < 0, 0.0,
                         np.where(dt_hit < rise, dt_hit / rise, np.exp(-np.clip(dt_hit - rise, 0, None) / decay)))
        person_cols["acc_x"] = person_cols["acc_x"] + _SPIKE["amplitude"] * pulse
    r_ref = r_ankle + np.array([0.0, 0.5, 0.0])
    _, om_r, a_r = pendulum_point_motion(R_enu_from_ship=R, omega_ship=om, omega_dot_ship=omd, a_ref_enu=a_cg,
                                         r_ankle_ship=r_ref, axis_ship=n_axis, gamma=np.zeros_like(t_x),
                                         gamma_dot=np.zeros_like(t_x), gamma_ddot=np.zeros_like(t_x), height_m=0.0)
    ref_cols = imu_readings(R_enu_from_sensor=R, omega_sensor=om_r, a_enu=a_r, dt=1 / fs, rng=rng, noise=MTX)
    xbus_frame = "NWU" if cfg.person_format == "mtb" else "ENU"

    logs = {
        "ship": {ship_dev: _imu_stream(t_ship, ship_cols, ship_dev, ship_frame, fs)},
        "person": {"00300A02": _imu_stream(t_xdev, _to_frame(person_cols, xbus_frame), "00300A02", xbus_frame, fs),
                   "00300A03": _imu_stream(t_xdev, _to_frame(ref_cols, xbus_frame), "00300A03", xbus_frame, fs)},
    }
    from ..seakeeping.motion import point_motion

    deck_sensor = point_motion(motion, r_ship_imu, name="sensor")
    deck_sensor = deck_sensor.replace(data=deck_sensor.data.set_axis(deck_sensor.t - _MARGIN_S, axis=0)
                                      .rename_axis("t"), source="truth:sensor")
    keep = (deck_subject.t >= 0) & (deck_subject.t < cfg.duration_s)
    truth = {
        "deck_at_subject": deck_subject.replace(data=deck_subject.data[keep]),
        "deck_at_sensor": deck_sensor.replace(data=deck_sensor.data[keep]),
        "sway": sway,
    }
    cams = _cameras(cfg, clocks, 1.0 / rate)
    model = {"body": body.to_dict(), "design": {k: TRUE_MODEL[k] for k in ("wn", "zeta", "ff_kp_frac", "ff_kd_frac")},
             "gains": {"K_P": design.K_P, "K_D": design.K_D, "K_I": design.K_I, "K_Pff": design.K_Pff,
                       "K_Dff": design.K_Dff},
             "observer": TRUE_MODEL["observer"], "delay_s": TRUE_MODEL["delay_s"],
             "sway_noise_rad": TRUE_MODEL["sway_noise_rad"], "R_body_from_mtx": R_body_from_mtx.tolist()}
    geometry = {"R_ship_from_mtig": R_mount_ship.tolist(), "R_body_from_mtx": R_body_from_mtx.tolist(),
                "sway_axis": n_axis.tolist(), "course_rad": _COURSE_RAD, "rao": rao.name,
                "deck_ref_mtx_position_m": r_ref.tolist()}
    return SynthTrial(cfg, tl, logs, {"ship": ship_dev, "person": "00300A02"}, truth, clocks, cams, model, geometry,
                      g_spline, rate)


def _camera_geometry(cfg: SynthConfig) -> list[tuple[CameraModel, CameraPose]]:
    """Intrinsics and pose of every camera of the rig (no randomness), each checked to see the volume."""
    out = []
    s = cfg.width / 1920.0
    for i, (pos, aim) in enumerate(cfg.camera_rig):
        model = CameraModel(cfg.width, cfg.height, fx=cfg.focal_px * (1 + 0.004 * i), fy=cfg.focal_px * (1 + 0.004 * i),
                            cx=cfg.width / 2 + (4.0 - 3.0 * i) * s, cy=cfg.height / 2 + (-3.0 + 2.5 * i) * s,
                            k1=-0.105 + 0.01 * i, k2=0.085, k3=-0.02, p1=0.0004, p2=-0.0003)
        pose = CameraPose.look_at(pos, aim)
        _check_view(cfg, i, model, pose)
        out.append((model, pose))
    return out


def _cameras(cfg: SynthConfig, clocks: Mapping[str, ClockMap], field_s: float) -> tuple[CameraTruth, ...]:
    out = []
    for i, (model, pose) in enumerate(_camera_geometry(cfg)):
        cid = f"cam{i + 1}"
        c = clocks[cid]
        n_frames = int(math.ceil((cfg.duration_s + 0.5 - c.offset_s) / c.rate / (2 * field_s)))
        out.append(CameraTruth(cid, model, pose, c, cfg.field_orders[i], n_frames, field_s))
    return tuple(out)


def _check_view(cfg: SynthConfig, i: int, model: CameraModel, pose: CameraPose) -> None:
    """A camera must see the measurement volume: the wand's box and the subject, in front and inside the picture."""
    from itertools import product

    from ..errors import ParameterError

    c, h = wand_centre(cfg), WAND_HALF_EXTENT_M
    pts = np.array([c + np.array(s) * h for s in product((-1, 1), repeat=3)]
                   + [np.asarray(cfg.ankle_position_m) + np.array([0.0, 0.0, z]) for z in (0.3, 1.0, 1.5)])
    depth = pose.to_camera(pts)[:, 2]
    uv = project(pts, model, pose)
    inside = (depth > 0.2) & (uv[:, 0] >= 0) & (uv[:, 0] < model.width) & (uv[:, 1] >= 0) & (uv[:, 1] < model.height)
    if inside.mean() < 0.6:
        raise ParameterError(f"camera_rig[{i}]", f"camera {i + 1} at {list(cfg.camera_rig[i][0])} aimed at "
                             f"{list(cfg.camera_rig[i][1])} sees only {int(inside.sum())} of {len(pts)} points of the "
                             "measurement volume; aim it at the subject and the wand's sweep")


def _led_positions(trial: SynthTrial, t: Array, exposure_s: float) -> dict[str, tuple[Array, Array]]:
    """Every LED's ship-frame position (n, 3) and lit fraction (n,) in fields exposed ``exposure_s`` about ``t``."""
    cfg, tl = trial.config, trial.timeline
    n = t.size
    exp = np.array
    out: dict[str, tuple[Array, Array]] = {}
    out["sync"] = (np.repeat(np.asarray(cfg.sync_led_m)[None], n, 0),
                   exp([lit_fraction(x, tl.sync, exposure_s=exposure_s) for x in t]))
    out["switch"] = (np.repeat(np.asarray(cfg.switch_led_m)[None], n, 0),
                     exp([lit_fraction(x, tl.switch, exposure_s=exposure_s) for x in t]))
    out["wand"] = (wand_path(t, *tl.wand, wand_centre(cfg), WAND_HALF_EXTENT_M),
                   exp([lit_fraction(x, (tl.wand,), exposure_s=exposure_s) for x in t]))
    n_axis = np.asarray(trial.geometry["sway_axis"])
    h = float(trial.model["body"]["h"])
    sway = trial.truth["sway"]
    g = trial.gamma_spline(np.clip(t, sway.t[0], sway.t[-1]))
    offset = 0.12 * n_axis + np.array([0.0, 0.0, h])  # on the hip, towards the cameras, at CoM height
    pos = np.asarray(cfg.ankle_position_m)[None] + np.einsum("nij,j->ni", axis_rotation(n_axis, g), offset)
    out["subject"] = (pos, exp([lit_fraction(x, (tl.subject,), exposure_s=exposure_s) for x in t]))
    return out


def camera_scenes(trial: SynthTrial, cam: CameraTruth, *, start: int = 0, stop: int | None = None) -> Iterator[
        tuple[FieldScene, dict[str, tuple[float, float, float]]]]:
    """Field scenes of one camera in temporal order, each with the true image position of every lit LED.

    Yields ``(scene, truth)`` with ``truth[led] = (x, y, exposure)`` in full-frame pixels.
    """
    n_fields = 2 * cam.n_frames if stop is None else min(2 * cam.n_frames, stop)
    chunk = 500
    f = cam.model.fx
    for k0 in range(start, n_fields, chunk):
        k = np.arange(k0, min(k0 + chunk, n_fields))
        t_dev = k * cam.field_period_s
        t = cam.clock.to_trial(t_dev)
        exposure = cam.field_period_s  # the auto shutter (one field period; the clock's ppm rate error aside)
        leds = _led_positions(trial, t, exposure)
        leds_m = _led_positions(trial, t - 0.001, exposure)
        leds_p = _led_positions(trial, t + 0.001, exposure)
        per: list[list[tuple[str, Blob]]] = [[] for _ in k]
        for name, (pos, lit) in leds.items():
            on = lit > 0
            if not on.any():
                continue
            uv = project(pos[on], cam.model, cam.pose)
            v = (project(leds_p[name][0][on], cam.model, cam.pose) - project(leds_m[name][0][on], cam.model,
                                                                             cam.pose)) / 0.002
            depth = cam.pose.to_camera(pos[on])[:, 2]
            for j, idx in enumerate(np.flatnonzero(on)):
                x, y = float(uv[j, 0]), float(uv[j, 1])
                if depth[j] <= 0.1 or not (2 <= x <= cam.model.width - 3 and 2 <= y <= cam.model.height - 3):
                    continue
                r_px = max(1.8, 2.0 * f * LED_RADIUS_M / depth[j])
                per[idx].append((name, Blob(x, y, r_px, 210.0, float(lit[idx]), float(v[j, 0]), float(v[j, 1]))))
        for i in range(len(k)):
            blobs = tuple(b for _, b in per[i])
            yield FieldScene(float(t_dev[i]), blobs), {nm: (b.x, b.y, b.exposure) for nm, b in per[i]}
