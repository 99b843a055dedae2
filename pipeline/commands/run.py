"""``run --drive ID``: every stage for one drive of ``params.yaml``, outside DVC.

Calibrations of all gauges are refitted first. Progress goes to stderr as each stage ends
(the stage's time, or ``skipped (unchanged)`` when its inputs, code and params are those it
last ran with); stdout gets the stage times and the report's path at the end. Only drives
listed in ``params.yaml`` are run: their outputs are the ones DVC tracks.
"""

from __future__ import annotations

import argparse
import importlib
import os
import time

from pipeline.config import load_config
from pipeline.fleet.executor import run_stage
from pipeline.paths import Paths
from pipeline.registry import PER_DRIVE_STAGES


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run all stages for one drive of params.yaml outside DVC",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--drive",
        required=True,
        metavar="ID",
        help="drive id: a folder in raw/drives listed in the drives of params.yaml",
    )
    parser.add_argument("--force", action="store_true", help="rerun unchanged stages too")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pipeline import progress
    from pipeline.commands._drives import check_listed_drive

    paths = Paths.at(args.root)
    config = load_config(paths.params)
    drive_id = check_listed_drive(config, paths, args.drive, "--drive")
    before = os.environ.get(progress.ENV)
    if args.quiet:
        os.environ[progress.ENV] = "0"
    try:
        _run(config, paths, drive_id, incremental=config.fleet.incremental and not args.force)
    finally:
        if before is None:
            os.environ.pop(progress.ENV, None)
        else:
            os.environ[progress.ENV] = before
    return 0


def _run(config, paths: Paths, drive_id: str, incremental: bool) -> None:
    from pipeline import progress
    from pipeline.fleet.executor import DriveTask, raise_failures, run_tasks

    progress.recorded(clear=True)
    start = time.perf_counter()
    run_stage("calibrate", config, paths)
    progress.stage_done("all gauges", "calibrate", time.perf_counter() - start)
    # one task in this process: one drive's stages in order, each skipped when unchanged
    task = DriveTask(drive_id, PER_DRIVE_STAGES, incremental=incremental)
    raise_failures(run_tasks(config, paths, [task], workers=1))
    for name in PER_DRIVE_STAGES:
        module = importlib.import_module(f"pipeline.stages.{name}")
        if hasattr(module, "finish"):  # once after all drives (report: the calibration page)
            module.finish(config, paths)
    for _, name, seconds in progress.recorded(clear=True):
        print(f"{name:<10} {'skipped (unchanged)' if seconds is None else f'{seconds:6.2f} s'}")
    print(f"report: {paths.drive_report_dir(drive_id) / 'index.html'}")
