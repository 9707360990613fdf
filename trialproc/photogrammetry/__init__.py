"""trialproc.photogrammetry: camera model, calibration, exterior orientation, camera clocks, triangulation, stability.

The public entry points (import from the sub-modules; nothing heavy is
imported here):

* :mod:`.camera` - ``CameraModel``, ``CameraPose``, ``project``, ``undistort_points``
* :mod:`.calibrate` - ``detect_target``, ``select_views``, ``calibrate_camera``, ``calibrate_from_frames``
* :mod:`.relative` - ``relative_pose``, ``initial_orientation``, ``orient_cameras``
* :mod:`.exterior` - ``orient_from_tracks`` (a trial's cameras from their LED tracks), ``led_points``
* :mod:`.timing` - ``ClockShift``, ``common_instants``, ``refine_time_offsets``, ``tie_to_switch``,
  ``refine_clock_maps`` (the camera clocks refined by the photogrammetry)
* :mod:`.bundle` - ``bundle_adjust``, ``KnownDistance``, ``BundleResult``, ``pose_from_gravity``
* :mod:`.triangulate` - ``triangulate``
* :mod:`.stability` - ``detect_camera_motion``
* :mod:`.precision` - ``point_precision``, ``precision_map``, ``fraser_q``
"""

__all__: list[str] = []
