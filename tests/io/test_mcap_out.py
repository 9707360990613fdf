"""The trial MCAP reads back with the mcap reader: summary, channels, counts, time range, content."""

import json

import numpy as np
from mcap.reader import make_reader

from trialproc.io.mcap_out import CameraEntry, ImageFrame, Trajectory, write_trial_mcap
from trialproc.types import Stream


def test_mcap_round_trip_matches_streams(tmp_path, rng):
    t = np.arange(0, 2.0, 0.01)
    roll = 0.05 * np.sin(2 * np.pi * 0.2 * t)
    acc = rng.normal(size=t.size)
    acc[7] = np.nan
    ship = Stream.from_arrays(t, {"roll": roll, "acc_y": acc}, {"roll": "rad", "acc_y": "m/s^2"},
                              frame="ship", source="ship_at_subject")
    led = Stream.from_arrays(t[::2], {"x": t[::2]}, {"x": "px"}, frame="image:cam1", source="cam1")
    cam = CameraEntry("cam1", 1920, 1080, np.array([[1500, 0, 960], [0, 1500, 540], [0, 0, 1.0]]),
                      np.array([-0.1, 0.01, 0, 0, 0]), np.eye(3), np.array([1.0, 2.0, 1.5]))
    traj = Trajectory("led", t[:10], np.c_[t[:10], t[:10], t[:10]])
    t0 = 1276329600.0  # 2010-06-12 08:00:00 UTC
    s = write_trial_mcap(tmp_path / "trial.mcap", streams={"ship_at_subject": ship, "led_cam1": led}, t0_unix_s=t0,
                         cameras=[cam], trajectories=[traj], images=[ImageFrame("cam1", 0.5, b"\xff\xd8jpeg")])
    assert s.counts["/streams/ship_at_subject"] == 200 and s.counts["/streams/led_cam1"] == 100

    with open(tmp_path / "trial.mcap", "rb") as fh:
        reader = make_reader(fh)
        summ = reader.get_summary()
        topics = {c.topic: c for c in summ.channels.values()}
        assert set(topics) == {"/streams/ship_at_subject", "/streams/led_cam1", "/camera/cam1/calibration", "/tf",
                               "/points/led/scene", "/camera/cam1/image"}
        counts = {summ.channels[k].topic: v for k, v in summ.statistics.channel_message_counts.items()}
        assert counts == s.counts
        assert summ.statistics.message_start_time == int(t0 * 1e9)
        assert summ.statistics.message_end_time == int(t0 * 1e9) + int(round(1.99 * 1e9))
        assert summ.chunk_indexes and all(ci.compression == "zstd" for ci in summ.chunk_indexes)
        schema = summ.schemas[topics["/streams/ship_at_subject"].schema_id]
        assert "[m/s^2]" in json.loads(schema.data)["properties"]["acc_y"]["description"]
        assert summ.schemas[topics["/tf"].schema_id].name == "foxglove.FrameTransform"
        got = {}
        for _, _, msg in reader.iter_messages(topics=["/streams/ship_at_subject"], starting_at=int((t0 + 0.05) * 1e9),
                                               ending_at=int((t0 + 0.08) * 1e9)):
            d = json.loads(msg.data)
            got[round(d["t"], 6)] = d
    assert sorted(got) == [0.05, 0.06, 0.07, 0.08]
    assert got[0.06]["roll"] == roll[6] and got[0.07]["acc_y"] is None


def _orientation_doc(intrinsics):
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    cams = {"cam1": {"R_ship_from_camera": R.tolist(), "position_m": [1.0, 2.0, 3.0],
                     "position_sigma_m": [0.001] * 3, "rotation_sigma_rad": [0.002] * 3, "intrinsics": intrinsics},
            "cam2": {"R_ship_from_camera": np.eye(3).tolist(), "position_m": [0.0, 0.0, 2.0]}}
    return {"sigma0_px": 0.4, "reprojection_rms_px": 0.5, "n_points": 10, "n_outliers": 0, "cameras": cams}


def test_cameras_for_the_mcap_come_from_orientation_json(tmp_path):
    from trialproc.io.mcap_out import read_mcap_cameras

    intr = {"fx": 1500.0, "fy": 1490.0, "cx": 960.0, "cy": 540.0, "width": 1920, "height": 1080, "k1": -0.1,
            "k2": 0.0, "p1": 0.0, "p2": 0.002, "k3": 0.03}
    path = tmp_path / "orientation.json"
    path.write_text(json.dumps(_orientation_doc(intr)))
    cams = read_mcap_cameras(path)
    assert [c.id for c in cams] == ["cam1"]  # cam2 has no interior orientation: left out
    c = cams[0]
    np.testing.assert_array_equal(c.K, [[1500.0, 0, 960.0], [0, 1490.0, 540.0], [0, 0, 1.0]])
    np.testing.assert_array_equal(c.dist, [-0.1, 0.0, 0.0, 0.002, 0.03])  # OpenCV's order k1 k2 p1 p2 k3
    np.testing.assert_array_equal(c.R_ship_from_camera, [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(c.position_m, [1.0, 2.0, 3.0])
    assert (c.width, c.height) == (1920, 1080)
    assert read_mcap_cameras(tmp_path / "absent.json") == []  # an IMU-only trial


def test_cameras_for_the_mcap_bad_orientation_json(tmp_path):
    import pytest

    from trialproc.errors import FormatError
    from trialproc.io.mcap_out import read_mcap_cameras

    path = tmp_path / "orientation.json"
    path.write_text(json.dumps(_orientation_doc({"fx": 1500.0, "fy": 1490.0, "cx": 960.0, "cy": 540.0,
                                                 "height": 1080})))
    with pytest.raises(FormatError, match=r"orientation\.json: .*cameras\.cam1\.intrinsics: missing or incomplete"):
        read_mcap_cameras(path)
    path.write_text(json.dumps({"cameras": {"cam1": {"position_m": [0, 0, 0]}}}))
    with pytest.raises(FormatError, match="cameras.cam1: missing 'R_ship_from_camera'"):
        read_mcap_cameras(path)


def test_trajectories_are_the_3d_point_streams_and_the_clock_starts_at_midnight_utc():
    import datetime as dt

    from trialproc.io.mcap_out import t0_unix_from_date, trajectories_from_streams

    t = np.arange(5.0)
    xyz = Stream.from_arrays(t, {"x": t, "y": 2 * t, "z": 3 * t}, {"x": "m", "y": "m", "z": "m"}, frame="ship",
                             source="tri")
    flat = Stream.from_arrays(t, {"x": t}, {"x": "m"}, frame="ship", source="tri")
    trajs = trajectories_from_streams({"points3d_led": xyz, "points3d_flat": flat, "phi": xyz})
    assert [tr.id for tr in trajs] == ["led"]
    np.testing.assert_array_equal(trajs[0].xyz, np.c_[t, 2 * t, 3 * t])
    assert t0_unix_from_date(dt.date(2010, 6, 12)) == 1276300800.0  # 2010-06-12 00:00:00 UTC


def test_stream_messages_are_the_json_of_each_sample_with_null_for_non_finite(tmp_path):
    t = np.array([0.0, 1e-7, 0.1, 12345.678901234567])
    a = np.array([np.inf, -0.0, 5e-324, 1.7976931348623157e308])
    b = np.array([1e16, -np.inf, np.nan, 1 / 3])
    s = Stream.from_arrays(t, {"a": a, 'quote"d': b}, {"a": "m", 'quote"d': "rad"}, frame="ship", source="x")
    write_trial_mcap(tmp_path / "trial.mcap", streams={"x": s}, t0_unix_s=0.0)
    with open(tmp_path / "trial.mcap", "rb") as fh:
        texts = [msg.data.decode() for _, _, msg in make_reader(fh).iter_messages(topics=["/streams/x"])]
    def finite(v):
        return float(v) if np.isfinite(v) else None
    expected = [json.dumps({"t": float(ti), "a": finite(ai), 'quote"d': finite(bi)}, separators=(",", ":"))
                for ti, ai, bi in zip(t, a, b, strict=True)]
    assert sorted(texts, key=lambda x: json.loads(x)["t"]) == expected
