"""Every path the pipeline reads or writes, in one place.

Nothing else builds a path string. The stage folders come from :mod:`pipeline.registry`, which
also generates ``dvc.yaml``. Drive and gauge ids are checked so that no path escapes the repository.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from pipeline import registry
from pipeline.errors import InputError

#: Folder of the manifests inside a stage's first output folder.
MANIFEST_FOLDER = ".manifest"

_ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")

#: Stage output folders under ``processed/`` (one file per drive in each) and the stages that
#: write a quality table (``processed/quality/<stage>/<drive>.parquet``): from the registry.
PER_DRIVE_TABLES: tuple[str, ...] = registry.PER_DRIVE_TABLES
QUALITY_STAGES: tuple[str, ...] = registry.QUALITY_STAGES


def check_id(value: str, what: str, where: str = "") -> str:
    """Return ``value`` if it is a safe identifier for a file name, else raise InputError.

    Safe ids are 1-128 characters of letters, digits, ``_``, ``.`` and ``-``, not starting with
    a dot, so they cannot contain path separators or ``..``. ``what`` names the source in the
    error (a file, an argument) and ``where`` the place in it (a key).
    """
    if not isinstance(value, str) or not _ID_PATTERN.match(value) or ".." in value:
        raise InputError(
            what,
            where,
            "an id of letters, digits, '_', '.', '-' (no path separators or '..')",
            repr(value),
        )
    return value


def _ids(folder: Path, keep) -> list[str]:
    """Sorted names of the entries of ``folder`` that ``keep`` accepts (none without it)."""
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if keep(p))


@dataclass(frozen=True)
class Paths:
    """Locations of all inputs and outputs below one repository root."""

    root: Path

    @classmethod
    def at(cls, root: str | Path) -> Paths:
        return cls(Path(root).resolve())

    # raw inputs -------------------------------------------------------------------------
    @property
    def params(self) -> Path:
        return self.root / "params.yaml"

    @property
    def raw(self) -> Path:
        return self.root / "raw"

    @property
    def raw_drives(self) -> Path:
        return self.raw / "drives"

    def drive_dir(self, drive_id: str) -> Path:
        return self.raw_drives / check_id(drive_id, "drive id")

    def drive_yaml(self, drive_id: str) -> Path:
        return self.drive_dir(drive_id) / "drive.yaml"

    def drive_file(self, drive_id: str, name: str, key: str = "") -> Path:
        """A raw file named in a drive.yaml (at ``key``), confined to the drive's folder."""
        base = self.drive_dir(drive_id)
        path = (base / name).resolve()
        if base.resolve() not in path.parents:
            raise InputError(
                str(self.drive_yaml(drive_id)),
                f"key {key}" if key else "file name",
                "a file inside the drive folder",
                repr(name),
            )
        return path

    def drive_ids(self) -> list[str]:
        """The drive folders of ``raw/drives`` that hold a drive.yaml (for did-you-mean hints)."""
        return _ids(self.raw_drives, lambda p: p.is_dir() and (p / "drive.yaml").is_file())

    @property
    def raw_vehicles(self) -> Path:
        return self.raw / "vehicles"

    def vehicle_yaml(self, vehicle_id: str) -> Path:
        return self.raw_vehicles / f"{check_id(vehicle_id, 'vehicle id')}.yaml"

    def vehicle_ids(self) -> list[str]:
        """The vehicle ids of ``raw/vehicles/<id>.yaml``."""
        return [p[: -len(".yaml")] for p in _ids(self.raw_vehicles, lambda p: p.suffix == ".yaml")]

    @property
    def raw_calibration(self) -> Path:
        return self.raw / "calibration"

    def gauge_dir(self, gauge_id: str) -> Path:
        return self.raw_calibration / check_id(gauge_id, "gauge id")

    def gauge_ids(self) -> list[str]:
        """The gauge folders of ``raw/calibration``."""
        return _ids(self.raw_calibration, Path.is_dir)

    def calibration_session(self, gauge_id: str, date_iso: str) -> Path:
        return self.gauge_dir(gauge_id) / f"{check_id(date_iso, 'calibration date')}.csv"

    # processed outputs ------------------------------------------------------------------
    @property
    def processed(self) -> Path:
        return self.root / "processed"

    def stage_dir(self, table: str) -> Path:
        if table not in PER_DRIVE_TABLES:
            raise KeyError(table)
        return self.processed / table

    def table(self, table: str, drive_id: str) -> Path:
        """``processed/<table>/<drive>.parquet``."""
        return self.stage_dir(table) / f"{check_id(drive_id, 'drive id')}.parquet"

    def quality_dir(self, stage: str) -> Path:
        if stage not in QUALITY_STAGES:
            raise KeyError(stage)
        return self.processed / "quality" / stage

    def quality(self, stage: str, drive_id: str) -> Path:
        """``processed/quality/<stage>/<drive>.parquet``: that stage's data-quality rows."""
        return self.quality_dir(stage) / f"{check_id(drive_id, 'drive id')}.parquet"

    @property
    def calibration_dir(self) -> Path:
        return self.processed / "calibration"

    def calibration_json(self, gauge_id: str) -> Path:
        return self.calibration_dir / f"{check_id(gauge_id, 'gauge id')}.json"

    @property
    def calibration_fits(self) -> Path:
        return self.calibration_dir / "fits.parquet"

    def identified_vehicle(self, drive_id: str) -> Path:
        """``processed/identification/<drive>.yaml``: the vehicle identified from the drive."""
        return self.processed / "identification" / f"{check_id(drive_id, 'drive id')}.yaml"

    @property
    def identification_dir(self) -> Path:
        return self.processed / "identification"

    def identification_json(self, drive_id: str) -> Path:
        """``processed/identification/<drive>.json``: the identified parameters."""
        return self.identification_dir / f"{check_id(drive_id, 'drive id')}.json"

    def identification_yaml(self, drive_id: str) -> Path:
        """``processed/identification/<drive>.yaml``: the identified car as a vehicle file."""
        return self.identification_dir / f"{check_id(drive_id, 'drive id')}.yaml"

    @property
    def metrics_dir(self) -> Path:
        return self.processed / "metrics"

    def metrics(self, drive_id: str) -> Path:
        return self.metrics_dir / f"{check_id(drive_id, 'drive id')}.json"

    # reports ----------------------------------------------------------------------------
    @property
    def reports(self) -> Path:
        return self.root / "reports"

    @property
    def drive_reports(self) -> Path:
        return self.reports / "drives"

    def drive_report_dir(self, drive_id: str) -> Path:
        return self.drive_reports / check_id(drive_id, "drive id")

    def manifest(self, stage: str, drive_id: str) -> Path:
        """``<first output folder of stage>/.manifest/<drive>.json``: the stage's record of the
        hashes of a drive's inputs, code, params and outputs (:mod:`pipeline.fleet.incremental`)."""
        folder = self.root / registry.stage(stage).outs[0].path
        return folder / MANIFEST_FOLDER / f"{check_id(drive_id, 'drive id')}.json"

    @property
    def calibration_report_dir(self) -> Path:
        return self.reports / "calibration"

    @property
    def fleet_report_dir(self) -> Path:
        return self.reports / "fleet"

    @property
    def bench_json(self) -> Path:
        return self.reports / "bench.json"
