"""The synthetic trial: every file reads back with trialproc's readers and OpenCV, truth is consistent."""

import json

import cv2
import numpy as np
import pytest

from trialproc.io.imu_log import read_imu_log
from trialproc.io.streams import read_stream
from trialproc.io.video import probe_video
from trialproc.manifest import load_manifest
from trialproc.synth.scene import SynthConfig, timeline
from trialproc.synth.trial import generate_trial
from trialproc.testing import check_stream_contract


@pytest.fixture(scope="module")
def trial_obj():
    return generate_trial(SynthConfig(seed=3, duration_s=20.0, width=640, height=360, calibration_views=12))


def test_manifest_is_valid_and_names_every_file(synthetic_trial):
    m = load_manifest(synthetic_trial)
    assert [i.id for i in m.imus] == ["ship", "person"] and len(m.cameras) == 3
    assert all(p.exists() for p in m.input_files())
    assert m.known_distances[0].between == ("sync", "switch")


def test_imu_logs_read_back_as_generated(synthetic_trial, trial_obj):
    m = load_manifest(synthetic_trial)
    ship_log, dmg = read_imu_log(m.imu("ship").file)
    assert dmg.total == 0
    ship = ship_log.device()
    want = trial_obj.imu_logs["ship"]["00500A1B"]
    check_stream_contract(ship)
    assert len(ship) == len(want) == 2000
    for c in ("acc_x", "gyr_z", "q_w", "pressure"):
        assert np.array_equal(ship.column(c), want.column(c)), c  # ASCII round trip is exact
    # latitude is stored in degrees: back within one ulp of the radians written
    assert np.allclose(ship.column("lat"), want.column("lat"), rtol=2.3e-16, atol=0)
    person_log, dmg = read_imu_log(m.imu("person").file)
    assert dmg.total == 0 and sorted(person_log.devices) == ["00300A02", "00300A03"]
    p = person_log.device("00300A02")
    wp = trial_obj.imu_logs["person"]["00300A02"]
    assert len(p) == len(wp)
    assert np.allclose(p.column("acc_x"), wp.column("acc_x"), rtol=1e-6, atol=1e-5)  # float32 in MTData
    assert p.meta.get("global_frame", "NWU") == "NWU"


def test_switch_spike_sits_at_the_true_instant(trial_obj):
    """The knock on the MTx is where the true Xbus clock puts the switch event."""
    p = trial_obj.imu_logs["person"]["00300A02"]
    c = trial_obj.clocks["xbus"]
    acc = np.abs(p.column("acc_x") - np.median(p.column("acc_x")))
    for hit in timeline(20.0).switch_hit_s:
        t_hit = (hit - c.offset_s) / c.rate
        near = np.abs(p.t - t_hit) < 0.5
        k = int(np.argmax(np.where(near, acc, -1)))
        assert abs(p.t[k] - t_hit) <= 0.011 and acc[k] > 20


def test_videos_have_the_frames_and_field_timing(synthetic_trial, trial_obj):
    for cam in trial_obj.cameras:
        path = synthetic_trial / "video" / f"{cam.id}.avi"
        info = probe_video(path)
        assert (info.width, info.height) == (640, 360)
        cap = cv2.VideoCapture(str(path))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == cam.n_frames
        cap.release()


def test_moving_led_is_displaced_between_the_two_fields_of_a_frame(synthetic_trial, trial_obj):
    """During the wand sweep the even and odd rows of one frame show the LED 20 ms apart."""
    cam = trial_obj.cameras[1]  # bff
    truth = read_stream(synthetic_trial / "truth" / f"led_image_{cam.id}.parquet")
    field_no = np.rint(truth.t / 0.02).astype(int)
    wx, wy = np.full(field_no.max() + 2, np.nan), np.full(field_no.max() + 2, np.nan)
    wx[field_no], wy[field_no] = truth.column("wand_x"), truth.column("wand_y")
    speed = np.hypot(wx[1::2] - wx[0::2][: wx[1::2].size], wy[1::2] - wy[0::2][: wy[1::2].size])
    frame_no = int(np.nanargmax(speed))  # the frame whose two fields are furthest apart
    cap = cv2.VideoCapture(str(synthetic_trial / "video" / f"{cam.id}.avi"))
    for _ in range(frame_no + 1):  # decode up to it (no seeking: MJPEG index seeking is not exact everywhere)
        ok, img = cap.read()
    cap.release()
    assert ok
    gray = img[..., 0].astype(float)
    first_parity = 1 if cam.field_order == "bff" else 0

    def centroid(parity, x, y):
        rows = np.arange(gray.shape[0])
        sel = rows[(rows % 2) == parity]
        sel = sel[np.abs(sel - y) < 12]
        cols = np.arange(max(0, int(x) - 12), min(gray.shape[1], int(x) + 13))
        win = gray[np.ix_(sel, cols)]
        win = np.clip(win - np.median(gray), 0, None)
        win[win < 25] = 0  # keep the LED, not the textured background
        return (win.sum(0) @ cols) / win.sum(), (win.sum(1) @ sel) / win.sum()

    i0, i1 = 2 * frame_no, 2 * frame_no + 1
    c0 = centroid(first_parity, wx[i0], wy[i0])
    c1 = centroid(1 - first_parity, wx[i1], wy[i1])
    moved = np.hypot(wx[i1] - wx[i0], wy[i1] - wy[i0])
    assert moved > 3.0
    assert np.hypot(c1[0] - c0[0], c1[1] - c0[1]) > 0.7 * moved
    # each field shows the LED where the truth puts it at that field's own instant, not at the other's
    # (a crude centroid on a Motion-JPEG frame, so only "nearer its own instant" is asserted)
    d_own0, d_other0 = np.hypot(c0[0] - wx[i0], c0[1] - wy[i0]), np.hypot(c0[0] - wx[i1], c0[1] - wy[i1])
    d_own1, d_other1 = np.hypot(c1[0] - wx[i1], c1[1] - wy[i1]), np.hypot(c1[0] - wx[i0], c1[1] - wy[i0])
    assert d_own0 < 0.5 * d_other0 and d_own1 < 0.5 * d_other1


def test_truth_files_come_from_the_simulation(synthetic_trial, trial_obj):
    clocks = json.loads((synthetic_trial / "truth" / "clocks.json").read_text())
    assert set(clocks["clocks"]) == {"ship", "person", "cam1", "cam2", "cam3"}
    assert clocks["clocks"]["person"]["offset_s"] == trial_obj.clocks["xbus"].offset_s
    cams = json.loads((synthetic_trial / "truth" / "cameras.json").read_text())
    for cam in trial_obj.cameras:
        assert np.allclose(cams["cameras"][cam.id]["R_ship_from_camera"], cam.pose.R_ship_from_camera)
    sway = read_stream(synthetic_trial / "truth" / "sway.parquet")
    assert np.allclose(sway.column("alpha"), sway.column("gamma") + sway.column("phi"))
    assert np.array_equal(sway.column("gamma"), trial_obj.truth["sway"].column("gamma"))
    model = json.loads((synthetic_trial / "truth" / "model.json").read_text())
    assert model["design"]["wn"] != 2.02  # the true subject is not the default model


def test_bad_configs_name_the_parameter():
    from trialproc.errors import ParameterError

    with pytest.raises(ParameterError, match=r"hs_m: must be finite and > 0"):
        SynthConfig(hs_m=0)
    with pytest.raises(ParameterError, match=r"duration_s: must be at least 16 s"):
        SynthConfig(duration_s=5)
    with pytest.raises(ParameterError, match=r"field_orders: must be one of 'tff', 'bff'"):
        SynthConfig(field_orders=("tff", "xyz", "bff"))
    with pytest.raises(ParameterError, match=r"h264_crf: must be 0-51 \(x264's constant rate factor\), got 52"):
        SynthConfig(h264_crf=52)
    with pytest.raises(ParameterError, match=r"clock_drifts_ppm: one for the Xbus and one per camera \(4\), got"):
        SynthConfig(clock_drifts_ppm=(10.0, 20.0))
    with pytest.raises(ParameterError, match=r"clock_drifts_ppm: each within \+-1000 ppm"):
        SynthConfig(clock_drifts_ppm=(10.0, 20.0, 30.0, 5000.0))


def test_given_clock_drifts_set_the_rates_and_leave_every_other_draw_alone():
    from trialproc.synth.trial import _clocks

    drawn = _clocks(SynthConfig(seed=5), np.random.default_rng(1))
    given = _clocks(SynthConfig(seed=5, clock_drifts_ppm=(-100.0, 100.0, 0.0, -37.5)), np.random.default_rng(1))
    assert [given[d].rate for d in ("xbus", "cam1", "cam2", "cam3")] == [1 - 1e-4, 1 + 1e-4, 1.0, 1 - 37.5e-6]
    assert all(given[d].offset_s == drawn[d].offset_s for d in drawn)
    assert 20e-6 <= drawn["xbus"].rate - 1 <= 45e-6


def test_a_camera_that_cannot_see_the_volume_is_refused():
    from trialproc.errors import ParameterError
    from trialproc.synth.scene import CAMERA_RIG

    rig = (CAMERA_RIG[0], ((4.1, -2.2, 2.9), (8.0, -6.0, 2.9)), CAMERA_RIG[2])  # camera 2 looks away
    with pytest.raises(ParameterError, match=r"camera_rig\[1\]: camera 2 at .* sees only 0 of 11 points"):
        generate_trial(SynthConfig(duration_s=16.0, width=320, height=240, camera_rig=rig))


def test_the_manifest_holds_the_survey_as_measured_not_the_truth(synthetic_trial):
    from trialproc.synth.scene import wand_home
    from trialproc.synth.write import DISTANCE_SIGMA_M, SURVEY_SIGMA_M, surveyed

    m = load_manifest(synthetic_trial)
    truth = json.loads((synthetic_trial / "truth" / "config.json").read_text())
    ref = {r.name: np.asarray(r.position_m) for r in m.reference_points}
    assert all(r.sigma_m == SURVEY_SIGMA_M for r in m.reference_points)
    assert not np.allclose(ref["switch"], truth["switch_led_m"])  # tape and level are not exact
    z = []
    for seed in range(40):  # the errors are drawn with the sigmas the manifest states
        c = SynthConfig(seed=seed)
        s = surveyed(c)
        for name, true in (("switch", c.switch_led_m), ("sync", c.sync_led_m), ("wand_home", wand_home(c))):
            z += list((s[name] - np.asarray(true)) / SURVEY_SIGMA_M)
        z.append((s["sync_switch_m"] - np.linalg.norm(np.subtract(c.sync_led_m, c.switch_led_m))) / DISTANCE_SIGMA_M)
    assert 0.85 < float(np.sqrt(np.mean(np.square(z)))) < 1.15 and max(map(abs, z)) < 4.5


def test_the_subject_sways_with_the_com_its_markers_give(trial_obj):
    from trialproc.biomech.com import estimate_com, summarise_static_com
    from trialproc.biomech.static_capture import standing_template

    m = standing_template(trial_obj.config.subject_height_m)[None]
    winter = summarise_static_com(estimate_com(m), m).height_m  # what a perfect static capture measures
    assert trial_obj.model["body"]["h"] == pytest.approx(winter, abs=1e-12)
    assert winter / trial_obj.config.subject_height_m == pytest.approx(0.549, abs=0.001)
