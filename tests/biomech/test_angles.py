"""gamma (LED, ship frame), alpha (MTx quaternions) and alpha = gamma + phi on synthetic sway."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from trialproc.biomech.angles import (
    alpha_from_imu,
    check_alpha_gamma_phi,
    check_inverted_pendulum,
    gamma_from_led,
    lean_from_deck_sensor,
    phi_from_ship_attitude,
    sway_basis,
)
from trialproc.errors import ParameterError
from trialproc.testing import check_stream_contract
from trialproc.types import Stream

FS = 100.0
ANKLE = np.array([1.2, 0.4, 0.0])
L_LED = 1.0  # ankle -> LED at CoM height, m
#: the MTx mounted on the back, rotated 90 deg about the body axis (a non-trivial mounting)
R_BODY_FROM_SENSOR = Rotation.from_euler("z", 90, degrees=True).as_matrix()


def _rot(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(angle)[:, None] * axis).as_matrix()


FACING = {
    "port": np.array([0, 1.0, 0]),
    "starboard": np.array([0, -1.0, 0]),
    "forward": np.array([1.0, 0, 0]),
    "aft": np.array([-1.0, 0, 0]),
}


def _scene(
    facing: str,
    n: int = 1500,
    *,
    roll_amp: float = 0.08,
    pitch_amp: float = 0.0,
    out_amp: float = 0.0,
    yaw: float = 0.7,
) -> dict[str, np.ndarray]:
    """Ship motion, true sway and the resulting LED track and MTx quaternions.

    The upright body has x = facing direction, y = its left, z = deck normal;
    it leans by gamma about the sway axis a = f x z (a backward lean) after a
    lean rho about d = a x z, which tilts it towards -a (out of the plane).
    """
    t = np.arange(n) / FS
    gamma = 0.03 * np.sin(2 * np.pi * 0.25 * t) + 0.01 * np.sin(2 * np.pi * 0.9 * t + 1.0)
    rho = out_amp * np.sin(2 * np.pi * 0.1 * t)
    roll = roll_amp * np.sin(2 * np.pi * 0.12 * t)
    pitch = pitch_amp * np.sin(2 * np.pi * 0.17 * t + 0.4)
    z = np.array([0.0, 0.0, 1.0])
    f = FACING[facing]
    B_body = np.stack([f, np.cross(z, f), z], axis=1)
    a = np.cross(f, z)  # the sway axis f x z
    R_ship_from_body = _rot(a, gamma) @ _rot(np.cross(a, z), rho) @ B_body
    led = ANKLE + L_LED * R_ship_from_body[:, :, 2]
    R_world_from_ship = Rotation.from_euler("ZYX", np.stack([np.full(n, yaw), pitch, roll], axis=1)).as_matrix()
    R_world_from_sensor = R_world_from_ship @ R_ship_from_body @ R_BODY_FROM_SENSOR
    return {
        "t": t,
        "gamma": gamma,
        "rho": rho,
        "roll": roll,
        "pitch": pitch,
        "led": led,
        "R_ws": R_world_from_sensor,
        "yaw": np.full(n, yaw),
    }


def _imu_stream(t: np.ndarray, R: np.ndarray, *, frame: str = "ENU") -> Stream:
    q = Rotation.from_matrix(R).as_quat()  # scipy: x, y, z, w
    cols = {"q_w": q[:, 3], "q_x": q[:, 0], "q_y": q[:, 1], "q_z": q[:, 2]}
    return Stream.from_arrays(
        t, cols, {k: "1" for k in cols}, frame="sensor:mtx", source="person", meta={"global_frame": frame}
    )


#: thesis eq. 4.12-4.13: phi is the deck angle about the sway axis f x z
PHI_TRUTH = {
    "port": lambda s: s["roll"],
    "starboard": lambda s: -s["roll"],
    "forward": lambda s: -s["pitch"],
    "aft": lambda s: s["pitch"],
}


@pytest.mark.parametrize("facing", ["port", "starboard", "forward", "aft"])
def test_noise_free_angles_match_truth(facing: str) -> None:
    across = facing in ("port", "starboard")
    s = _scene(facing, roll_amp=0.08 if across else 0.0, pitch_amp=0.0 if across else 0.05)
    g = gamma_from_led(s["led"], ANKLE, facing=facing, t=s["t"])
    check_stream_contract(g)
    np.testing.assert_allclose(g.column("gamma"), s["gamma"], atol=1e-9)
    np.testing.assert_allclose(g.column("height_m"), L_LED * np.cos(s["gamma"]), atol=1e-12)
    phi_true = PHI_TRUTH[facing](s)
    a = alpha_from_imu(_imu_stream(s["t"], s["R_ws"]), facing=facing, R_body_from_sensor=R_BODY_FROM_SENSOR)
    check_stream_contract(a)
    np.testing.assert_allclose(a.column("alpha"), s["gamma"] + phi_true, atol=1e-9)
    a2 = alpha_from_imu(
        _imu_stream(s["t"], s["R_ws"]), facing=facing, R_body_from_sensor=R_BODY_FROM_SENSOR, ship_yaw=s["yaw"]
    )
    np.testing.assert_allclose(a2.column("alpha"), s["gamma"] + phi_true, atol=1e-9)
    phi = phi_from_ship_attitude(s["roll"], s["pitch"], facing=facing)
    np.testing.assert_allclose(phi, phi_true, atol=1e-12)
    res = check_alpha_gamma_phi(a, g, phi)
    assert res.n == len(s["t"]) and res.rms < 1e-9 and res.max_abs < 1e-9


@pytest.mark.parametrize("facing", ["starboard", "aft"])
def test_gamma_sigma_covers_the_error_of_noisy_points(facing: str) -> None:
    """Points with 1, 2 and 3 mm of noise on x, y, z: the stated sigma is the spread of gamma's error."""
    s = _scene(facing, roll_amp=0.0)
    rng = np.random.default_rng(11)
    sig = np.broadcast_to([1e-3, 2e-3, 3e-3], s["led"].shape)
    g = gamma_from_led(s["led"] + rng.normal(size=s["led"].shape) * sig, ANKLE, facing=facing, t=s["t"],
                       sigma_m=np.asarray(sig))
    z = (g.column("gamma") - s["gamma"]) / g.column("gamma_sigma")
    assert 0.95 < np.sqrt(np.mean(z**2)) < 1.05
    # upright, only the point's error along the lean direction (where the subject faces) counts: y (2 mm)
    # for a port/starboard facing, x (1 mm) fore/aft
    along = 2e-3 if facing == "starboard" else 1e-3
    upright = np.abs(s["gamma"]) < 1e-3
    assert np.median(g.column("gamma_sigma")[upright]) == pytest.approx(along / L_LED, rel=0.01)
    with pytest.raises(ParameterError, match=r"sigma_m: must be >= 0 and finite"):
        gamma_from_led(s["led"], ANKLE, facing=facing, t=s["t"], sigma_m=-np.asarray(sig))


def test_out_of_plane_lean_from_both_sensors_and_pendulum_flag() -> None:
    s = _scene("port", roll_amp=0.0, out_amp=np.deg2rad(3.0))
    g = gamma_from_led(s["led"], ANKLE, facing="port", t=s["t"])
    np.testing.assert_allclose(g.column("gamma"), s["gamma"], atol=1e-9)
    np.testing.assert_allclose(g.column("out_of_plane"), -s["rho"], atol=1e-9)  # positive towards +a
    np.testing.assert_allclose(g.column("oop_m"), -L_LED * np.sin(s["rho"]), atol=1e-12)
    a = alpha_from_imu(_imu_stream(s["t"], s["R_ws"]), facing="port", R_body_from_sensor=R_BODY_FROM_SENSOR)
    np.testing.assert_allclose(a.column("alpha"), s["gamma"], atol=1e-9)
    np.testing.assert_allclose(a.column("out_of_plane"), -s["rho"], atol=1e-9)
    chk = check_inverted_pendulum(g, max_out_of_plane_rad=np.deg2rad(2.0))
    expected = np.abs(s["rho"]) <= np.deg2rad(2.0)
    np.testing.assert_array_equal(chk.holds, expected)
    assert chk.first_violation_t == pytest.approx(s["t"][np.flatnonzero(~expected)[0]])
    assert chk.max_out_of_plane_rad == pytest.approx(np.deg2rad(3.0), rel=1e-4)


def test_pendulum_flag_on_height_change() -> None:
    s = _scene("forward", roll_amp=0.0)
    led = s["led"].copy()
    led[1000:, 2] -= 0.05  # the subject bends the knees
    chk = check_inverted_pendulum(gamma_from_led(led, ANKLE, facing="forward", t=s["t"]), max_height_change_m=0.03)
    assert chk.holds[:1000].all() and not chk.holds[1000:].any()
    assert chk.first_violation_t == pytest.approx(s["t"][1000])
    assert chk.fraction_holding == pytest.approx(1000 / 1500)


def test_general_ship_motion_residual_is_reported() -> None:
    """Roll, pitch and yaw together: alpha = gamma + phi is a planar identity, the residual says how far."""
    s = _scene("port", roll_amp=np.deg2rad(5.0), pitch_amp=np.deg2rad(2.0))
    g = gamma_from_led(s["led"], ANKLE, facing="port", t=s["t"])
    a = alpha_from_imu(_imu_stream(s["t"], s["R_ws"]), facing="port", R_body_from_sensor=R_BODY_FROM_SENSOR)
    res = check_alpha_gamma_phi(a, g, phi_from_ship_attitude(s["roll"], s["pitch"], facing="port"))
    assert 0 < res.rms < np.deg2rad(0.05)
    assert res.to_dict()["n"] == 1500


def test_noisy_sensors_rms_below_0p2_deg(rng: np.random.Generator) -> None:
    """Noise: LED 1 mm per coordinate (videogrammetry); MTx orientation 0.15 deg per axis (thesis 5.4.1)."""
    s = _scene("starboard", n=3000)
    led = s["led"] + rng.normal(0.0, 1e-3, s["led"].shape)
    noise = Rotation.from_rotvec(rng.normal(0.0, np.deg2rad(0.15), (3000, 3))).as_matrix()
    R_noisy = noise @ s["R_ws"]
    g = gamma_from_led(led, ANKLE, facing="starboard", t=s["t"])
    a = alpha_from_imu(_imu_stream(s["t"], R_noisy), facing="starboard", R_body_from_sensor=R_BODY_FROM_SENSOR)
    err_g = np.rad2deg(np.sqrt(np.mean((g.column("gamma") - s["gamma"]) ** 2)))
    err_a = np.rad2deg(np.sqrt(np.mean((a.column("alpha") - s["gamma"] - PHI_TRUTH["starboard"](s)) ** 2)))
    assert err_g <= 0.2 and err_a <= 0.2
    assert err_g > 0.01 and err_a > 0.05  # the noise is really there
    res = check_alpha_gamma_phi(a, g, phi_from_ship_attitude(s["roll"], s["pitch"], facing="starboard"))
    assert np.rad2deg(res.rms) <= 0.3


def test_euler_input_and_ned_global_frame_agree_with_quaternions() -> None:
    s = _scene("aft", roll_amp=0.0, pitch_amp=0.05)
    ref = alpha_from_imu(_imu_stream(s["t"], s["R_ws"]), facing="aft", R_body_from_sensor=R_BODY_FROM_SENSOR)
    ypr = Rotation.from_matrix(s["R_ws"]).as_euler("ZYX")
    eul = Stream.from_arrays(
        s["t"],
        {"roll": ypr[:, 2], "pitch": ypr[:, 1], "yaw": ypr[:, 0]},
        {"roll": "rad", "pitch": "rad", "yaw": "rad"},
        frame="sensor:mtx",
        source="person",
    )
    np.testing.assert_allclose(
        alpha_from_imu(eul, facing="aft", R_body_from_sensor=R_BODY_FROM_SENSOR).column("alpha"),
        ref.column("alpha"),
        atol=1e-12,
    )
    R_ned = np.diag([1.0, -1.0, -1.0]) @ s["R_ws"]  # the z-up world read as NWU, turned into NED
    ned = alpha_from_imu(_imu_stream(s["t"], R_ned, frame="NED"), facing="aft", R_body_from_sensor=R_BODY_FROM_SENSOR)
    np.testing.assert_allclose(ned.column("alpha"), ref.column("alpha"), atol=1e-12)


def test_led_stream_input_and_nan_rows() -> None:
    s = _scene("port", n=50)
    led = s["led"].copy()
    led[7] = np.nan
    st = Stream.from_arrays(
        s["t"],
        {"x": led[:, 0], "y": led[:, 1], "z": led[:, 2]},
        {"x": "m", "y": "m", "z": "m"},
        frame="ship",
        source="led:cam1",
    )
    g = gamma_from_led(st, ANKLE, facing="port")
    assert np.isnan(g.column("gamma")[7]) and np.isfinite(np.delete(g.column("gamma"), 7)).all()
    np.testing.assert_allclose(np.delete(g.column("gamma"), 7), np.delete(s["gamma"], 7), atol=1e-9)
    res = check_alpha_gamma_phi(g.column("gamma"), g.column("gamma"), np.zeros(50))
    assert res.n == 49


def test_sign_convention_is_a_backward_lean_about_f_cross_z() -> None:
    """Positive angles: anticlockwise about f x z (ship +x facing port, the thesis' case), a backward lean."""
    np.testing.assert_allclose(sway_basis("port"), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(sway_basis("forward"), [[-1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-15)
    for facing in ("port", "starboard", "forward", "aft"):
        back = -FACING[facing]
        g = gamma_from_led((np.array([0.0, 0.0, 1.0]) + 0.1 * back)[None], (0.0, 0.0, 0.0), facing=facing)
        assert g.column("gamma")[0] == pytest.approx(np.arctan(0.1)), facing
    # a sloped deck: measured from a normal tilted by 0.1 rad about +x, the same point leans 0.1 rad less
    n = (0.0, -np.sin(0.1), np.cos(0.1))
    g = gamma_from_led(np.array([[0.0, -0.1, 1.0]]), (0.0, 0.0, 0.0), facing="port", deck_normal=n)
    assert g.column("gamma")[0] == pytest.approx(np.arctan(0.1) - 0.1, abs=1e-12)
    # a roll of +0.1 rad (anticlockwise about x, starboard side down): phi = +0.1 facing port, -0.1 starboard
    roll, pitch = np.array([0.1]), np.array([0.0])
    assert phi_from_ship_attitude(roll, pitch, facing="port")[0] == pytest.approx(0.1)
    assert phi_from_ship_attitude(roll, pitch, facing="starboard")[0] == pytest.approx(-0.1)


def test_bad_inputs() -> None:
    s = _scene("port", n=10)
    with pytest.raises(ParameterError, match="facing: must be one of 'port', 'starboard', 'forward', 'aft'"):
        gamma_from_led(s["led"], ANKLE, facing="up")
    with pytest.raises(ParameterError, match="deck_normal: must be a non-zero vector"):
        gamma_from_led(s["led"], ANKLE, facing="port", deck_normal=(0, 0, 0))
    with pytest.raises(ParameterError, match="must not be parallel to the sway axis of facing 'port'"):
        gamma_from_led(s["led"], ANKLE, facing="port", deck_normal=(1, 0, 0))
    with pytest.raises(ParameterError, match=r"led_ship: must have shape \(n, 3\)"):
        gamma_from_led(s["led"][:, :2], ANKLE, facing="port")
    with pytest.raises(ParameterError, match=r"t: must have shape \(10,\)"):
        gamma_from_led(s["led"], ANKLE, facing="port", t=np.arange(3.0))
    cam = Stream.from_arrays(
        s["t"],
        {c: s["led"][:, i] for i, c in enumerate("xyz")},
        {c: "m" for c in "xyz"},
        frame="camera:cam1",
        source="led",
    )
    with pytest.raises(ParameterError, match="must be in the ship frame"):
        gamma_from_led(cam, ANKLE, facing="port")
    acc = Stream.from_arrays(s["t"], {"acc_x": np.zeros(10)}, {"acc_x": "m/s^2"}, frame="sensor:x", source="p")
    with pytest.raises(ParameterError, match="needs columns q_w..q_z, roll/pitch/yaw or rm_11..rm_33"):
        alpha_from_imu(acc, facing="port")
    imu = _imu_stream(s["t"], s["R_ws"])
    with pytest.raises(ParameterError, match="R_body_from_sensor: must be a proper rotation"):
        alpha_from_imu(imu, facing="port", R_body_from_sensor=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ParameterError, match="ship_yaw: is supported for z-up global frames"):
        alpha_from_imu(_imu_stream(s["t"], s["R_ws"], frame="NED"), facing="port", ship_yaw=np.zeros(10))
    with pytest.raises(ParameterError, match="global_frame: must be one of"):
        alpha_from_imu(_imu_stream(s["t"], s["R_ws"], frame="XYZ"), facing="port")
    with pytest.raises(ParameterError, match="must have one length, got 3, 2, 3"):
        check_alpha_gamma_phi(np.zeros(3), np.zeros(2), np.zeros(3))
    with pytest.raises(ParameterError, match="no sample where all three are finite"):
        check_alpha_gamma_phi(np.full(3, np.nan), np.zeros(3), np.zeros(3))
    with pytest.raises(ParameterError, match="max_out_of_plane_rad: must be finite and > 0"):
        check_inverted_pendulum(gamma_from_led(s["led"], ANKLE, facing="port"), max_out_of_plane_rad=0.0)


def _orientation_stream(t: np.ndarray, R: np.ndarray) -> Stream:
    q = Rotation.from_matrix(R).as_quat()  # x, y, z, w
    cols = {"q_w": q[:, 3], "q_x": q[:, 0], "q_y": q[:, 1], "q_z": q[:, 2]}
    return Stream.from_arrays(t, cols, dict.fromkeys(cols, "1"), frame="ENU", source="mtx")


def test_lean_relative_to_a_deck_sensor_cancels_the_ship_and_the_mountings() -> None:
    """Ship rolling, pitching and turning; both MTx mounted askew: the relative lean is gamma - gamma_mid."""
    t = np.arange(0, 20, 0.01)

    def ship_at(t: np.ndarray) -> Rotation:
        return Rotation.from_euler("zyx", np.c_[0.3 + 0.02 * t, 0.05 * np.sin(0.7 * t), 0.12 * np.sin(1.1 * t + 0.3)])

    ship = ship_at(t)
    gamma = 0.04 * np.sin(2.1 * t) + 0.02 * np.sin(5.3 * t + 1.0)
    axis = np.array([0.2, 1.0, 0.0]) / np.hypot(0.2, 1.0)  # the ankle axis in the ship frame
    body = Rotation.from_rotvec(gamma[:, None] * axis)
    person_mount = Rotation.from_euler("xyz", [80, -5, 30], degrees=True)
    deck_mount = Rotation.from_euler("xyz", [3, 2, -120], degrees=True)
    person = _orientation_stream(t, (ship * body * person_mount).as_matrix())
    deck = _orientation_stream(t, (ship * deck_mount).as_matrix())
    lean = lean_from_deck_sensor(person, deck)
    check_stream_contract(lean)
    got = lean.column("lean")
    want = gamma - gamma[t.size // 2]
    sign = np.sign(got @ want)
    assert np.abs(sign * got - want).max() < 1e-9
    # on other instants the deck sensor is interpolated (slerp): still exact to the interpolation
    deck_half = _orientation_stream(t[::2] + 0.005, (ship_at(t[::2] + 0.005) * deck_mount).as_matrix())
    got2 = lean_from_deck_sensor(person, deck_half).column("lean")
    inner = (t > 0.1) & (t < 19.9)
    assert np.abs(np.sign(got2 @ want) * got2 - want)[inner].max() < 1e-4


def test_lean_relative_to_a_deck_sensor_bad_input() -> None:
    t = np.arange(2.0)
    s = _orientation_stream(t, np.stack([np.eye(3)] * 2))
    with pytest.raises(ParameterError, match="person_imu: fewer than three instants with both orientations"):
        lean_from_deck_sensor(s, s)


def _deck_stream(s: dict[str, np.ndarray]) -> Stream:
    cols = {"roll": s["roll"], "pitch": s["pitch"], "yaw": s["yaw"]}
    return Stream.from_arrays(s["t"], cols, {k: "rad" for k in cols}, frame="ship", source="deck")


def _led_stream(t: np.ndarray, xyz: np.ndarray) -> Stream:
    cols = {a: xyz[:, i] for i, a in enumerate("xyz")}
    return Stream.from_arrays(t, cols, {a: "m" for a in cols}, frame="ship", source="points3d_led")


#: NWU from ENU: north is ENU's y, west is ENU's -x
R_NWU_FROM_ENU = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("frame", ["ENU", "NWU"])
def test_body_angles_of_a_trial_match_the_truth(frame: str) -> None:
    from trialproc.biomech.angles import measure_body_angles

    s = _scene("port", yaw=0.7)
    R = s["R_ws"] if frame == "ENU" else R_NWU_FROM_ENU @ s["R_ws"]
    # the LED is carried elsewhere first (the wand, far from the subject), then worn at CoM height
    led = s["led"].copy()
    led[:300] += np.array([3.0, 2.0, 0.5])
    res = measure_body_angles(_deck_stream(s), facing="port", person_imu=_imu_stream(s["t"], R, frame=frame),
                              R_body_from_sensor=R_BODY_FROM_SENSOR, led_points=_led_stream(s["t"], led),
                              ankle_m=ANKLE)
    # alpha in the ship's sway plane (the deck's heading carried into the MTx's frame) = gamma + roll
    np.testing.assert_allclose(res.alpha.column("alpha"), s["gamma"] + s["roll"], atol=1e-9)
    np.testing.assert_allclose(res.phi.column("phi"), s["roll"], atol=1e-12)
    assert res.n_led_points == len(s["t"]) - 300 and res.subject_led.t[0] == s["t"][300]
    np.testing.assert_allclose(res.gamma.column("gamma"), s["gamma"][300:], atol=1e-9)
    assert res.residual.rms < 1e-9 and res.residual.n == len(s["t"]) - 300
    assert res.pendulum.fraction_holding == 1.0 and abs(res.led_offset_rad) < 1e-12
    summ = res.summary()
    assert summ["subject_led"] == {"n": len(s["t"]) - 300, "t_first_s": s["t"][300], "t_last_s": s["t"][-1]}
    assert summ["pendulum"]["flagged"] is False and summ["alpha_gamma_phi"]["rms_rad"] < 1e-9
    assert {res.alpha.source, res.gamma.source, res.phi.source} == {"angles:alpha", "angles:gamma", "angles:phi"}


def test_alpha_s_sigma_is_its_disagreement_with_the_video_and_the_thesis_figure_without_one() -> None:
    from trialproc.biomech.angles import ALPHA_SIGMA_RAD, measure_body_angles

    s = _scene("port", yaw=0.7)
    # the MTx's attitude drifts slowly about the sway axis (world frame, yaw 0.7): alpha is off by err, worse
    # than the thesis' 0.15 deg
    err = 0.004 + 0.003 * np.sin(2 * np.pi * 0.05 * s["t"])
    axis_world = _rot(np.array([0.0, 0.0, 1.0]), np.array([0.7]))[0] @ np.cross(FACING["port"], [0.0, 0.0, 1.0])
    R = _rot(axis_world, err) @ s["R_ws"]
    imu = _imu_stream(s["t"], R)
    res = measure_body_angles(_deck_stream(s), facing="port", person_imu=imu, R_body_from_sensor=R_BODY_FROM_SENSOR,
                              led_points=_led_stream(s["t"], s["led"]), ankle_m=ANKLE)
    np.testing.assert_allclose(res.alpha.column("alpha") - (s["gamma"] + s["roll"]), err, atol=1e-6)
    rms = float(np.sqrt(np.mean(err**2)))
    np.testing.assert_allclose(res.alpha.column("alpha_sigma"), rms, rtol=1e-3)
    assert res.alpha.units["alpha_sigma"] == "rad"
    assert res.summary()["alpha_sigma"] == {"rad": pytest.approx(rms, rel=1e-3), "from": "video"}
    # a residual smaller than the thesis' figure does not make alpha better than it
    small = _imu_stream(s["t"], _rot(axis_world, 0.2 * err) @ s["R_ws"])
    res = measure_body_angles(_deck_stream(s), facing="port", person_imu=small,
                              R_body_from_sensor=R_BODY_FROM_SENSOR, led_points=_led_stream(s["t"], s["led"]),
                              ankle_m=ANKLE)
    assert res.residual.rms < ALPHA_SIGMA_RAD and res.summary()["alpha_sigma"] == {"rad": ALPHA_SIGMA_RAD,
                                                                                   "from": "thesis"}
    alone = measure_body_angles(_deck_stream(s), facing="port", person_imu=imu, R_body_from_sensor=R_BODY_FROM_SENSOR)
    assert np.all(alone.alpha.column("alpha_sigma") == ALPHA_SIGMA_RAD) and alone.alpha_sigma_from == "thesis"
    assert abs(ALPHA_SIGMA_RAD - 0.0026180) < 1e-7  # 0.15 deg


def test_an_led_worn_off_the_sway_plane_is_no_lean_out_of_it() -> None:
    from trialproc.biomech.angles import measure_body_angles, sway_axis

    s = _scene("port")
    c = 0.12  # the LED sits 12 cm off the sway plane (on the hip, towards the cameras)
    led = s["led"] + c * sway_axis("port")
    res = measure_body_angles(_deck_stream(s), facing="port", led_points=_led_stream(s["t"], led), ankle_m=ANKLE)
    assert res.led_offset_rad == pytest.approx(np.arctan2(c, L_LED), abs=1e-12)
    np.testing.assert_allclose(res.gamma.column("gamma"), s["gamma"], atol=1e-9)
    assert res.pendulum.max_out_of_plane_rad < 1e-9 and not res.summary()["pendulum"]["flagged"]
    assert res.alpha is None and res.residual is None and "alpha_gamma_phi" not in res.summary()


def test_body_angles_without_the_subjects_led() -> None:
    from trialproc.biomech.angles import measure_body_angles

    s = _scene("port")
    alone = measure_body_angles(_deck_stream(s), facing="port")
    assert alone.gamma is None and alone.alpha is None and alone.summary() == {"facing": "port"}
    far = _led_stream(s["t"], s["led"] + np.array([0.0, 0.0, 3.0]))  # 4 m above the ankle: not the subject
    res = measure_body_angles(_deck_stream(s), facing="port", led_points=far, ankle_m=ANKLE)
    assert res.gamma is None and res.n_led_points == 0
    assert res.summary()["subject_led"] == {"n": 0, "note": "no stretch of LED points looks like the subject's LED"}
    few = _led_stream(s["t"][:9], s["led"][:9])
    assert measure_body_angles(_deck_stream(s), facing="port", led_points=few, ankle_m=ANKLE).gamma is None
    with pytest.raises(ParameterError, match="facing: must be one of"):
        measure_body_angles(_deck_stream(s), facing="up")
