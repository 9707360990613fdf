"""OpenSim files: IMU orientations as ``.sto`` (OpenSense) and marker trajectories as ``.trc``.

Orientations (``*_orientations.sto``): the format OpenSense's IMU readers
write and ``IMUPlacer``/``IMUInverseKinematicsTool`` read. A header of
``key=value`` lines (``DataRate``, ``DataType=Quaternion``, ``version=3``,
``OpenSimVersion``) closed by ``endheader``, then a tab-separated table
whose first column is ``time`` (s) and each other column one IMU, named
``<id>_imu`` (OpenSense pairs a column with the model body of that name
without the suffix), holding its unit quaternion as ``w,x,y,z``: the sensor's
orientation in the IMU's own earth frame (Xsens ENU or NWU, z up, named in
the header's ``earth_frame``), exactly as the log holds it. OpenSim's
ground is y up: give OpenSense the rotation from that frame (for z-up Xsens
data ``sensor_to_opensim_rotations = -pi/2 0 0``), as with Xsens' own exports.

Markers (``.trc``): the tab-separated Motion Analysis format OpenSim's
``TRCFileAdapter`` reads: ``PathFileType 4``, the rate/count/units line,
``Frame#``, ``Time`` and one name per marker over its ``X<n> Y<n> Z<n>``
columns, a blank line, then one row per frame (frames from 1). Coordinates
in m in OpenSim's axes: X = ship x (forward), Y = ship z (up), Z = -ship y
(starboard), right-handed; a marker not seen in a frame is ``NaN``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .._check import check_shape
from ..errors import ParameterError
from ..types import Stream

__all__ = ["sto_orientations", "trc_markers", "marker_names", "R_OPENSIM_FROM_SHIP", "QUATERNION_COLUMNS"]

#: OpenSim ground (x forward, y up, z right) from the ship frame (x forward, y port, z up)
R_OPENSIM_FROM_SHIP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: the quaternion columns of an IMU stream, in OpenSim's order w, x, y, z
QUATERNION_COLUMNS = ("q_w", "q_x", "q_y", "q_z")
_OPENSIM_VERSION = "4.4"


def _rate_hz(t: NDArray[np.float64]) -> float:
    return float(1.0 / np.median(np.diff(t))) if len(t) > 1 else 0.0


def sto_orientations(imus: Mapping[str, Stream], *, earth_frame: str = "") -> str:
    """The OpenSense orientations file of IMUs sampled together (module docstring).

    Parameters
    ----------
    imus : mapping of label to Stream
        Each IMU's stream (columns ``q_w, q_x, q_y, q_z``), all on the same
        time base; the label becomes the column ``<label>_imu``.
    earth_frame : str
        The frame the quaternions are in (``"ENU"``, ``"NWU"``), written to the header.

    Returns
    -------
    str
        The file's text.

    Raises
    ------
    ParameterError
        No IMU, an IMU without quaternions, or IMUs on different time bases.
    """
    if not imus:
        raise ParameterError("imus", "no IMU stream with orientations (q_w, q_x, q_y, q_z) to export")
    t = next(iter(imus.values())).t
    cells: list[list[str]] = []
    for label, s in imus.items():
        if not set(QUATERNION_COLUMNS) <= set(s.data.columns):
            raise ParameterError(label, f"has no orientation: needs the columns {', '.join(QUATERNION_COLUMNS)}")
        if len(s.t) != len(t) or not np.array_equal(s.t, t):
            raise ParameterError(label, "is not on the time base of the first IMU: resample before export")
        q = s.data[list(QUATERNION_COLUMNS)].to_numpy(dtype=np.float64)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        cells.append([",".join(f"{v:.9g}" for v in row) if np.all(np.isfinite(row)) else "nan,nan,nan,nan"
                      for row in q])
    head = [f"DataRate={_rate_hz(t):.6f}", "DataType=Quaternion", "version=3", f"OpenSimVersion={_OPENSIM_VERSION}"]
    if earth_frame:
        head.append(f"earth_frame={earth_frame}")
    lines = [*head, "endheader", "\t".join(["time", *(f"{k}_imu" for k in imus)])]
    lines += ["\t".join([f"{t[i]:.6f}", *(c[i] for c in cells)]) for i in range(len(t))]
    return "\n".join(lines) + "\n"


def marker_names(stream: Stream) -> list[str]:
    """Marker names of a stream with ``<name>_x, <name>_y, <name>_z`` columns (or one point ``x, y, z``)."""
    cols = list(stream.data.columns)
    if {"x", "y", "z"} <= set(cols):
        return [""]
    return [c[:-2] for c in cols if c.endswith("_x") and f"{c[:-2]}_y" in cols and f"{c[:-2]}_z" in cols]


def trc_markers(stream: Stream, *, file_name: str, names: Sequence[str] | None = None) -> str:
    """The ``.trc`` text of a marker stream in the ship frame (module docstring), in m, OpenSim's axes.

    Parameters
    ----------
    stream : Stream
        Markers as ``<name>_x, _y, _z`` columns (m, ship frame), or one point ``x, y, z`` (named ``file_name``'s stem).
    file_name : str
        The file's name, as the header's first line carries it.
    names : sequence of str, optional
        The markers to write (default: every one, in column order).

    Raises
    ------
    ParameterError
        No markers, or a stream not in the ship frame.
    """
    if stream.frame != "ship":
        raise ParameterError("frame", f"markers must be in the ship frame, got {stream.frame!r}")
    found = marker_names(stream)
    chosen = list(names) if names is not None else found
    if not chosen or any(n not in found for n in chosen):
        raise ParameterError("markers", f"no markers {chosen!r} in the stream (it has {found!r})")
    xyz = np.stack([stream.data[[f"{n}_x" if n else "x", f"{n}_y" if n else "y", f"{n}_z" if n else "z"]].to_numpy()
                    for n in chosen], axis=1)
    xyz = check_shape("markers", xyz, (None, len(chosen), 3)) @ R_OPENSIM_FROM_SHIP.T
    labels = [n or file_name.rsplit(".", 1)[0] for n in chosen]
    t = stream.t
    rate = _rate_hz(t)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{rate:.6f}\t{rate:.6f}\t{len(t)}\t{len(labels)}\tm\t{rate:.6f}\t1\t{len(t)}",
             "\t".join(["Frame#", "Time", *(f"{n}\t\t" for n in labels)]).rstrip("\t"),
             "\t".join(["", "", *(f"X{k}\tY{k}\tZ{k}" for k in range(1, len(labels) + 1))]),
             ""]
    for i in range(len(t)):
        vals = ["NaN" if not np.isfinite(v) else f"{v:.6f}" for v in xyz[i].ravel()]
        lines.append("\t".join([str(i + 1), f"{t[i]:.6f}", *vals]))
    return "\n".join(lines) + "\n"
