"""Synchronisation end to end through the pipeline's path: rendered + encoded camera videos, person and ship IMUs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from trialproc.errors import ParameterError, SyncError
from trialproc.io.video import Field, iter_fields
from trialproc.sync.trial import SyncOptions, sync_cameras, sync_trial
from trialproc.synth.render import Background, Blob, FieldRenderer
from trialproc.types import Stream
from trialproc.video.led import LedTrack, track_leds

pytestmark = pytest.mark.video

#: trial clock = offset + rate * camera clock
CAMS = {
    "cam1": (0.0123, 1 + 30e-6, "tff", ".mts"),
    "cam2": (-0.2371, 1 - 20e-6, "bff", ".mp4"),
    "cam3": (0.1313, 1 + 5e-6, "tff", ".avi"),
}
LED = [(0.6137, 1.8322), (2.4711, 3.3046)]
PERSON = (-5.0, 1 + 10e-6)  # the person IMU's clock started 5 s before the trial clock


def _ship_rate(t: np.ndarray) -> np.ndarray:
    return np.stack([
        0.05 * np.sin(0.55 * t) + 0.02 * np.sin(1.31 * t + 1.0),
        0.03 * np.sin(0.83 * t + 0.4) + 0.01 * np.sin(0.37 * t),
        0.01 * np.sin(0.37 * t + 2.0) + 0.004 * np.sin(1.31 * t),
    ], axis=1)  # fmt: skip


def _imu_streams(rng: np.random.Generator) -> tuple[Stream, Stream]:
    t_ship = np.arange(0.0, 300.0, 0.01)
    acc = np.tile([0.0, 0.0, 9.81], (t_ship.size, 1))
    g = _ship_rate(t_ship) + rng.normal(0, 1e-3, (t_ship.size, 3))
    units = {**{f"acc_{a}": "m/s^2" for a in "xyz"}, **{f"gyr_{a}": "rad/s" for a in "xyz"}}
    cols = {
        **{f"acc_{a}": acc[:, i] for i, a in enumerate("xyz")},
        **{f"gyr_{a}": g[:, i] for i, a in enumerate("xyz")},
    }
    ship = Stream.from_arrays(t_ship, cols, units, frame="sensor:ship", source="ship")
    t_p = np.arange(0.0, 290.0, 0.01)
    trial = PERSON[0] + PERSON[1] * t_p
    acc_p = np.tile([0.0, 0.0, 9.81], (t_p.size, 1)) + rng.normal(0, 0.05, (t_p.size, 3))
    for on, _ in LED:  # the switch hits the MTx as it turns the LED on
        dt = trial - on
        acc_p[:, 2] += 40 * np.where(dt < 0, 0, np.where(dt < 0.004, dt / 0.004, np.exp(-np.clip(dt, 0, None) / 0.01)))
    g_p = _ship_rate(trial) + rng.normal(0, 2e-3, (t_p.size, 3))
    cols_p = {
        **{f"acc_{a}": acc_p[:, i] for i, a in enumerate("xyz")},
        **{f"gyr_{a}": g_p[:, i] for i, a in enumerate("xyz")},
    }
    person = Stream.from_arrays(t_p, cols_p, units, frame="sensor:mtx", source="person")
    return ship, person


@pytest.fixture(scope="module")
def tracks(make_clip) -> dict[str, LedTrack]:
    out = {}
    for cam, (offset, rate, order, ext) in CAMS.items():
        path, _ = make_clip(f"sync_{cam}", order, ext, n_fields=200, on=LED, offset_s=offset, rate=rate)
        track, dmg = track_leds(iter_fields(path), source=cam)
        assert dmg.count("no_led") == 0
        out[cam] = replace(track, width=320, height=240)  # the clips' size (tests/video/conftest.py)
    return out


@pytest.fixture(scope="module")
def CAMS_T0(tracks) -> dict[str, float]:  # noqa: N802
    """First field instant of each file: an MPEG-TS clock starts at 1.48 s, and that belongs to the camera clock."""
    return {cam: float(tr.t_device[0]) for cam, tr in tracks.items()}


def _truth_trial(cam: str, t_dev: float, t0: dict[str, float]) -> float:
    offset, rate, _, _ = CAMS[cam]
    return offset + rate * (t_dev - t0[cam])


def test_camera_offsets_from_led_events_within_2_ms(tracks, CAMS_T0) -> None:  # noqa: N803
    maps = sync_cameras(tracks, reference_camera="cam1")
    errs = []
    for cam in ("cam2", "cam3"):
        for t_rel in (0.5, 2.0, 3.5):
            t_dev = CAMS_T0[cam] + t_rel
            t_ref_true = CAMS_T0["cam1"] + (_truth_trial(cam, t_dev, CAMS_T0) - CAMS["cam1"][0]) / CAMS["cam1"][1]
            errs.append(float(maps[cam].to_trial(t_dev)) - t_ref_true)
        assert len(maps[cam].events) == 4
    rms = float(np.sqrt(np.mean(np.square(errs))))
    print(f"camera offset RMS error {rms * 1e3:.3f} ms")
    assert rms <= 2e-3
    assert all(m.offset_sigma_s > 0 for c, m in maps.items() if c != "cam1")


def test_sync_trial_maps_every_device_onto_the_ship_clock(tracks, CAMS_T0, rng) -> None:  # noqa: N803
    ship, person = _imu_streams(rng)
    res = sync_trial(ship, {"person": person}, tracks, person, options=SyncOptions(max_lag_s=6.0))
    assert res.reference == "ship" and set(res.clocks) == {"ship", "person", "cam1", "cam2", "cam3"}
    p = res.clocks["person"]
    assert float(p.to_trial(100.0)) == pytest.approx(PERSON[0] + PERSON[1] * 100.0, abs=5e-3)
    for cam in CAMS:
        t_dev = CAMS_T0[cam] + 2.0
        # the switch is timed on a 100-Hz IMU: about half a sample, plus the person-to-ship lag
        assert float(res.clocks[cam].to_trial(t_dev)) == pytest.approx(_truth_trial(cam, t_dev, CAMS_T0), abs=1e-2)
    knocks = [e for e in res.events if e.kind == "switch"]
    assert [e.imu_t_trial for e in knocks] == pytest.approx([on for on, _ in LED], abs=1e-2)
    assert sorted({e.device for e in res.events if e.kind != "switch"}) == ["cam2", "cam3"]
    with pytest.raises(ParameterError, match="switch_imu: is needed"):
        sync_trial(ship, {"person": person}, tracks, options=SyncOptions(max_lag_s=6.0))
    with pytest.raises(SyncError, match="no switch spike in the ship IMU"):
        sync_trial(ship, {"person": person}, tracks, ship, switch_on="ship", options=SyncOptions(max_lag_s=6.0))


def _track(on: np.ndarray, source: str) -> LedTrack:
    n = on.size
    x = np.where(on, 100.0, np.nan)
    return LedTrack(0.02 * np.arange(n), (np.arange(n) % 2).astype(np.int8), x, x, x, on, np.zeros(n, np.uint8),
                    source=source)  # fmt: skip


def test_led_never_seen_seen_in_some_cameras_or_seen_continuously() -> None:
    off = np.zeros(50, bool)
    blink = off.copy()
    blink[10:30] = True
    r = FieldRenderer(120, 160, Background(level=30), noise_sigma=1.5, seed=21)
    fields = (
        Field(r.render_field([Blob(80, 60, 4.0, 160)], k % 2), 0.02 * k, k % 2, k, k // 2, k % 2) for k in range(30)
    )
    always, _ = track_leds(fields, source="cam3")
    assert always.on.all() and always.onsets == () and always.offsets == ()
    b = _track(blink, "cam1")
    b = LedTrack(b.t_device, b.parity, b.x, b.y, b.intensity, b.on, b.flags, (0.2,), (0.6,), "cam1")
    with pytest.raises(SyncError, match="LED never seen in any camera"):
        sync_cameras({"cam1": _track(off, "cam1"), "cam2": _track(off, "cam2")})
    with pytest.raises(SyncError, match=r"LED never seen in camera\(s\) cam2 but seen in cam1"):
        sync_cameras({"cam1": b, "cam2": _track(off, "cam2")})
    with pytest.raises(SyncError, match=r"LED seen in every field of camera\(s\) cam3: no on/off event"):
        sync_cameras({"cam1": b, "cam3": always})
    with pytest.raises(ParameterError, match="reference_camera: must be one of"):
        sync_cameras({"cam1": b}, reference_camera="cam9")
