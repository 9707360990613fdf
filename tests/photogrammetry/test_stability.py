"""A camera moved by the equivalent of 1 px mid-trial is flagged; a still rig is not."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from trialproc.errors import CalibrationError, ParameterError
from trialproc.photogrammetry.bundle import bundle_adjust
from trialproc.photogrammetry.camera import CameraPose, project, rotation_from_rvec
from trialproc.photogrammetry.stability import detect_camera_motion
from trialproc.photogrammetry.triangulate import triangulate


def _trial(rng, cabin_rig, *, move_px: float = 0.0, vibrate: bool = False):  # noqa: ANN001, ANN202
    """600 LED positions over 600 s; camera 1 turns by ``move_px / f`` rad about its y axis at t = 300 s."""
    rig = cabin_rig(rng, n_points=600, noise_px=0.3)
    t = np.sort(rng.uniform(0, 600, 600))
    uv = rig.uv.copy()
    if move_px:
        p = rig.poses[1]
        turned = CameraPose(p.R_ship_from_camera @ rotation_from_rvec([0.0, move_px / rig.models[1].fx, 0.0]),
                            p.position_m)
        late = t > 300
        moved = project(rig.points[late], rig.models[1], turned)
        uv[1, late] = moved + rng.normal(scale=0.3, size=moved.shape)
    if vibrate:
        span = (t > 100) & (t < 140)
        uv[2, span] += rng.normal(scale=1.2, size=(span.sum(), 2))
    res = bundle_adjust(uv, rig.models, rig.poses, rig.points, known_distances=rig.distances, sigma_px=0.3)
    return (uv, res.models, res.poses), t


def test_moved_camera_is_flagged(rng, cabin_rig, caplog) -> None:  # noqa: ANN001
    res, t = _trial(rng, cabin_rig, move_px=1.0)
    with caplog.at_level(logging.WARNING):
        st = detect_camera_motion(*res, t, camera_ids=["cam1", "cam2", "cam3"])
    assert [s.moved for s in st] == [False, True, False]
    assert abs(st[1].change_time_s - 300) < 15
    assert 0.8 < abs(st[1].shift_px[0]) < 1.2 and abs(st[1].shift_px[1]) < 0.2  # the 1 px move, along x
    assert "camera cam2 MOVED" in caplog.text
    with pytest.raises(CalibrationError, match="camera\\(s\\) cam2 moved or vibrated"):
        detect_camera_motion(*res, t, camera_ids=["cam1", "cam2", "cam3"], strict=True)


def test_still_rig_is_not_flagged(rng, cabin_rig) -> None:  # noqa: ANN001
    res, t = _trial(rng, cabin_rig)
    st = detect_camera_motion(*res, t)
    assert all(s.stable for s in st)
    assert all(s.statistic < s.threshold for s in st)


def test_vibrating_camera_is_flagged(rng, cabin_rig) -> None:  # noqa: ANN001
    res, t = _trial(rng, cabin_rig, vibrate=True)
    st = detect_camera_motion(*res, t)
    assert [s.vibrating for s in st] == [False, False, True]
    a, b = st[2].vibration_windows_s[0]
    assert 80 < a < 140 and 100 < b < 160


def test_bad_shapes() -> None:
    with pytest.raises(ParameterError, match="need shapes"):
        detect_camera_motion(np.zeros((3, 10, 2)), [None] * 3, [None] * 3, np.zeros(9))  # type: ignore[list-item]


def test_small_significant_step_below_the_floor_is_not_a_move(rng, cabin_rig) -> None:  # noqa: ANN001
    res, t = _trial(rng, cabin_rig, move_px=1.0)
    st = detect_camera_motion(*res, t, min_shift_px=2.0)
    assert not any(s.moved for s in st)
    st = detect_camera_motion(*res, t, min_shift_px=0.5)
    assert [s.moved for s in st] == [False, True, False]


def _led_track(rng, cabin_rig, *, shake: tuple[float, float, float] | None = None, timing_s: float = 7e-4,  # noqa: ANN001, ANN202
               offset_s: float = 0.0):
    """An LED over 20 s at 50 fields/s seen by the three cabin cameras, as the trial's LEDs move.

    3-12 s the wand is swept through the volume (up to some 400 px/s in the pictures), then the subject's LED sways
    slowly at hip height. Each camera measures the LED with 0.07 px of centroid noise and at an instant off by
    ``timing_s`` (RMS, per field): a moving LED scatters with its speed. ``shake = (t0, t1, amplitude_px)`` turns
    camera 2 back and forth at 6 Hz (about its x and y axes) in that span; camera 2's clock is ``offset_s`` off.
    """
    rig = cabin_rig(rng, n_points=30)
    t = np.arange(0.0, 20.0, 0.02)

    def path(tt: np.ndarray) -> np.ndarray:
        u = np.clip((tt - 3.0) / 9.0, 0.0, 1.0) * 2 * np.pi
        wand = np.c_[2.0 + 0.5 * np.sin(u), 1.8 + 0.5 * np.sin(2 * u + 0.6), 1.0 + 0.4 * np.sin(3 * u + 1.3)]
        sway = np.c_[2.0 + 0.03 * np.sin(2 * np.pi * 0.3 * tt), 1.8 + 0.01 * np.sin(2 * np.pi * 0.2 * tt),
                     np.full(tt.size, 1.0)]
        return np.where((tt < 12.5)[:, None], wand, sway)

    uv = np.empty((3, t.size, 2))
    for c, (m, p) in enumerate(zip(rig.models, rig.poses, strict=True)):
        late = offset_s if c == 2 else 0.0
        seen = project(path(t + late + rng.normal(scale=timing_s, size=t.size)), m, p)
        if shake is not None and c == 2:
            t0, t1, amp = shake
            span = (t >= t0) & (t <= t1)
            a = amp / m.fx * np.sin(2 * np.pi * 6.0 * t[span])
            for i, k in enumerate(np.flatnonzero(span)):
                turned = CameraPose(p.R_ship_from_camera @ rotation_from_rvec([a[i], 0.7 * a[i], 0.0]), p.position_m)
                seen[k] = project(path(t[k:k + 1]), m, turned)[0]
        uv[c] = seen + rng.normal(scale=0.07, size=seen.shape)
    return uv, rig.models, rig.poses, t


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_a_rigid_rig_tracking_a_fast_wand_does_not_vibrate(cabin_rig, seed: int) -> None:
    uv, models, poses, t = _led_track(np.random.default_rng(seed), cabin_rig)
    st = detect_camera_motion(uv, models, poses, t, min_shift_px=0.25)
    assert not any(s.vibrating or s.moved for s in st)
    # the noise model found the scatter of a still LED (0.07 px per camera, through the intersection of the two
    # others) and the timing scatter of a moving one (0.7 ms per camera)
    for s in st:
        assert 0.07 < s.noise_px < 0.2 and 3e-4 < s.noise_tau_s < 1.5e-3, (s.noise_px, s.noise_tau_s)


@pytest.mark.parametrize("span", [(14.0, 17.0), (5.0, 8.0)])
def test_a_shaking_camera_is_found_while_the_led_is_slow_or_fast(rng, cabin_rig, span: tuple[float, float]) -> None:
    """1.5 px of 6 Hz shake in camera 3: the rig is not called stable, in that span only. Which camera shook,
    three cameras do not always tell: the two-camera intersection a camera is checked against can magnify
    another camera's shake beyond its own residual (so only one camera is named, not always camera 3)."""
    uv, models, poses, t = _led_track(rng, cabin_rig, shake=(*span, 1.5))
    st = detect_camera_motion(uv, models, poses, t, camera_ids=["cam1", "cam2", "cam3"])
    shaking = [s for s in st if s.vibrating]
    assert len(shaking) == 1 and not any(s.moved for s in st)
    assert len(shaking[0].vibration_windows_s) == 1
    a, b = shaking[0].vibration_windows_s[0]
    assert span[0] - 0.6 < a and b < span[1] + 0.6 and shaking[0].vibration_px >= 0.75


@pytest.mark.parametrize("offset_ms", [-3.0, 4.0])
def test_a_rigid_rig_whose_camera_clock_is_off_by_milliseconds_neither_moved_nor_vibrates(
        cabin_rig, offset_ms: float) -> None:
    """A clock a few ms off (what a sync's sigma allows) makes the fast wand's residuals follow its velocity,
    1-2 px, gone when the slow subject's LED takes over: a step of the mean, not a move. The check takes the
    timing part out and says how large it is."""
    uv, models, poses, t = _led_track(np.random.default_rng(5), cabin_rig, offset_s=offset_ms * 1e-3)
    uv[:, (t > 12.3) & (t < 12.7)] = np.nan  # the wand's LED goes off, the subject's comes on
    st = detect_camera_motion(uv, models, poses, t, min_shift_px=0.25)
    assert not any(s.vibrating or s.moved for s in st), [(s.moved, s.shift_px, s.vibrating) for s in st]
    # the part that followed the velocity, largest in the camera whose clock is off: the wand at up to 400 px/s
    assert st[2].timing_px == max(s.timing_px for s in st) and 0.2 < st[2].timing_px < 2.0, [s.timing_px for s in st]


def test_a_camera_knocked_while_the_wand_is_swept_is_still_found(cabin_rig) -> None:
    """Taking the timing part out does not take a knock with it: camera 2 turned by 1 px mid-sweep."""
    rng = np.random.default_rng(6)
    uv, models, poses, t = _led_track(rng, cabin_rig, offset_s=2e-3)
    uv[:, (t > 12.3) & (t < 12.7)] = np.nan
    m, p = models[1], poses[1]
    turned = CameraPose(p.R_ship_from_camera @ rotation_from_rvec([0.0, 1.0 / m.fx, 0.0]), p.position_m)
    late = (t > 8.0) & np.isfinite(uv[0, :, 0])
    X = triangulate(uv[[0, 2]][:, late], [models[0], models[2]], [poses[0], poses[2]]).points
    uv[1, late] = project(X, m, turned) + rng.normal(scale=0.07, size=(int(late.sum()), 2))
    st = detect_camera_motion(uv, models, poses, t, camera_ids=["cam1", "cam2", "cam3"], min_shift_px=0.25)
    assert [s.moved for s in st] == [False, True, False]
    assert abs(st[1].change_time_s - 8.0) < 0.5 and 0.7 < abs(st[1].shift_px[0]) < 1.3


def test_a_transient_in_the_first_half_second_is_not_a_move(cabin_rig) -> None:
    """Half a pixel for the first 0.5 s of the record (the first fields of a sweep), then nothing: a change of
    the mean, but one that does not last (``MIN_SIDE_S``), so not a move."""
    uv, models, poses, t = _led_track(np.random.default_rng(7), cabin_rig)
    first = t < 0.5
    uv[1, first] += np.array([0.5, 0.3])
    st = detect_camera_motion(uv, models, poses, t, min_shift_px=0.25)
    assert not any(s.moved for s in st), [(s.moved, s.change_time_s, s.shift_px) for s in st]
