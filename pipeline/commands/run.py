"""``run --drive ID``: every stage for one drive, outside DVC."""

from __future__ import annotations

import argparse
import time

from pipeline.config import load_config
from pipeline.fleet.executor import run_stage
from pipeline.paths import Paths, check_id
from pipeline.registry import STAGE_ORDER


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run all stages for one drive outside DVC",
        description="Run ingest through report for one drive (the drive need not be listed in "
        "params.yaml). Calibrations of all gauges are refitted first.",
    )
    parser.add_argument("--drive", required=True, help="drive id (a folder in raw/drives)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    paths = Paths.at(args.root)
    config = load_config(paths.params)
    drive_id = check_id(args.drive, "--drive")
    if not paths.drive_yaml(drive_id).is_file():
        from pipeline.errors import InputError

        raise InputError(
            "--drive", "", "a drive folder with drive.yaml in raw/drives", repr(drive_id)
        )
    for name in STAGE_ORDER:
        if name == "fleet":
            continue
        start = time.perf_counter()
        run_stage(name, config, paths, [drive_id])
        print(f"{name:<10} {time.perf_counter() - start:6.2f} s")
    print(f"report: {paths.drive_report_dir(drive_id) / 'index.html'}")
    return 0
