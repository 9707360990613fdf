"""The set-up and timeline of a synthetic sea trial (pure data, no randomness but the seed).

Geometry (ship frame {s}: x forward, y to port, z up; origin at the ship's
centre of gravity, the point whose motion the RAOs give; the working deck at
``DECK_Z`` above it) follows the thesis' cabin set-up (5.3.2, 5.5.1): three
camcorders high on the cabin walls, 2-4 m from the subject, who stands on
the deck behind the wheelhouse; the MTi-G bolted to the deck nearby.

Timeline (trial clock, s), kept apart so every event is unambiguous:

====================  ======================================================
0.8                   mechanical switch hits the person's MTx and lights the
                      switch LED for 0.3 s (ties video to the Xbus clock; by
                      protocol the first LED event of the recording)
1.6 - 2.1             sync LED on (event 1: ties the cameras together)
3.0 - 3.0 + wand      the wand LED rests 1 s on a marked spot of the deck
                      ("wand_home"), then is swept through the measurement
                      volume (exterior orientation by bundle adjustment)
after the wand        the subject's LED at CoM height is on (gamma)
end - 3.4             the switch hits the MTx again (second tie: clock rates)
end - 2.0 - end - 1.5 sync LED on again (second camera event: clock rates)
====================  ======================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .._check import check_option, check_positive
from ..errors import ParameterError

__all__ = ["SynthConfig", "Timeline", "DECK_Z", "timeline", "wand_path", "wand_home", "CAMERA_RIG", "WAND_HOLD_S"]

Array = NDArray[np.float64]

#: height of the working deck above the centre of gravity, m
DECK_Z = 0.9

#: camera centres and aim points in the ship frame (cabin walls, thesis Figure 5.26 style)
CAMERA_RIG: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((4.3, 1.6, DECK_Z + 2.1), (2.0, -0.1, DECK_Z + 1.0)),
    ((4.1, -2.2, DECK_Z + 2.0), (2.0, -0.1, DECK_Z + 1.0)),
    ((0.2, -2.4, DECK_Z + 2.2), (2.0, -0.1, DECK_Z + 1.0)),
)


@dataclass(frozen=True)
class SynthConfig:
    """Everything that defines a synthetic trial; the same config and seed give the same bytes.

    Parameters
    ----------
    seed : int
        Seed of every random draw (wave phases, sensor noise, pixel noise).
    duration_s : float
        Length of the trial on the trial clock (>= 16 s).
    width, height : int
        Video frame size (1920x1080 like the thesis' camcorders; smaller for quick trials).
    hs_m, tp_s : float
        Significant wave height and peak period of the sea state.
    spectrum : {"jonswap", "bretschneider", "pierson-moskowitz"}
    wave_heading_deg : float
        Wave direction relative to the ship (180 = head seas, 90 = beam seas from starboard).
    speed_mps : float
        Ship speed; one of the speeds of the RAO table (the bundled table has 0 and 4 m/s).
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces.
    ship_format, person_format : {"ascii", "mtb", "mcap"}
        File formats of the two IMU logs.
    video_codec : {"mjpeg", "h264"}
    field_orders : tuple of {"tff", "bff"}
        Field order of each camera.
    h264_crf : int
        x264's constant rate factor of every H.264 file (0-51; at 1080i with the default pixel noise 14
        gives about 25 Mbit/s, the top of AVCHD's range, 15 about 13 Mbit/s, 18 under 4 Mbit/s).
    clock_drifts_ppm : tuple of float, optional
        Rate error of the Xbus Master's clock and of each camera's, ppm (trial = offset + (1 + ppm 1e-6)
        device). None draws them: the Xbus 20-45 ppm fast, each camera within +-40 ppm.
    """

    seed: int = 1
    duration_s: float = 60.0
    width: int = 1920
    height: int = 1080
    hs_m: float = 1.0
    tp_s: float = 5.0
    spectrum: str = "jonswap"
    wave_heading_deg: float = 110.0
    speed_mps: float = 4.0
    facing: str = "port"
    subject_mass_kg: float = 77.3
    subject_height_m: float = 1.754
    ship_format: str = "ascii"
    person_format: str = "mtb"
    video_codec: str = "mjpeg"
    field_orders: tuple[str, ...] = ("tff", "bff", "tff")
    pixel_noise: float = 1.2
    jpeg_quality: int = 80
    h264_crf: int = 14
    calibration_views: int = 14
    imu_rate_hz: float = 100.0
    ship_imu_position_m: tuple[float, float, float] = (1.1, 0.35, DECK_Z)
    ankle_position_m: tuple[float, float, float] = (2.0, -0.1, DECK_Z)
    sync_led_m: tuple[float, float, float] = (2.6, 0.7, DECK_Z + 1.55)
    switch_led_m: tuple[float, float, float] = (1.5, -0.55, DECK_Z + 1.2)
    camera_rig: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = CAMERA_RIG
    clock_drifts_ppm: tuple[float, ...] | None = None
    extra: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.duration_s < 16:
            raise ParameterError("duration_s", f"must be at least 16 s for the event timeline, got {self.duration_s}")
        check_positive("hs_m", self.hs_m)
        check_positive("tp_s", self.tp_s)
        if self.width < 160 or self.height < 120 or self.height % 2:
            raise ParameterError("width/height", f"need at least 160x120 and an even height, got "
                                 f"{self.width}x{self.height}")
        check_option("spectrum", self.spectrum, ("jonswap", "bretschneider", "pierson-moskowitz"))
        check_option("facing", self.facing, ("port", "starboard", "forward", "aft"))
        for k in ("ship_format", "person_format"):
            check_option(k, getattr(self, k), ("ascii", "mtb", "mcap"))
        check_option("video_codec", self.video_codec, ("mjpeg", "h264"))
        if not 0 <= self.h264_crf <= 51:
            raise ParameterError("h264_crf", f"must be 0-51 (x264's constant rate factor), got {self.h264_crf}")
        for fo in self.field_orders:
            check_option("field_orders", fo, ("tff", "bff"))
        if len(self.field_orders) != len(self.camera_rig):
            raise ParameterError("field_orders", f"one per camera ({len(self.camera_rig)}), got {self.field_orders}")
        if self.clock_drifts_ppm is not None:
            if len(self.clock_drifts_ppm) != 1 + len(self.camera_rig):
                raise ParameterError("clock_drifts_ppm", f"one for the Xbus and one per camera "
                                     f"({1 + len(self.camera_rig)}), got {self.clock_drifts_ppm}")
            if not all(abs(d) <= 1000.0 for d in self.clock_drifts_ppm):
                raise ParameterError("clock_drifts_ppm", f"each within +-1000 ppm, got {self.clock_drifts_ppm}")

    @property
    def n_cameras(self) -> int:
        return len(self.camera_rig)

    @property
    def focal_px(self) -> float:
        """Principal distance: a camcorder's wide end, about 62 degrees of horizontal view."""
        return 0.83 * self.width

    @property
    def wave_heading_rad(self) -> float:
        return math.radians(self.wave_heading_deg)


@dataclass(frozen=True)
class Timeline:
    """When each LED is lit (trial clock): lists of (on, off) intervals, s."""

    sync: tuple[tuple[float, float], ...]
    switch: tuple[tuple[float, float], ...]
    wand: tuple[float, float]
    subject: tuple[float, float]
    switch_hit_s: tuple[float, ...]


def timeline(duration_s: float) -> Timeline:
    """The event timeline of a trial of this length (see the module docstring)."""
    wand = min(12.0, 0.3 * duration_s)
    return Timeline(
        sync=((1.6, 2.1), (duration_s - 2.0, duration_s - 1.5)),
        switch=((0.8, 1.1), (duration_s - 3.4, duration_s - 3.1)),
        wand=(3.0, 3.0 + wand),
        subject=(3.5 + wand, duration_s - 3.8),
        switch_hit_s=(0.8, duration_s - 3.4),
    )


#: how long the wand rests at its home spot before the sweep, s
WAND_HOLD_S = 1.0


def wand_path(t: Array, t0: float, t1: float, centre: Array, half_extent: Array) -> Array:
    """Wand LED positions (n, 3): at rest at its home spot for :data:`WAND_HOLD_S`, then a Lissajous sweep
    filling the box ``centre +- half_extent`` until ``t1`` (the home spot is where the sweep starts)."""
    u = np.clip((np.asarray(t, dtype=np.float64) - t0 - WAND_HOLD_S) / (t1 - t0 - WAND_HOLD_S), 0.0, 1.0)
    ph = 2 * np.pi * u
    # the sweep starts (home) at the bottom of the box, well off the line of the switch and sync LEDs: the
    # three reference points then fix the frame's rotation to about 0.25 deg with 3 mm each (10 cm off
    # that line, the home of an earlier sweep left 2 deg about it)
    pos: Array = centre[None] + half_extent[None] * np.c_[np.sin(ph), np.sin(2 * ph + 0.6), -np.cos(3 * ph)]
    return pos


def wand_home(config: SynthConfig) -> Array:
    """The marked spot where the wand LED rests (ship frame, m)."""
    tl = timeline(config.duration_s)
    home: Array = wand_path(np.array([tl.wand[0]]), *tl.wand, wand_centre(config), WAND_HALF_EXTENT_M)[0]
    return home


#: half size of the box the wand sweeps, m
WAND_HALF_EXTENT_M = np.array([0.5, 0.55, 0.45])


def wand_centre(config: SynthConfig) -> Array:
    """Centre of the wand's sweep: in front of the subject at chest height (ship frame, m)."""
    c: Array = np.asarray(config.ankle_position_m, dtype=np.float64) + np.array([0.2, 0.1, 1.1])
    return c
