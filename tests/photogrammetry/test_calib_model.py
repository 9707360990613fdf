"""The distortion terms chosen by the data: synthetic board views of a known camera."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.photogrammetry.calib_detect import board_points
from trialproc.photogrammetry.calib_model import jackknife_sigmas
from trialproc.photogrammetry.calibrate import TargetView, calibrate_camera
from trialproc.photogrammetry.camera import CameraModel, CameraPose, project

TRUTH = CameraModel(640, 480, 530.0, 530.0, 320.0, 240.0, k1=-0.25, k2=0.08)  # no k3, no decentring
OBJ = board_points(6, 9, 0.03)
UP = (0.0, -1.0, 0.0)


def _views(rng: np.random.Generator, *, odd: bool, lens: CameraModel = TRUTH, n: int = 12) -> list[TargetView]:
    """``n`` views of a 9 x 6 board 0.35-0.5 m away through ``lens``, 0.1 px of noise; ``odd`` adds a close one
    whose outer corners alone are pushed outwards by 0.5 r^6 (a k3-like error of that view only)."""
    centre = OBJ.mean(axis=0)
    out = []
    for i in range(n):
        a, e = np.radians(rng.uniform(-30, 30, 2))
        shift = np.r_[rng.uniform(-0.06, 0.06, 2), 0.0]
        eye = centre + shift + rng.uniform(0.35, 0.5) * np.array([np.sin(a) * np.cos(e), np.sin(e),
                                                                   -np.cos(a) * np.cos(e)])
        uv = project(OBJ, lens, CameraPose.look_at(eye, centre + shift, up_ship=UP))
        out.append(TargetView(f"v{i}", uv + rng.normal(scale=0.1, size=uv.shape), OBJ, 100.0, lens.size))
    if odd:
        uv = project(OBJ, TRUTH, CameraPose.look_at(centre + [0.0, 0.0, -0.2], centre, up_ship=UP))
        r = np.linalg.norm((uv - [320.0, 240.0]) / 530.0, axis=1)
        uv = uv + (uv - [320.0, 240.0]) * (0.5 * r**6)[:, None] + rng.normal(scale=0.1, size=uv.shape)
        out.append(TargetView("odd", uv, OBJ, 100.0, TRUTH.size))
    return out


def test_terms_the_views_ask_for() -> None:
    res = calibrate_camera(_views(np.random.default_rng(3), odd=False))
    assert res.lens is not None and {"k1", "k2"} <= set(res.lens.free) and "k3" not in res.lens.free
    # the truth has no decentring either, but a pair of null terms passes AIC's 4 in 13.5 % of sets: here at
    # 2.5 sigma it does (the reason says so)
    assert [s["kept"] for s in res.lens.steps] == [True, True, True, False]
    assert res.lens.reason.startswith("terms chosen by AIC: k1 kept (AIC gain ")
    assert abs(res.model.k1 - TRUTH.k1) < 3 * res.model.sigmas["k1"] and "k3" not in res.model.sigmas
    free = calibrate_camera(_views(np.random.default_rng(3), odd=False), terms="free")
    assert free.lens is not None and free.lens.free == ("k1", "k2", "p1", "p2", "k3")
    fixed = calibrate_camera(_views(np.random.default_rng(3), odd=False), terms="free", fix=["k3", "p1"])
    assert fixed.lens is not None and fixed.lens.free == ("k1", "k2") and fixed.model.k3 == 0.0


def test_a_term_one_view_decides_is_held_and_the_view_named() -> None:
    res = calibrate_camera(_views(np.random.default_rng(3), odd=True), reject=False)
    assert res.lens is not None and res.lens.steps[-1] == {**res.lens.steps[-1], "term": "k3", "kept": True}
    assert "k3" not in res.lens.free  # by AIC k3 was kept (9 sigma), but only the odd view asks for it
    assert "k3 then held: leaving view odd out moves " in res.lens.reason and "(one view decides it)" in res.lens.reason
    assert any(x.startswith("stability: leaving view odd out moves ") for x in res.failed_gates)
    kept = calibrate_camera(_views(np.random.default_rng(3), odd=True), reject=False, terms="free")
    assert kept.lens is not None and "k3" in kept.lens.free  # terms asked for stay; the gate judges them


def _shared_error_views(rng: np.random.Generator, n: int = 14) -> list[TargetView]:
    """Board views whose corners share an error within each view: a smooth quadratic field of 0.25 px
    coefficients, drawn anew for every view, plus 0.05 px independent noise."""
    centre = OBJ.mean(axis=0)
    out = []
    for i in range(n):
        a, e = np.radians(rng.uniform(-35, 35, 2))
        shift = np.r_[rng.uniform(-0.06, 0.06, 2), 0.0]
        eye = centre + shift + rng.uniform(0.35, 0.5) * np.array([np.sin(a) * np.cos(e), np.sin(e),
                                                                   -np.cos(a) * np.cos(e)])
        uv = project(OBJ, TRUTH, CameraPose.look_at(eye, centre + shift, up_ship=UP))
        x, y = ((uv - [320.0, 240.0]) / 320.0).T
        c = rng.normal(scale=0.25, size=(2, 3))
        field = np.column_stack([c[k, 0] * x**2 + c[k, 1] * x * y + c[k, 2] * y**2 for k in range(2)])
        out.append(TargetView(f"v{i}", uv + field + rng.normal(scale=0.05, size=uv.shape), OBJ, 100.0, TRUTH.size))
    return out


def test_sigmas_cover_errors_the_corners_of_a_view_share() -> None:
    formal, reported = [], []
    for seed in range(12):
        res = calibrate_camera(_shared_error_views(np.random.default_rng(seed)), terms=("k1", "k2"), reject=False)
        for n in ("fx", "fy", "cx", "cy", "k1", "k2"):
            err = getattr(res.model, n) - getattr(TRUTH, n)
            formal.append(err / res.formal_sigmas[n])
            reported.append(err / res.model.sigmas[n])
    z_formal, z = float(np.sqrt(np.mean(np.square(formal)))), float(np.sqrt(np.mean(np.square(reported))))
    assert z_formal > 1.6  # OpenCV's sigmas, corners taken as independent: measured 2.1
    assert 0.7 < z < 1.4, z  # the larger of those and the jackknife over the views: measured 0.84
    assert max(abs(x) for x in reported) < 4.0


def test_the_kept_terms_sigmas_cover_a_small_k3_the_choice_held() -> None:
    lens = CameraModel(640, 480, 530.0, 530.0, 320.0, 240.0, k1=-0.25, k2=0.08, k3=-0.04)
    z, z_exact, held, widened = [], [], 0, []
    for seed in range(10):
        res = calibrate_camera(_views(np.random.default_rng(seed), odd=False, lens=lens, n=11), reject=False)
        assert res.lens is not None
        if "k3" in res.lens.free:
            continue
        held += 1
        assert "; sigmas widened to the lens models the views support as well (quasi-AIC, c " in res.lens.reason
        assert ": k3 freed +" in res.lens.reason
        widened.append(res.model.sigmas["k2"] / res.formal_sigmas["k2"])
        z += [(getattr(res.model, n) - getattr(lens, n)) / res.model.sigmas[n] for n in ("k1", "k2")]
        z_exact += [(getattr(res.model, n) - getattr(lens, n)) / res.formal_sigmas[n] for n in ("k1", "k2")]
    assert held >= 5  # k3 = -0.04 is below what 11 views of this board ask for, most of the time (7 of 10)
    assert float(np.sqrt(np.mean(np.square(z_exact)))) > 2.0  # OpenCV's sigmas, the hold taken as exact: 3.6
    assert 0.5 < float(np.sqrt(np.mean(np.square(z)))) < 1.3, z  # measured 0.81
    assert min(widened) > 1.2


def test_jackknife_sigmas_of_a_mean_are_its_standard_error_widened_for_student_s_t() -> None:
    x = np.random.default_rng(5).normal(size=9)
    loo = [{"m": float(np.delete(x, i).mean())} for i in range(9)]
    assert jackknife_sigmas(loo, ["m"])["m"] == pytest.approx(np.std(x, ddof=1) / 3.0 * np.sqrt(8 / 6), rel=1e-12)
    three = [{"m": float(np.delete(x[:3], i).mean())} for i in range(3)]
    assert jackknife_sigmas(three, ["m"])["m"] == pytest.approx(np.std(x[:3], ddof=1) / np.sqrt(3), rel=1e-12)
    assert jackknife_sigmas(loo[:1], ["m"]) == {}


def test_means_of_few_samples_in_units_of_their_jackknife_sigma_have_an_rms_of_one() -> None:
    """Means of 8 normal samples: their errors over the jackknife's standard error alone have an RMS of
    sqrt(7/5) = 1.18 (Student's t with 7 degrees of freedom); over the sigma returned, 1."""
    rng = np.random.default_rng(8)
    z = []
    for _ in range(4000):
        x = rng.normal(size=8)
        loo = [{"m": float(np.delete(x, i).mean())} for i in range(8)]
        z.append(x.mean() / jackknife_sigmas(loo, ["m"])["m"])
    assert abs(float(np.sqrt(np.mean(np.square(z)))) - 1.0) < 0.04
