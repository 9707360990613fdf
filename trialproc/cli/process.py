"""``trialproc process TRIAL_DIR``: the main job, end to end, cached."""

from __future__ import annotations

import argparse
import sys

NAME = "process"
HELP = "process a trial folder end to end (cached: a rerun redoes only what changed)"


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("trial_dir", metavar="TRIAL_DIR", help="folder with trial.toml")
    p.add_argument("--pipeline", default=None, help="pipeline name or file (default: the manifest's, onboard_trial)")
    p.add_argument("--force", action="store_true", help="rerun every stage")
    p.add_argument("--from", dest="from_stage", metavar="STAGE", help="rerun from this stage on")
    p.add_argument("--only", metavar="STAGE", help="rerun only this stage (earlier outputs must exist)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="process a copy of the trial made in DIR (outputs in DIR/out; TRIAL_DIR is left as it is)")


def run(args: argparse.Namespace) -> int:
    from ..manifest import load_manifest
    from ..progress import ProgressBar
    from ..runner.core import check_generation, run_pipeline
    from ..runner.pipeline import load_pipeline
    from ..runner.stage import MapFn, serial_map

    trial_dir = _copy_trial(args.trial_dir, args.out) if args.out else args.trial_dir
    manifest = load_manifest(trial_dir)
    pipeline = load_pipeline(args.pipeline or manifest.trial.pipeline)
    bar = ProgressBar(enabled=not args.quiet and sys.stderr.isatty())
    say = None if args.quiet else bar.write
    map_fn: MapFn = serial_map
    if args.jobs and args.jobs > 1:  # independent pieces of a stage (one camera each) in worker processes
        from ..runner.campaign import ProcessMap

        map_fn = ProcessMap(args.jobs)
    report = run_pipeline(manifest, pipeline, force=args.force, from_stage=args.from_stage, only=args.only,
                          progress=bar, announce=say, map_fn=map_fn)
    bar.close()
    if not args.quiet:
        print(f"trial {report.trial_id}: {len(report.ran)} stage(s) ran, {len(report.cached)} cached")
        for line in report.lines():
            print("  " + line)
        gen = check_generation(manifest.out_dir)
        print(f"outputs in {manifest.out_dir} (generation {gen.generation})" if gen.ok else gen.message)
    return 0


def _copy_trial(trial_dir: str, dest: str) -> str:
    """A copy of the trial's inputs in ``dest`` (its ``out/`` left behind); returns the copy's folder."""
    import shutil
    from pathlib import Path

    from ..errors import InputError, MissingInputError

    src, dst = Path(trial_dir).resolve(), Path(dest).resolve()
    if not (src / "trial.toml").is_file():
        raise MissingInputError(src / "trial.toml", "TRIAL_DIR (a trial folder holds trial.toml)")
    if dst == src or dst.is_relative_to(src):
        raise InputError(f"--out {dest}: inside the trial folder {trial_dir}; give a folder outside it")
    if dst.exists() and not dst.is_dir():
        raise InputError(f"--out {dest}: is a file; give a folder")
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("out"), dirs_exist_ok=True)
    return str(dst)
