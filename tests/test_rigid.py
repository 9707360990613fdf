"""The one similarity / rotation fit of the code base against exact transforms."""

import numpy as np
import pytest

from trialproc.errors import ParameterError
from trialproc.rigid import fit_rotation, fit_similarity


def _rotation(rng, d=3):
    q, r = np.linalg.qr(rng.normal(size=(d, d)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_similarity_recovers_an_exact_transform(seed):
    rng = np.random.default_rng(seed)
    R, s, t = _rotation(rng), 0.3 + 3 * rng.random(), rng.normal(size=3)
    X = rng.normal(size=(12, 3))
    s_fit, R_fit, t_fit = fit_similarity(X, s * X @ R.T + t)
    assert s_fit == pytest.approx(s, rel=1e-12)
    np.testing.assert_allclose(R_fit, R, atol=1e-12)
    np.testing.assert_allclose(t_fit, t, atol=1e-12)


def test_rigid_fit_holds_the_scale_and_never_reflects():
    rng = np.random.default_rng(5)
    R, t = _rotation(rng), np.array([1.0, -2.0, 0.5])
    X = rng.normal(size=(8, 3))
    s, R_fit, t_fit = fit_similarity(X, 2.0 * X @ R.T + t, scale=False)
    assert s == 1.0 and np.linalg.det(R_fit) == pytest.approx(1.0)
    # a mirrored set is fitted by the best proper rotation, never by a reflection
    mirrored = X * np.array([1.0, 1.0, -1.0])
    _, R_m, _ = fit_similarity(X, mirrored)
    assert np.linalg.det(R_m) == pytest.approx(1.0)


def test_similarity_is_the_least_squares_optimum_under_noise():
    rng = np.random.default_rng(7)
    R, t = _rotation(rng), rng.normal(size=3)
    X = rng.normal(size=(200, 3))
    Y = 1.5 * X @ R.T + t + 0.01 * rng.normal(size=X.shape)
    s, R_fit, t_fit = fit_similarity(X, Y)
    cost = np.sum((Y - (s * X @ R_fit.T + t_fit)) ** 2)
    for _ in range(20):  # any small perturbation of the answer fits worse
        dR = _rotation(np.random.default_rng(rng.integers(1 << 30)))
        w = 1e-3
        Rp = np.linalg.qr(R_fit + w * dR)[0] @ np.diag(np.sign(np.diag(np.linalg.qr(R_fit + w * dR)[1])))
        assert np.sum((Y - (s * X @ Rp.T + t_fit)) ** 2) >= cost
        assert np.sum((Y - ((s + w) * X @ R_fit.T + t_fit)) ** 2) >= cost


def test_rotation_of_vectors():
    rng = np.random.default_rng(3)
    R = _rotation(rng)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(fit_rotation(v, v @ R.T), R, atol=1e-12)
    np.testing.assert_allclose(fit_rotation(v[:, :2], v[:, :2] @ _rotation(rng, 2).T).shape, (2, 2))


def test_bad_inputs_name_the_problem():
    with pytest.raises(ParameterError, match=r"matched \(n, d\) arrays, got shapes \(3, 3\) and \(4, 3\)"):
        fit_similarity(np.zeros((3, 3)), np.zeros((4, 3)))
    with pytest.raises(ParameterError, match="finite points"):
        fit_similarity(np.full((3, 3), np.nan), np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="points that are not all the same"):
        fit_similarity(np.ones((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="matched"):
        fit_rotation(np.zeros(3), np.zeros(3))
