"""``trialproc export TRIAL_DIR --to opensim|anipose``: a processed trial in the files of the field's tools.

``opensim``: ``<id>_orientations.sto`` per IMU with quaternions (OpenSense),
``.trc`` marker files of the static capture and the triangulated points;
``anipose``: ``calibration.toml`` of the oriented cameras (aniposelib). The
files go to ``out/export/<tool>/`` unless ``--out`` says where
(:mod:`trialproc.export.opensim`, :mod:`trialproc.export.anipose`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "export"
HELP = "write a processed trial for OpenSim (.sto orientations, .trc markers) or anipose (calibration.toml)"


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("trial_dir", metavar="TRIAL_DIR", help="a trial folder already processed")
    p.add_argument("--to", required=True, choices=["opensim", "anipose"], help="the tool to write for")
    p.add_argument("--out", metavar="DIR", default=None, help="folder to write (default TRIAL_DIR/out/export/TOOL)")


def run(args: argparse.Namespace) -> int:
    from ..errors import MissingInputError
    from ..io.atomic import write_text_atomic
    from ..manifest import load_manifest

    m = load_manifest(args.trial_dir, check_files=False)
    if not (m.out_dir / "streams").is_dir():
        raise MissingInputError(m.out_dir / "streams", f"the processed trial (run 'trialproc process "
                                                       f"{args.trial_dir}' first)")
    dest = Path(args.out) if args.out else m.out_dir / "export" / args.to
    files = _opensim_files(m.out_dir) if args.to == "opensim" else _anipose_files(m.out_dir)
    for name, text in files.items():
        path = write_text_atomic(dest / name, text)
        if not args.quiet:
            print(path)
    return 0


def _opensim_files(out: Path) -> dict[str, str]:
    from ..export.opensim import QUATERNION_COLUMNS, marker_names, sto_orientations, trc_markers
    from ..io.streams import read_streams

    streams = read_streams(out / "streams")
    files = {}
    for name, s in streams.items():
        if name.endswith("_trial") and set(QUATERNION_COLUMNS) <= set(s.data.columns):
            imu = name.removesuffix("_trial").removeprefix("imu_")
            files[f"{imu}_orientations.sto"] = sto_orientations({imu: s}, earth_frame=str(s.meta.get("global_frame",
                                                                                                    "")))
        elif s.frame == "ship" and marker_names(s) and (name == "static_markers" or name.startswith("points3d_")):
            files[f"{name}.trc"] = trc_markers(s, file_name=f"{name}.trc")
    return files


def _anipose_files(out: Path) -> dict[str, str]:
    from ..errors import MissingInputError
    from ..export.anipose import calibration_toml
    from ..io.mcap_out import read_mcap_cameras
    from ..io.report_inputs import read_json_document

    path = out / "orientation.json"
    if not path.is_file():
        raise MissingInputError(path, "--to anipose (a trial with oriented cameras)")
    doc = read_json_document(path) or {}
    rms = doc.get("reprojection_rms_px")
    return {"calibration.toml": calibration_toml(read_mcap_cameras(path),
                                                 error_px=float(rms) if isinstance(rms, int | float) else None)}
