"""aniposelib's ``calibration.toml``: the trial's cameras as a ``CameraGroup`` loads them.

One table per camera, ``[cam_<k>]`` in order, with ``name``, ``size``
(width, height, px), ``matrix`` (the 3x3 camera matrix), ``distortions``
(OpenCV's k1, k2, p1, p2, k3), ``rotation`` (Rodrigues vector) and
``translation`` of the extrinsics ``x_cam = R(rotation) X + translation``,
the world being the ship frame in m; then ``[metadata]``. The same keys and
meanings as ``aniposelib.cameras.CameraGroup.dump``/``load`` (anipose's own
calibration step writes them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..io.mcap_out import CameraEntry

__all__ = ["calibration_toml", "rodrigues"]


def rodrigues(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation vector (axis x angle, rad) of a rotation matrix, as ``cv2.Rodrigues`` gives it."""
    R = np.asarray(R, dtype=np.float64)
    c = max(-1.0, min(1.0, (float(np.trace(R)) - 1.0) / 2.0))
    angle = math.acos(c)
    if angle < 1e-12:
        return np.zeros(3)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if math.pi - angle < 1e-6:  # near 180 deg sin vanishes: the axis from (R + I) / 2 = a a^T, its sign from w
        B = (R + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / math.sqrt(B[k, k])
        axis = -axis if float(w @ axis) < 0 else axis
        return np.asarray(angle * axis / np.linalg.norm(axis), dtype=np.float64)
    return np.asarray(angle * w / (2.0 * math.sin(angle)), dtype=np.float64)


def _vec(v: Sequence[float] | NDArray[np.float64]) -> str:
    return "[ " + ", ".join(repr(float(x)) for x in v) + ",]"


def calibration_toml(cameras: Sequence[CameraEntry], *, error_px: float | None = None) -> str:
    """The text of ``calibration.toml`` for ``cameras`` (module docstring).

    Parameters
    ----------
    cameras : sequence of CameraEntry
        Interior orientation and pose in the ship frame of each camera
        (:func:`trialproc.io.mcap_out.read_mcap_cameras`).
    error_px : float, optional
        The bundle adjustment's reprojection RMS, written as ``metadata.error``.

    Raises
    ------
    ParameterError
        No camera.
    """
    if not cameras:
        raise ParameterError("cameras", "no oriented camera with an interior orientation to export")
    parts = []
    for k, c in enumerate(cameras):
        R_cam_from_ship = np.asarray(c.R_ship_from_camera, dtype=np.float64).T
        t = -R_cam_from_ship @ np.asarray(c.position_m, dtype=np.float64)
        K = np.asarray(c.K, dtype=np.float64)
        parts.append("\n".join([
            f"[cam_{k}]", f'name = "{c.id}"', f"size = [ {int(c.width)}, {int(c.height)},]",
            "matrix = [ " + ", ".join(_vec(row) for row in K) + ",]",
            f"distortions = {_vec(c.dist)}", f"rotation = {_vec(rodrigues(R_cam_from_ship))}",
            f"translation = {_vec(t)}", ""]))
    meta = ["[metadata]", "adjusted = true"]
    if error_px is not None:
        meta.append(f"error = {float(error_px)!r}")
    return "\n".join(parts) + "\n".join(meta) + "\n"
