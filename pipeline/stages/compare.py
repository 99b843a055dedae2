"""Stage ``compare``: measured vs simulated statistics -> ``processed/comparison``, metrics.

Every simulated car (``vehicle``: nominal, identified) gets its rows; the DLC over the vehicle
file's static wheel load (``*_dlc_vehicle_static``) uses the file's loads for both cars, the
simulated DLC (``simulated_dlc``) each car's own static load.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.analysis.compare import (
    DurabilitySettings,
    chosen_vehicle,
    comparison_table,
    drive_metrics,
    measured_static_loads,
)
from pipeline.analysis.statistics import regression_metrics
from pipeline.config import ComparisonSettings, PipelineConfig
from pipeline.errors import InputError
from pipeline.io.atomic import write_json
from pipeline.io.drive import NOT_SIMULATED, read_drive_meta
from pipeline.io.parquet import read_table, table_metadata, write_table
from pipeline.io.simulated import CombinationRows
from pipeline.io.vehicle import read_vehicle, read_vehicle_file
from pipeline.paths import Paths
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.segmentation.sections import road_coverage, section_inclusion


def durability_settings(settings: ComparisonSettings, source: str) -> DurabilitySettings:
    """The S-N curve of ``params.yaml`` ``comparison``; non-positive values are user errors."""
    for key in ("sn_slope", "sn_reference_range_N", "sn_reference_cycles"):
        value = getattr(settings, key)
        if not value > 0:
            raise InputError(source, f"key comparison.{key}", "a positive number", repr(value))
    return DurabilitySettings(
        settings.sn_slope, settings.sn_reference_range_N, settings.sn_reference_cycles
    )


SMOOTHED_COLUMNS = [schema.TIME] + [schema.load(w) for w in schema.WHEELS]
SIMULATED_COLUMNS = [schema.load(w) for w in schema.WHEELS] + [
    f"{w}_airborne" for w in schema.WHEELS
]


def simulated_vehicle_labels(path: Path) -> list[str]:
    """The cars of ``simulated`` (``nominal`` first; a table without the column: nominal)."""
    rows = CombinationRows(path)
    if not rows.has_vehicle:
        return [schema.NOMINAL_VEHICLE]
    return sorted(rows.vehicles(), key=lambda v: (v != schema.NOMINAL_VEHICLE, v))


def simulated_combinations(
    path: Path, vehicle: str | None = None, rows: CombinationRows | None = None
) -> Iterator[tuple[tuple[str, str], pd.DataFrame]]:
    """Each (model, tyre model) of ``simulated`` (of one car, ``vehicle``) in sorted order
    with its loads and airborne flags, read one at a time (a one-hour drive's eight
    combinations do not fit at once); ``rows``: the table's :class:`CombinationRows`."""
    rows = CombinationRows(path) if rows is None else rows
    for model, tyre_model in rows.combinations(vehicle):
        frame = rows.read(SIMULATED_COLUMNS, model, tyre_model, vehicle)
        if len(frame):
            yield (model, tyre_model), frame


def identified_static_loads(paths: Paths, drive_id: str) -> dict[str, float]:
    """Static wheel loads of the identified car (N), from its vehicle file."""
    car = read_vehicle_file(paths.identification_yaml(drive_id))
    return dict(zip(schema.WHEELS, car.static_wheel_load_N, strict=True))


def inclusion_of(config: PipelineConfig, paths: Paths, drive_id: str, sections: pd.DataFrame):
    """:func:`section_inclusion` of the drive's sections, the road coverage measured on the
    profile's own axis (section limits moved there through the alignment), and the drive's GPS
    gaps beyond the limit (signals metadata)."""
    profile_x = read_table(paths.table("profile", drive_id), columns=[schema.DISTANCE])[
        schema.DISTANCE
    ].to_numpy(dtype=float)
    distance_map = DistanceMap.from_table(read_table(paths.table("alignment", drive_id)))
    coverage = road_coverage(
        distance_map.profile_distance(sections["start_m"].to_numpy(dtype=float)),
        distance_map.profile_distance(sections["end_m"].to_numpy(dtype=float)),
        float(np.nanmin(profile_x)) if profile_x.size else np.nan,
        float(np.nanmax(profile_x)) if profile_x.size else np.nan,
    )
    signals_meta = table_metadata(paths.table("signals", drive_id))
    gps_gaps = schema.decode_ranges_m(signals_meta.get(schema.GPS_GAPS_KEY, ""))
    return section_inclusion(sections, coverage, config.report.min_road_coverage, gps_gaps)


# --- a drive without road input (issue 21) ---------------------------------------------------
def skip_drive(paths: Paths, drive_id: str) -> None:
    """A drive without road input: a comparison table without rows and metrics that say why
    (nothing was simulated, :data:`pipeline.io.drive.NOT_SIMULATED`)."""
    write_table(
        paths.table("comparison", drive_id),
        pd.DataFrame({"section_id": pd.Series([], dtype="int64")}),
    )
    write_json(paths.metrics(drive_id), {"drive_id": drive_id, "skipped": NOT_SIMULATED})


# ----------------------------------------------------------------------------------------------
def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``compare`` for one drive: the rows of every simulated car (``vehicle``),
    the metrics of the drive's answer (the identified car where simulated) with the nominal
    car's beside them (``nominal``)."""
    settings = config.comparison
    durability = durability_settings(settings, str(paths.params))
    meta = read_drive_meta(paths, drive_id)
    if meta.road is None:
        skip_drive(paths, drive_id)
        return
    vehicle = read_vehicle(paths, meta.vehicle_id)
    quality_path = paths.quality("loads", drive_id)
    measured_static = (
        measured_static_loads(read_table(quality_path)) if quality_path.is_file() else {}
    )
    sections = read_table(paths.table("sections", drive_id))
    smoothed = read_table(paths.table("smoothed", drive_id), columns=SMOOTHED_COLUMNS)
    roughness = read_table(paths.table("roughness", drive_id))
    inclusion = inclusion_of(config, paths, drive_id, sections)
    simulated_path = paths.table("simulated", drive_id)
    file_static = dict(zip(schema.WHEELS, vehicle.static_wheel_load_N, strict=True))
    tables = []
    shared: dict = {}  # the measured statistics and spectra, the same for every car
    rows = CombinationRows(simulated_path)
    for label in simulated_vehicle_labels(simulated_path):
        static = (
            file_static
            if label == schema.NOMINAL_VEHICLE
            else identified_static_loads(paths, drive_id)
        )
        tables.append(
            comparison_table(
                smoothed,
                simulated_combinations(simulated_path, label if rows.has_vehicle else None, rows),
                sections,
                roughness,
                measured_static_N=measured_static,
                simulated_static_N=static,
                durability=durability,
                inclusion=inclusion,
                vehicle=label,
                reference_static_N=file_static,
                measured_cache=shared,
            )
        )
    table = pd.concat(tables, ignore_index=True) if len(tables) > 1 else tables[0]
    write_table(paths.table("comparison", drive_id), table)
    model, tyre_model = settings.reference_model, settings.reference_tyre_model
    headline = chosen_vehicle(table)
    metrics = {"drive_id": drive_id} | drive_metrics(table, model, tyre_model, headline)
    metrics["statistics"] = regression_metrics(table, model, tyre_model, headline)
    if headline != schema.NOMINAL_VEHICLE:
        metrics["nominal"] = drive_metrics(table, model, tyre_model, schema.NOMINAL_VEHICLE)
    write_json(paths.metrics(drive_id), metrics)
