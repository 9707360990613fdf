"""The synthetic sensors read what a rigid ship and a swaying subject would make them read."""

import numpy as np
import pytest

from trialproc.imu.kinematics import STANDARD_GRAVITY, euler_rates_to_body_rates, euler_to_matrix, remove_gravity
from trialproc.synth.sensors import ImuNoise, axis_rotation, imu_readings, pendulum_point_motion

W = np.array([0.9, 0.7, 0.3])  # rad/s of roll, pitch, yaw
A = np.array([0.08, 0.03, 0.02])  # rad


def _ship(t):
    ang = A * np.sin(np.outer(t, W))
    rate = A * W * np.cos(np.outer(t, W))
    acc = -A * W**2 * np.sin(np.outer(t, W))
    p_cg = np.c_[0.3 * np.sin(0.8 * t), 0.2 * np.cos(1.1 * t), 0.5 * np.sin(0.6 * t)]
    a_cg = np.c_[-0.3 * 0.64 * np.sin(0.8 * t), -0.2 * 1.21 * np.cos(1.1 * t), -0.5 * 0.36 * np.sin(0.6 * t)]
    return ang, rate, acc, p_cg, a_cg


def _gamma(t):
    w = 1.7
    return 0.05 * np.sin(w * t), 0.05 * w * np.cos(w * t), -0.05 * w**2 * np.sin(w * t)


def _position(t, ankle, axis, h):
    ang, _, _, p_cg, _ = _ship(t)
    R = euler_to_matrix(ang[:, 0], ang[:, 1], ang[:, 2])
    g, _, _ = _gamma(t)
    d = ankle[None] + np.einsum("nij,j->ni", axis_rotation(axis, g), np.array([0, 0, h]))
    return p_cg + np.einsum("nij,nj->ni", R, d)


def test_pendulum_point_acceleration_matches_double_derivative_of_position():
    t = np.linspace(0.0, 10.0, 41)
    ankle, axis, h = np.array([1.2, 0.4, 0.1]), np.array([1.0, 0.0, 0.0]), 0.98
    ang, rate, acc, _, a_cg = _ship(t)
    om, omd = euler_rates_to_body_rates(ang, rate, acc)
    g, gd, gdd = _gamma(t)
    R = euler_to_matrix(ang[:, 0], ang[:, 1], ang[:, 2])
    R_body, om_body, a = pendulum_point_motion(R_enu_from_ship=R, omega_ship=om, omega_dot_ship=omd, a_ref_enu=a_cg,
                                               r_ankle_ship=ankle, axis_ship=axis, gamma=g, gamma_dot=gd,
                                               gamma_ddot=gdd, height_m=h)
    dt = 1e-4
    num = (_position(t + dt, ankle, axis, h) - 2 * _position(t, ankle, axis, h)
           + _position(t - dt, ankle, axis, h)) / dt**2
    assert np.abs(a - num).max() < 2e-6
    # orientation: R_body = R_ship R_sway; angular velocity from dR/dt = R [omega]x
    Rp = euler_to_matrix(*_ship(t + dt)[0].T) @ axis_rotation(axis, _gamma(t + dt)[0])
    Rm = euler_to_matrix(*_ship(t - dt)[0].T) @ axis_rotation(axis, _gamma(t - dt)[0])
    Om = np.einsum("nji,njk->nik", R_body, (Rp - Rm) / (2 * dt))
    om_num = np.c_[Om[:, 2, 1], Om[:, 0, 2], Om[:, 1, 0]]
    assert np.abs(om_body - om_num).max() < 1e-7


def test_noise_free_readings_invert_to_the_true_motion(rng):
    n = 50
    R = euler_to_matrix(rng.normal(scale=0.1, size=n), rng.normal(scale=0.1, size=n), rng.normal(size=n))
    a = rng.normal(size=(n, 3))
    om = rng.normal(size=(n, 3))
    quiet = ImuNoise(0, 0, 0, 0, 0, 0)
    c = imu_readings(R_enu_from_sensor=R, omega_sensor=om, a_enu=a, dt=0.01, rng=rng, noise=quiet)
    f = np.c_[c["acc_x"], c["acc_y"], c["acc_z"]]
    assert np.abs(remove_gravity(f, R) - a).max() < 1e-12
    assert np.abs(np.c_[c["gyr_x"], c["gyr_y"], c["gyr_z"]] - om).max() == 0
    q = np.c_[c["q_w"], c["q_x"], c["q_y"], c["q_z"]]
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    # at rest on a level deck the accelerometer reads +g up
    c0 = imu_readings(R_enu_from_sensor=np.eye(3)[None], omega_sensor=np.zeros((1, 3)), a_enu=np.zeros((1, 3)),
                      dt=0.01, rng=rng, noise=quiet)
    assert c0["acc_z"][0] == pytest.approx(STANDARD_GRAVITY) and c0["acc_x"][0] == 0


def test_noise_has_the_stated_size(rng):
    n = 20000
    noise = ImuNoise(acc_sd=0.01, gyr_sd=0.002, mag_sd=0.0, acc_bias_sd=0.0, gyr_bias_sd=0.0, orientation_sd_rad=0.0)
    c = imu_readings(R_enu_from_sensor=np.repeat(np.eye(3)[None], n, 0), omega_sensor=np.zeros((n, 3)),
                     a_enu=np.zeros((n, 3)), dt=0.01, rng=rng, noise=noise)
    assert np.std(c["acc_x"]) == pytest.approx(0.01, rel=0.03)
    assert np.std(c["gyr_z"]) == pytest.approx(0.002, rel=0.03)
