"""``report [--drive ID] [--screenshots]``: rebuild one drive's report from its outputs,
and/or write the first viewport of every report page to ``reports/screens/``."""

from __future__ import annotations

import argparse

from pipeline.config import load_config
from pipeline.errors import InputError
from pipeline.paths import Paths, check_id
from pipeline.stages.report import write_drive_report


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "report",
        help="rebuild one drive's HTML report; screenshot the report pages",
        description="Rebuild reports/drives/<ID>/index.html and its figures from processed/; "
        "with --screenshots, write the first viewport (1400 x 900) of every drive page, the "
        "fleet page and the calibration page to reports/screens/ (needs chromium).",
    )
    parser.add_argument("--drive", help="drive id")
    parser.add_argument(
        "--screenshots",
        action="store_true",
        help="write reports/screens/<page>.png, the first screen of each page",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    paths = Paths.at(args.root)
    config = load_config(paths.params)
    if not args.drive and not args.screenshots:
        raise InputError("report", "arguments", "--drive ID and/or --screenshots", "neither")
    if args.drive:
        drive_id = check_id(args.drive, "--drive")
        if not paths.table("comparison", drive_id).is_file():
            raise InputError(
                "--drive",
                "",
                f"processed outputs of {drive_id} (run the pipeline "
                "first: dvc repro, or python -m pipeline run --drive ID)",
                "none",
            )
        write_drive_report(config, paths, drive_id)
    if args.screenshots:
        from pipeline.report.screens import screenshot_pages

        drives = [check_id(args.drive, "--drive")] if args.drive else list(config.drives)
        pages = {f"drive-{d}": paths.drive_report_dir(d) / "index.html" for d in drives}
        pages["fleet"] = paths.fleet_report_dir / "index.html"
        pages["calibration"] = paths.calibration_report_dir / "index.html"
        for shot in screenshot_pages(pages, paths.reports / "screens"):
            print(f"screenshot: {shot}")
    return 0
