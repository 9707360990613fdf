"""What every Xsens reader returns: one :class:`XsensLog` per file.

Every reader (ASCII export, binary Xbus/MTData/MTData2 stream or ``.mtb`` log,
ROS 2 MCAP bag) maps its columns onto the canonical names below, in SI units,
so the rest of trialproc never knows which format a log came from.

Time: each device's stream is indexed by **device time** in seconds
(``t``), taken from SampleTimeFine (10 kHz ticks, 32-bit wrap) when present,
else from the unwrapped packet counter divided by the update rate, else from
the sample index. The raw counter stays as column ``packet_counter``. Sync
(:mod:`trialproc.sync`) maps device time onto the trial clock later.

Frames: vector columns ``acc_*``, ``gyr_*``, ``mag_*``, ``dv_*`` are in the
sensor frame (``Stream.frame == "sensor:<device id>"``); orientation columns
``q_*``, ``roll/pitch/yaw`` and ``rm_*`` give the sensor frame relative to the
Xsens global frame named in ``meta["global_frame"]`` (``"ENU"``, ``"NED"`` or
``"NWU"``); ``free_acc_*`` and ``vel_*`` are in that global frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..types import Stream

__all__ = ["XsensLog", "CANONICAL_UNITS", "UNKNOWN_DEVICE", "NOT_MEASURED", "mask_not_measured"]

#: the device key of a log that does not name its device (no id in its stream, header or file name)
UNKNOWN_DEVICE = "unknown"

#: canonical column name -> SI unit
CANONICAL_UNITS: Mapping[str, str] = {
    "packet_counter": "count",
    "sample_time_fine": "count",
    **{f"acc_{a}": "m/s^2" for a in "xyz"},
    **{f"free_acc_{a}": "m/s^2" for a in "xyz"},
    **{f"gyr_{a}": "rad/s" for a in "xyz"},
    **{f"mag_{a}": "a.u." for a in "xyz"},
    **{f"dv_{a}": "m/s" for a in "xyz"},
    **{f"dq_{a}": "1" for a in "wxyz"},
    **{f"q_{a}": "1" for a in "wxyz"},
    "roll": "rad",
    "pitch": "rad",
    "yaw": "rad",
    **{f"rm_{i}{j}": "1" for i in "123" for j in "123"},
    "lat": "rad",
    "lon": "rad",
    "alt": "m",
    **{f"vel_{a}": "m/s" for a in "xyz"},
    "temp": "degC",
    "pressure": "Pa",
    "status": "count",
    "utc_time": "s",  # seconds since the Unix epoch, UTC
}


@dataclass(frozen=True)
class XsensLog:
    """The content of one Xsens file.

    Parameters
    ----------
    path : Path
        The file read.
    format : str
        What it was, e.g. ``"xsens-ascii/mtm2022"``, ``"xsens-ascii/mt-software-2009"``,
        ``"xbus/mtdata2"``, ``"xbus/mtdata"``, ``"xbus-master/mtdata"``, ``"ros2-mcap"``.
    devices : Mapping[str, Stream]
        One stream per device id (8 hex digits, upper case, e.g. ``"00B42D4B"``;
        ``"unknown"`` when the file does not say).
    header : Mapping[str, Any]
        What the file says about itself (update rate in Hz as ``"rate_hz"``,
        firmware, scenario/filter profile, software version, output mode ...).
    """

    path: Path
    format: str
    devices: Mapping[str, Stream]
    header: Mapping[str, Any] = field(default_factory=dict)

    def device(self, device_id: str | None = None) -> Stream:
        """The stream of one device; with ``None``, the only device of the file."""
        from ..errors import InputError

        if device_id is None:
            if len(self.devices) != 1:
                raise InputError(f"{self.path}: holds devices {sorted(self.devices)}; name one")
            return next(iter(self.devices.values()))
        key = device_id.upper() if device_id.upper() in self.devices else device_id
        if key not in self.devices:
            raise InputError(f"{self.path}: no device {device_id!r} (holds {sorted(self.devices)})")
        return self.devices[key]


#: (columns, rows where they are "not measured", columns made missing there, reason): a value no sensor can
#: measure that devices and exports write in place of a missing one
NOT_MEASURED: tuple[tuple[tuple[str, ...], str, tuple[str, ...], str], ...] = (
    (("lat", "lon"), "all_zero", ("lat", "lon", "alt"), "no GNSS fix (latitude and longitude 0)"),
    (("utc_time",), "before_1981", ("utc_time",),
     "no valid UTC (a date before 1981: the GPS epoch 1980-01-06 or zero a receiver reports before it has the time)"),
    (("pressure",), "all_zero", ("pressure",), "pressure 0 Pa (not measured in that sample)"),
    (("mag_x", "mag_y", "mag_z"), "all_zero", ("mag_x", "mag_y", "mag_z"),
     "magnetic field 0 0 0 (not measured in that sample)"),
    (("q_w", "q_x", "q_y", "q_z"), "all_zero", ("q_w", "q_x", "q_y", "q_z"),
     "quaternion 0 0 0 0 (no orientation in that sample)"),
    (tuple(f"rm_{i}{j}" for i in "123" for j in "123"), "all_zero",
     tuple(f"rm_{i}{j}" for i in "123" for j in "123"), "rotation matrix of zeros (no orientation in that sample)"),
)
#: 1981-01-01T00:00:00Z in s since the Unix epoch
_UTC_FIRST_VALID = 347155200.0


def mask_not_measured(stream: Stream) -> Stream:
    """Make the "not measured" placeholders of a device stream missing, and say why.

    GNSS without a fix (latitude = longitude = 0, its altitude with it), UTC
    before 1981 (the GPS epoch 1980-01-06 or 0 a receiver reports without
    the time) and all-zero pressure, magnetic field, quaternion or rotation
    matrix, as the rules in :data:`NOT_MEASURED` list, become NaN.

    Parameters
    ----------
    stream : Stream
        One device of an :class:`XsensLog`.

    Returns
    -------
    Stream
        The same stream when nothing matched; else a copy with the values NaN
        and ``meta["not_measured"]``: column -> ``{"count", "first_sample",
        "reason"}`` (first sample: 0-based index).
    """
    import numpy as np

    df = stream.data
    found: dict[str, dict[str, Any]] = {}
    masked = None
    for cols, rule, targets, reason in NOT_MEASURED:
        if not all(c in df.columns for c in cols):
            continue
        vals = df[list(cols)].to_numpy(dtype=np.float64)
        rows = np.all(vals == 0.0, axis=1) if rule == "all_zero" else vals[:, 0] < _UTC_FIRST_VALID
        if not rows.any():
            continue
        if masked is None:
            masked = df.copy()
        idx = np.flatnonzero(rows)
        for c in targets:
            if c in masked.columns:
                masked.loc[masked.index[idx], c] = np.nan
                found[c] = {"count": int(len(idx)), "first_sample": int(idx[0]), "reason": reason}
    if masked is None:
        return stream
    return stream.replace(data=masked, meta={**stream.meta, "not_measured": found})
