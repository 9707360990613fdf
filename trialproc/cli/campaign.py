"""``trialproc campaign ROOT``: every trial below ROOT, in parallel, plus a campaign table and page."""

from __future__ import annotations

import argparse
import sys
from typing import Any

__all__ = ["NAME", "HELP", "register", "run"]

NAME = "campaign"
HELP = "process every trial folder below ROOT in parallel; write campaign/campaign.parquet and campaign.html"


def register(p: argparse.ArgumentParser) -> None:
    """Arguments of ``trialproc campaign``."""
    p.add_argument("root", metavar="ROOT", help="folder holding trial folders (any depth)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster (tcp://host:8786, or 'local' for a LocalCluster of --jobs workers); "
                        "needs trialproc[dask]")
    p.add_argument("--serial", action="store_true", help="one trial after the other in this process")
    p.add_argument("--camera-jobs", type=int, default=None, metavar="N",
                   help="processes for the cameras of one trial (default: cores left idle by the trial pool)")
    p.add_argument("--retries", type=int, default=2, help="restarts of a trial whose worker died (default 2)")
    p.add_argument("--force", action="store_true", help="rerun every stage of every trial")


def run(args: argparse.Namespace) -> int:
    """Find the trials, process them, write the table and the page; 1 if any trial failed."""
    from ..progress import ProgressBar
    from ..runner.campaign import find_trials, run_campaign, write_campaign_outputs

    trials = find_trials(args.root)
    mode = "dask" if args.scheduler else ("serial" if args.serial else "processes")
    bar = ProgressBar(enabled=not args.quiet and sys.stderr.isatty())
    with _Scheduler(args.scheduler, args.jobs) as scheduler:
        outcomes = run_campaign(trials, mode=mode, jobs=args.jobs, scheduler=scheduler, force=args.force,
                                camera_jobs=args.camera_jobs, retries=args.retries, progress=bar)
    table, page = write_campaign_outputs(args.root, outcomes)
    bad = [o for o in outcomes if not o.ok]
    if not args.quiet:
        ran = sum(len(o.ran) for o in outcomes)
        print(f"{len(outcomes)} trial(s), {len(bad)} failed, {ran} stage run(s); table {table}; page {page}")
        for o in bad:
            print(f"  FAILED {o.trial_dir}: {o.error}")
    return 1 if bad else 0


class _Scheduler:
    """``--scheduler local`` starts (and stops) a LocalCluster; any other value is passed on as is."""

    def __init__(self, address: str | None, jobs: int | None) -> None:
        self.address, self.jobs = address, jobs
        self.cluster: Any = None

    def __enter__(self) -> object:
        if self.address != "local":
            return self.address
        from ..errors import InputError

        try:
            from distributed import LocalCluster
        except ImportError as err:
            raise InputError("--scheduler local needs Dask: pip install 'trialproc[dask]'") from err
        self.cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1, processes=True,  # type: ignore[no-untyped-call]
                                    dashboard_address=":0")
        return str(self.cluster.scheduler_address)

    def __exit__(self, *exc: object) -> None:
        if self.cluster is not None:
            self.cluster.close()
