"""IMU versus videogrammetry on the plate test (thesis 5.4.2, Figures 5.11, 5.12).

The IMU sits on a rigid plate carrying three or more photogrammetric
targets. From the targets' 3D positions per video frame:

1. the plate pose, ``R_world_from_plate`` and its origin, by the rigid
   (Kabsch) fit of the plate's known target layout (:func:`fit_plate_pose`,
   through :func:`trialproc.rigid.fit_similarity`);
2. the sensor's position and orientation, through the mounting
   ``R_plate_from_sensor`` and the sensor's position on the plate;
3. the sensor's acceleration by differentiating its position twice, plus
   gravity, turned into the sensor frame: the specific force an
   accelerometer measures, ``f_sensor = R_sensor_from_world (a_world - g_world)``
   ("the components due to gravity were calculated and added", thesis 5.4.2);
4. Z-Y-X Euler angles of ``R_world_from_sensor``.

Both are compared with the IMU's own acceleration and orientation at the
video instants (IMU linearly interpolated; the two records must already be on
one clock). Each channel gets bias (mean IMU - video), RMS difference, the
standard deviation of the difference and the correlation.

The lab (video) frame must have z up; the IMU's global frame (ENU, NWU or
NED, ``meta["global_frame"]``) shares the vertical but not the heading, so
roll and pitch compare directly while a constant heading offset shows up as
the yaw bias.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_finite, check_increasing, check_positive, check_shape
from ..biomech.rotations import R_from_quaternion, R_global_from_stream, euler_zyx_from_R, quaternion_from_R
from ..errors import ParameterError, ProcessingError
from ..filters import lowpass
from ..rigid import fit_similarity
from ..types import Stream

__all__ = ["ChannelAgreement", "ImuVideoResult", "fit_plate_pose", "second_derivative", "compare_imu_video"]

_CHANNELS = ("acc_x", "acc_y", "acc_z", "roll", "pitch", "yaw")
_Z_UP_FROM = {"ENU": np.eye(3), "NWU": np.eye(3), "NED": np.diag([1.0, -1.0, -1.0])}


@dataclass(frozen=True)
class ChannelAgreement:
    """Agreement of one channel, IMU minus video.

    ``bias`` is the mean difference, ``rms`` the RMS difference, ``std`` the
    standard deviation of the difference (RMS with the bias removed),
    ``corr`` Pearson's correlation (NaN if a channel is constant), ``n`` the
    number of samples used; in the channel's unit (m/s^2 or rad).
    """

    name: str
    unit: str
    bias: float
    rms: float
    std: float
    corr: float
    n: int


@dataclass(frozen=True)
class ImuVideoResult:
    """Output of :func:`compare_imu_video`.

    Arrays have one row per video frame (time ``t``, s, trial clock); ``acc_*``
    is specific force in the sensor frame (m/s^2), ``euler_*`` Z-Y-X roll,
    pitch, yaw (rad), video world / IMU global frame. ``fit_rms_m`` is the
    Kabsch residual per frame (m).
    """

    t: NDArray[np.float64]
    acc_video: NDArray[np.float64]
    acc_imu: NDArray[np.float64]
    euler_video: NDArray[np.float64]
    euler_imu: NDArray[np.float64]
    fit_rms_m: NDArray[np.float64]
    channels: Mapping[str, ChannelAgreement]

    def to_stream(self, *, frame: str = "sensor") -> Stream:
        """Both sides per video frame as one Stream (``acc_x_video``, ``acc_x_imu``, ``roll_video`` ...)."""
        return _result_stream(self, frame)

    def to_dict(self) -> dict[str, Any]:
        """Key figures for ``summary.json`` (SI units)."""
        return {
            name: {"bias": c.bias, "rms": c.rms, "std": c.std, "corr": c.corr, "n": c.n, "unit": c.unit}
            for name, c in self.channels.items()
        } | {"fit_rms_m": float(np.nanmedian(self.fit_rms_m)) if np.isfinite(self.fit_rms_m).any() else None}


def _result_stream(res: ImuVideoResult, frame: str) -> Stream:
    cols: dict[str, NDArray[np.float64]] = {}
    units: dict[str, str] = {}
    for src, acc, eul in (("video", res.acc_video, res.euler_video), ("imu", res.acc_imu, res.euler_imu)):
        for j, a in enumerate("xyz"):
            cols[f"acc_{a}_{src}"], units[f"acc_{a}_{src}"] = acc[:, j], "m/s^2"
        for j, name in enumerate(("roll", "pitch", "yaw")):
            cols[f"{name}_{src}"], units[f"{name}_{src}"] = eul[:, j], "rad"
    cols["fit_rms"], units["fit_rms"] = res.fit_rms_m, "m"
    return Stream.from_arrays(res.t, cols, units, frame=frame, source="imu_video", meta={"summary": res.to_dict()})


def fit_plate_pose(
    targets_world: NDArray[np.float64],
    targets_plate: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Rigid pose of the plate per frame from 3+ targets (Kabsch).

    Parameters
    ----------
    targets_world : ndarray, shape (n_frames, n_targets, 3)
        Measured target positions, world (lab) frame, m; NaN = not seen.
    targets_plate : ndarray, shape (n_targets, 3)
        The same targets in the plate frame, m; not collinear.

    Returns
    -------
    R_world_from_plate : ndarray, shape (n_frames, 3, 3)
    p_world : ndarray, shape (n_frames, 3)
        Plate-frame origin in the world frame, m.
    rms_m : ndarray, shape (n_frames,)
        RMS residual of the fit, m. Frames with fewer than 3 targets (or
        collinear visible targets) are NaN.

    Notes
    -----
    Minimises ``sum |R b_k + p - w_k|^2`` (Kabsch 1976) per frame with
    :func:`trialproc.rigid.fit_similarity` (scale held at 1).
    """
    B = check_finite("targets_plate", check_shape("targets_plate", targets_plate, (None, 3)))
    n_t = B.shape[0]
    W = check_shape("targets_world", targets_world, (None, n_t, 3))
    if n_t < 3:
        raise ParameterError("targets_plate", f"needs at least 3 targets for an orientation, got {n_t}")
    if _is_collinear(B):
        raise ParameterError("targets_plate", "targets are collinear; the orientation about their line is undefined")
    n = W.shape[0]
    R = np.full((n, 3, 3), np.nan)
    p = np.full((n, 3), np.nan)
    rms = np.full(n, np.nan)
    seen = np.asarray(np.isfinite(W).all(axis=2), dtype=bool)
    for i in range(n):
        k = seen[i]
        if k.sum() < 3 or _is_collinear(B[k]):
            continue
        b, w = B[k], W[i, k]
        _, R[i], p[i] = fit_similarity(b, w, scale=False)
        rms[i] = float(np.sqrt(np.mean(np.sum((b @ R[i].T + p[i] - w) ** 2, axis=1))))
    return R, p, rms


def _is_collinear(pts: NDArray[np.float64]) -> bool:
    s = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    return bool(s[0] == 0 or s[1] < 1e-6 * s[0])


def second_derivative(x: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Three-point second derivative on (possibly uneven) stamps; NaN at the two ends.

    Parameters
    ----------
    x : ndarray, shape (n, m)
    t : ndarray, shape (n,), s, strictly increasing

    Notes
    -----
    ``x'' ~ 2 [(x+ - x)/h2 - (x - x-)/h1] / (h1 + h2)``; exact for cubics on
    uniform stamps (for quadratics otherwise). NaN neighbours give NaN.
    """
    out = np.full_like(x, np.nan)
    if x.shape[0] < 3:
        return out
    h1 = (t[1:-1] - t[:-2])[:, None]
    h2 = (t[2:] - t[1:-1])[:, None]
    out[1:-1] = 2.0 * ((x[2:] - x[1:-1]) / h2 - (x[1:-1] - x[:-2]) / h1) / (h1 + h2)
    return out


def _lowpass(t: NDArray[np.float64], x: NDArray[np.float64], cutoff_hz: float) -> NDArray[np.float64]:
    """Zero-phase 4th-order Butterworth of the columns of ``x`` on each gap-free run.

    :func:`trialproc.filters.lowpass` on the columns as a stream (NaN runs and time gaps filtered separately).
    """
    cols = {f"c{j}": x[:, j] for j in range(x.shape[1])}
    s = Stream.from_arrays(t, cols, {k: "m" for k in cols}, frame="world", source="plate trajectory")
    out = lowpass(s, cutoff_hz=cutoff_hz, method="butterworth", order=4)
    return np.column_stack([out.column(k) for k in cols])


def _interp_imu(imu: Stream, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """IMU specific force (n, 3) and R_zup_from_sensor (n, 3, 3) at times ``t``; NaN outside the record."""
    ti = imu.t
    acc = np.stack([np.interp(t, ti, imu.column(f"acc_{a}"), left=np.nan, right=np.nan) for a in "xyz"], axis=1)
    gframe = str(imu.meta.get("global_frame", "ENU")).upper()
    if gframe not in _Z_UP_FROM:
        raise ParameterError("global_frame", f"must be one of 'ENU', 'NWU', 'NED', got {gframe!r}")
    q = quaternion_from_R(_Z_UP_FROM[gframe] @ R_global_from_stream(imu))
    # same hemisphere sample to sample, then normalised linear interpolation
    flip = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0))
    q[1:] *= flip[:, None]
    qi = np.stack([np.interp(t, ti, q[:, j], left=np.nan, right=np.nan) for j in range(4)], axis=1)
    ok = np.isfinite(qi).all(axis=1)
    R = np.full((t.shape[0], 3, 3), np.nan)
    if ok.any():
        R[ok] = R_from_quaternion(qi[ok])
    return acc, R


def _agreement(
    name: str, unit: str, imu: NDArray[np.float64], video: NDArray[np.float64], *, angle: bool
) -> ChannelAgreement:
    d = imu - video
    if angle:
        d = (d + np.pi) % (2 * np.pi) - np.pi
    ok = np.isfinite(d)
    if not ok.any():
        return ChannelAgreement(name, unit, np.nan, np.nan, np.nan, np.nan, 0)
    dd = d[ok]
    a, v = imu[ok], video[ok]
    corr = float(np.corrcoef(a, v)[0, 1]) if a.std() > 0 and v.std() > 0 else float("nan")
    return ChannelAgreement(
        name, unit, float(dd.mean()), float(np.sqrt(np.mean(dd**2))), float(dd.std()), corr, int(ok.sum())
    )


def compare_imu_video(
    targets_world: NDArray[np.float64],
    t_video: NDArray[np.float64],
    imu: Stream,
    /,
    *,
    targets_plate: NDArray[np.float64],
    R_plate_from_sensor: NDArray[np.float64] | None = None,
    sensor_in_plate_m: Sequence[float] = (0.0, 0.0, 0.0),
    gravity_m_s2: float = 9.81,
    lowpass_hz: float | None = None,
) -> ImuVideoResult:
    """Compare IMU accelerations and Euler angles with the videogrammetric plate motion.

    Parameters
    ----------
    targets_world : ndarray, shape (n_frames, n_targets, 3)
        Triangulated target positions per video frame, lab frame with z up, m.
    t_video : ndarray, shape (n_frames,)
        Frame (field) times on the IMU's clock, s, strictly increasing.
    imu : Stream
        The IMU: ``acc_x..z`` (specific force, sensor frame, m/s^2) and
        orientation (``q_*`` or ``roll/pitch/yaw``, sensor relative to the
        global frame ``meta["global_frame"]``).
    targets_plate : ndarray, shape (n_targets, 3)
        Target layout in the plate frame, m (3 or more, not collinear).
    R_plate_from_sensor : ndarray, shape (3, 3), optional
        Mounting of the IMU on the plate; identity by default.
    sensor_in_plate_m : sequence of 3 floats
        Accelerometer position in the plate frame, m.
    gravity_m_s2 : float
        Local gravity.
    lowpass_hz : float, optional
        Zero-phase Butterworth low-pass of the sensor trajectory before
        differentiating (twice-differentiated positions are noisy, thesis
        Figure 5.11). The IMU is not filtered.

    Returns
    -------
    ImuVideoResult

    Raises
    ------
    ParameterError
        Inconsistent shapes, a bad plate layout, missing IMU columns.
    ProcessingError
        No video frame inside the IMU record.
    """
    t = check_increasing("t_video", t_video)
    W = check_shape("targets_world", targets_world, (t.shape[0], None, 3))
    if not isinstance(imu, Stream):
        raise ParameterError("imu", f"must be a Stream, got {type(imu).__name__}")
    for c in ("acc_x", "acc_y", "acc_z"):
        if c not in imu.data.columns:
            raise ParameterError(
                "imu", f"needs columns acc_x, acc_y, acc_z; {imu.source!r} has {list(imu.data.columns)}"
            )
    g = check_positive("gravity_m_s2", gravity_m_s2)
    R_ps = np.eye(3) if R_plate_from_sensor is None else _rotation("R_plate_from_sensor", R_plate_from_sensor)
    r_s = check_finite("sensor_in_plate_m", check_shape("sensor_in_plate_m", sensor_in_plate_m, (3,)))
    R_wp, p_w, rms = fit_plate_pose(W, targets_plate)
    R_ws = R_wp @ R_ps
    pos = p_w + np.einsum("nij,j->ni", R_wp, r_s)
    if lowpass_hz is not None:
        fs = 1.0 / float(np.median(np.diff(t)))
        cut = check_positive("lowpass_hz", lowpass_hz)
        if cut >= fs / 2:
            raise ParameterError("lowpass_hz", f"must be below the video Nyquist frequency {fs / 2:g} Hz, got {cut:g}")
        pos = _lowpass(t, pos, cut)
    a_w = second_derivative(pos, t)
    f_w = a_w + np.array([0.0, 0.0, g])  # specific force = a - g_world, g_world = (0, 0, -g)
    acc_video = np.einsum("nji,nj->ni", R_ws, f_w)  # R_sensor_from_world = R_ws^T
    acc_imu, R_imu = _interp_imu(imu, t)
    if not np.isfinite(acc_imu).any():
        raise ProcessingError(
            f"no video frame ({t[0]:.3f}-{t[-1]:.3f} s) lies inside the IMU record {imu.source!r} "
            f"({imu.t[0]:.3f}-{imu.t[-1]:.3f} s); synchronise the clocks first"
        )
    eul_v = np.full((t.shape[0], 3), np.nan)
    okv = np.isfinite(R_ws).all(axis=(1, 2))
    eul_v[okv] = euler_zyx_from_R(R_ws[okv])
    eul_i = np.full((t.shape[0], 3), np.nan)
    oki = np.isfinite(R_imu).all(axis=(1, 2))
    eul_i[oki] = euler_zyx_from_R(R_imu[oki])
    chans: dict[str, ChannelAgreement] = {}
    for j, a in enumerate("xyz"):
        chans[f"acc_{a}"] = _agreement(f"acc_{a}", "m/s^2", acc_imu[:, j], acc_video[:, j], angle=False)
    for j, name in enumerate(("roll", "pitch", "yaw")):
        chans[name] = _agreement(name, "rad", eul_i[:, j], eul_v[:, j], angle=True)
    return ImuVideoResult(t, acc_video, acc_imu, eul_v, eul_i, rms, MappingProxyType(chans))


def _rotation(name: str, R: Any) -> NDArray[np.float64]:
    M = check_finite(name, check_shape(name, R, (3, 3)))
    if not np.allclose(M @ M.T, np.eye(3), atol=1e-6) or np.linalg.det(M) < 0:
        raise ParameterError(name, "must be a proper rotation matrix (orthonormal, det +1)")
    return M
