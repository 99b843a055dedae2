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
        description="Run one stage of dvc.yaml over every drive listed in params.yaml.",
    )
    parser.add_argument("name", choices=STAGE_ORDER, help="stage name")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    paths = Paths.at(args.root)
    config = load_config(paths.params)
    run_stage(args.name, config, paths)
    return 0
