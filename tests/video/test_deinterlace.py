"""Deinterlacers against a progressive ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.synth.render import Background, Blob, FieldRenderer, render_chessboard
from trialproc.video.deinterlace import (
    deinterlace_ela,
    deinterlace_linear,
    deinterlace_motion,
    iter_deinterlaced,
    psnr,
)
from trialproc.video.fields import Field


def _scene(t: float) -> tuple[Blob, ...]:
    return (Blob(60 + 300 * t, 120 + 30 * np.sin(6 * t), 40, 150, vx=300), Blob(200, 60 + 200 * t, 12, 120, vy=200))


def test_motion_adaptive_beats_line_interpolation_on_moving_content() -> None:
    r = FieldRenderer(240, 320, Background(level=60, texture=25, texture_scale_px=1.5, seed=7), noise_sigma=0.0)
    ts = 0.02 * np.arange(12)
    fields = [r.render_field(_scene(t), k % 2) for k, t in enumerate(ts)]
    got: dict[str, list[float]] = {"linear": [], "ela": [], "motion": []}
    for k in range(1, 11):
        truth = r.render_progressive(_scene(ts[k]))
        got["linear"].append(psnr(deinterlace_linear(fields[k], k % 2), truth))
        got["ela"].append(psnr(deinterlace_ela(fields[k], k % 2), truth))
        got["motion"].append(psnr(deinterlace_motion(fields[k - 1], fields[k], fields[k + 1], k % 2), truth))
    mean = {k: float(np.mean(v)) for k, v in got.items()}
    assert mean["motion"] > mean["linear"] + 3.0  # dB
    assert all(m > lin for m, lin in zip(got["motion"], got["linear"], strict=True))
    # through the iterator: the same numbers
    fl = [Field(f, float(t), k % 2, k, k // 2, k % 2, 0) for k, (f, t) in enumerate(zip(fields, ts, strict=True))]
    out = list(iter_deinterlaced(fl, method="motion"))
    assert len(out) == 12 and out[3][0] == pytest.approx(ts[3])
    assert psnr(out[3][1], r.render_progressive(_scene(ts[3]))) == pytest.approx(got["motion"][2])


def test_ela_beats_line_interpolation_on_oblique_edges() -> None:
    th = np.deg2rad(62)
    H = np.array([[30 * np.cos(th), -30 * np.sin(th), 170], [30 * np.sin(th), 30 * np.cos(th), 10], [0, 0, 1]])
    truth = render_chessboard(H, n_cols=6, n_rows=6, height=240, width=320, supersample=4).astype(float)
    for parity in (0, 1):
        field = truth[parity::2]
        missing = np.zeros(truth.shape, bool)
        missing[1 - parity :: 2] = True
        lin = psnr(deinterlace_linear(field, parity), truth, mask=missing)
        ela = psnr(deinterlace_ela(field, parity), truth, mask=missing)
        assert ela > lin + 0.5


def test_line_interpolation_is_exact_on_a_vertical_ramp() -> None:
    ramp = np.repeat(np.arange(20.0)[:, None], 5, axis=1)
    for parity in (0, 1):
        out = deinterlace_linear(ramp[parity::2], parity)
        inner = slice(1, 19)
        np.testing.assert_allclose(out[inner], ramp[inner])
        np.testing.assert_array_equal(out[parity::2], ramp[parity::2])  # the field's own lines untouched


def test_static_scene_is_rebuilt_exactly_by_the_motion_adaptive_method() -> None:
    r = FieldRenderer(60, 80, Background(level=50, texture=30, texture_scale_px=1.0, seed=9), noise_sigma=0.0)
    truth = r.render_progressive([])
    f0, f1, f2 = r.render_field([], 1), r.render_field([], 0), r.render_field([], 1)
    assert psnr(deinterlace_motion(f0, f1, f2, 0), truth) > 45  # only rounding to 8 bits remains
    assert psnr(deinterlace_linear(f1, 0), truth) < psnr(deinterlace_motion(f0, f1, f2, 0), truth) - 10


def test_psnr_and_bad_input() -> None:
    a = np.zeros((4, 4))
    assert psnr(a, a) == np.inf
    assert psnr(a + 255 / 10, a) == pytest.approx(20.0)
    with pytest.raises(ParameterError, match="truth: must have the image's shape"):
        psnr(a, np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="parity: must be one of"):
        deinterlace_linear(a, 2)
    with pytest.raises(ParameterError, match="field: must be a 2-D field"):
        deinterlace_ela(np.zeros(4), 0)
    with pytest.raises(ParameterError, match="previous: neighbouring fields must have"):
        deinterlace_motion(np.zeros((3, 4)), a, a, 0)
    with pytest.raises(ParameterError, match="method: must be one of"):
        list(iter_deinterlaced([], method="yadif"))
