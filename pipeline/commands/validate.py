"""``validate DRIVE_DIR``: run every input check of a raw drive without processing it.

The folder may be anywhere: in ``raw/drives`` of a repository (whose vehicles and calibrations
are then used), or outside, e.g. fresh from the car, checked against the vehicles and
calibrations of the repository at ``--root`` before it is copied into ``raw/drives``. Nothing
is written, anywhere.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.errors import InputError, did_you_mean
from pipeline.paths import Paths, check_id


@dataclass(frozen=True)
class _FolderPaths(Paths):
    """The repository's paths, with drive ``drive_id`` read from ``folder`` wherever it is."""

    drive_id: str = ""
    folder: Path = field(default_factory=Path)

    def drive_dir(self, drive_id: str) -> Path:
        if drive_id == self.drive_id:
            return self.folder
        return super().drive_dir(drive_id)


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="check a raw drive folder (anywhere) without processing it; writes nothing",
        description="Read and check drive.yaml, the strain, speed and road files, the vehicle "
        "file and the gauges' calibrations of one drive folder; write nothing. The folder may "
        "be in raw/drives or anywhere else (then the vehicles and calibrations of the "
        "repository at --root are used). Exit 0 when clean, 2 with one line naming the "
        "problem otherwise.",
    )
    parser.add_argument(
        "drive_dir",
        metavar="DRIVE_DIR",
        help="the drive folder with its drive.yaml, e.g. raw/drives/sample-expressway-b",
    )
    parser.add_argument("--json", action="store_true", help="print the checks' counts as JSON")
    parser.set_defaults(func=run)


def _check_gauge(paths: Paths, meta, wheel: str, gauge: str, settings) -> None:
    """The gauge has a session on or before the drive date that ``calibrate`` can fit with
    ``settings`` (CalibrationSettings); its recorded fits are readable."""
    from pipeline.calibration.fit import fit_session
    from pipeline.io.calibration import (
        SESSION_ROW_OFFSET,
        read_gauge_fits,
        read_session,
        session_date,
    )

    gauge_dir = paths.gauge_dir(gauge)
    sessions = sorted(gauge_dir.glob("*.csv")) if gauge_dir.is_dir() else []
    if not sessions:
        raise InputError(
            str(meta.source),
            f"key strain.gauges.{wheel}",
            f"calibration sessions in raw/calibration/{gauge}",
            "none",
            did_you_mean(gauge, [g for g in paths.gauge_ids() if g != gauge]),
        )
    dated = sorted((session_date(path), path) for path in sessions)
    usable = [path for date, path in dated if date <= meta.date]
    if not usable:
        raise InputError(
            str(meta.source),
            "key date",
            f"a date on or after a calibration session of gauge {gauge} "
            f"({', '.join(d.isoformat() for d, _ in dated)})",
            meta.date.isoformat(),
        )
    fit_session(
        read_session(usable[-1]),
        source=str(usable[-1]),
        settings=settings,
        row_offset=SESSION_ROW_OFFSET,
    )
    fits = paths.calibration_json(gauge)
    if fits.is_file():
        read_gauge_fits(fits)


def _drive_id(folder: Path) -> str:
    """The drive id a folder outside raw/drives declares (its folder name if it names none)."""
    from pipeline.io.yaml import read_yaml

    data = read_yaml(folder / "drive.yaml")
    declared = data.get("drive_id") if isinstance(data, dict) else None
    return (
        check_id(str(declared), str(folder / "drive.yaml"), "key drive_id")
        if declared
        else folder.name
    )


def _folder(text: str) -> Path:
    """The drive folder named on the command line, or a user error with the nearest ones."""
    folder = Path(text)
    if folder.exists() and not folder.is_dir():
        raise InputError(text, "", "a drive folder containing drive.yaml", "a file")
    if not folder.is_dir():
        parent = folder.parent if folder.parent.is_dir() else None
        siblings = [p.name for p in parent.iterdir() if p.is_dir()] if parent else []
        close = did_you_mean(folder.name, [s for s in siblings if not s.startswith(".")])
        raise InputError(
            text,
            "",
            "a drive folder containing drive.yaml",
            "no such folder",
            close if close.startswith("did you mean") else "",
        )
    if not (folder / "drive.yaml").is_file():
        raise InputError(text, "", "a drive folder containing drive.yaml", "no drive.yaml")
    return folder.resolve()


def run(args: argparse.Namespace) -> int:
    from pipeline.config import config_from, load_config
    from pipeline.io.vehicle import read_vehicle
    from pipeline.stages.ingest import ingest_drive, speed_plan

    folder = _folder(args.drive_dir)
    in_repository = folder.parent.name == "drives" and folder.parent.parent.name == "raw"
    if in_repository:
        # raw/drives/<id> of a repository: its own vehicles, calibrations and params
        paths = Paths.at(folder.parents[2])
        drive_id = folder.name
    else:
        root = Path(args.root).resolve()
        drive_id = _drive_id(folder)
        paths = _FolderPaths(root, drive_id=drive_id, folder=folder)
    # the repository's settings (the defaults when it has no params.yaml)
    if paths.params.is_file():
        config = load_config(paths.params)
    else:
        config = config_from({"drives": [drive_id]}, "defaults")
    result = ingest_drive(paths, drive_id, config.ingest, plan=speed_plan(config))
    read_vehicle(paths, result.meta.vehicle_id)
    for wheel, gauge in result.meta.strain.gauges.items():
        _check_gauge(paths, result.meta, wheel, gauge, config.calibration)
    flagged = result.quality[result.quality["action"].isin(["flagged", "dropped"])]
    summary = {
        "drive_id": drive_id,
        "folder": str(folder),
        "in_raw_drives": in_repository,
        "strain_samples": len(result.signals),
        "profile_points": len(result.profile),
        "flags": [
            {"check": r.check, "column": r.column, "action": r.action, "count": int(r.n_affected)}
            for r in flagged.itertuples(index=False)
        ],
    }
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
        return 0
    state = f"{len(summary['flags'])} warnings" if summary["flags"] else "clean"
    print(
        f"{drive_id}: {summary['strain_samples']} strain samples, "
        f"{summary['profile_points']} profile points; {state}"
    )
    for flag in summary["flags"]:
        print(
            f"warning: {drive_id}: {flag['check']} ({flag['column']}): "
            f"{flag['count']} samples {flag['action']}"
        )
    if not in_repository:
        print(
            f"to analyse it: copy the folder to {paths.raw_drives / drive_id} "
            "and add the id to the drives of params.yaml"
        )
    return 0
