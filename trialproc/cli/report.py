"""``trialproc report TRIAL_DIR``: rebuild ``out/report.html`` from ``out/`` without recomputing.

The report shows one run: ``out/`` must hold one complete generation
(:func:`trialproc.runner.generation.check_generation`). A mixed or unfinished
``out/`` (a run interrupted, a file changed since) is refused with what to
run; ``--allow-mixed`` builds the page anyway, with a warning.
"""

from __future__ import annotations

import argparse

NAME = "report"
HELP = "regenerate the validation report of a processed trial (no recomputation)"


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("trial_dir", metavar="TRIAL_DIR", help="a trial folder already processed")
    p.add_argument("--allow-mixed", action="store_true",
                   help="build the report even when out/ does not hold one complete run (warns)")


def run(args: argparse.Namespace) -> int:
    import sys

    from ..errors import InputError, MissingInputError
    from ..io.report_inputs import read_json_document
    from ..manifest import load_manifest
    from ..runner.generation import check_generation
    from ..runner.stages.report import report_summary, write_report

    m = load_manifest(args.trial_dir, check_files=False)
    summary_path = m.out_dir / "summary.json"
    summary = read_json_document(summary_path)
    if summary is None:
        raise MissingInputError(summary_path, f"the processed trial (run 'trialproc process {args.trial_dir}' first)")
    check = check_generation(m.out_dir)
    if not check.ok:
        if not args.allow_mixed:
            raise InputError(f"{check.message} (or build it anyway with 'trialproc report --allow-mixed')")
        print(f"warning: {check.message}; the report may mix runs", file=sys.stderr)
    from ..progress import ProgressBar

    bar = ProgressBar(enabled=not args.quiet and sys.stderr.isatty())
    path = write_report(m, report_summary(summary), bar)
    print(f"report: {path}")
    return 0
