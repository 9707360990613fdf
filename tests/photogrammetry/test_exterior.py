"""Exterior orientation of a trial from LED tracks: reference points, tie points, clock refinement, against truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from trialproc.errors import CalibrationError, ParameterError
from trialproc.photogrammetry.camera import CameraModel, CameraPose, project
from trialproc.photogrammetry.exterior import (
    ExteriorResult,
    OrientOptions,
    led_points,
    named_points,
    orient_from_tracks,
    spread_points,
)
from trialproc.photogrammetry.timing import ClockShift
from trialproc.types import Stream

RATE = 50.0


def cabin_model() -> CameraModel:
    """A 1920x1080 camcorder, ~69 deg horizontal field, mild barrel distortion (as the bundle tests' rig)."""
    return CameraModel(1920, 1080, 1400.0, 1400.0, 962.0, 538.0, k1=-0.12, k2=0.03, k3=0.0, p1=2e-4, p2=-1e-4)

CENTRES = np.array([[0.0, -0.5, 2.0], [4.0, -0.3, 2.1], [2.0, 4.5, 2.2]])
TARGET = np.array([2.0, 1.8, 1.0])
IDS = ("c0", "c1", "c2")
#: camera c2's fields are really 4 ms later than its clock (after the sync stage) says
C2_LATE_S = 0.004


@dataclass(frozen=True)
class RefPoint:
    name: str
    position_m: tuple[float, float, float]
    sigma_m: float
    t_s: float


@dataclass(frozen=True)
class Distance:
    between: tuple[str, str]
    m: float
    sigma_m: float


REFS = (RefPoint("r1", (1.2, 1.2, 0.4), 0.001, 1.3), RefPoint("r2", (2.9, 1.4, 0.5), 0.001, 5.3),
        RefPoint("r3", (2.0, 2.4, 1.6), 0.001, 9.3))
DISTS = (Distance(("r1", "r2"), float(np.linalg.norm(np.subtract(REFS[0].position_m, REFS[1].position_m))), 5e-4),
         Distance(("r2", "r3"), float(np.linalg.norm(np.subtract(REFS[1].position_m, REFS[2].position_m))), 5e-4))


def led_position(t: np.ndarray) -> np.ndarray:
    """The LED: still at each reference point for 0.6 s around its t_s, off 0.1 s either side, else a wand sweep."""
    centre, amp = np.array([2.0, 1.8, 1.0]), np.array([1.0, 0.65, 0.65])
    X = centre + amp * np.stack([np.sin(0.9 * t), np.sin(1.3 * t + 0.7), np.sin(0.55 * t + 1.9)], axis=1)
    for rp in REFS:
        near = np.abs(t - rp.t_s)
        X[near <= 0.3] = rp.position_m
        X[(near > 0.3) & (near <= 0.4)] = np.nan
    return X


def make_tracks(rng: np.random.Generator, *, duration_s: float = 20.0, noise_px: float = 0.1
                ) -> tuple[dict[str, Stream], dict[str, CameraModel], list[CameraPose]]:
    poses = [CameraPose.look_at(c, TARGET) for c in CENTRES]
    models = {c: cabin_model() for c in IDS}
    tracks = {}
    for k, cid in enumerate(IDS):
        t = np.arange(0.0, duration_s, 1.0 / RATE) + 0.006 * k  # the cameras' fields at different phases
        late = C2_LATE_S if cid == "c2" else 0.0
        X = led_position(t + late)
        on = np.isfinite(X[:, 0])
        uv = np.full((t.size, 2), np.nan)
        uv[on] = project(X[on], models[cid], poses[k]) + rng.normal(scale=noise_px, size=(int(on.sum()), 2))
        out = ~((uv[:, 0] >= 0) & (uv[:, 0] < 1920) & (uv[:, 1] >= 0) & (uv[:, 1] < 1080))
        uv[out] = np.nan
        tracks[cid] = Stream.from_arrays(t, {"t_device": t, "x": uv[:, 0], "y": uv[:, 1]},
                                         {"t_device": "s", "x": "px", "y": "px"}, frame=f"image:{cid}", source=cid)
    return tracks, models, poses


OPTIONS = OrientOptions(clock_iterations=4, max_points=400, sigma_px=0.1, min_shift_px=0.25)


@pytest.fixture(scope="module")
def scene() -> tuple[dict[str, Stream], dict[str, CameraModel], list[CameraPose], ExteriorResult]:
    tracks, models, poses = make_tracks(np.random.default_rng(11))
    return tracks, models, poses, orient_from_tracks(tracks, models, REFS, DISTS, options=OPTIONS)


def test_poses_in_the_ship_frame_and_the_late_camera_found(scene) -> None:  # noqa: ANN001
    _, _, truth, ext = scene
    assert ext.camera_ids == IDS and ext.reference_names == ("r1", "r2", "r3")
    for est, true in zip(ext.poses, truth, strict=True):
        assert np.linalg.norm(est.position_m - true.position_m) < 0.0015
        dR = est.R_ship_from_camera @ true.R_ship_from_camera.T
        assert np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))) < 0.05
    assert max(ext.reference_residual_m.values()) < 0.0005
    # the clocks: c1 agrees with the reference camera (within a few percent of a field; its fields are 6 ms
    # out of phase, so it is seen through interpolation), c2 is found 4 ms late
    assert abs(ext.shifts["c1"].offset_s - ext.shifts["c0"].offset_s) < 3e-4
    assert ext.shifts["c2"].offset_s - ext.shifts["c0"].offset_s == pytest.approx(C2_LATE_S, abs=1e-4)
    assert 1 <= len(ext.rounds) <= OPTIONS.clock_iterations and ext.rounds[0].step_s > 2e-3
    assert ext.rounds[-1].rms_px < 0.5 * ext.rounds[0].rms_px and ext.rounds[-1].rms_px < 0.15
    assert ext.switch.n == 0  # no switch hits given
    assert ext.t_s.size == ext.uv.shape[1] == ext.residuals_px.shape[1] <= OPTIONS.max_points
    assert not any(s.moved for s in ext.stability)


def test_summary_holds_the_final_shifts(scene) -> None:  # noqa: ANN001
    ext = scene[3]
    final = {c: ClockShift(0.001, 0.0, 10.0) for c in IDS}
    s = ext.summary(final)
    assert s["clock_refinement"]["shifts"]["c2"] == {"offset_ms": 1.0, "rate_ppm": 0.0, "t_ref_s": 10.0}
    assert len(s["clock_refinement"]["iterations"]) == len(ext.rounds)
    assert set(s["reference_points"]) == {"r1", "r2", "r3"} and s["switch_tie"] == {"n": 0}
    assert set(s["intrinsics"]) == set(IDS) and s["any_camera_moved"] is False
    assert 0 < s["median_point_sigma_m"] < 0.01
    with pytest.raises(ParameterError, match="shifts: need one per camera"):
        ExteriorResult(ext.camera_ids, ext.bundle, ext.reference_names, {}, ext.t_s, ext.uv, {"c0": ClockShift()},
                       ext.switch, ext.rounds)


def test_led_points_on_the_refined_clock(scene) -> None:  # noqa: ANN001
    tracks, models, truth, ext = scene
    pts = led_points(tracks, [models[c] for c in IDS], truth, ext.shifts, sigma_px=0.1)
    s = pts.stream
    assert set(s.data.columns) == {"x", "y", "z", "sigma_x", "sigma_y", "sigma_z", "n_cameras"}
    assert s.units["x"] == "m" and s.units["n_cameras"] == "count" and s.frame == "ship"
    # at the corrected instants the triangulated LED is where it truly was (away from the jumps to the ref points)
    X = s.data[["x", "y", "z"]].to_numpy()
    true = led_position(s.t + ext.shifts["c0"].offset_s)  # the reference camera's residual shift, a few us
    moving = np.all(np.isfinite(true), axis=1) & np.all(np.isfinite(X), axis=1)
    err = np.linalg.norm(X[moving] - true[moving], axis=1)
    assert np.median(err) < 0.002 and pts.n_points == s.data.shape[0] > 500
    assert (s.column("n_cameras") >= 2).all() and 0 < pts.median_sigma_m < 0.005
    with pytest.raises(ParameterError, match=r"models, poses: need one per track \(3\), got 2 and 3"):
        led_points(tracks, [models["c0"], models["c1"]], truth, ext.shifts)


def test_named_points_take_the_median_while_the_led_is_still() -> None:
    t = np.arange(0.0, 12.0, 0.02)
    uv = np.full((2, t.size, 2), np.nan)
    uv[:, :, 0], uv[:, :, 1] = 100.0 + t, 50.0
    for k, rp in enumerate(REFS):
        still = np.abs(t - rp.t_s) <= 0.3
        uv[:, still, 0] = 1000.0 + k
    uv[1, np.abs(t - REFS[0].t_s) <= 0.05, 0] = 5000.0  # a few outliers in one camera: the median ignores them
    npnt = named_points(t, uv, REFS)
    assert npnt.names == ("r1", "r2", "r3") and npnt.uv.shape == (2, 3, 2)
    np.testing.assert_array_equal(npnt.uv[0, :, 0], [1000.0, 1001.0, 1002.0])
    assert npnt.uv[1, 0, 0] == 1000.0
    assert npnt.near.sum() == sum(int((np.abs(t - rp.t_s) <= 0.6).sum()) for rp in REFS)
    seen = np.abs(t - REFS[1].t_s) > 0.2  # t holds the reference camera's instants that saw the LED
    with pytest.raises(CalibrationError, match=r"reference point 'r2': no LED seen within 0.12 s of t_s = 5.3 s"):
        named_points(t[seen], uv[:, seen], REFS)
    with pytest.raises(ParameterError, match=r"uv: must have shape \(n_cams, n=3, 2\)"):
        named_points(t[:3], uv, REFS)


def test_spread_points_caps_each_cell() -> None:
    # 2000 instants on a small arc in one cell (the subject swaying), 60 spread over the picture (the wand)
    rng = np.random.default_rng(2)
    arc = np.column_stack([300 + 5 * rng.random(2000), 200 + 5 * rng.random(2000)])
    wand = np.column_stack([1920 * rng.random(60), 1080 * rng.random(60)])
    uv = np.vstack([arc, wand])
    cand = np.arange(uv.shape[0])
    keep = spread_points(uv, cand, 200, width=1920, height=1080)
    assert keep.size <= 200 and np.all(np.diff(keep) > 0)
    assert np.isin(np.arange(2000, 2060), keep).all()  # every wand instant kept (at most one per cell here)
    assert (keep < 2000).sum() < 150  # the arc no longer dominates
    np.testing.assert_array_equal(spread_points(uv, cand[:50], 200, width=1920, height=1080), cand[:50])
    with pytest.raises(ParameterError, match="n_max: must be at least 1, got 0"):
        spread_points(uv, cand, 0, width=1920, height=1080)


def test_orient_from_tracks_refuses_bad_inputs() -> None:
    tracks, models, _ = make_tracks(np.random.default_rng(1), duration_s=2.0)
    with pytest.raises(CalibrationError, match=r"reference_points: need three or more fixed LEDs .* got 2"):
        orient_from_tracks(tracks, models, REFS[:2], DISTS, options=OPTIONS)
    with pytest.raises(ParameterError, match="models: no camera model for c2"):
        orient_from_tracks(tracks, {"c0": models["c0"], "c1": models["c1"]}, REFS, DISTS, options=OPTIONS)
    with pytest.raises(ParameterError, match="tracks: need the LED tracks of two cameras or more, got 1"):
        orient_from_tracks({"c0": tracks["c0"]}, models, REFS, DISTS, options=OPTIONS)
    with pytest.raises(ParameterError, match="clock_iterations: must be at least 1, got 0"):
        OrientOptions(0, 100, 0.5, 0.25)
    with pytest.raises(ParameterError, match="sigma_px: must be finite and > 0"):
        OrientOptions(2, 100, 0.0, 0.25)
    with pytest.raises(ParameterError, match="max_points: must be at least 1"):
        OrientOptions(2, 0, 0.5, 0.25)


def test_datum_strength_of_a_triangle_and_of_points_nearly_on_a_line() -> None:
    from trialproc.photogrammetry.exterior import datum_strength

    R, s = 0.8, 0.003  # an equilateral triangle of radius R in a plane: inertia diag(1.5, 1.5, 3) R^2 / s^2
    a = np.radians([90.0, 210.0, 330.0])
    tri = np.c_[R * np.cos(a), R * np.sin(a), np.zeros(3)] + [2.0, 0.5, 1.7]
    d = datum_strength(tri, [s] * 3)
    assert d.rotation_sigma_rad == pytest.approx(s / (R * np.sqrt(1.5)), rel=1e-12)
    assert abs(d.axis[2]) < 1e-12  # the weakest axis lies in the triangle's plane
    # the synthetic scene's switch, sync and wand home: the home lies 10 cm from the switch-sync line
    line = datum_strength([[1.5, -0.55, 2.1], [2.6, 0.7, 2.45], [2.2, 0.310553, 2.433601]], [s] * 3)
    along = np.subtract([2.6, 0.7, 2.45], [1.5, -0.55, 2.1])
    assert np.degrees(line.rotation_sigma_rad) == pytest.approx(2.0, abs=0.05)
    assert abs(line.axis @ along) / np.linalg.norm(along) > 0.99
    with pytest.raises(ParameterError, match="need two or more points with one sigma each, got 3 and 2"):
        datum_strength(tri, [s, s])
