"""``repro``: ``dvc repro`` the full analysis, then say where the reports are.

The drives of ``params.yaml`` are checked first (a mistyped id is refused with the nearest
drive folders). A user error inside a stage that ``dvc repro`` runs ends ``repro`` with exit
code 2 and that error's one line (dvc itself would exit with 255); any other failure of dvc
keeps dvc's exit code.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from pipeline.config import load_config
from pipeline.errors import InputError
from pipeline.paths import Paths


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "repro",
        help="run the full analysis with dvc repro and list the reports",
        description="Run dvc repro (analytics off) on every drive in params.yaml, then print "
        "the paths of the drive reports and the fleet report. A user error in a stage exits "
        "with 2 and its one line.",
    )
    parser.add_argument("--force", action="store_true", help="dvc repro -f: rerun every stage")
    parser.set_defaults(func=run)


def _dvc_command() -> list[str]:
    beside = Path(sys.executable).with_name("dvc")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("dvc")
    if found is None:
        raise InputError(
            "dvc",
            "",
            "dvc installed beside Python",
            "no dvc executable",
            "pip install -c requirements.lock -e .",
        )
    return [found]


def _stage_error(path: Path) -> InputError | None:
    """The user error a stage recorded in ``path`` (see ``pipeline.cli.ERROR_FILE_ENV``)."""
    try:
        fields = json.loads(path.read_text(encoding="utf-8"))
        return InputError(
            fields["file"], fields["where"], fields["expected"], fields["found"], fields["fix"]
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def run(args: argparse.Namespace) -> int:
    from pipeline.cli import ERROR_FILE_ENV
    from pipeline.commands._drives import check_listed_drives

    paths = Paths.at(args.root)
    config = load_config(paths.params)
    check_listed_drives(config, paths)
    command = [*_dvc_command(), "repro", *(["-f"] if args.force else [])]
    with tempfile.TemporaryDirectory(prefix="pipeline-repro-") as folder:
        error_file = Path(folder) / "error.json"
        # dvc.yaml runs `python -m pipeline`: make that the Python of this environment
        bin_dir = str(Path(sys.executable).parent)
        env = {
            **os.environ,
            "DVC_NO_ANALYTICS": "1",
            "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
            ERROR_FILE_ENV: str(error_file),
        }
        completed = subprocess.run(command, cwd=paths.root, env=env, check=False)
        error = _stage_error(error_file) if completed.returncode != 0 else None
    if error is not None:
        raise error  # printed as its one line, exit code 2
    if completed.returncode != 0:
        return completed.returncode
    print("\nReports:")
    for drive_id in config.drives:
        print(f"  {paths.drive_report_dir(drive_id) / 'index.html'}")
    print(f"  {paths.calibration_report_dir / 'index.html'}")
    print(f"  {paths.fleet_report_dir / 'index.html'}")
    return 0
