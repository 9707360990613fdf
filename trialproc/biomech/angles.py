"""Body lean angles: gamma (cameras), alpha (MTx) and alpha = gamma + phi.

DESIGN.md / thesis 4 and 5.4.3: the subject is an inverted pendulum pivoting
at the ankle and swaying in one plane, the antero-posterior (sagittal) plane,
fixed by the direction the subject faces on deck.

* ``gamma`` - lean of the pendulum (ankle -> CoM, or ankle -> LED at CoM
  height) from the **deck normal**: what the cameras, fixed to the ship, see
  (thesis eq. 4.1).
* ``alpha`` - lean of the body axis from the **vertical**: what the MTx on
  the subject sees (eq. 4.13).
* ``phi`` - inclination of the deck from the horizontal in the same plane, so
  that ``alpha = gamma + phi`` (eq. 4.13; phi is the deck roll angle, eq. 4.12,
  for a subject facing port or starboard).

Sign convention, shared with :mod:`trialproc.posture` (thesis 4.2: angles
positive anticlockwise in the ship reference system): the three angles are
right-handed rotations about the **sway axis** ``a = f x z`` (``f`` the facing
direction): ship +x facing port (the thesis' case, where ``phi`` is the roll
angle, eq. 4.12), -x facing starboard, -y facing forward, +y facing aft. A
positive angle is a **backward** lean of the subject (as Figure 4.1 draws
it), and to first order ``phi = roll`` (port), ``-roll`` (starboard),
``-pitch`` (forward), ``+pitch`` (aft); :func:`phi_from_ship_attitude`
computes it exactly for any attitude.

Out of the plane: ``out_of_plane`` is the lean towards the +sway axis and
``oop_m`` the CoM component along it (thesis Figure 5.18).
:func:`check_inverted_pendulum` flags the samples where the single-plane
pendulum hypothesis stops holding.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._check import check_finite, check_option, check_positive, check_shape
from ..errors import ParameterError
from ..filters import bridged_mask
from ..types import Stream
from .rotations import UP_IN_GLOBAL, R_from_euler_zyx, R_global_from_stream

__all__ = [
    "FACINGS",
    "facing_vector",
    "sway_axis",
    "sway_basis",
    "gamma_from_led",
    "alpha_from_imu",
    "phi_from_ship_attitude",
    "lean_from_deck_sensor",
    "AngleResidual",
    "check_alpha_gamma_phi",
    "PendulumCheck",
    "check_inverted_pendulum",
    "BodyAngles",
    "ALPHA_SIGMA_RAD",
    "measure_body_angles",
    "input_share",
]

FACINGS = ("port", "starboard", "forward", "aft")
#: alpha's sigma when no video measures the lean too: the MTx's attitude accuracy in the thesis' trials,
#: "about 0.15 deg" (thesis 5.4.1)
ALPHA_SIGMA_RAD = float(np.deg2rad(0.15))
_FACING_SHIP = {
    "port": (0.0, 1.0, 0.0),
    "starboard": (0.0, -1.0, 0.0),
    "forward": (1.0, 0.0, 0.0),
    "aft": (-1.0, 0.0, 0.0),
}


def facing_vector(facing: str) -> NDArray[np.float64]:
    """Unit vector, ship frame (x forward, y port, z up), of the direction the subject faces.

    Parameters
    ----------
    facing : {"port", "starboard", "forward", "aft"}
    """
    check_option("facing", facing, FACINGS)
    return np.array(_FACING_SHIP[facing])


def sway_axis(facing: str) -> NDArray[np.float64]:
    """The sway axis ``f x z``, ship frame: +x facing port, -x starboard, -y forward, +y aft."""
    return np.cross(facing_vector(facing), np.array([0.0, 0.0, 1.0]))


def sway_basis(facing: str, deck_normal: Sequence[float] = (0.0, 0.0, 1.0)) -> NDArray[np.float64]:
    """Orthonormal rows ``(d, a, n)`` in the ship frame: lean direction, sway axis, deck normal.

    ``a`` is the sway axis (:func:`sway_axis`) made orthogonal to ``n`` and
    ``d = a x n``: a positive rotation about ``a`` tilts ``n`` towards ``d``.

    Parameters
    ----------
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces on deck.
    deck_normal : sequence of 3 floats
        Deck normal, ship frame (normalised here).

    Returns
    -------
    ndarray, shape (3, 3)
        Rows ``d``, ``a``, ``n``, ship frame.

    Raises
    ------
    ParameterError
        If the deck normal is zero or parallel to the sway axis.
    """
    n = check_finite("deck_normal", check_shape("deck_normal", deck_normal, (3,)))
    norm = float(np.linalg.norm(n))
    if norm < 1e-12:
        raise ParameterError("deck_normal", "must be a non-zero vector")
    n = n / norm
    a = sway_axis(facing)
    a = a - (a @ n) * n
    an = float(np.linalg.norm(a))
    if an < 1e-6:
        raise ParameterError("deck_normal", f"must not be parallel to the sway axis of facing {facing!r}")
    a = a / an
    return np.stack([np.cross(a, n), a, n])


def _points_and_time(points: Any, t: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    if isinstance(points, Stream):
        p = np.stack([points.column(c) for c in ("x", "y", "z")], axis=1)
        if points.frame != "ship":
            raise ParameterError(
                "led_ship", f"must be in the ship frame, stream {points.source!r} is in {points.frame!r}"
            )
        return p, points.t, points.source
    p = check_shape("led_ship", points, (None, 3))
    tt = np.arange(p.shape[0], dtype=np.float64) if t is None else np.asarray(t, dtype=np.float64)
    if tt.shape != (p.shape[0],):
        raise ParameterError("t", f"must have shape ({p.shape[0]},), got {tt.shape}")
    return p, tt, "led"


def gamma_from_led(
    led_ship: NDArray[np.float64] | Stream,
    ankle_m: Sequence[float],
    /,
    *,
    facing: str,
    deck_normal: Sequence[float] = (0.0, 0.0, 1.0),
    t: NDArray[np.float64] | None = None,
    sigma_m: NDArray[np.float64] | None = None,
) -> Stream:
    """Lean from the deck normal, gamma, of the ankle -> LED (or CoM) line.

    Parameters
    ----------
    led_ship : ndarray, shape (n, 3), or Stream with columns x, y, z
        Positions (m) in the ship frame of a point on the pendulum: the LED at
        CoM height (thesis 5.4.3) or the body CoM of :func:`estimate_com`.
        NaN rows give NaN angles.
    ankle_m : sequence of 3 floats
        Ankle (pivot) position, ship frame, m.
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces; fixes the sway plane.
    deck_normal : sequence of 3 floats
        Deck normal in the ship frame (a flat deck is +z).
    t : ndarray, shape (n,), optional
        Time (s) for an array input; default the sample index.
    sigma_m : ndarray, shape (n, 3), optional
        1-sigma of each point per ship axis, m (the triangulation's
        ``sigma_x``, ``sigma_y``, ``sigma_z``): gamma's own sigma is added.

    Returns
    -------
    Stream
        Frame ``"ship"``; columns ``gamma`` and ``out_of_plane`` (rad),
        ``inplane_m``, ``oop_m``, ``height_m`` (m: components of
        ankle -> point along the lean direction ``d``, the sway axis ``a`` and
        the deck normal ``n``; ``oop_m`` is Figure 5.18's out-of-plane CoM
        component); with ``sigma_m``, ``gamma_sigma`` (rad).

    Notes
    -----
    With ``p = point - ankle`` and the basis ``(d, a, n)`` of
    :func:`sway_basis`: ``gamma = atan2(p.d, p.n)`` (eq. 4.1, sign of the
    module notes) and ``out_of_plane = atan2(p.a, hypot(p.d, p.n))``.
    gamma's gradient in the point is ``(p.n d - p.d n) / (p.d^2 + p.n^2)``;
    its sigma takes the point's axes as independent. The ankle is a given
    position (no sigma): an error of it is a constant offset of gamma.
    """
    p, tt, source = _points_and_time(led_ship, t)
    ankle = check_finite("ankle_m", check_shape("ankle_m", ankle_m, (3,)))
    if np.isinf(p).any():
        raise ParameterError("led_ship", "holds inf; mark a missing sample with NaN")
    d_lean, a, n = sway_basis(facing, deck_normal)
    r = p - ankle
    inplane, oop, h = r @ d_lean, r @ a, r @ n
    gamma = np.arctan2(inplane, h)
    out = np.arctan2(oop, np.hypot(inplane, h))
    cols = {"gamma": gamma, "out_of_plane": out, "inplane_m": inplane, "oop_m": oop, "height_m": h}
    units = {"gamma": "rad", "out_of_plane": "rad", "inplane_m": "m", "oop_m": "m", "height_m": "m"}
    if sigma_m is not None:
        sig = check_shape("sigma_m", sigma_m, (p.shape[0], 3))
        if np.any(sig < 0) or np.isinf(sig).any():
            raise ParameterError("sigma_m", "must be >= 0 and finite (NaN for an unknown sigma)")
        grad = (h[:, None] * d_lean - inplane[:, None] * n) / (inplane**2 + h**2)[:, None]
        cols["gamma_sigma"] = np.sqrt(np.sum((grad * sig) ** 2, axis=1))
        units["gamma_sigma"] = "rad"
    return Stream.from_arrays(
        tt, cols, units,
        frame="ship",
        source=f"gamma_from_led({source})",
        meta={"facing": facing, "deck_normal": [float(v) for v in n], "ankle_m": [float(v) for v in ankle]},
    )


def alpha_from_imu(
    person_imu: Stream,
    /,
    *,
    facing: str,
    R_body_from_sensor: NDArray[np.float64] | None = None,
    ship_yaw: NDArray[np.float64] | None = None,
) -> Stream:
    """Lean from the vertical, alpha, of the subject's body axis, from the MTx orientation.

    Parameters
    ----------
    person_imu : Stream
        Orientation of the MTx relative to the Xsens global frame
        (``meta["global_frame"]``: ``"ENU"`` default, ``"NWU"`` or ``"NED"``):
        columns ``q_w..q_z`` or ``roll, pitch, yaw`` (rad), see
        :mod:`trialproc.io.xsens_log`.
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces on deck: fixes the sway axis and the sign.
    R_body_from_sensor : ndarray, shape (3, 3), optional
        Mounting of the MTx: body frame x forward (chest out), y left, z up
        along the body (ankle -> CoM). Identity by default.
    ship_yaw : ndarray, shape (n,), optional
        Ship heading (rad) in the same global frame (z-up frames only). With
        it the sway plane is the ship's (vertical + the subject's facing
        direction on deck), as for gamma; without it, the plane of the body's
        own forward axis.

    Returns
    -------
    Stream
        Frame ``"vertical"``; columns ``alpha`` and ``out_of_plane`` (rad).

    Notes
    -----
    With ``z_b`` the body axis, ``u`` up in the global frame, ``a`` the
    horizontal sway axis and ``d = a x u``: ``alpha = atan2(z_b.d, z_b.u)``
    (eq. 4.13: the lean from the vertical, same sign as gamma).
    """
    if not isinstance(person_imu, Stream):
        raise ParameterError("person_imu", f"must be a Stream, got {type(person_imu).__name__}")
    check_option("facing", facing, FACINGS)
    gframe = str(person_imu.meta.get("global_frame", "ENU")).upper()
    check_option("global_frame", gframe, tuple(UP_IN_GLOBAL))
    R_gs = R_global_from_stream(person_imu)
    R_bs = np.eye(3) if R_body_from_sensor is None else _check_rotation("R_body_from_sensor", R_body_from_sensor)
    R_gb = R_gs @ R_bs.T
    z_b, x_b = R_gb[:, :, 2], R_gb[:, :, 0]
    u = UP_IN_GLOBAL[gframe]
    if ship_yaw is None:
        # the body's forward axis gives the plane; the sway axis is forward x up
        f_h = x_b - (x_b @ u)[:, None] * u
        f_h = f_h / np.linalg.norm(f_h, axis=1, keepdims=True)
        a_h = np.cross(f_h, u)
    else:
        if gframe == "NED":
            raise ParameterError("ship_yaw", "is supported for z-up global frames (ENU, NWU) only")
        yaw = check_shape("ship_yaw", ship_yaw, (len(person_imu),))
        zeros = np.zeros_like(yaw)
        a_h = R_from_euler_zyx(zeros, zeros, yaw) @ sway_axis(facing)
    d_h = np.cross(a_h, u)
    zd, za, zu = np.sum(z_b * d_h, axis=1), np.sum(z_b * a_h, axis=1), z_b @ u
    alpha = np.arctan2(zd, zu)
    out = np.arctan2(za, np.hypot(zd, zu))
    return Stream.from_arrays(
        person_imu.t,
        {"alpha": alpha, "out_of_plane": out},
        {"alpha": "rad", "out_of_plane": "rad"},
        frame="vertical",
        source=f"alpha_from_imu({person_imu.source})",
        meta={"facing": facing, "global_frame": gframe},
    )


def lean_from_deck_sensor(person_imu: Stream, deck_imu: Stream, /) -> Stream:
    """The body's rotation relative to the deck, from the person's MTx and an MTx fixed to the deck.

    Both sensors' orientations are in one global frame and on one clock (two
    MTx on one Xbus Master). The person's orientation in the deck sensor's
    frame, ``R_rel(t) = R_deck(t)^T R_person(t)``, turns about the ankle
    axis only while the subject sways in the sway plane, whatever the two
    sensors' mountings; the rotation from its mid-record value, projected on
    its principal axis, is ``gamma(t) - gamma_mid`` up to its sign (fix the
    sign against another measurement of gamma). The ship's motion and
    heading cancel, and so does any error the two sensors share.

    Returns
    -------
    Stream
        Column ``lean`` (rad) at the person stream's instants (deck stream
        interpolated when its instants differ), frame ``sway:relative``.
    """
    from scipy.spatial.transform import Rotation

    Rp = R_global_from_stream(person_imu)
    if deck_imu.t.size == person_imu.t.size and np.allclose(deck_imu.t, person_imu.t, atol=1e-6):
        Rd = R_global_from_stream(deck_imu)
    else:
        rot = Rotation.from_matrix(R_global_from_stream(deck_imu))
        from scipy.spatial.transform import Slerp

        inside = np.clip(person_imu.t, deck_imu.t[0], deck_imu.t[-1])
        Rd = Slerp(deck_imu.t, rot)(inside).as_matrix()
    R_rel = np.einsum("nji,njk->nik", Rd, Rp)
    ok = np.isfinite(R_rel).all(axis=(1, 2))
    if ok.sum() < 3:
        raise ParameterError("person_imu", "fewer than three instants with both orientations")
    R0 = R_rel[np.flatnonzero(ok)[ok.sum() // 2]]
    v = np.full((R_rel.shape[0], 3), np.nan)
    v[ok] = Rotation.from_matrix(R_rel[ok] @ R0.T).as_rotvec()
    _, _, Vt = np.linalg.svd(v[ok] - v[ok].mean(0), full_matrices=False)
    lean = v @ Vt[0]
    return Stream.from_arrays(person_imu.t, {"lean": lean}, {"lean": "rad"}, frame="sway:relative",
                              source="angles:lean_relative")


def phi_from_ship_attitude(
    roll: NDArray[np.float64],
    pitch: NDArray[np.float64],
    /,
    *,
    facing: str,
) -> NDArray[np.float64]:
    """Deck inclination phi (rad) in the subject's sway plane, so that alpha = gamma + phi.

    Parameters
    ----------
    roll, pitch : ndarray, shape (n,)
        Ship roll and pitch (rad), thesis 1.4 convention.
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces on deck (fixes the sway axis).

    Returns
    -------
    ndarray, shape (n,)
        Lean of the deck normal from the vertical about the sway axis:
        exactly ``roll`` (facing port), ``-roll`` (starboard), ``-pitch``
        (forward) or ``pitch`` (aft) when the ship turns about that axis alone.
    """
    r = check_shape("roll", roll, (None,))
    p = check_shape("pitch", pitch, (r.shape[0],))
    R = R_from_euler_zyx(r, p, np.zeros_like(r))
    n_w = R[:, :, 2]
    a_w = R @ sway_axis(facing)
    a_w[:, 2] = 0.0
    a_w /= np.linalg.norm(a_w, axis=1, keepdims=True)
    d_w = np.cross(a_w, np.array([0.0, 0.0, 1.0]))
    return np.asarray(np.arctan2(np.sum(n_w * d_w, axis=1), n_w[:, 2]))


@dataclass(frozen=True)
class AngleResidual:
    """Statistics of ``alpha - (gamma + phi)`` (rad)."""

    rms: float
    mean: float
    max_abs: float
    n: int
    residual: NDArray[np.float64]

    def to_dict(self) -> dict[str, float | int]:
        """JSON-friendly figures (rad) for ``summary.json``."""
        return {"rms_rad": self.rms, "mean_rad": self.mean, "max_abs_rad": self.max_abs, "n": self.n}


def _values(name: str, x: Any, column: str) -> NDArray[np.float64]:
    if isinstance(x, Stream):
        return x.column(column)
    return check_shape(name, x, (None,))


def check_alpha_gamma_phi(alpha: Any, gamma: Any, phi: Any) -> AngleResidual:
    """How well ``alpha = gamma + phi`` holds, sample by sample.

    Parameters
    ----------
    alpha, gamma, phi : ndarray, shape (n,), or Stream
        Angles (rad) on the same time base (Streams: columns ``alpha``,
        ``gamma``, ``phi``). NaN samples are left out of the statistics.

    Returns
    -------
    AngleResidual
        RMS, mean, max |residual| and the residual itself.

    Raises
    ------
    ParameterError
        Different lengths, or no sample where all three are finite.
    """
    a, g, p = _values("alpha", alpha, "alpha"), _values("gamma", gamma, "gamma"), _values("phi", phi, "phi")
    if not a.shape == g.shape == p.shape:
        raise ParameterError("alpha, gamma, phi", f"must have one length, got {a.shape[0]}, {g.shape[0]}, {p.shape[0]}")
    r = a - g - p
    ok = np.isfinite(r)
    if not ok.any():
        raise ParameterError("alpha, gamma, phi", "have no sample where all three are finite")
    rr = r[ok]
    return AngleResidual(float(np.sqrt(np.mean(rr**2))), float(rr.mean()), float(np.abs(rr).max()), int(ok.sum()), r)


@dataclass(frozen=True)
class PendulumCheck:
    """Where the single-plane inverted pendulum holds (thesis 5.4.3, Figure 5.18)."""

    holds: NDArray[np.bool_]
    first_violation_t: float | None
    max_out_of_plane_rad: float
    max_height_change_m: float
    fraction_holding: float


def check_inverted_pendulum(
    angles: Stream,
    /,
    *,
    max_out_of_plane_rad: float = float(np.deg2rad(2.0)),
    max_height_change_m: float = 0.03,
) -> PendulumCheck:
    """Flag samples where the lean leaves the sway plane or the pendulum shortens.

    Parameters
    ----------
    angles : Stream
        Output of :func:`gamma_from_led` (``out_of_plane`` and ``height_m``) or
        of :func:`alpha_from_imu` (``out_of_plane`` only).
    max_out_of_plane_rad : float
        Largest accepted lean out of the sway plane (rad); default 2 deg.
    max_height_change_m : float
        Largest accepted change of the pivot -> CoM height from its median (m):
        a subject bending the knees or stepping is no rigid pendulum.

    Returns
    -------
    PendulumCheck
    """
    check_positive("max_out_of_plane_rad", max_out_of_plane_rad)
    check_positive("max_height_change_m", max_height_change_m)
    out = angles.column("out_of_plane")
    holds = np.abs(out) <= max_out_of_plane_rad
    dh = np.zeros_like(out)
    if "height_m" in angles.data.columns:
        h = angles.column("height_m")
        dh = np.abs(h - np.nanmedian(h)) if np.isfinite(h).any() else np.full_like(h, np.nan)
        holds &= dh <= max_height_change_m
    bad = np.flatnonzero(~holds)
    first = float(angles.t[bad[0]]) if bad.size else None
    return PendulumCheck(
        holds,
        first,
        float(np.nanmax(np.abs(out))) if np.isfinite(out).any() else float("nan"),
        float(np.nanmax(dh)) if np.isfinite(dh).any() else float("nan"),
        float(holds.mean()) if holds.size else 0.0,
    )


@dataclass(frozen=True)
class BodyAngles:
    """The subject's lean angles of one trial (:func:`measure_body_angles`).

    Attributes
    ----------
    facing : str
    phi : Stream
        ``phi`` (rad), the deck's tilt in the sway plane, at the deck stream's instants.
    alpha : Stream or None
        :func:`alpha_from_imu` of the person's MTx (None without one).
    gamma : Stream or None
        :func:`gamma_from_led` of the subject's LED (None without cameras or
        when no stretch of points is the subject's LED).
    subject_led : Stream or None
        The LED points taken as the subject's (ship frame, m).
    n_led_points : int or None
        How many LED points are the subject's (None: no LED points given).
    pendulum : PendulumCheck or None
        :func:`check_inverted_pendulum` of gamma, its constant out-of-plane
        angle (where the LED sits) removed.
    led_offset_rad : float
        That constant angle (median of gamma's ``out_of_plane``); NaN without gamma.
    residual : AngleResidual or None
        ``alpha - (gamma + phi)`` at gamma's instants (needs alpha and gamma).
    alpha_sigma_from : str
        Where alpha's ``alpha_sigma`` column comes from: ``"video"`` (the RMS of
        ``residual``, when larger than the thesis' figure) or ``"thesis"``
        (:data:`ALPHA_SIGMA_RAD`); ``""`` without alpha.
    bridged_share : mapping of str to float
        Per angle (``phi``, ``alpha``, ``gamma``): the share of its samples
        that rest on bridged or missing input (:func:`input_share`).
    """

    facing: str
    phi: Stream
    alpha: Stream | None = None
    gamma: Stream | None = None
    subject_led: Stream | None = None
    n_led_points: int | None = None
    pendulum: PendulumCheck | None = None
    led_offset_rad: float = float("nan")
    residual: AngleResidual | None = None
    bridged_share: Mapping[str, float] = field(default_factory=dict)
    alpha_sigma_from: str = ""

    def summary(self) -> dict[str, Any]:
        """Key figures for ``summary.json`` (rad, m, s)."""
        out: dict[str, Any] = {"facing": self.facing}
        if any(v > 0 for v in self.bridged_share.values()):  # absent: no angle rests on bridged or missing input
            out["bridged_share"] = max(self.bridged_share.values())  # the stage's figure: its worst angle's
            out["bridged_share_by_angle"] = dict(self.bridged_share)
        if self.subject_led is not None and self.n_led_points:
            led = self.subject_led
            out["subject_led"] = {"n": self.n_led_points, "t_first_s": float(led.t[0]), "t_last_s": float(led.t[-1])}
        elif self.n_led_points is not None:
            out["subject_led"] = {"n": 0, "note": "no stretch of LED points looks like the subject's LED"}
        if self.pendulum is not None:
            pend = self.pendulum
            out["pendulum"] = {"flagged": bool(not np.all(pend.holds)), "fraction_holding": pend.fraction_holding,
                               "led_offset_rad": self.led_offset_rad,
                               "max_out_of_plane_rad": pend.max_out_of_plane_rad}
        if self.residual is not None:
            out["alpha_gamma_phi"] = self.residual.to_dict()
        if self.alpha is not None and "alpha_sigma" in self.alpha.data.columns:
            out["alpha_sigma"] = {"rad": float(self.alpha.column("alpha_sigma")[0]), "from": self.alpha_sigma_from}
        return out


def input_share(source: Stream, values: Any) -> float:
    """Share of a derived record's samples that rest on bridged or missing input.

    Parameters
    ----------
    source : Stream
        The input the record was computed from, sample by sample: its short
        gaps bridged by a filter (``meta["filter"]["bridged"]``,
        :func:`trialproc.filters.bridged_mask`) or before a derivative
        (``meta["bridged_samples"]``), and its time gaps (steps of more than
        1.5 median intervals: the samples they lack).
    values : array_like, shape (len(source),)
        The derived samples; non-finite ones are missing.

    Returns
    -------
    float
        (missing or bridged samples + samples the gaps lack) / (samples + samples the gaps lack); 0 when empty.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (len(source),):
        raise ParameterError("values", f"must have one value per sample of the source ({len(source)}), got {v.shape}")
    if not len(source):
        return 0.0
    bad = ~np.isfinite(v) | bridged_mask(source)
    idx = source.meta.get("bridged_samples")
    if idx:
        bad[np.asarray(idx, dtype=np.intp)] = True
    lacking = 0
    if len(source) > 2:
        step = np.diff(source.t)
        dt = float(np.median(step))
        lacking = int(np.sum(np.maximum(np.rint(step[step > 1.5 * dt] / dt) - 1, 0)))
    return float((np.count_nonzero(bad) + lacking) / (len(source) + lacking))


def _ship_heading_alpha(person_imu: Stream, deck: Stream, *, facing: str,
                        R_body_from_sensor: NDArray[np.float64] | None) -> Stream:
    """alpha in the ship's sway plane: the ship's heading (ENU) carried into the person IMU's global frame."""
    from ..imu.kinematics import R_enu_from_global

    R = R_enu_from_global(str(person_imu.meta.get("global_frame", "ENU")))
    yaw = np.interp(person_imu.t, deck.t, np.unwrap(deck.column("yaw"))) - np.arctan2(R[1, 0], R[0, 0])
    alpha = alpha_from_imu(person_imu, facing=facing, R_body_from_sensor=R_body_from_sensor, ship_yaw=yaw)
    return alpha.replace(source="angles:alpha")


def measure_body_angles(
    deck: Stream,
    /,
    *,
    facing: str,
    person_imu: Stream | None = None,
    R_body_from_sensor: Any = None,
    led_points: Stream | None = None,
    ankle_m: Sequence[float] = (0.0, 0.0, 0.0),
    max_out_of_plane_rad: float = float(np.deg2rad(2.0)),
    max_height_change_m: float = 0.03,
    min_led_points: int = 10,
) -> BodyAngles:
    """gamma from the LED, alpha from the MTx, phi from the deck, and the checks on them (thesis 5.4-5.5).

    Parameters
    ----------
    deck : Stream
        Deck motion at the subject, unfiltered (``roll``, ``pitch``, ``yaw`` in
        rad; :func:`trialproc.imu.deck.deck_motion`), on the trial clock.
    facing : {"port", "starboard", "forward", "aft"}
        Where the subject faces.
    person_imu : Stream, optional
        The person's MTx on the trial clock (orientation columns,
        ``meta["global_frame"]``); alpha is measured in the ship's sway plane
        (the ship's heading from ``deck``).
    R_body_from_sensor : array_like, shape (3, 3), optional
        Mounting of the MTx (:func:`alpha_from_imu`).
    led_points : Stream, optional
        Triangulated LED points (``x, y, z`` in m, ship frame); the subject's
        stretch is found by :func:`trialproc.biomech.subject_led.subject_led_segment`.
    ankle_m : sequence of 3 floats
        Ankle point, ship frame, m.
    max_out_of_plane_rad, max_height_change_m : float
        Limits of :func:`check_inverted_pendulum`.
    min_led_points : int
        Fewest LED points that make a gamma record.

    Returns
    -------
    BodyAngles

    Raises
    ------
    ParameterError
        Bad facing, rotation, columns or limits.
    """
    from .subject_led import subject_led_segment

    check_option("facing", facing, FACINGS)
    phi = Stream.from_arrays(deck.t, {"phi": phi_from_ship_attitude(deck.column("roll"), deck.column("pitch"),
                                                                    facing=facing)}, {"phi": "rad"},
                             frame=f"sway:{facing}", source="angles:phi")
    shares = {"phi": input_share(deck, phi.column("phi"))}
    alpha = None
    if person_imu is not None:
        R_bs = None if R_body_from_sensor is None else np.asarray(R_body_from_sensor, dtype=np.float64)
        alpha = _ship_heading_alpha(person_imu, deck, facing=facing, R_body_from_sensor=R_bs)
        shares["alpha"] = input_share(person_imu, alpha.column("alpha"))
    if led_points is None:
        with_sigma, how = _with_sigma(alpha, None, min_led_points)
        return BodyAngles(facing, phi, with_sigma, bridged_share=shares, alpha_sigma_from=how)
    ankle = np.asarray(ankle_m, dtype=np.float64)
    sel = subject_led_segment(led_points, ankle)
    if sel.sum() < min_led_points:
        with_sigma, how = _with_sigma(alpha, None, min_led_points)
        return BodyAngles(facing, phi, with_sigma, n_led_points=0, bridged_share=shares, alpha_sigma_from=how)
    led = led_points.replace(data=led_points.data[sel])
    sig_cols = ("sigma_x", "sigma_y", "sigma_z")
    sigma = (np.stack([led.column(c) for c in sig_cols], axis=1)
             if all(c in led.data.columns for c in sig_cols) else None)
    gamma = gamma_from_led(led.select(["x", "y", "z"]), tuple(float(v) for v in ankle), facing=facing,
                           sigma_m=sigma)
    gamma = gamma.replace(source="angles:gamma")
    # the LED is worn off the sway plane (on the hip, towards the cameras): its constant out-of-plane
    # angle is where it sits, only a change of it is a lean out of the plane
    oop = gamma.column("out_of_plane")
    offset = float(np.nanmedian(oop))
    lean = gamma.with_columns({"out_of_plane": oop - np.nanmedian(oop)}, {"out_of_plane": "rad"})
    pend = check_inverted_pendulum(lean, max_out_of_plane_rad=max_out_of_plane_rad,
                                   max_height_change_m=max_height_change_m)
    residual = None
    if alpha is not None:
        a = np.interp(gamma.t, alpha.t, alpha.column("alpha"), left=np.nan, right=np.nan)
        f = np.interp(gamma.t, phi.t, phi.column("phi"), left=np.nan, right=np.nan)
        ok = np.isfinite(a) & np.isfinite(f)
        residual = check_alpha_gamma_phi(a[ok], gamma.column("gamma")[ok], f[ok])
    shares["gamma"] = input_share(led, gamma.column("gamma"))
    alpha, how = _with_sigma(alpha, residual, min_led_points)
    return BodyAngles(facing, phi, alpha, gamma, led, int(sel.sum()), pend, offset, residual, shares, how)


def _with_sigma(alpha: Stream | None, residual: AngleResidual | None, min_n: int) -> tuple[Stream | None, str]:
    """alpha with its ``alpha_sigma`` column, and where that came from.

    The MTx's attitude is good to the thesis' 0.15 deg (:data:`ALPHA_SIGMA_RAD`), an error that wanders
    over tens of seconds. Where the video measures the lean too, the RMS of ``alpha - (gamma + phi)``, the
    disagreement of two independent measurements of one angle (the attitude error, the clock tie and the
    lean's drift among it), can say it is worse: alpha's sigma is the larger of the two (one for the
    record, the error being slow). All of the residual is charged to alpha, which overstates alpha's share
    by what gamma and the deck's attitude add; how the three share it is not known. It cannot say alpha is
    better: over the subject's few seconds of a short trial it is about one sample of the slow error, and
    came out 2-5 times smaller than alpha's error on some 20 s trials. Without the video (or with fewer
    than ``min_n`` common instants), the thesis' figure.
    """
    if alpha is None:
        return None, ""
    video = residual is not None and residual.n >= min_n and residual.rms > ALPHA_SIGMA_RAD
    sigma, how = (residual.rms, "video") if video and residual is not None else (ALPHA_SIGMA_RAD, "thesis")
    return alpha.with_columns({"alpha_sigma": np.full(len(alpha), sigma)}, {"alpha_sigma": "rad"}), how


def _check_rotation(name: str, R: Any) -> NDArray[np.float64]:
    M = check_finite(name, check_shape(name, R, (3, 3)))
    if not np.allclose(M @ M.T, np.eye(3), atol=1e-6) or np.linalg.det(M) < 0:
        raise ParameterError(name, "must be a proper rotation matrix (orthonormal, det +1)")
    return M
