"""Static capture: detection, epipolar matching, labelling and CoM against synthetic truth."""

import cv2
import numpy as np
import pytest

from trialproc.biomech.com import estimate_com, summarise_static_com
from trialproc.biomech.segments import MARKERS
from trialproc.biomech.static_capture import (
    LabelFixes,
    detect_markers,
    epipolar_distances,
    label_markers,
    match_markers,
    parse_label_fixes,
    reconstruct_static_capture,
    standing_template,
)
from trialproc.errors import ParameterError, ProcessingError
from trialproc.photogrammetry.camera import CameraModel, CameraPose, project
from trialproc.synth.scene import SynthConfig
from trialproc.synth.static import render_static_capture
from trialproc.synth.trial import generate_trial

# 640x360: fx = 531 px, the subject 2.6-3.3 m from the cameras, so the 18 mm disc is 2.9-3.7 px
# across and its 45 mm white patch 7-9 px: the smallest size at which detection stays reliable.
W, H = 640, 360
N_FRAMES = 3


@pytest.fixture(scope="module")
def trial():
    return generate_trial(SynthConfig(seed=3, duration_s=16.0, width=W, height=H))


def _capture(trial, **kw):
    cap = render_static_capture(trial, seconds=N_FRAMES * 0.04, seed=5, **kw)
    ids = [c.id for c in trial.cameras]
    frames = list(zip(*[list(cap.videos[c]) for c in ids], strict=True))
    return cap, frames


def _reconstruct(trial, frames, **kw):
    return reconstruct_static_capture(frames, [c.model for c in trial.cameras], [c.pose for c in trial.cameras],
                                      height_m=trial.config.subject_height_m, facing=trial.config.facing, **kw)


@pytest.fixture(scope="module")
def full(trial):
    cap, frames = _capture(trial)
    return cap, frames, _reconstruct(trial, frames)


def test_all_21_markers_labelled_and_accurate(full):
    cap, _, res = full
    assert res.markers.shape == (N_FRAMES, 21, 3) and not res.missing()
    err = np.linalg.norm(res.markers - cap.markers, axis=2)
    # markers are at least 6 cm apart, so every one within 5 mm of its truth means every label is right
    assert err.max() < 0.005
    assert np.sqrt(np.mean(err**2)) < 0.0015
    # a marker half covered by a nearer patch in one view may drop out there: two views remain
    assert (res.n_views >= 2).all() and (res.n_views == 3).mean() > 0.9
    assert np.nanmax(res.reprojection_px) < 1.5


def test_com_height_matches_the_true_markers(full, trial):
    cap, _, res = full
    est, true = estimate_com(res.markers), estimate_com(cap.markers)
    s_est, s_true = summarise_static_com(est, res.markers), summarise_static_com(true, cap.markers)
    assert abs(s_est.height_m - s_true.height_m) < 0.001
    assert np.linalg.norm(s_est.com_m - s_true.com_m) < 0.001
    deck_z = trial.config.ankle_position_m[2]
    # Table 5.5's segment CoMs on these marker sites put the CoM at 0.58-0.59 H above the sole
    # (the 0.56 H regression of the posture model is a little lower; see docs/static-capture.md)
    assert 0.53 < (s_est.com_m[2] - deck_z) / trial.config.subject_height_m < 0.60


@pytest.mark.parametrize("cams", [("cam1", "cam2", "cam3"), ("cam2", "cam3")])
def test_marker_hidden_from_all_or_all_but_one_camera_is_reported_by_name(trial, cams, caplog):
    cap, frames = _capture(trial, hidden={"r_elbow": cams})
    res = _reconstruct(trial, frames)
    assert res.missing() == {"r_elbow": N_FRAMES}
    assert "8 (r_elbow)" in res.describe_missing() and "r_elbow" in caplog.text
    assert estimate_com(res.markers).missing_markers() == {"r_elbow": N_FRAMES}
    # the single camera that still sees it is named (cam1 is camera 0)
    assert res.single_view == ({} if len(cams) == 3 else {"r_elbow": 0})
    assert ("seen by camera 0 only" in res.describe_missing()) == (len(cams) == 2)
    ok = np.arange(21) != 7
    assert np.abs(res.markers[:, ok] - cap.markers[:, ok]).max() < 0.005


def test_marker_seen_by_two_of_three_cameras_is_kept(trial):
    cap, frames = _capture(trial, hidden={"l_knee": ("cam2",), 21: ("cam1",)})
    res = _reconstruct(trial, frames)
    assert not res.missing()
    assert (res.n_views[:, 3] == 2).all() and (res.n_views[:, 20] == 2).all()
    assert np.linalg.norm(res.markers - cap.markers, axis=2).max() < 0.006


def test_anatomical_occlusion_reports_every_marker_seen_once_and_labels_the_rest(trial):
    # with stickers facing along the body's normals this rig (three cameras on one side of the subject)
    # sees most markers once only: those must be reported, the ones it does label must be right
    cap, frames = _capture(trial, occlusion=True)
    n_seen = np.sum([v for v in cap.visible.values()], axis=0)
    res = _reconstruct(trial, frames)
    once = {MARKERS[k] for k in range(21) if n_seen[k] < 2}
    assert once and once <= set(res.missing())
    found = np.flatnonzero(np.isfinite(res.markers[0, :, 0]))
    assert found.size >= 5
    d = np.linalg.norm(res.markers[0, found][:, None] - cap.markers[0][None], axis=2)
    assert np.array_equal(d.argmin(axis=1), found)
    assert np.median(d.min(axis=1)) < 0.003


def test_label_fix_csv_changes_the_labels(full, trial):
    _, frames, res = full
    first = res.first
    i_r, i_l = int(np.flatnonzero(first.labels == 3)[0]), int(np.flatnonzero(first.labels == 4)[0])
    fixes = parse_label_fixes(f"marker,point\nr_knee,{i_l}\n4,{i_r}\n# c7 is not there\nc7,-\n")
    fixed = _reconstruct(trial, frames[:1], fixes=fixes)
    assert fixed.first.labels[i_l] == 3 and fixed.first.labels[i_r] == 4
    assert np.allclose(fixed.markers[0, 2], res.markers[0, 3]) and np.allclose(fixed.markers[0, 3], res.markers[0, 2])
    assert "c7" in fixed.missing()
    xyz = res.points_first[i_r]
    by_pos = parse_label_fixes(f"x,y,z,marker\n{xyz[0]},{xyz[1]},{xyz[2]},l_ankle\n")
    lab = label_markers(res.points_first, standing_template(trial.config.subject_height_m), facing="port",
                        fixes=by_pos)
    assert lab.labels[i_r] == 2


def test_labelling_recovers_any_heading_with_missing_markers_and_clutter(rng):
    T = standing_template(1.80)
    for heading in np.deg2rad([0.0, 75.0, 180.0, 250.0]):
        c, s = np.cos(heading), np.sin(heading)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        pts = (T + rng.normal(scale=0.008, size=T.shape)) @ R.T + np.array([3.0, -1.0, 0.9])
        keep = np.setdiff1d(np.arange(21), [4, 12, 20])
        clutter = np.array([[3.0, -1.0, 3.0], [5.0, 1.0, 1.5]])
        order = rng.permutation(len(keep) + 2)
        allp = np.vstack([pts[keep], clutter])[order]
        # the expected facing is 40 degrees off: the heading search has to find the rest
        res = label_markers(allp, T, facing=(np.cos(heading + 0.7), np.sin(heading + 0.7), 0.0))
        truth = np.concatenate([keep + 1, [0, 0]])[order]
        assert np.array_equal(res.labels, truth)
        assert res.missing == ("r_hip", "r_ear", "c7")
        assert abs(np.angle(np.exp(1j * (res.heading_rad - heading)))) < np.deg2rad(3)


def _draw_discs(centres, diameter_px, size=(120, 160), ss=8):
    """Dark discs on white patches drawn at sub-pixel centres by supersampling."""
    h, w = size
    big = np.full((h * ss, w * ss), 128, np.uint8)
    for x, y in centres:
        c = (int(round(((x + 0.5) * ss - 0.5) * 16)), int(round(((y + 0.5) * ss - 0.5) * 16)))
        cv2.circle(big, c, int(1.25 * diameter_px * ss * 16), 235, -1, cv2.LINE_AA, shift=4)
        cv2.circle(big, c, int(0.5 * diameter_px * ss * 16), 20, -1, cv2.LINE_AA, shift=4)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def test_detection_is_subpixel_and_rejects_noise(rng):
    centres = np.array([[20.3, 30.7], [60.55, 25.1], [100.0, 80.25], [135.8, 95.4]])
    img = _draw_discs(centres, 4.0).astype(np.float64)
    img += rng.normal(scale=1.5, size=img.shape)
    img[5, 5] = img[70, 40] = 0  # single dark pixels
    img[110, 10:150] = 30  # a dark line
    d = detect_markers(np.clip(img, 0, 255).astype(np.uint8))
    assert d.shape == (4, 2)
    err = np.linalg.norm(d[np.argsort(d[:, 0])] - centres, axis=1)
    assert err.max() < 0.08


def test_luma_and_float_images_give_the_same_centres_bit_for_bit(rng):
    # two discs joined across their patches (the half-kernel search) and a clutter of others, in one corner of
    # a large frame: the uint8 path labels the dark pixels' bounding box only, the float path the same way
    centres = np.array([[20.3, 30.7], [60.55, 25.1], [100.0, 80.25], [135.8, 95.4], [141.2, 95.6]])
    frame = np.full((540, 960), 235, np.uint8)
    patch = np.clip(_draw_discs(centres, 4.0).astype(np.float64) + rng.normal(scale=1.5, size=(120, 160)), 0, 255)
    frame[300:420, 700:860] = patch.astype(np.uint8)
    luma = detect_markers(frame)
    floats = detect_markers(frame.astype(np.float64))
    assert len(luma) >= 4
    np.testing.assert_array_equal(luma, floats)


def test_epipolar_distance_of_a_rectified_pair_is_the_row_offset():
    m = CameraModel(640, 360, 500.0, 500.0, 320.0, 180.0)
    a = CameraPose(np.eye(3), np.zeros(3))
    b = CameraPose(np.eye(3), np.array([0.5, 0.0, 0.0]))
    X = np.array([[0.1, 0.2, 3.0], [-0.4, 0.1, 4.0]])
    ua, ub = project(X, m, a), project(X, m, b)
    ub[1, 1] += 2.0
    from trialproc.biomech.static_capture import _fundamental

    d = epipolar_distances(ua, ub, _fundamental(m, a, m, b))
    assert d[0, 0] < 1e-9 and d[1, 1] == pytest.approx(2.0, rel=1e-9)


def test_image_without_markers_is_an_error():
    with pytest.raises(ProcessingError, match="found 0 marker"):
        detect_markers(np.full((100, 100), 128, np.uint8))
    with pytest.raises(ParameterError, match="image: must be a grey image"):
        detect_markers(np.zeros(10))


def test_cameras_whose_epipolar_geometry_does_not_match_are_an_error(full, trial):
    _, frames, _ = full
    dets = [detect_markers(f) for f in frames[0]]
    models = [c.model for c in trial.cameras]
    poses = [c.pose for c in trial.cameras]
    with pytest.raises(ProcessingError, match="epipolar geometry does not match"):
        match_markers(dets, models, [poses[1], poses[0], poses[2]])
    with pytest.raises(ParameterError, match="at least 2 cameras"):
        match_markers(dets[:1], models[:1], poses[:1])
    with pytest.raises(ParameterError, match="one image per camera"):
        _reconstruct(trial, [frames[0][:2]])


def test_too_few_points_or_a_misfit_are_errors(rng):
    T = standing_template(1.75)
    with pytest.raises(ProcessingError, match="at least 4 triangulated markers"):
        label_markers(T[:3], T)
    with pytest.raises(ProcessingError, match="template does not fit"):
        label_markers(rng.uniform(0, 5, size=(21, 3)), T)
    with pytest.raises(ParameterError, match="facing"):
        label_markers(T, T, facing="up")
    with pytest.raises(ParameterError, match="height_m"):
        standing_template(175.0)


def test_bad_label_fixes_are_errors():
    T = standing_template(1.75)
    with pytest.raises(ParameterError, match="line 2: cannot read"):
        parse_label_fixes("marker,point\nr_knee,seven\n")
    with pytest.raises(ParameterError, match="must be a number 1-21"):
        parse_label_fixes("marker,point\nnose,3\n")
    with pytest.raises(ParameterError, match="header must be"):
        parse_label_fixes("name,where\nr_knee,3\n")
    with pytest.raises(ParameterError, match="fixed to point 40"):
        label_markers(T, T, fixes=LabelFixes({3: 40}))
    with pytest.raises(ProcessingError, match="no point within 0.05 m"):
        label_markers(T, T, fixes=parse_label_fixes("x,y,z,marker\n9,9,9,c7\n"))


# ---------------------------------------------------------------- the static_com stage


def _trial_folder(trial, root, *, with_videos=True, orientation=True, **capture):
    import json

    from trialproc.photogrammetry.camera import describe_model
    from trialproc.synth.static import write_static_capture

    cfg = trial.config
    written = write_static_capture(trial, root, seconds=N_FRAMES * 0.04, seed=5, **capture) if with_videos else None
    lines = ["[trial]", 'id = "static-test"', "date = 2010-06-12", "", "[subject]",
             f"mass_kg = {cfg.subject_mass_kg}", f"height_m = {cfg.subject_height_m}", f'facing = "{cfg.facing}"',
             f"ankle_position_m = {list(cfg.ankle_position_m)}", "", "[ship]", 'name = "test"', "length_m = 16.3",
             "", "[[imu]]", 'id = "ship"', 'file = "imu/ship.txt"', ""]
    for c in trial.cameras:
        lines += ["[[camera]]", f'id = "{c.id}"', f'file = "video/{c.id}.avi"', f'field_order = "{c.field_order}"', ""]
    (root / "imu").mkdir()
    (root / "video").mkdir()
    for c in trial.cameras:
        (root / "video" / f"{c.id}.avi").write_bytes(b"")
    (root / "imu" / "ship.txt").write_text("not read by this stage\n")
    if with_videos:
        lines += ["[static]", "videos = { " + ", ".join(f'{c} = "{p}"' for c, p in written["videos"].items()) + " }"]
    (root / "trial.toml").write_text("\n".join(lines) + "\n")
    if orientation:
        cams = {c.id: {"R_ship_from_camera": c.pose.R_ship_from_camera.tolist(),
                       "position_m": c.pose.position_m.tolist(), "intrinsics": describe_model(c.model)}
                for c in trial.cameras}
        (root / "out").mkdir(exist_ok=True)
        (root / "out" / "orientation.json").write_text(json.dumps({"cameras": cams}))
    return written


def _run_stage(root):
    from trialproc.manifest import load_manifest
    from trialproc.runner.core import Pipeline, run_pipeline

    return run_pipeline(load_manifest(root, check_files=False), Pipeline("static", ("static_com",)))


def test_stage_writes_the_com_height_and_the_markers(trial, tmp_path):
    import json

    from trialproc.io.streams import read_stream
    from trialproc.testing import check_stream_contract

    written = _trial_folder(trial, tmp_path, hidden={"l_ear": ("cam1", "cam2", "cam3")})
    rep = _run_stage(tmp_path)
    assert rep.ran == ["static_com"]
    doc = json.loads((tmp_path / "out" / "static_com.json").read_text())
    truth = written["capture"].markers
    true_h = summarise_static_com(estimate_com(truth), truth).com_m[2] - trial.config.ankle_position_m[2]
    # l_ear missing: the head segment (and so the body CoM) is undefined without gap filling
    assert doc["missing_markers"] == {"l_ear": N_FRAMES} and "14 (l_ear)" in doc["describe_missing"]
    assert doc["n_frames"] == N_FRAMES and doc["n_valid_frames"] == 0 and doc["com_height_m"] is None
    assert rep.records[0].summary["com_height_m"] is None
    assert len(doc["points_first_frame"]) >= 20 and doc["seen_by_one_camera"] == {}
    s = read_stream(tmp_path / "out" / "streams" / "static_markers.parquet")
    check_stream_contract(s)
    assert s.data.shape == (N_FRAMES, 63) and s.units["c7_z"] == "m"
    assert np.allclose(s.data["c7_z"], truth[:, 20, 2], atol=0.005)
    assert np.isnan(s.data["l_ear_x"]).all()
    assert 0.53 < true_h / trial.config.subject_height_m < 0.60


def test_stage_com_height_within_a_millimetre_and_cached(trial, tmp_path):
    import json

    written = _trial_folder(trial, tmp_path)
    rep = _run_stage(tmp_path)
    doc = json.loads((tmp_path / "out" / "static_com.json").read_text())
    truth = written["capture"].markers
    true_h = summarise_static_com(estimate_com(truth), truth).com_m[2] - trial.config.ankle_position_m[2]
    assert abs(doc["com_height_m"] - true_h) < 0.001
    assert rep.records[0].summary["com_height_m"] == pytest.approx(doc["com_height_m"])
    assert _run_stage(tmp_path).cached == ["static_com"]
    # a label fix swapping the knees is a new input: the stage runs again and the labels change
    labels = doc["labels_first_frame"]
    (tmp_path / "static" / "label_fixes.csv").write_text(
        f"marker,point\nr_knee,{labels.index(4)}\nl_knee,{labels.index(3)}\n")
    assert _run_stage(tmp_path).ran == ["static_com"]
    doc2 = json.loads((tmp_path / "out" / "static_com.json").read_text())
    assert doc2["labels_first_frame"][labels.index(4)] == 3 and doc2["label_fixes"] == "label_fixes.csv"


def test_stage_is_skipped_without_a_static_section_and_needs_poses(trial, tmp_path):
    _trial_folder(trial, tmp_path, with_videos=False)
    rep = _run_stage(tmp_path)
    assert rep.records[0].status == "skipped" and "no [static]" in rep.records[0].reason
    other = tmp_path / "b"
    other.mkdir()
    _trial_folder(trial, other, orientation=False)
    with pytest.raises(ProcessingError, match="needs the camera poses of orientation.json"):
        _run_stage(other)
