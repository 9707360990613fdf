"""Field order: from the flags and from the content, on every kind of test clip; fields woven back."""

from __future__ import annotations

from itertools import islice

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.io.video import iter_fields, probe_video
from trialproc.synth.render import Background, Blob, FieldRenderer, FieldScene, render_video
from trialproc.video.fields import Field, comb_energy, detect_field_order, split_fields, weave_field_pair, weave_fields
from trialproc.video.order import FieldOrder, decide_field_order, order_from_pictures

pytestmark = pytest.mark.video

CLIPS = [("tff", ".avi"), ("bff", ".avi"), ("tff", ".mp4"), ("bff", ".mp4"), ("tff", ".mts"), ("bff", ".mts")]


def _frames(path, order: str) -> list[np.ndarray]:
    """Decode and re-weave frames exactly as stored (the order only decides which field comes first)."""
    fields = [f.data.copy() for f in iter_fields(path, field_order=order)]
    return [weave_fields(fields[k], fields[k + 1], field_order=order) for k in range(0, len(fields) - 1, 2)]


@pytest.mark.parametrize(("order", "ext"), CLIPS)
def test_content_shows_the_field_order_of_every_clip(make_clip, order, ext) -> None:
    path, _ = make_clip("order", order, ext, n_fields=40)
    res = detect_field_order(_frames(path, order)[:12])
    assert res.order == order and res.confident
    assert res.ratio > 1.15
    # the reader follows the flags where there are some, and takes the top field first where there are none
    info = probe_video(path)
    assert info.field_order == (order if ext != ".avi" else "unknown")
    first = next(iter_fields(path, field_order="auto"))
    assert first.parity == (0 if order == "tff" or ext == ".avi" else 1)
    # the decision: the flags where there are some, the content for Motion-JPEG; both give the truth
    pictures = order_from_pictures(list(islice(iter_fields(path, field_order="auto"), 24)))
    assert pictures is not None and pictures.order == order and pictures.confident and pictures.n_frames == 12
    got = decide_field_order("auto", container=info.field_order, pictures=pictures)
    assert got == FieldOrder(order, "container" if ext != ".avi" else "pictures")


@pytest.mark.parametrize(("order", "ext"), [("tff", ".avi"), ("bff", ".mp4")])
def test_the_wrong_order_is_less_smooth(make_clip, order, ext) -> None:
    path, truth = make_clip("order", order, ext, n_fields=40)
    wrong = "bff" if order == "tff" else "tff"
    frames = _frames(path, order)
    res = detect_field_order(frames[:12])
    cost_right = res.cost_tff if order == "tff" else res.cost_bff
    cost_wrong = res.cost_bff if order == "tff" else res.cost_tff
    assert cost_wrong > 1.15 * cost_right
    # read in the wrong order, the LED would jump back and forth: field instants no longer follow its path
    fields = list(iter_fields(path, field_order=wrong))
    assert fields[0].parity != fields[1].parity and fields[0].parity == (0 if wrong == "tff" else 1)


def test_static_scene_is_not_confident() -> None:
    r = FieldRenderer(120, 160, Background(level=80, texture=15), noise_sigma=2.0, seed=4)
    frames = [r.render_frame([Blob(80, 60, 4, 100)], [Blob(80, 60, 4, 100)], field_order="tff") for _ in range(8)]
    res = detect_field_order(frames)
    assert not res.confident
    assert res.ratio < 1.1


def test_large_moving_object_gives_a_clear_answer() -> None:
    r = FieldRenderer(120, 160, Background(level=30), noise_sigma=1.0, seed=5)
    scenes = [FieldScene(0.02 * k, (Blob(20 + 4 * k, 60 + 1.5 * k, 30, 150),)) for k in range(16)]
    for order in ("tff", "bff"):
        res = detect_field_order(list(render_video(r, scenes, field_order=order)))
        assert res.order == order and res.ratio > 1.5


def test_split_weave_comb() -> None:
    f = np.arange(48, dtype=np.uint8).reshape(8, 6)
    top, bottom = split_fields(f)
    np.testing.assert_array_equal(weave_fields(top, bottom, field_order="tff"), f)
    np.testing.assert_array_equal(weave_fields(bottom, top, field_order="bff"), f)
    ramp = np.repeat(np.arange(16.0)[:, None], 4, axis=1)  # a linear vertical ramp: no combing at all
    assert comb_energy(ramp[0::2], ramp[1::2]) == pytest.approx(0.0)
    assert comb_energy(ramp[0::2], ramp[1::2] + 2) == pytest.approx(4.0)
    with pytest.raises(ParameterError, match="frame: must be a 2-D image with an even number of rows"):
        split_fields(np.zeros((5, 4)))
    with pytest.raises(ParameterError, match="second: must match"):
        weave_fields(top, bottom[:2], field_order="tff")
    with pytest.raises(ParameterError, match="frames: need at least 2"):
        detect_field_order([f])
    with pytest.raises(ParameterError, match="frames: all frames must have the same shape"):
        detect_field_order([f, f[:4]])


def _field(frame: np.ndarray, parity: int, *, row0: int | None = None, col0: int = 0, frame_index: int = 0) -> Field:
    """The field of ``frame`` (full-frame rows from ``row0``) as a reader yields it."""
    r0 = parity if row0 is None else row0
    return Field(frame[r0::2, col0:], 0.0, parity, parity, frame_index, r0, col0)


def test_a_pair_of_fields_weaves_back_into_its_frame() -> None:
    f = np.arange(80, dtype=np.uint8).reshape(10, 8)
    top, bottom = _field(f, 0), _field(f, 1)
    np.testing.assert_array_equal(weave_field_pair(top, bottom), f)
    np.testing.assert_array_equal(weave_field_pair(bottom, top), f)  # either order
    # a ROI from odd row 3: the bottom field starts above the top one; the result starts at row 4
    roi_top, roi_bottom = _field(f, 0, row0=4, col0=2), _field(f, 1, row0=3, col0=2)
    np.testing.assert_array_equal(weave_field_pair(roi_bottom, roi_top), f[4:10, 2:])
    # an odd number of rows: the longer field is cut to the shorter
    g = f[:9]
    np.testing.assert_array_equal(weave_field_pair(_field(g, 0), _field(g, 1)), g[:8])


def test_fields_that_are_not_a_pair_are_refused() -> None:
    f = np.zeros((8, 6), np.uint8)
    with pytest.raises(ParameterError, match="b: must be the other field of frame 0 .*got parity 0 of frame 0"):
        weave_field_pair(_field(f, 0), _field(f, 0))
    with pytest.raises(ParameterError, match="b: must be the other field of frame 0 .*got parity 1 of frame 3"):
        weave_field_pair(_field(f, 0), _field(f, 1, frame_index=3))
    with pytest.raises(ParameterError, match=r"b: must cover the same columns as the other field \(0 \+ 6\), got 2"):
        weave_field_pair(_field(f, 0), _field(f, 1, col0=2))


def test_the_video_modules_import_no_reader_and_form_no_cycle() -> None:
    """``Field`` lives in ``video/``: the reader depends on the domain's types, never the other way round."""
    from trialproc.runner.hashing import module_imports

    mods = ["trialproc.io.video", "trialproc.video.fields", "trialproc.video.led", "trialproc.video.order",
            "trialproc.video.pipeline", "trialproc.video.deinterlace"]
    packages = {"trialproc", "trialproc.io", "trialproc.video"}  # a parent package is no dependency of its own
    graph: dict[str, set[str]] = {}
    todo = list(mods)
    while todo:  # everything these modules reach
        m = todo.pop()
        if m not in graph:
            graph[m] = {d for d in module_imports(m) if d not in packages and d != m}
            todo += graph[m]
    for m in mods[1:]:
        assert not any(d.startswith("trialproc.io") for d in graph[m]), m
    assert "trialproc.video.fields" in graph["trialproc.io.video"]
    assert graph["trialproc.video.fields"] <= {"trialproc._check", "trialproc.errors"}
    done: set[str] = set()

    def visit(m: str, path: tuple[str, ...]) -> None:
        assert m not in path, " -> ".join((*path, m))
        if m in done:
            return
        for d in graph[m]:
            visit(d, (*path, m))
        done.add(m)

    for m in mods:
        visit(m, ())
