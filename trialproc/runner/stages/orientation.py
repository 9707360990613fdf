"""The ``orientation`` stage: bundle-adjusted camera poses in the ship frame, with the camera clocks refined.

Reads the LED tracks on the trial clock (stage ``sync``), the intrinsics
(stage ``interior``), the switch hits and the person IMU's clock map from the
sync stage's file, and the person's MTx and the deck MTx on its Xbus
(stage ``ingest_imu``). Orients the cameras and refines their clocks
(:func:`trialproc.photogrammetry.exterior.orient_from_tracks`), ties them to
the IMU clock by the subject's lean (:func:`trialproc.biomech.lean_tie.tie_by_lean`)
and writes ``out/orientation.json`` (poses, sigmas, intrinsics, clock
refinement), ``out/sync.json`` (the sync stage's clocks with the cameras
refined) and the bundle residuals ``streams/residuals_<camera>.parquet``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ...manifest import Manifest
from ..stage import Stage, StageContext, StageOutput

if TYPE_CHECKING:
    from ...biomech.lean_tie import LeanTie, LeanTieOptions
    from ...photogrammetry.camera import CameraModel
    from ...photogrammetry.exterior import ExteriorResult, OrientOptions
    from ...types import ClockMap, Stream, SyncEvent

__all__ = ["OrientationParams", "orientation_stage", "STAGES"]


@dataclass(frozen=True)
class OrientationParams:
    """``[params.orientation]``."""

    #: bundle adjustment and clock refinement rounds at most
    clock_iterations: int = 4
    #: tie points at most (spread over the reference camera's picture)
    max_points: int = 1500
    #: a priori image measurement sigma, px
    sigma_px: float = 0.5
    #: a camera is flagged as moved from this image shift on, px
    min_shift_px: float = 0.25
    #: the lean tie needs the subject's LED at this many instants
    lean_min_samples: int = 100
    #: the lean tie's search range, s
    lean_max_lag_s: float = 0.04
    #: the lean tie is used only when its sigma is at most this, s (it is weighed against the switch tie by inverse
    #: variance; its sigma counts the MTx orientations' slow error, so a few ms still add to the switch's 2-3 ms)
    lean_max_sigma_s: float = 0.01

    def orient_options(self) -> OrientOptions:
        """The options of :func:`~trialproc.photogrammetry.exterior.orient_from_tracks`."""
        from ...photogrammetry.exterior import OrientOptions

        return OrientOptions(self.clock_iterations, self.max_points, self.sigma_px, self.min_shift_px)

    def lean_options(self) -> LeanTieOptions:
        """The options of :func:`~trialproc.biomech.lean_tie.tie_by_lean`."""
        from ...biomech.lean_tie import LeanTieOptions

        return LeanTieOptions(self.lean_min_samples, self.lean_max_lag_s, self.lean_max_sigma_s)


def _tracks_and_models(ctx: StageContext) -> tuple[dict[str, Stream], dict[str, CameraModel]]:
    from ...io.calibration_store import read_calibration
    from ...io.streams import read_stream

    ids = [c.id for c in ctx.manifest.cameras]
    return ({c: read_stream(ctx.file("sync", f"led_{c}")) for c in ids},
            {c: read_calibration(ctx.file("interior", f"calibration_{c}")).model for c in ids})


def _lean_sensors(ctx: StageContext) -> tuple[Stream | None, Stream | None, str]:
    """The person's MTx and the first other MTx in its log (the deck's), device clock, and that one's id."""
    from ...io.streams import read_stream

    if not any(i.id == "person" for i in ctx.manifest.imus) or not ctx.has("ingest_imu", "imu_person"):
        return None, None, ""
    person = read_stream(ctx.file("ingest_imu", "imu_person"))
    partners = sorted(ctx.files("ingest_imu", "imu_person__"))
    if not partners:
        return person, None, ""
    return person, read_stream(ctx.file("ingest_imu", partners[0])), partners[0].removeprefix("imu_person__")


def _write(m: Manifest, ext: ExteriorResult, lean: LeanTie, clocks: dict[str, ClockMap],
           events: Sequence[SyncEvent]) -> StageOutput:
    from ...io.orientation_json import orientation_from_bundle, write_orientation
    from ...io.streams import write_stream
    from ...io.sync_json import write_sync_json
    from ...photogrammetry.timing import refine_clock_maps
    from ...sync.trial import switch_residuals
    from ...types import Stream

    orient = orientation_from_bundle(ext.bundle, ext.camera_ids, clock_shifts=lean.shifts)
    out = StageOutput({"orientation": write_orientation(m.out_dir / "orientation.json", orient)})
    for c, cid in enumerate(ext.camera_ids):
        r = ext.residuals_px[c]
        out.files[f"residuals_{cid}"] = write_stream(
            Stream.from_arrays(ext.t_s, {"dx": r[:, 0], "dy": r[:, 1]}, {"dx": "px", "dy": "px"},
                               frame=f"image:{cid}", source="orientation"),
            m.out_dir / "streams" / f"residuals_{cid}.parquet")
    final = refine_clock_maps(clocks, lean.shifts)
    out.files["sync"] = write_sync_json(m.out_dir / "sync.json", final, reference=m.sync.reference,
                                        events=switch_residuals(events, final))
    out.summary = {**ext.summary(lean.shifts), "lean_tie": lean.summary()}
    return out


def orientation_stage(ctx: StageContext) -> StageOutput:
    """Bundle-adjusted camera poses in the ship frame, with precision, stability and the refined camera clocks."""
    from ...biomech.lean_tie import tie_by_lean
    from ...io.sync_json import read_sync_events, read_sync_json
    from ...photogrammetry.exterior import orient_from_tracks

    m, p = ctx.manifest, ctx.params
    tracks, models = _tracks_and_models(ctx)
    sync_file = ctx.file("sync", "sync")
    _, clocks = read_sync_json(sync_file)
    events = read_sync_events(sync_file)
    hits = [e.imu_t_trial for e in events if e.kind == "switch" and e.imu]
    ext = orient_from_tracks(tracks, models, m.reference_points, m.known_distances, options=p.orient_options(),
                             switch_t_s=hits)
    person, deck, deck_id = _lean_sensors(ctx)
    lean = tie_by_lean(ext, tracks, person, deck, clocks.get("person"), ankle_m=m.subject.ankle_position_m,
                       facing=m.subject.facing, options=p.lean_options(), deck_id=deck_id)
    return _write(m, ext, lean, clocks, events)


def _two_cameras(m: Manifest) -> str | None:
    return None if len(m.cameras) >= 2 else "fewer than two cameras: no photogrammetry"


STAGES = (Stage("orientation", orientation_stage, params=OrientationParams, needs=("interior", "sync", "ingest_imu"),
                skip=_two_cameras),)
