"""``stage NAME``: run one DVC stage over every drive listed in ``params.yaml``."""

from __future__ import annotations

import argparse

from pipeline.config import load_config
from pipeline.fleet.executor import run_stage
from pipeline.paths import Paths
from pipeline.registry import STAGE_ORDER


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "stage",
        help="run one pipeline stage over all drives (what dvc.yaml calls)",
        description="Run one stage of dvc.yaml over every drive listed in params.yaml; "
        "progress (per drive: the stage's time, or skipped when unchanged) goes to stderr.",
    )
    parser.add_argument(
        "name", metavar="NAME", choices=STAGE_ORDER, help=f"stage: {', '.join(STAGE_ORDER)}"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pipeline.commands._drives import check_listed_drives

    paths = Paths.at(args.root)
    config = load_config(paths.params)
    if args.name != "calibrate":  # the only stage that does not read the drives
        check_listed_drives(config, paths)
    run_stage(args.name, config, paths)
    return 0
