"""Camera clocks from the photogrammetry: LED tracks at common instants, bundle residuals, switch hits."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.photogrammetry.timing import (
    ClockShift,
    SwitchTie,
    common_instants,
    offset_all,
    refine_clock_maps,
    refine_time_offsets,
    sample_track,
    tie_to_switch,
)
from trialproc.types import ClockMap, Stream

RATE = 50.0  # fields per second


def led(t: np.ndarray) -> np.ndarray:
    """The LED's true image position at trial time t, px (peak speed about 380 px/s)."""
    return np.stack([320 + 200 * np.sin(2 * np.pi * 0.3 * t), 180 + 100 * np.cos(2 * np.pi * 0.2 * t)], axis=1)


def track(t: np.ndarray, xy: np.ndarray, *, device_offset_s: float = 0.0, onsets_s: tuple[float, ...] = (),
          name: str = "cam") -> Stream:
    return Stream.from_arrays(t, {"t_device": t - device_offset_s, "x": xy[:, 0], "y": xy[:, 1]},
                              {"t_device": "s", "x": "px", "y": "px"}, frame=f"image:{name}", source=name,
                              meta={"onsets_s": list(onsets_s)})


def fields(duration_s: float) -> np.ndarray:
    return np.arange(0.0, duration_s, 1.0 / RATE)


def test_clock_shift_is_an_offset_and_a_rate_about_its_reference() -> None:
    s = ClockShift(0.002, 1e-4, 10.0)
    np.testing.assert_allclose(s.apply([10.0, 20.0]), [10.002, 20.0 + 0.002 + 1e-3], rtol=0, atol=1e-15)
    assert ClockShift().apply(3.25) == 3.25
    with pytest.raises(ParameterError, match="ClockShift: must be finite"):
        ClockShift(float("nan"))


def test_sample_track_is_linear_between_fields_and_refuses_gaps() -> None:
    t = fields(2.0)
    xy = np.stack([100 + 40 * t, 50 - 10 * t], axis=1)  # uniform motion: linear interpolation is exact
    xy[30] = np.nan  # the LED not seen in one field
    s = track(t, xy)
    q = np.array([0.31, 0.5, 0.59, 0.61, 2.5])
    uv = sample_track(s, q)
    np.testing.assert_allclose(uv[0], [100 + 40 * 0.31, 50 - 10 * 0.31], atol=1e-9)
    # 0.59 and 0.61 lie next to the unseen field 30 (0.60 s); 2.5 s is beyond the track
    assert np.isnan(uv[2:]).all() and np.isfinite(uv[1]).all()
    # a shift moves the track: at trial time q the shifted track shows what it held at q - 0.004
    np.testing.assert_allclose(sample_track(s, [0.5], ClockShift(0.004))[0], [100 + 40 * 0.496, 50 - 10 * 0.496],
                               atol=1e-9)
    # fields 0.1 s apart are too far apart for the default 25 ms
    sparse = track(t[::5], np.stack([40 * t[::5], 0 * t[::5]], axis=1))
    assert np.isnan(sample_track(sparse, [0.15])).all()
    assert np.isfinite(sample_track(sparse, [0.15], max_gap_s=0.06)).all()
    with pytest.raises(ParameterError, match="a track needs two fields or more, 'one' has 1"):
        sample_track(track(t[:1], xy[:1], name="one"), q)
    with pytest.raises(ParameterError, match="max_gap_s: must be finite and > 0"):
        sample_track(s, q, max_gap_s=0.0)


def test_common_instants_at_the_reference_fields() -> None:
    t = fields(4.0)
    a, b = led(t), led(t + 0.01)  # b's fields are offset by half a field
    a[::7] = np.nan
    tracks = {"a": track(t, a, name="a"), "b": track(t + 0.01, b, name="b")}
    tc, uv = common_instants(tracks, "a")
    np.testing.assert_array_equal(tc, t[np.isfinite(a[:, 0])])
    assert uv.shape == (2, tc.size, 2)
    np.testing.assert_array_equal(uv[0], a[np.isfinite(a[:, 0])])
    # b sampled between its fields: the LED's position at the reference instants within the interpolation error
    inner = np.isfinite(uv[1, :, 0])
    assert inner.sum() >= tc.size - 2
    assert np.max(np.abs(uv[1, inner] - led(tc[inner]))) < 0.05
    with pytest.raises(ParameterError, match="ref: 'c' is not one of the tracks \\(a, b\\)"):
        common_instants(tracks, "c")


def _residuals(tracks: dict[str, Stream], shifts: dict[str, ClockShift]) -> tuple[np.ndarray, np.ndarray]:
    """What a bundle adjustment leaves: each camera's observation minus the LED's true position."""
    t, uv = common_instants(tracks, "a", shifts=shifts)
    return t, uv - led(t)[None]


def test_refine_time_offsets_recovers_an_offset() -> None:
    t = fields(20.0)
    d = 0.003  # camera b's fields are really 3 ms later than its clock says
    tracks = {"a": track(t, led(t), name="a"), "b": track(t, led(t + d), name="b")}
    shifts = {"a": ClockShift(), "b": ClockShift()}
    tc, r = _residuals(tracks, shifts)
    new = refine_time_offsets(tracks, ["a", "b"], tc, r, shifts)
    assert new["a"].offset_s == 0.0 and new["a"].rate == 0.0
    assert new["b"].offset_s == pytest.approx(d, abs=2e-6) and new["b"].rate == 0.0  # 20 s: no rate
    assert new["b"].t_ref_s == pytest.approx(float(np.median(tc)))
    # from a partial correction, the step adds what is left
    shifts = {"a": ClockShift(), "b": ClockShift(0.001, 0.0, 3.0)}
    tc, r = _residuals(tracks, shifts)
    again = refine_time_offsets(tracks, ["a", "b"], tc, r, shifts)
    assert again["b"].offset_s == pytest.approx(d, abs=2e-6)


def test_refine_time_offsets_recovers_a_rate_on_a_long_record() -> None:
    t = fields(60.0)
    d0, d1 = 0.002, 40e-6  # 40 ppm: 2.4 ms over the minute
    tm = float(np.median(t))
    tracks = {"a": track(t, led(t), name="a"), "b": track(t, led(t + d0 + d1 * (t - tm)), name="b")}
    shifts = {"a": ClockShift(), "b": ClockShift()}
    tc, r = _residuals(tracks, shifts)
    new = refine_time_offsets(tracks, ["a", "b"], tc, r, shifts)
    assert new["b"].offset_s == pytest.approx(d0, abs=3e-6)
    assert new["b"].rate == pytest.approx(d1, abs=2e-7)


def test_refine_time_offsets_needs_a_moving_led_and_matching_shapes() -> None:
    t = fields(10.0)
    still = np.tile([300.0, 200.0], (t.size, 1))
    tracks = {"a": track(t, still, name="a"), "b": track(t, still + 0.5, name="b")}
    shifts = {"a": ClockShift(), "b": ClockShift(0.004, 0.0, 0.0)}
    tc, uv = common_instants(tracks, "a", shifts=shifts)
    new = refine_time_offsets(tracks, ["a", "b"], tc, uv - still[0], shifts)
    assert new["b"].offset_s == pytest.approx(0.004)  # a still LED says nothing about time: no step
    with pytest.raises(ParameterError, match=r"residuals_px: must have shape \(n_cams=2, n=3, 2\)"):
        refine_time_offsets(tracks, ["a", "b"], tc[:3], uv, shifts)


def test_tie_to_switch_moves_every_camera_by_the_mean_difference() -> None:
    t = fields(10.0)
    xy = led(t)
    # onsets on each camera's own clock; the device clocks run 0.5 s and 0.8 s behind the trial clock
    tracks = {"a": track(t, xy, device_offset_s=0.5, onsets_s=(1.5, 5.5), name="a"),
              "b": track(t, xy, device_offset_s=0.8, onsets_s=(1.2, 5.2, 8.0), name="b")}
    hits = [2.003, 6.001]  # the IMU felt the switch here (trial clock); b's onset at 8.8 s pairs with nothing
    shifts = {"a": ClockShift(), "b": ClockShift(0.001, 0.0, 0.0)}
    new, tie = tie_to_switch(tracks, shifts, hits)
    diffs = np.array([2.0 - 2.003, 6.0 - 6.001, 2.001 - 2.003, 6.001 - 6.001])
    np.testing.assert_allclose(tie.differences_s, diffs, atol=1e-12)
    assert tie.n == 4 and tie.correction_s == pytest.approx(-diffs.mean())
    assert tie.sigma_s == pytest.approx(np.std(diffs, ddof=1) / 2.0)
    assert new["a"].offset_s == pytest.approx(-diffs.mean())
    assert new["b"].offset_s == pytest.approx(0.001 - diffs.mean())
    s = tie.summary()
    assert s["n"] == 4 and s["correction_ms"] == pytest.approx(-1e3 * diffs.mean()) and len(s["differences_ms"]) == 4
    same, none = tie_to_switch(tracks, shifts, [])
    assert same == shifts and none == SwitchTie() and none.summary() == {"n": 0}
    one = tie_to_switch({"a": tracks["a"]}, shifts, [2.003])[1]
    assert one.n == 1 and np.isnan(one.sigma_s)
    with pytest.raises(ParameterError, match="shifts: need one for every track; missing b"):
        tie_to_switch(tracks, {"a": ClockShift()}, hits)


def test_offset_all() -> None:
    out = offset_all({"a": ClockShift(0.001, 2e-6, 4.0), "b": ClockShift()}, -0.0005)
    assert out == {"a": ClockShift(0.0005, 2e-6, 4.0), "b": ClockShift(-0.0005, 0.0, 0.0)}


def test_refine_clock_maps_composes_the_refinement() -> None:
    cam = ClockMap(-0.31, 1.00002, 0.002, 1e-6, ({"kind": "switch"},))
    ship = ClockMap(0.0, 1.0, 0.0, 0.0)
    shift = ClockShift(0.003, 25e-6, 12.0)
    out = refine_clock_maps({"cam1": cam, "ship": ship}, {"cam1": shift})
    dev = np.linspace(0.0, 90.0, 7)
    np.testing.assert_allclose(out["cam1"].to_trial(dev), shift.apply(cam.to_trial(dev)), rtol=0, atol=1e-12)
    assert (out["cam1"].offset_sigma_s, out["cam1"].rate_sigma) == (0.002, 1e-6)
    assert out["cam1"].events == ({"kind": "bundle_refinement", "offset_s": 0.003, "rate": 25e-6, "t_ref_s": 12.0},)
    assert out["ship"] == ship
    with pytest.raises(ParameterError, match="shifts: no clock map for cam9"):
        refine_clock_maps({"ship": ship}, {"cam9": shift})
