"""``validate DRIVE_DIR``: run every input check of a raw drive without processing it.

The folder may be anywhere: in ``raw/drives`` of a repository (whose vehicles and calibrations
are then used), or outside, e.g. fresh from the car, checked against the vehicles and
calibrations of the repository at ``--root`` before it is copied into ``raw/drives``. Nothing
is written, anywhere.

Besides ingest's checks, the static wheel-load check of stage ``loads`` runs (the four gauges'
sum at the first standstill against the vehicle's weight plus ``payload_kg``, within
``ingest.max_static_load_error``): each gauge's session valid on the drive date is fitted in
memory with the ``calibration`` settings, as stage ``calibrate`` fits it.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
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


def _check_gauge(paths: Paths, meta, wheel: str, gauge: str, settings) -> Path:
    """The gauge has a session on or before the drive date that ``calibrate`` can fit with
    ``settings`` (CalibrationSettings); its recorded fits are readable.

    Returns the session file valid on the drive date.
    """
    from pipeline.io.calibration import read_gauge_fits, session_date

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
    _fit_in_memory(usable[-1], gauge, settings)  # refuses a session calibrate cannot fit
    fits = paths.calibration_json(gauge)
    if fits.is_file():
        read_gauge_fits(fits)
    return usable[-1]


@functools.lru_cache(maxsize=64)
def _fit_cached(session: str, digest: str, gauge: str, settings):
    from pipeline.calibration.fit import fit_session
    from pipeline.io.calibration import SESSION_ROW_OFFSET, read_session, session_date

    del digest  # part of the cache key only: the session file's content
    return fit_session(
        read_session(session),
        source=session,
        settings=settings,
        gauge_id=gauge,
        session_date=session_date(session),
        row_offset=SESSION_ROW_OFFSET,
    )


def _fit_in_memory(session: Path, gauge: str, settings):
    """The calibration fit of one session file, as stage ``calibrate`` makes it (not written;
    kept for the process, keyed by the file's content, for repeated validations)."""
    digest = hashlib.sha256(session.read_bytes()).hexdigest()
    return _fit_cached(str(session), digest, gauge, settings)


def _check_static_load(paths: Paths, config, drive_id: str, result, sessions) -> None:
    """Stage ``loads``' static wheel-load check on the ingest result, writing nothing."""
    from pipeline.stages.loads import drive_loads

    fits = {
        gauge: [_fit_in_memory(session, gauge, config.calibration)]
        for gauge, session in sessions.items()
    }
    drive_loads(
        paths,
        drive_id,
        config.ingest.standstill_speed_mps,
        max_static_load_error=config.ingest.max_static_load_error,
        meta=result.meta,
        signals=result.signals,
        fits=fits,
    )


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


def _config(paths: Paths, drive_id: str):
    """The config of ``params.yaml``, or the defaults of every section without one."""
    from pipeline.config import build_section, config_from, load_config, section_class

    if paths.params.is_file():
        config = load_config(paths.params)
    else:
        config = config_from({"drives": [drive_id]}, "defaults")
    if config.calibration is None:
        calibration = build_section(section_class("calibration"), {}, "defaults", "calibration")
        config = dataclasses.replace(config, calibration=calibration)
    return config


def run(args: argparse.Namespace) -> int:
    from pipeline.ingestion.drive import ingest_drive
    from pipeline.io.vehicle import read_vehicle
    from pipeline.stages.ingest import speed_plan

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
    config = _config(paths, drive_id)
    result = ingest_drive(paths, drive_id, config.ingest, plan=speed_plan(config))
    read_vehicle(paths, result.meta.vehicle_id)
    sessions = {
        gauge: _check_gauge(paths, result.meta, wheel, gauge, config.calibration)
        for wheel, gauge in result.meta.strain.gauges.items()
    }
    _check_static_load(paths, config, drive_id, result, sessions)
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
