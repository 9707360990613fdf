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


def run(args: argparse.Namespace) -> int:
    from ..manifest import load_manifest
    from ..progress import ProgressBar
    from ..runner.core import check_generation, run_pipeline
    from ..runner.pipeline import load_pipeline
    from ..runner.stage import MapFn, serial_map

    manifest = load_manifest(args.trial_dir)
    pipeline = load_pipeline(args.pipeline or manifest.trial.pipeline)
    bar = ProgressBar(enabled=not args.quiet and sys.stderr.isatty())
    say = None if args.quiet else (lambda s: print(s, file=sys.stderr))
    map_fn: MapFn = serial_map
    if args.jobs and args.jobs > 1:  # independent pieces of a stage (one camera each) in worker processes
        from ..runner.campaign import ProcessMap

        map_fn = ProcessMap(args.jobs)
    report = run_pipeline(manifest, pipeline, force=args.force, from_stage=args.from_stage, only=args.only,
                          progress=bar, announce=say, map_fn=map_fn)
    if not args.quiet:
        print(f"trial {report.trial_id}: {len(report.ran)} stage(s) ran, {len(report.cached)} cached")
        for line in report.lines():
            print("  " + line)
        gen = check_generation(manifest.out_dir)
        print(f"outputs in {manifest.out_dir} (generation {gen.generation})" if gen.ok else gen.message)
    return 0
