"""Frames a camera lost without a gap in its timestamps, found from the LED and repaired.

A constant-rate container (an AVI without per-frame times, a camcorder that
skips frames when its card is slow) stamps frame ``n`` at ``n / fps`` whether
or not frames were lost before it: after ``k`` lost frames every later frame
is ``k`` frame periods early, and nothing in the file says so. Two things do:

* **The LED's switch instants against the other cameras.** All cameras see
  the same LED events; the differences of one camera's event times and
  another's are a constant (the clocks' offset, within the sub-field
  accuracy of :func:`~trialproc.video.led.switch_times`) until one camera
  loses frames, and then that constant less ``k`` frame periods. The sign
  says which camera lost them: the one whose later events come early.
  (:func:`find_frame_drops`, on every pair of cameras.)
* **The LED's motion.** Between the last event before the step and the first
  after it, the field where a moving LED jumps by many times its usual
  field-to-field displacement is where the frames went missing. Without a
  moving LED there the drop is placed in the middle of that window, and the
  window's fields are counted as resting on missing input.

:func:`repair_frame_drops` re-stamps the fields and switch instants after each
drop by ``k`` frame periods (the lost frames become a gap in time, as they
would in a file with timestamps), and says what it did. Clock drift between
camcorders is taken as smaller than the tolerance (a quarter frame over the
recording: 10 ms at 25 fps, some 200 s at 50 ppm); longer recordings are
best cut into parts.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from .led import FLAG_LOST, LedTrack

__all__ = ["FrameDrop", "DropRepair", "find_frame_drops", "repair_frame_drops", "frame_period", "input_share",
           "damaged_at"]

log = logging.getLogger(__name__)

#: the most frames one drop may cost (a longer stretch is no drop but another recording)
MAX_DROP_FRAMES = 250
#: a field-to-field step of the LED this many times its local median locates a drop
MOTION_JUMP = 4.0


@dataclass(frozen=True)
class FrameDrop:
    """``frames`` frames lost by ``camera`` after its field at ``after_s`` (device clock, before repair).

    ``window_s`` is where the events put the drop (between the last event
    before it and the first after), ``located_by`` how ``after_s`` was chosen
    inside it: ``"led_motion"`` (the LED's jump) or ``"window"`` (its middle).
    """

    camera: str
    after_s: float
    frames: int
    window_s: tuple[float, float]
    located_by: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form for ``summary.json``."""
        return {"after_s": self.after_s, "frames": self.frames, "window_s": list(self.window_s),
                "located_by": self.located_by}


@dataclass(frozen=True)
class DropRepair:
    """What :func:`repair_frame_drops` returns: the re-stamped tracks and the drops found per camera."""

    tracks: Mapping[str, LedTrack]
    drops: Mapping[str, tuple[FrameDrop, ...]] = field(default_factory=dict)

    def dropped_frames(self, camera: str) -> int:
        """Frames ``camera`` lost without a timestamp gap (0 when none)."""
        return sum(d.frames for d in self.drops.get(camera, ()))

    def uncertain_share(self, camera: str) -> float:
        """Share of the camera's fields whose instant rests on a drop placed without the LED's motion."""
        track = self.tracks[camera]
        if not len(track):
            return 0.0
        unsure = np.zeros(len(track), dtype=bool)
        for d in self.drops.get(camera, ()):
            if d.located_by == "window":
                lo, hi = d.window_s
                unsure |= (track.t_device > lo) & (track.t_device < hi + d.frames * frame_period(track))
        return float(unsure.mean())


def frame_period(track: LedTrack) -> float:
    """The camera's frame period, s: two median field steps."""
    if len(track) < 3:
        raise ParameterError("track", f"needs at least 3 fields to tell its frame rate, got {len(track)}")
    return 2.0 * float(np.median(np.diff(track.t_device)))


def input_share(track: LedTrack, *, missing_frames: int = 0, uncertain_share: float = 0.0) -> float:
    """Share of a camera's fields that rest on bridged or missing input.

    Parameters
    ----------
    track : LedTrack
        The camera's track (decoded fields).
    missing_frames : int
        Frames the video lost (dropped, corrupt): two fields each, counted in the whole as well.
    uncertain_share : float
        Share of the track's fields whose instant is uncertain (:meth:`DropRepair.uncertain_share`).

    Returns
    -------
    float
        (LED dropouts bridged inside an on period + lost fields + uncertain
        fields) / (decoded + lost fields); 0 for an empty track.
    """
    n = len(track) + 2 * missing_frames
    if n == 0:
        return 0.0
    bridged = int(np.count_nonzero(track.flags & FLAG_LOST))
    return float((bridged + 2 * missing_frames + uncertain_share * len(track)) / n)


def damaged_at(t_fields: Any, flags: Any, t: Any) -> NDArray[np.bool_]:
    """Per instant ``t``: does a camera's LED measurement there rest on bridged or missing input?

    True where the camera's nearest field is an LED dropout bridged inside an
    on period (``FLAG_LOST``) or ``t`` falls into a gap of its fields (lost
    frames: a step of more than 1.5 field periods), inside the track's span.

    Parameters
    ----------
    t_fields : array_like, shape (n,)
        The track's field instants, s (any clock, increasing).
    flags : array_like, shape (n,)
        The track's ``FLAG_*`` bits.
    t : array_like, shape (m,)
        Instants on the same clock, s.

    Returns
    -------
    ndarray of bool, shape (m,)
    """
    tf = np.asarray(t_fields, dtype=np.float64)
    fl = np.asarray(flags).astype(np.int64)
    tt = np.asarray(t, dtype=np.float64)
    out = np.zeros(tt.size, dtype=bool)
    if tf.size < 3:
        return out
    step = np.diff(tf)
    period = float(np.median(step))
    j = np.clip(np.searchsorted(tf, tt), 1, tf.size - 1)
    nearest = np.where(tt - tf[j - 1] <= tf[j] - tt, j - 1, j)
    out |= (fl[nearest] & FLAG_LOST) != 0
    out |= (step[j - 1] > 1.5 * period) & (tt > tf[j - 1] + 0.75 * period) & (tt < tf[j] - 0.75 * period)
    return out


def _events(track: LedTrack) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    t = np.asarray([*track.onsets, *track.offsets], dtype=np.float64)
    kind = np.asarray([1] * len(track.onsets) + [0] * len(track.offsets), dtype=np.int8)
    order = np.argsort(t)
    return t[order], kind[order]


def _clusters(d: NDArray[np.float64], tol: float) -> list[NDArray[np.intp]]:
    """Groups of differences within ``tol`` of their first, largest group first."""
    order = np.argsort(d)
    groups: list[NDArray[np.intp]] = []
    start = 0
    for i in range(1, order.size + 1):
        if i == order.size or d[order[i]] - d[order[start]] > tol:
            groups.append(order[start:i])
            start = i
    return sorted(groups, key=lambda g: -g.size)


def _steps(a: LedTrack, b: LedTrack, tol: float) -> Iterator[tuple[float, float, float, float, float]]:
    """Candidate single steps in b's event times against a's: (shift_s, a_lo, a_hi, b_lo, b_hi), clearest first.

    ``shift_s`` is how much later b's events come after the step than before
    it, relative to a's; the windows are the last event before the step and
    the first after it, each on its own camera's clock. The events of the
    largest group of equal differences (the clocks' offset) lie all on one
    side of the step, those of the candidate all on the other.
    """
    ta, ka = _events(a)
    tb, kb = _events(b)
    if ta.size < 4 or tb.size < 4:
        return
    ia, ib = np.meshgrid(np.arange(ta.size), np.arange(tb.size), indexing="ij")
    same = ka[ia] == kb[ib]
    ia, ib = ia[same], ib[same]
    d = tb[ib] - ta[ia]
    groups = [g for g in _clusters(d, tol) if g.size >= 2]
    if len(groups) < 2:
        return
    main = groups[0]
    for other in groups[1:]:
        shift = float(np.median(d[other]) - np.median(d[main]))
        early, late = (main, other) if ta[ia[main]].max() < ta[ia[other]].min() else (other, main)
        if ta[ia[early]].max() >= ta[ia[late]].min() or tb[ib[early]].max() >= tb[ib[late]].min():
            continue  # not one before the other: no step
        yield (shift if late is other else -shift, float(ta[ia[early]].max()), float(ta[ia[late]].min()),
               float(tb[ib[early]].max()), float(tb[ib[late]].min()))


def _locate(camera: str, track: LedTrack, lo: float, hi: float, frames: int) -> FrameDrop:
    """The drop inside ``(lo, hi)`` of the camera's clock: at the LED's jump, else in the middle."""
    t, x, y = track.t_device, track.x, track.y
    inside = np.flatnonzero((t >= lo) & (t < hi))
    if inside.size > 2:
        step = np.hypot(np.diff(x), np.diff(y))
        i = inside[:-1][np.isfinite(step[inside[:-1]])]
        if i.size > 4:
            local = np.array([np.median(step[max(0, j - 25):j + 26][np.isfinite(step[max(0, j - 25):j + 26])])
                              for j in i])
            score = step[i] / np.maximum(local, 0.05)
            best = int(np.argmax(score))
            if score[best] >= MOTION_JUMP:
                return FrameDrop(camera, float(t[i[best]]), frames, (lo, hi), "led_motion")
    mid = 0.5 * (lo + hi)
    last = t[t <= mid]
    return FrameDrop(camera, float(last[-1]) if last.size else lo, frames, (lo, hi), "window")


def find_frame_drops(tracks: Mapping[str, LedTrack], *, tol_s: float | None = None) -> list[FrameDrop]:
    """The first frame drop the LED events of every pair of cameras show, if any (module notes).

    Parameters
    ----------
    tracks : mapping of str to LedTrack
        Each camera's LED track with its switch instants (device clocks).
    tol_s : float, optional
        How far two cameras' event differences may scatter and still be one
        offset; default a quarter of the shortest frame period.

    Returns
    -------
    list of FrameDrop
        The first drop found (pairs of cameras in the order of their ids,
        for each the candidate steps with the most events first), or none;
        :func:`repair_frame_drops` repairs it and looks again.
    """
    periods = {c: frame_period(t) for c, t in tracks.items() if len(t) >= 3}
    if len(periods) < 2:
        return []
    tol = tol_s if tol_s is not None else 0.25 * min(periods.values())
    for a, b in itertools.combinations(sorted(periods), 2):
        for shift, a_lo, a_hi, b_lo, b_hi in _steps(tracks[a], tracks[b], tol):
            # b's later events early (shift < 0): b lost frames; a's early (shift > 0): a did
            cam, lo, hi = (b, b_lo, b_hi) if shift < 0 else (a, a_lo, a_hi)
            k = abs(shift) / periods[cam]
            frames = int(round(k))
            if 1 <= frames <= MAX_DROP_FRAMES and abs(k - frames) * periods[cam] <= tol:
                return [_locate(cam, tracks[cam], lo, hi, frames)]
    return []


def _restamp(track: LedTrack, drop: FrameDrop) -> LedTrack:
    dt = drop.frames * frame_period(track)
    t = np.where(track.t_device > drop.after_s + 1e-9, track.t_device + dt, track.t_device)

    def shifted(ev: Sequence[float]) -> tuple[float, ...]:
        return tuple(float(v + dt) if v > drop.after_s + 1e-9 else float(v) for v in ev)

    return replace(track, t_device=t, onsets=shifted(track.onsets), offsets=shifted(track.offsets))


def repair_frame_drops(tracks: Mapping[str, LedTrack], *, tol_s: float | None = None,
                       max_drops: int = 20) -> DropRepair:
    """Find frame drops (:func:`find_frame_drops`) and re-stamp each camera's track after them.

    Parameters
    ----------
    tracks : mapping of str to LedTrack
        Each camera's LED track (device clock).
    tol_s : float, optional
        As in :func:`find_frame_drops`.
    max_drops : int
        Most drops repaired in all (each found and repaired in turn).

    Returns
    -------
    DropRepair
        The tracks, those of cameras that lost frames re-stamped (fields and
        switch instants after each drop later by its frames), and the drops
        per camera (device clock of the file).
    """
    out = dict(tracks)
    drops: dict[str, list[FrameDrop]] = {}
    for _ in range(max_drops):
        found = find_frame_drops(out, tol_s=tol_s)
        if not found:
            break
        for d in found:
            log.warning("camera %s: %d frame(s) lost without a timestamp gap after %.3f s (the LED's switch "
                        "instants against the other cameras; placed by %s): later fields re-stamped",
                        d.camera, d.frames, d.after_s, d.located_by.replace("_", " "))
            out[d.camera] = _restamp(out[d.camera], d)
            drops.setdefault(d.camera, []).append(d)
    return DropRepair(out, {c: tuple(v) for c, v in drops.items()})
