"""Target fields: the CSV, circular targets found and identified by the layout, and the camera recovered."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trialproc.errors import CalibrationError, FormatError, MissingInputError, ParameterError
from trialproc.io.target_field import read_target_field, write_target_field
from trialproc.photogrammetry.camera import INTRINSIC_NAMES, CameraModel, CameraPose, project
from trialproc.photogrammetry.target_field import (
    TargetField,
    calibrate_target_field,
    detect_circular_targets,
    detect_target_field,
)
from trialproc.synth.calibration_media import CalibrationRenderer, interlaced_frames, make_target_field, target_motions

TRUTH = CameraModel(640, 360, 531.2, 529.0, 321.3, 179.0, k1=-0.105, k2=0.085, p1=4e-4, p2=-3e-4)


def _field(depth_m: float, seed: int = 1) -> TargetField:
    ids, pts, diam = make_target_field(depth_m=depth_m, seed=seed)
    return TargetField(tuple(ids), pts, diam, source="field.csv")


@pytest.fixture(scope="module")
def renderer() -> CalibrationRenderer:
    return CalibrationRenderer(TRUTH)


def _pictures(renderer: CalibrationRenderer, field: TargetField, n: int, seed: int, polarity: str = "bright"
              ) -> tuple[list[tuple[str, np.ndarray]], list[tuple[np.ndarray, np.ndarray]]]:
    def render(R: np.ndarray, t: np.ndarray) -> np.ndarray:
        return renderer.target_field(R, t, field.points_m, field.diameters_m, polarity=polarity)

    motions = target_motions(TRUTH, field.points_m, n, seed=seed, distance_m=(0.9, 1.6))
    return list(interlaced_frames(render, motions, seed=seed)), [m.at(0.0) for m in motions]


def test_the_csv_round_trips_and_says_what_is_wrong_with_the_line(tmp_path: Path) -> None:
    f = _field(0.1)
    path = write_target_field(tmp_path / "field.csv", f.ids, f.points_m, f.diameters_m)
    back = read_target_field(path)
    assert back.ids == f.ids and back.references == f.references and not back.planar
    np.testing.assert_array_equal(back.points_m, f.points_m)
    flat = read_target_field(write_target_field(tmp_path / "flat.csv", f.ids, f.points_m * [1, 1, 0]))
    assert flat.planar and flat.references == () and flat.reference_ratio == 1.0
    good = "id,x,y,z\n" + "".join(f"T{i},{i * 0.1},0.0,0.0\n" for i in range(6))
    cases = {
        "id,x,y\nA,1,2\n": r"line 1: header 'id,x,y': missing column\(s\) z",
        "id,x,y,z,colour\nA,1,2,3,red\n": r"line 1: header .*unknown or repeated column\(s\) colour",
        good + "T9,0.1,0.2\n": r"line 8: has 3 field\(s\), the header 4",
        good + "T9,0.1,zero,0\n": r"line 8: a value is not a number",
        good + "T0,0.1,0.2,0\n": r"line 8: target id 'T0' was given before \(line 2\)",
        "id,x,y,z,diameter_m\n" + "".join(f"T{i},{i},0,0,{i * 0.01}\n" for i in range(6)):
            r"line 2: coordinates must be finite and the diameter positive",
        "id,x,y,z\n# a comment\nA,0,0,0\nB,1,0,0\n": r"has 2 target\(s\); a target field needs at least 6",
        "\n\n": "holds no targets",
    }
    for i, (text, msg) in enumerate(cases.items()):
        (tmp_path / f"bad{i}.csv").write_text(text)
        with pytest.raises(FormatError, match=msg):
            read_target_field(tmp_path / f"bad{i}.csv")
    with pytest.raises(MissingInputError, match=r"nope.csv: no such file \(named by calibration_target.file\)"):
        read_target_field(tmp_path / "nope.csv", key="calibration_target.file")


def test_a_field_without_enough_references_cannot_be_identified() -> None:
    f = _field(0.1)
    with pytest.raises(ParameterError, match="target field field.csv: a 3-D field needs 6 to 7 reference targets .*"
                                             "not all in one plane; it has 0"):
        TargetField(f.ids, f.points_m, np.full(len(f.ids), 0.02), source="field.csv").check_matchable()
    flat_refs = f.points_m.copy()
    flat_refs[list(f.references), 2] = 0.0
    with pytest.raises(ParameterError, match="reference targets of a 3-D field must not all lie in one plane"):
        TargetField(f.ids, flat_refs, f.diameters_m).check_matchable()
    with pytest.raises(ParameterError, match="target id 'A' is given twice"):
        TargetField(("A",) * 6, np.zeros((6, 3)), np.ones(6))


@pytest.mark.parametrize("polarity", ["bright", "dark"])
def test_discs_are_found_and_identified_at_sub_pixel_precision(renderer: CalibrationRenderer, polarity: str) -> None:
    field = _field(0.1)
    frames, poses = _pictures(renderer, field, 2, seed=4, polarity=polarity)
    for (label, img), (R, t) in zip(frames, poses, strict=True):
        truth = project(field.points_m, TRUTH, CameraPose.from_camera_transform(R, t))
        blobs = detect_circular_targets(img, polarity=polarity)
        assert len(blobs.areas) == len(field.ids)
        d = np.linalg.norm(blobs.centres[:, None] - truth[None], axis=2).min(axis=1)
        assert np.sqrt(np.mean(d**2)) < 0.1
        view = detect_target_field(img, field, label=label)  # polarity found by itself
        assert view is not None and len(view.image_points) == len(field.ids)
        idx = [int(np.flatnonzero(np.all(field.points_m == X, axis=1))[0]) for X in view.object_points]
        err = view.image_points - truth[idx]  # each disc named as the truth names it
        assert np.abs(err).max() < 0.5 and np.sqrt(np.mean(err**2)) < 0.1


def test_a_picture_without_the_references_gives_no_view(renderer: CalibrationRenderer) -> None:
    field = _field(0.1)
    small = np.full(len(field.ids), 0.02)
    R, t = target_motions(TRUTH, field.points_m, 1, seed=2)[0].at(0.0)
    img = np.clip(renderer.target_field(R, t, field.points_m, small), 0, 255).astype(np.uint8)
    assert detect_target_field(img, field) is None
    with pytest.raises(CalibrationError, match="cam2: the target field field.csv was identified in none of 1 "
                                               "image\\(s\\); its 6 reference targets must all be in view"):
        calibrate_target_field(iter([("a.png", img)]), field, what="cam2: ")


@pytest.mark.parametrize("depth_m", [0.1, pytest.param(0.0, marks=pytest.mark.slow)])
def test_a_target_field_gives_the_truth_within_two_sigma(renderer: CalibrationRenderer, depth_m: float) -> None:
    """A 3-D field (posts up to 10 cm) and, slow, a planar one: seed 2 of bench/calibration_accuracy.py.

    One seed is one draw: the bench's 10 seeds put 98 % of the errors within 2 sigma (3-D field).
    """
    field = _field(depth_m, seed=2)
    frames, _ = _pictures(renderer, field, 10, seed=2)
    res = calibrate_target_field(iter(frames), field, terms=("k1", "k2", "p1", "p2"))
    model = res.model
    names = [n for n in INTRINSIC_NAMES if n != "k3"]
    z = np.array([(getattr(model, n) - getattr(TRUTH, n)) / model.sigmas[n] for n in names])
    assert np.all(np.abs(z) < 2.0), dict(zip(names, z.round(2), strict=True))
    assert 0.2 < float(np.sqrt(np.mean(z**2))) < 1.5
    assert res.n_images == 10 and len(res.views) >= 8 and res.rms_px < 0.1


def test_a_3d_view_starts_from_its_dlt(renderer: CalibrationRenderer) -> None:
    from trialproc.photogrammetry.target_field import initial_camera

    field = _field(0.1)
    frames, _ = _pictures(renderer, field, 3, seed=6)
    views = [v for v in (detect_target_field(img, field, label=lab) for lab, img in frames) if v is not None]
    start = initial_camera(views, (640, 360))
    assert start is not None and abs(start.fx - TRUTH.fx) < 0.1 * TRUTH.fx and abs(start.cx - TRUTH.cx) < 40
    flat = [v for v in (detect_target_field(img, _field(0.0), label=lab)
                        for lab, img in _pictures(renderer, _field(0.0), 1, seed=6)[0]) if v is not None]
    assert flat and initial_camera(flat, (640, 360)) is None  # OpenCV starts a planar field alone



def test_a_poor_target_field_calibration_is_refused_with_the_gate_named(renderer: CalibrationRenderer) -> None:
    from trialproc.photogrammetry.calibrate import CalibrationRefusedError

    field = _field(0.1, seed=2)
    frames, _ = _pictures(renderer, field, 5, seed=2)
    with pytest.raises(CalibrationRefusedError, match=r"(?s)cam2: calibration refused by .*quality gate.*views"):
        calibrate_target_field(iter(frames), field, what="cam2: ", refuse_poor=True)
    res = calibrate_target_field(iter(frames), field)  # written, with the failed gate said
    assert any(line.startswith("views") for line in res.failed_gates) and res.n_found == 5
