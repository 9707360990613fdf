"""Fixtures for the report tests: Debian's Chromium driven over the DevTools protocol, and a full set of inputs.

The browser speaks the DevTools protocol over a pipe (``--remote-debugging-pipe``:
JSON messages separated by NUL bytes, commands on the child's fd 3, replies
and events on its fd 4), so no websocket client is needed.
"""

from __future__ import annotations

import base64
import contextlib
import functools
import json
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars", "--mute-audio", "--remote-debugging-pipe",
)


def _install_chromium() -> None:
    """``apt-get update && apt-get install -y chromium``; fail the test (never skip) with the reason."""
    if shutil.which("apt-get") is None:
        pytest.fail(f"{CHROMIUM} is missing and there is no apt-get to install Debian's chromium package")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for cmd in (["apt-get", "update"], ["apt-get", "install", "-y", "chromium"]):
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
        except (OSError, subprocess.TimeoutExpired) as err:
            pytest.fail(f"installing chromium: {' '.join(cmd)} failed: {err}")
        if r.returncode != 0:
            tail = (r.stderr or r.stdout).strip().splitlines()[-5:]
            pytest.fail(f"installing chromium: {' '.join(cmd)} exited {r.returncode}: {' | '.join(tail)}")
    if not CHROMIUM.exists():
        pytest.fail(f"apt-get installed chromium but {CHROMIUM} is still missing")


@pytest.fixture(scope="session")
def chromium() -> Path:
    """Path of Debian's chromium, installed with apt-get when missing."""
    if not CHROMIUM.exists():
        _install_chromium()
    return CHROMIUM


class Browser:
    """One headless Chromium with a fresh profile, one page, every console/network event recorded."""

    def __init__(self, exe: Path, *, width: int = 1280, height: int = 900) -> None:
        self.profile = tempfile.mkdtemp(prefix="trialproc-chromium-")
        to_child_r, self._w = os.pipe()
        self._r, from_child_w = os.pipe()

        def _fds() -> None:  # in the child: the protocol wants the pipes on fds 3 and 4
            a, b = os.dup(to_child_r), os.dup(from_child_w)  # above 4 already, so 3 and 4 can be overwritten
            os.dup2(a, 3)
            os.dup2(b, 4)

        # stderr to a file: a pipe nobody reads could fill up and stall the browser
        self._log = open(os.path.join(self.profile, "stderr.log"), "wb")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [str(exe), *FLAGS, f"--user-data-dir={self.profile}", f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._log, preexec_fn=_fds,
            pass_fds=(3, 4),  # kept open by subprocess after _fds ran
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict[str, Any]] = []
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.page_id = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable", on_page=True)
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}, on_page=True)

    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buf:
            if time.monotonic() > deadline:
                raise TimeoutError("no DevTools message from chromium in time")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                err = Path(self._log.name).read_text(errors="replace")[-800:]
                raise RuntimeError(f"chromium closed the DevTools pipe: {err}")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        out: dict[str, Any] = json.loads(msg)
        return out

    def call(self, method: str, params: dict[str, Any] | None = None, *, on_page: bool = False,
             timeout_s: float = 60.0) -> dict[str, Any]:
        """Send one command and wait for its reply (events meanwhile go to :attr:`events`)."""
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if on_page:
            msg["sessionId"] = self.page_id
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        while True:
            m = self._read_message(deadline)
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                res: dict[str, Any] = m.get("result", {})
                return res
            if "method" in m:
                self.events.append(m)

    def wait_event(self, method: str, timeout_s: float = 60.0) -> dict[str, Any]:
        """Wait for an event (or return it if it came already)."""
        for e in self.events:
            if e["method"] == method:
                return e
        deadline = time.monotonic() + timeout_s
        while True:
            m = self._read_message(deadline)
            if "method" in m:
                self.events.append(m)
                if m["method"] == method:
                    return m

    def open(self, path: Path) -> None:
        """Load a local file and wait for its load event."""
        self.events.clear()
        self.call("Page.navigate", {"url": path.resolve().as_uri()}, on_page=True)
        self.wait_event("Page.loadEventFired")

    def evaluate(self, expression: str) -> Any:
        """Value of a JavaScript expression in the page (JSON-serialisable)."""
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True}, on_page=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"evaluate: {r['exceptionDetails']}")
        return r["result"].get("value")

    def screenshot(self, clip: dict[str, float] | None = None) -> np.ndarray:
        """PNG of a page rectangle (CSS px, page coordinates) or the whole page, as an RGB array."""
        import cv2

        if clip is None:
            size = self.call("Page.getLayoutMetrics", on_page=True)["cssContentSize"]
            clip = {"x": 0, "y": 0, "width": size["width"], "height": size["height"]}
        r = self.call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                                                 "clip": {**clip, "scale": 1}}, on_page=True)
        img = cv2.imdecode(np.frombuffer(base64.b64decode(r["data"]), np.uint8), cv2.IMREAD_COLOR)
        return np.asarray(img[:, :, ::-1])

    def problems(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries seen since the last :meth:`open`."""
        out = []
        for e in self.events:
            p = e.get("params", {})
            if e["method"] == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                out.append(f"exception: {d.get('text', '')} {d.get('exception', {}).get('description', '')}")
            elif e["method"] == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append("console: " + " ".join(str(a.get("value", a.get("description", ""))) for a in p["args"]))
            elif e["method"] == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append("log: " + str(p["entry"].get("text", "")))
        return out

    def requests(self) -> list[str]:
        """URLs the page asked for since the last :meth:`open`."""
        return [e["params"]["request"]["url"] for e in self.events if e["method"] == "Network.requestWillBeSent"]

    def close(self) -> None:
        with contextlib.suppress(RuntimeError, TimeoutError, OSError):
            self.call("Browser.close", timeout_s=10)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)
        self._log.close()
        shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture
def browser(chromium: Path) -> Iterator[Browser]:
    """A fresh headless Chromium (own profile) for one test."""
    b = Browser(chromium)
    try:
        yield b
    finally:
        b.close()


# ---------------------------------------------------------------- hand-made inputs for every section

#: the delay and gain of the "simulated" sway against the "measured" one in :func:`make_inputs`
SIM_DELAY_S = 0.25
SIM_GAIN = 0.9
CAMERAS = ("cam1", "cam2", "cam3")


def _stream(t: np.ndarray, cols: dict[str, np.ndarray], units: dict[str, str], source: str) -> Any:
    from trialproc.types import Stream

    return Stream.from_arrays(t, cols, units, frame="ship", source=source)


def _ship(t: np.ndarray, rng: np.random.Generator, noise: float) -> dict[str, np.ndarray]:
    w = 2 * np.pi * np.array([0.2, 0.31])
    roll = 0.05 * np.sin(w[0] * t) + 0.02 * np.sin(w[1] * t + 1.0)
    pitch = 0.015 * np.sin(w[1] * t + 0.3)
    cols = {"roll": roll, "pitch": pitch, "yaw": 0.01 * np.sin(0.05 * t)}
    for k, a in (("acc_x", 0.1), ("acc_y", 0.4), ("acc_z", 0.6)):
        cols[k] = a * np.sin(w[0] * t + len(k)) + noise * rng.standard_normal(len(t))
    return cols


def build_inputs(rng: np.random.Generator, *, duration_s: float = 30.0, rate_hz: float = 100.0,
                moved: bool = False, sync_sigma_s: float = 0.003) -> Any:
    """A ReportInputs with data for every section, made here (no files), following the stages' contract."""
    from trialproc.report.build import ReportInputs
    from trialproc.types import Damage, DamageEntry

    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    su = {"roll": "rad", "pitch": "rad", "yaw": "rad", "acc_x": "m/s^2", "acc_y": "m/s^2", "acc_z": "m/s^2"}
    streams: dict[str, Any] = {
        "ship_at_subject": _stream(t, _ship(t, rng, 0.0), su, "ship_at_subject"),
        "ship_at_subject_unfiltered": _stream(t, _ship(t, rng, 0.15), su, "ship_at_subject_unfiltered"),
        "ship_at_sensor": _stream(t, _ship(t, rng, 0.0), su, "ship_at_sensor"),
    }
    t_gap = np.delete(t, np.arange(500, 530))  # one gap of 0.31 s in the person IMU
    streams["imu_ship"] = _stream(t, {"acc_x": rng.standard_normal(len(t))}, {"acc_x": "m/s^2"}, "ship")
    streams["imu_person"] = _stream(t_gap, {"acc_x": rng.standard_normal(len(t_gap))}, {"acc_x": "m/s^2"}, "person")
    alpha = 0.03 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * np.sin(2 * np.pi * 0.11 * t + 0.5)
    alpha_meas = alpha + 0.002 * rng.standard_normal(len(t))
    sim = SIM_GAIN * np.interp(t - SIM_DELAY_S, t, alpha)
    phi = streams["ship_at_subject"].column("roll")
    tv = np.arange(0.0, duration_s, 0.02)  # video fields
    streams["alpha_measured"] = _stream(t, {"alpha": alpha_meas}, {"alpha": "rad"}, "alpha_measured")
    streams["phi"] = _stream(t, {"phi": phi}, {"phi": "rad"}, "phi")
    gamma = np.interp(tv, t, alpha - phi) + 0.004 * rng.standard_normal(len(tv))
    streams["gamma_video"] = _stream(tv, {"gamma": gamma}, {"gamma": "rad"}, "gamma_video")
    streams["simulation"] = _stream(t, {"alpha": sim, "gamma": sim - phi, "torque": 50 * sim},
                                    {"alpha": "rad", "gamma": "rad", "torque": "N m"}, "simulation")
    onsets = [2.0, 9.0, 17.0, 25.0]
    for k, cam in enumerate(CAMERAS):
        on = np.zeros(len(tv))
        for o in onsets:
            on[(tv >= o + 0.01 * k) & (tv < o + 1.0 + 0.01 * k)] = 1.0
        inten = 40 + 180 * on + 5 * rng.standard_normal(len(tv))
        streams[f"led_{cam}"] = _stream(tv, {"x": 300 + 0 * tv, "y": 200 + 0 * tv, "intensity": inten, "on": on},
                                        {"x": "px", "y": "px", "intensity": "1", "on": "1"}, f"led_{cam}")
        dx, dy = 0.3 * rng.standard_normal(len(tv)), 0.3 * rng.standard_normal(len(tv))
        if moved and cam == "cam2":
            dx[tv > 15.0] += 4.0
        streams[f"residuals_{cam}"] = _stream(tv, {"dx": dx, "dy": dy}, {"dx": "px", "dy": "px"}, f"residuals_{cam}")
    acc_truth = np.stack([0.5 * np.sin(2 * np.pi * 0.5 * tv), 0.3 * np.cos(2 * np.pi * 0.5 * tv), 9.81 + 0 * tv], 1)
    eul_truth = np.stack([0.1 * np.sin(2 * np.pi * 0.2 * tv), 0.05 * np.cos(2 * np.pi * 0.2 * tv), 0.2 + 0 * tv], 1)
    plate: dict[str, np.ndarray] = {}
    for src, noise in (("imu", 0.02), ("video", 0.2)):
        for j, a in enumerate("xyz"):
            plate[f"acc_{a}_{src}"] = acc_truth[:, j] + noise * rng.standard_normal(len(tv))
        for j, n in enumerate(("roll", "pitch", "yaw")):
            plate[f"{n}_{src}"] = eul_truth[:, j] + 0.05 * noise * rng.standard_normal(len(tv))
    chans = {}
    for name in ("acc_x", "acc_y", "acc_z", "roll", "pitch", "yaw"):
        d = plate[f"{name}_imu"] - plate[f"{name}_video"]
        chans[name] = {"bias": float(d.mean()), "rms": float(np.sqrt(np.mean(d**2))), "std": float(d.std()),
                       "corr": float(np.corrcoef(plate[f"{name}_imu"], plate[f"{name}_video"])[0, 1]), "n": len(d),
                       "unit": "m/s^2" if name.startswith("acc") else "rad"}
    from trialproc.types import Stream

    # as ImuVideoResult.to_stream() makes it: both sides per video frame, the key figures in meta["summary"]
    streams["imu_video"] = Stream.from_arrays(tv, plate, {k: ("m/s^2" if k.startswith("acc") else "rad")
                                                          for k in plate}, frame="sensor", source="imu_video",
                                              meta={"summary": chans})
    # what the posture stage writes: the measured alpha band-passed like the deck motion and the simulated one on
    # common instants, and the agreement computed from exactly these (trialproc.posture.trial.analyse_posture)
    from trialproc.filters import bandpass
    from trialproc.validation.compare import compare_signals

    meas_bp = bandpass(streams["alpha_measured"], low_hz=0.05, high_hz=2.0).column("alpha")
    agreement = compare_signals(meas_bp, sim, dt=1.0 / rate_hz, max_lag_s=2.0).to_dict()
    comparison = {"band_hz": [0.05, 2.0], "filter": "ideal", "filter_order": 4, "max_lag_s": 2.0}
    streams["alpha_compared"] = Stream.from_arrays(
        t, {"alpha_measured": meas_bp, "alpha_simulated": sim}, {"alpha_measured": "rad", "alpha_simulated": "rad"},
        frame="sway:port", source="posture:compared", meta={"agreement": agreement, **comparison})
    # what the mii stage writes: the personnel criteria of the deck motion at the subject
    from trialproc.validation.criteria import check_nordforsk_task, check_record, motion_statistics

    st = motion_statistics(streams["ship_at_subject"])
    criteria = [c.to_dict() for c in check_record(streams["ship_at_subject"], standard="stanag4154")
                + check_nordforsk_task("heavy_manual", vertical_acc_rms=st["vertical_acc_rms"],
                                       lateral_acc_rms=st["lateral_acc_rms"], roll_rms_rad=st["roll_rms_rad"])]
    dmg = Damage("person_xbus.mtb", 2970, {"counter_gap": DamageEntry(1, 12040, "byte"),
                                           "bad_checksum": DamageEntry(2, 4410, "byte")}).to_dict()
    stab = {c: {"moved": moved and c == "cam2", "change_s": 15.0 if moved and c == "cam2" else None,
                "shift_px": 4.0 if moved and c == "cam2" else 0.1} for c in CAMERAS}
    summary = {
        "_run": {"stages": {"ingest_imu": {"status": "done"}, "deck_motion": {"status": "done"},
                            "video_leds": {"status": "done"}, "sync": {"status": "done"},
                            "posture": {"status": "done"}, "mii": {"status": "skipped", "reason": "no observers"}}},
        "ingest_imu": {"imus": {
            "ship": {"file": "ship_mtig.txt", "format": "xsens-ascii", "devices": ["00500A1B"], "samples": len(t),
                     "rate_hz": rate_hz, "t_first_s": 0.0, "t_last_s": float(t[-1]), "columns": ["acc_x"],
                     "gaps": 0, "longest_step_s": 1.0 / rate_hz, "damage": Damage("ship_mtig.txt", len(t)).to_dict()},
            "person": {"file": "person_xbus.mtb", "format": "xbus-master/mtdata", "devices": ["00300A02"],
                       "samples": len(t_gap), "rate_hz": rate_hz, "t_first_s": 0.0, "t_last_s": float(t[-1]),
                       "columns": ["acc_x"], "gaps": 1, "longest_step_s": 31.0 / rate_hz, "damage": dmg}}},
        "deck_motion": {"band_hz": [0.05, 2.0], "filter": "ideal",
                        "ship_at_subject": {"roll": 0.038, "pitch": 0.011, "acc_x": 0.07, "acc_y": 0.28, "acc_z": 0.42},
                        "ship_at_sensor": {"roll": 0.038, "pitch": 0.011, "acc_x": 0.08, "acc_y": 0.30, "acc_z": 0.45}},
        "video_leds": {"cameras": {c: {"fields": len(tv), "led_fields": int(len(tv) * 0.9), "no_led": len(tv) // 10,
                                       "dropped_frames": 1 if c == "cam3" else 0, "field_order": "tff",
                                       "onsets_s": onsets, "offsets_s": [o + 1 for o in onsets],
                                       "damage": {"source": c, "good": len(tv), "damaged": 0, "kinds": {}}}
                                   for c in CAMERAS}},
        "sync": {"reference": "ship", "max_offset_sigma_s": sync_sigma_s,
                 "events": [{"device": d, "kind": "led", "t_device": o + 0.5, "t_trial": o,
                             "residual_s": 0.004 * rng.standard_normal()} for d in CAMERAS for o in onsets]
                 + [{"device": "person", "kind": "switch", "t_device": 3.2, "t_trial": 3.1, "residual_s": 0.001}]},
        "orientation": {"sigma0_px": 0.41, "reprojection_rms_px": 0.38, "n_points": 4200, "n_outliers": 12,
                        "any_camera_moved": moved, "stability": stab,
                        "intrinsics": {c: {"fx": 1650.0, "fy": 1652.0, "cx": 960.0, "cy": 540.0, "k1": -0.12,
                                           "k2": 0.03, "p1": 0.0, "p2": 0.0, "k3": 0.0, "rms_px": 0.21,
                                           "source": f"{c}/2010-06-01.toml"} for c in CAMERAS}},
        "angles": {"alpha_gamma_phi": {"rms_rad": 0.0045, "mean_rad": 0.001, "max_abs_rad": 0.015, "n": len(tv)},
                   "pendulum": {"flagged": False, "max_out_of_plane_rad": 0.02}},
        "posture": {"agreement": agreement, "comparison": comparison,
                    "identification": {"parameters": [
                        {"name": "wn", "value": 2.02, "sigma": 0.11, "identifiable": True},
                        {"name": "zeta", "value": 1.06, "sigma": 0.2, "identifiable": True},
                        {"name": "delay_s", "value": 0.12, "sigma": 0.4, "identifiable": False}],
                        "rmse": 0.011, "fit_percent": 44.0}},
        "mii": {"table": [
            {"model": "graham", "estimator": "rice", "count": 1, "per_minute": 0.4, "risk": "possible"},
            {"model": "boccadamo", "estimator": "rice", "count": 2, "per_minute": 0.7, "risk": "probable"},
            {"model": "active", "estimator": "simulation", "count": 0, "per_minute": 0.0, "risk": "negligible"}],
                "graham_per_minute": 0.4, "observed": 1, "notes": ["Tipping about the shoe edge, mu 0.7."],
                "criteria": criteria},
    }
    sync = {"reference": "ship", "clocks": {
        d: {"offset_s": -0.5 + 0.01 * k, "rate": 1.0 + 2e-5 * k, "offset_sigma_s": sync_sigma_s * (0.5 + 0.25 * k),
            "rate_sigma": 1e-6, "events": [{"t_device": o + 0.5, "t_trial": o} for o in onsets]}
        for k, d in enumerate(("ship", "person", *CAMERAS))}}
    ankle = np.array([2.0, -0.1, 0.9])
    cam_pos = {"cam1": [4.3, 1.6, 3.0], "cam2": [4.1, -2.2, 2.9], "cam3": [0.2, -2.4, 3.1]}
    orientation = {"sigma0_px": 0.41, "reprojection_rms_px": 0.38, "n_points": 4200, "n_outliers": 12, "cameras": {
        c: {"R_ship_from_camera": look_at(cam_pos[c], ankle + [0.0, 0.0, 1.0]).tolist(), "position_m": cam_pos[c],
            "position_sigma_m": [0.002, 0.003, 0.001], "rotation_sigma_rad": [0.001, 0.002, 0.001],
            "intrinsics": {"fx": 1650.0, "fy": 1652.0, "cx": 960.0, "cy": 540.0, "width": 1920, "height": 1080}}
        for c in CAMERAS}}
    manifest = {"trial": {"id": "handmade", "date": "2010-06-12", "notes": "made in the test"},
                "subject": {"mass_kg": 77.3, "height_m": 1.754, "facing": "port", "ankle_position_m": ankle.tolist()},
                "ship": {"name": "San Gaetano", "length_m": 16.3},
                "imu": [{"id": "ship", "position_m": [1.1, 0.35, 0.9]}, {"id": "person"}],
                "camera": [{"id": c} for c in CAMERAS],
                "model": {"wn": 2.02, "zeta": 1.06, "ff_kp_frac": 0.3, "ff_kd_frac": 0.95},
                "orientation": {"reference_points": [{"name": "switch", "position_m": [1.5, -0.55, 2.1]},
                                                     {"name": "sync", "position_m": [2.6, 0.7, 2.45]}]}}
    static_com = _static_capture(streams, rng, ankle)
    _add_sway_outputs(streams, summary, t, alpha_meas, tv, rng)
    provenance = {"inputs": {"trial.toml": {"sha256": "ab" * 32, "bytes": 2146}},
                  "versions": {"trialproc": "test", "numpy": np.__version__},
                  "parameters": {"processing": {"band_hz": [0.05, 2.0], "filter": "ideal"}, "pipeline": "onboard"}}
    return ReportInputs("handmade", summary, streams, manifest, sync, orientation, "test", static_com=static_com,
                        provenance=provenance)


def look_at(position: Any, target: Any) -> np.ndarray:
    """``R_ship_from_camera`` of a camera at ``position`` looking at ``target`` (image x right, y down, z ahead)."""
    z = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


#: markers of the hand-made static capture: (name, offset from the ankles' midpoint, m: along y, x, z)
_MARKERS = (("l_ankle", -0.1, 0.0, 0.07), ("r_ankle", 0.1, 0.0, 0.07), ("l_knee", -0.1, 0.0, 0.5),
            ("r_knee", 0.1, 0.0, 0.5), ("l_hip", -0.12, 0.0, 0.92), ("r_hip", 0.12, 0.0, 0.92),
            ("l_shoulder", -0.2, 0.0, 1.45), ("r_shoulder", 0.2, 0.0, 1.45), ("c7", 0.0, -0.05, 1.5),
            ("l_ear", -0.07, 0.0, 1.6), ("r_ear", 0.07, 0.0, 1.6))


def _static_capture(streams: dict[str, Any], rng: np.random.Generator, ankle: np.ndarray) -> dict[str, Any]:
    """The static_markers stream and static_com.json of a subject standing at ``ankle`` facing port; the LED
    points the triangulate stage writes (points3d_led) about the subject."""
    tf = np.arange(0.0, 2.0, 0.04)
    cols, units = {}, {}
    for name, lat, fwd, up in _MARKERS:
        for a, v in zip("xyz", (ankle[0] + lat, ankle[1] + fwd, ankle[2] - 0.07 + up), strict=True):
            cols[f"{name}_{a}"] = v + 0.002 * rng.standard_normal(len(tf))
            units[f"{name}_{a}"] = "m"
    streams["static_markers"] = _stream(tf, cols, units, "static_markers")
    led = ankle + [0.5, 0.3, 1.2] + 0.4 * rng.standard_normal((200, 3))
    streams["points3d_led"] = _stream(np.linspace(0, 20, 200), {a: led[:, j] for j, a in enumerate("xyz")},
                                      dict.fromkeys("xyz", "m"), "points3d_led")
    com = [float(ankle[0]), float(ankle[1]), float(ankle[2] + 0.97)]
    return {"com_m": com, "com_height_m": 1.03, "com_height_above_ankles_m": 0.97, "label_fit_rms_m": 0.009,
            "n_frames": len(tf), "n_valid_frames": len(tf), "missing_markers": {}}


def _add_sway_outputs(streams: dict[str, Any], summary: dict[str, Any], t: np.ndarray, alpha: np.ndarray,
                      tv: np.ndarray, rng: np.random.Generator) -> None:
    """What the angles, posture and mii stages add: the CoM point in the sway plane (gamma_video's inplane_m,
    oop_m), the body and the designed gains, the observed and predicted interruptions."""
    from trialproc.posture import anthropometry
    from trialproc.posture.design import design_controller

    g = streams["gamma_video"]
    h = 0.97
    inplane = h * np.sin(g.column("gamma"))
    oop = 0.12 + 0.002 * rng.standard_normal(len(tv))
    streams["gamma_video"] = _stream(tv, {"gamma": g.column("gamma"), "inplane_m": inplane, "oop_m": oop,
                                          "height_m": h + 0 * tv},
                                     {"gamma": "rad", "inplane_m": "m", "oop_m": "m", "height_m": "m"}, "gamma_video")
    body = anthropometry(77.3, 1.754)
    d = design_controller(body, wn=2.02, zeta=1.06)
    summary["posture"]["body"] = body.to_dict()
    summary["posture"]["gains"] = {"K_P": d.K_P, "K_D": d.K_D, "K_I": d.K_I, "K_Pff": d.K_Pff, "K_Dff": d.K_Dff}
    from trialproc.validation.mii_compare import detect_interruptions

    obs = detect_interruptions(t, alpha)
    summary["mii"]["comparison"] = {
        "duration_s": float(t[-1] - t[0]), "match_window_s": 2.0,
        "observed": {"source": "alpha", "count": len(obs), "rate_per_min": 60 * len(obs) / float(t[-1]),
                     "times_s": obs.tolist()},
        "predicted": {"graham": {"count": 1, "rate_per_min": 0.4, "hits": 1, "misses": max(0, len(obs) - 1),
                                 "false_alarms": 0, "times_s": [float(obs[0]) if len(obs) else 5.0]}}}



@pytest.fixture(scope="session")
def full_inputs() -> Any:
    """Inputs for every section of the report (90 s, the length of a thesis trial, 100 Hz, three cameras).

    Shared by the whole test run, never mutated.
    """
    return build_inputs(np.random.default_rng(20100612), duration_s=90.0)


@pytest.fixture(scope="session")
def full_report(full_inputs: Any) -> Any:
    """:func:`trialproc.report.build.build_report` of :func:`full_inputs`, built once."""
    from trialproc.report.build import build_report

    return build_report(full_inputs)


@pytest.fixture
def make_inputs(rng: np.random.Generator) -> Any:
    """``make_inputs(**options)``: :func:`build_inputs` with the test's seeded generator."""
    return functools.partial(build_inputs, rng)


# ---------------------------------------------------------------- a trial processed by the real pipeline


IMU_ONLY_STAGES = ("ingest_imu", "deck_motion", "posture", "mii", "export_mcap", "report")


@pytest.fixture
def imu_only_trial(tmp_path: Path, imu_only_trial_writer: Any) -> Path:
    """A trial folder with the sample trial's ship IMU alone (not processed)."""
    trial = tmp_path / "trial"
    imu_only_trial_writer(trial, stages=IMU_ONLY_STAGES)
    return trial


@pytest.fixture
def processed_imu_trial(imu_only_trial: Path) -> Path:
    """:func:`imu_only_trial` processed by ``trialproc process`` (IMU stages, model, MII, MCAP, report)."""
    from trialproc.cli import main

    pipe = imu_only_trial.parent / f"{imu_only_trial.name}.pipeline.toml"
    assert main(["process", str(imu_only_trial), "--pipeline", str(pipe), "--quiet"]) == 0
    return imu_only_trial
