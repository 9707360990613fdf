"""deck_motion end to end on an ideal IMU log of a closed-form rigid-body motion."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.errors import InputError, ParameterError
from trialproc.imu import kinematics as km
from trialproc.imu.deck import DECK_UNITS, deck_motion, deck_motion_record, resolve_global_frame
from trialproc.testing import check_stream_contract
from trialproc.types import Stream

PERIOD = 40.0
FS = 100.0


def _imu_stream(m, R_ship_from_sensor, global_frame="ENU"):
    f = m.specific_force(R_ship_from_sensor)
    R_enu_from_sensor = m.R @ R_ship_from_sensor
    R_global_from_sensor = km.R_enu_from_global(global_frame).T @ R_enu_from_sensor
    q = km.matrix_to_quat(R_global_from_sensor)
    gyr = np.einsum("ji,nj->ni", R_ship_from_sensor, m.omega)
    cols = {**{f"acc_{a}": f[:, i] for i, a in enumerate("xyz")},
            **{f"gyr_{a}": gyr[:, i] for i, a in enumerate("xyz")},
            **{f"q_{a}": q[:, i] for i, a in enumerate("wxyz")}}
    units = {k: ("m/s^2" if k.startswith("acc") else "rad/s" if k.startswith("gyr") else "1") for k in cols}
    return Stream.from_arrays(m.t, cols, units, frame="sensor:mti-g", source="mti-g",
                              meta={"global_frame": global_frame})


@pytest.fixture
def setup(motion_factory):
    t = np.arange(0, PERIOD, 1 / FS)
    m = motion_factory(t, period_s=PERIOD)
    R_ss = km.euler_to_matrix(0.0, 0.0, np.pi / 2)[0]
    return m, R_ss


@pytest.mark.parametrize("global_frame", ["ENU", "NED", "NWU"])
def test_deck_motion_recovers_exact_motion(setup, global_frame):
    m, R_ss = setup
    p_sensor = np.array([1.2, 0.3, 0.0])
    ankle = np.array([1.2, 0.4 + 2.0, 0.5])
    out = deck_motion(_imu_stream(m, R_ss, global_frame), position_sensor_m=p_sensor, R_ship_from_sensor=R_ss,
                      global_frame=global_frame, points={"subject": ankle}, derivative="spectral")
    assert set(out) == {"sensor", "subject"}
    for s in out.values():
        check_stream_contract(s)
        assert list(s.data.columns) == list(DECK_UNITS)
        assert s.frame == "ship"
    s = out["subject"]
    ang = np.column_stack([s.column(c) for c in ("roll", "pitch", "yaw")])
    np.testing.assert_allclose(ang, m.angles, atol=1e-10)
    rates = np.column_stack([s.column(c) for c in ("roll_rate", "pitch_rate", "yaw_rate")])
    np.testing.assert_allclose(rates, m.omega, atol=1e-12)
    acc_ang = np.column_stack([s.column(c) for c in ("roll_acc", "pitch_acc", "yaw_acc")])
    # the record holds whole periods of every harmonic of the angles, but the body rates are
    # non-linear in the angles: their spectrum is not band-limited, the FFT derivative is exact to ~1e-8
    np.testing.assert_allclose(acc_ang, m.omega_dot, atol=1e-6)
    acc = np.column_stack([s.column(f"acc_{a}") for a in "xyz"])
    np.testing.assert_allclose(acc, m.accel_point_ship(ankle - p_sensor), atol=1e-5)
    acc0 = np.column_stack([out["sensor"].column(f"acc_{a}") for a in "xyz"])
    np.testing.assert_allclose(acc0, m.accel_point_ship(np.zeros(3)), atol=1e-10)


def test_deck_motion_central_derivative_and_filter(setup):
    m, R_ss = setup
    out = deck_motion(_imu_stream(m, R_ss), position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss,
                      global_frame="ENU", points={})
    acc_ang = np.column_stack([out["sensor"].column(c) for c in ("roll_acc", "pitch_acc", "yaw_acc")])
    # central differences: error ~ (w dt)^2 / 6 * |omega_dot| plus the one-sided ends
    np.testing.assert_allclose(acc_ang[5:-5], m.omega_dot[5:-5], atol=2e-4)
    band = deck_motion(_imu_stream(m, R_ss), position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss,
                       global_frame="ENU", points={}, band_hz=(0.05, 2.0))["sensor"]
    assert band.meta["filter"] == "ideal" and band.meta["band_hz"] == [0.05, 2.0]
    # the band-passed yaw loses its 0.5 rad mean heading; roll is kept
    assert abs(np.mean(band.column("yaw"))) < 1e-9
    np.testing.assert_allclose(band.column("roll"), m.angles[:, 0], atol=2e-3)


def test_missing_samples_stay_missing(setup):
    m, R_ss = setup
    s = _imu_stream(m, R_ss)
    df = s.data.copy()
    df.iloc[1000:1010, df.columns.get_loc("q_w")] = np.nan  # orientation lost for 0.1 s: too long to bridge
    df.iloc[2500:2508, df.columns.get_loc("gyr_y")] = np.nan
    s = s.replace(data=df)
    kw = dict(position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, global_frame="ENU", points={"p": [1.0, 2.0, 0.0]})
    p = deck_motion(s, **kw)["p"]
    assert np.isnan(p.column("roll")[1000:1010]).all() and np.isnan(p.column("acc_x")[1000:1010]).all()
    assert np.isnan(p.column("pitch_rate")[2500:2508]).all() and np.isnan(p.column("pitch_acc")[2500:2508]).all()
    np.testing.assert_allclose(p.column("roll")[:1000], m.angles[:1000, 0], atol=1e-10)
    np.testing.assert_allclose(p.column("roll")[1010:], m.angles[1010:, 0], atol=1e-10)
    assert "bridged_share" not in p.meta
    f = deck_motion(s, band_hz=(0.1, 2.0), **kw)["p"]
    assert np.isnan(f.column("roll")[1000:1010]).all()
    assert np.isfinite(f.column("roll")[:1000]).all()
    # a 3-sample island between gaps cannot be band-passed: NaN, or an error with strict=True
    df.iloc[3000:3010, df.columns.get_loc("gyr_z")] = np.nan
    df.iloc[3013:3020, df.columns.get_loc("gyr_z")] = np.nan
    s2 = s.replace(data=df)
    assert np.isnan(deck_motion(s2, band_hz=(0.1, 2.0), **kw)["p"].column("yaw_rate")[3010:3013]).all()
    with pytest.raises(InputError, match=r"segment\(s\) shorter than 500 samples left NaN"):
        deck_motion(s2, band_hz=(0.1, 2.0), strict=True, **kw)


def test_short_gaps_are_bridged_and_their_share_stated(setup):
    m, R_ss = setup
    s = _imu_stream(m, R_ss)
    kw = dict(position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, global_frame="ENU", points={"p": [1.0, 2.0, 0.0]})
    ref = deck_motion(s, band_hz=(0.1, 2.0), **kw)["p"]
    rng = np.random.default_rng(3)
    drop = np.sort(rng.choice(np.arange(10, len(s) - 10), 80, replace=False))  # 2 % lost samples, isolated
    keep = np.setdiff1d(np.arange(len(s)), drop)
    lossy = s.replace(data=s.data.iloc[keep])
    df = lossy.data.copy()
    df.iloc[2000:2003, df.columns.get_loc("gyr_x")] = np.nan  # and three NaN rows
    lossy = lossy.replace(data=df)
    rec = deck_motion_record(lossy, band_hz=(0.1, 2.0), **kw)
    p = rec.streams["p"]
    assert len(p) == len(keep)
    for c in DECK_UNITS:
        assert np.isfinite(p.column(c)).all(), c
    # linear bridges of 10 ms in a motion of a few seconds' period: close to the gap-free result everywhere
    for c in ("roll", "roll_rate", "pitch_acc", "acc_y"):
        scale = np.abs(ref.column(c)).max()
        assert np.abs(p.column(c) - ref.column(c)[keep]).max() < 1e-3 * scale, c
    share = rec.bridged_share()
    flagged = len(p.meta["bridged_samples"])
    assert share == pytest.approx(flagged / len(p))
    assert 2 * 70 / len(p) <= share <= (2 * 80 + 5) / len(p)  # each lost sample flags its two neighbours
    assert deck_motion_record(s, band_hz=(0.1, 2.0), **kw).bridged_share() == 0.0


def test_a_long_gap_leaves_both_sides_filtered(setup):
    m, R_ss = setup
    s = _imu_stream(m, R_ss)
    keep = np.r_[0:700, 800:len(s)]  # a 1 s gap at 7 s of 40 s: 7 s is less than one period of 0.1 Hz
    kw = dict(position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, global_frame="ENU", points={})
    out = deck_motion(s.replace(data=s.data.iloc[keep]), band_hz=(0.1, 2.0), **kw)["sensor"]
    for c in DECK_UNITS:
        assert np.isfinite(out.column(c)).all(), c
    assert "bridged_share" not in out.meta  # 100 missing samples are not bridged, the sides are filtered apart


def test_orientation_sources_agree(setup):
    m, R_ss = setup
    s = _imu_stream(m, R_ss)
    R = km.quat_to_matrix(np.column_stack([s.column(f"q_{a}") for a in "wxyz"]))
    r, p, y = km.matrix_to_euler(R)
    rm = {f"rm_{i + 1}{j + 1}": R[:, i, j] for i in range(3) for j in range(3)}
    base = s.select([f"{v}_{a}" for v in ("acc", "gyr") for a in "xyz"])
    by_euler = base.with_columns({"roll": r, "pitch": p, "yaw": y}, {"roll": "rad", "pitch": "rad", "yaw": "rad"})
    by_matrix = base.with_columns(rm, {k: "1" for k in rm})
    kw = dict(position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, global_frame="ENU", points={"p": [1, 2, 3]})
    ref = deck_motion(s, **kw)["p"].data
    for other in (by_euler, by_matrix):
        np.testing.assert_allclose(deck_motion(other, **kw)["p"].data.to_numpy(), ref.to_numpy(), atol=1e-9)


def test_deck_motion_bad_inputs(setup):
    m, R_ss = setup
    s = _imu_stream(m, R_ss)
    kw = dict(position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, global_frame="ENU", points={})
    with pytest.raises(ParameterError, match="R_ship_from_sensor: must be a proper rotation"):
        deck_motion(s, **{**kw, "R_ship_from_sensor": 2 * np.eye(3)})
    with pytest.raises(ParameterError, match=r"position_sensor_m: must have shape \(3\)"):
        deck_motion(s, **{**kw, "position_sensor_m": [0, 0]})
    with pytest.raises(ParameterError, match="points: the name 'sensor' is reserved"):
        deck_motion(s, **{**kw, "points": {"sensor": [0, 0, 0]}})
    with pytest.raises(ParameterError, match=r"band_hz: must be \(low_hz, high_hz\) in Hz, got \(0.1,\)"):
        deck_motion(s, **{**kw, "band_hz": (0.1,)})
    with pytest.raises(ParameterError, match="high_hz: must be below the Nyquist frequency 50 Hz"):
        deck_motion(s, **{**kw, "band_hz": (0.1, 80.0)})
    with pytest.raises(ParameterError, match="filter: must be one of 'ideal', 'butterworth'"):
        deck_motion(s, **{**kw, "filter": "kalman"})
    with pytest.raises(ParameterError, match="order: must be an integer from 1 to 12, got 13"):
        deck_motion(s, **{**kw, "band_hz": (0.1, 2.0), "filter": "butterworth", "filter_order": 13})
    with pytest.raises(ParameterError, match="global_frame: must be one of 'ENU', 'NED', 'NWU', got 'XYZ'"):
        deck_motion(s, **{**kw, "global_frame": "xyz"})
    with pytest.raises(ParameterError, match=r"ship_imu: needs orientation columns"):
        deck_motion(s.select(["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"]), **kw)
    with pytest.raises(ParameterError, match=r"ship_imu: 'mti-g' lacks column\(s\) \['gyr_x'"):
        deck_motion(s.select(["acc_x", "acc_y", "acc_z", "q_w", "q_x", "q_y", "q_z"]), **kw)


def test_auto_global_frame_is_the_logs_own(setup):
    m, R_ss = setup
    ned = _imu_stream(m, R_ss, "NED")
    assert resolve_global_frame("auto", ned) == "NED" and resolve_global_frame("nwu", ned) == "NWU"
    assert resolve_global_frame("auto", ned.replace(meta={})) == "ENU"  # a log that does not say: ENU
    kw = dict(position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, points={})
    auto = deck_motion(ned, global_frame="auto", **kw)["sensor"]
    np.testing.assert_allclose(auto.column("roll"), m.angles[:, 0], atol=1e-10)
    with pytest.raises(ParameterError, match="global_frame: must be one of 'ENU', 'NED', 'NWU', got 'ABC'"):
        resolve_global_frame("auto", ned.replace(meta={"global_frame": "abc"}))


def test_filter_order_reaches_the_butterworth_band_pass(setup):
    m, R_ss = setup
    kw = dict(position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, global_frame="ENU", points={},
              band_hz=(0.05, 0.3), filter="butterworth")
    s = _imu_stream(m, R_ss)
    by_order = {n: deck_motion(s, filter_order=n, **kw)["sensor"] for n in (2, 4)}
    # the same as filtering the unfiltered angles with that order: the setting is not dropped on the way
    raw = deck_motion(s, position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss, global_frame="ENU", points={})["sensor"]
    from trialproc.filters import bandpass

    for n, out in by_order.items():
        ref = bandpass(raw.select(["roll"]), low_hz=0.05, high_hz=0.3, method="butterworth", order=n)
        np.testing.assert_allclose(out.column("roll"), ref.column("roll"), atol=1e-12)
    assert np.abs(by_order[2].column("roll") - by_order[4].column("roll")).max() > 1e-4


def test_deck_motion_record_keeps_the_unfiltered_motion_and_its_rms(setup):
    m, R_ss = setup
    ankle = np.array([1.0, 2.0, 0.5])
    rec = deck_motion_record(_imu_stream(m, R_ss), position_sensor_m=[0, 0, 0], R_ship_from_sensor=R_ss,
                             global_frame="auto", points={"subject": ankle}, band_hz=(0.0, 2.0))
    assert list(rec.streams) == ["sensor", "subject", "subject_unfiltered"]
    assert rec.band_hz == (0.0, 2.0) and rec.filter == "ideal" and rec.filter_order == 4
    raw = rec.streams["subject_unfiltered"]
    assert raw.meta["band_hz"] is None and rec.streams["subject"].meta["band_hz"] == [0.0, 2.0]
    np.testing.assert_allclose(raw.column("roll"), m.angles[:, 0], atol=1e-10)
    # a low-pass from 0 Hz keeps the mean heading, which a band-pass removes
    yaw = rec.streams["subject"].column("yaw")
    assert abs(np.mean(yaw) - np.mean(m.angles[:, 2])) < 1e-9 and abs(np.mean(m.angles[:, 2])) > 0.1
    rms = rec.rms()
    assert set(rms) == {"sensor", "subject", "subject_unfiltered"}
    assert rms["subject_unfiltered"]["roll"] == pytest.approx(np.sqrt(np.mean(m.angles[:, 0] ** 2)), rel=1e-9)
    assert set(rms["subject"]) == {"roll", "pitch", "acc_x", "acc_y", "acc_z"}
