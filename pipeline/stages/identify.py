"""Stage ``identify``: the car identified from its own drive -> ``processed/identification``.

Reads the smoothed loads, the speed, the sections, the alignment and the profile (the car
placed on the aligned profile by the distance map, as in the simulate stage) and the drive's
vehicle file; writes ``<drive>.json`` (parameters with uncertainty, correlation, validation)
and ``<drive>.yaml`` (the identified car in the format of ``raw/vehicles``).
"""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import yaml

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.identification.core import DriveData, Identification, identify
from pipeline.identification.output import to_json, to_vehicle_mapping
from pipeline.identification.settings import IdentificationSettings
from pipeline.io.atomic import write_json, write_text
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import read_column, read_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.segmentation.distance_map import DistanceMap


def _columns(path, names: list[str]) -> np.ndarray:
    """Columns ``names`` of a Parquet table as one float array (n, len(names)), read a column
    at a time (the read's peak: the array and one column, not a DataFrame beside it)."""
    out = None
    for k, name in enumerate(names):
        column = read_column(path, name, dtype=float)
        if out is None:
            out = np.empty((column.size, len(names)))
        out[:, k] = column
        del column
    return out


def drive_data(paths: Paths, drive_id: str, loads: str = "smoothed") -> DriveData:
    """The inputs of identification for one drive, from ``processed/``."""
    signals = _columns(
        paths.table("signals", drive_id), [schema.TIME, schema.SPEED, schema.DISTANCE]
    )
    table = paths.table(loads, drive_id)
    present = set(pq.read_schema(table).names)
    distance_map = DistanceMap.from_table(read_table(paths.table("alignment", drive_id)))
    profile = distance_map.aligned_profile(
        read_table(paths.table("profile", drive_id)), schema.DISTANCE
    )
    sections = read_table(paths.table("sections", drive_id))
    sd_columns = [schema.load_sd(w) for w in schema.WHEELS]
    return DriveData(
        time_s=np.ascontiguousarray(signals[:, 0]),
        speed_mps=np.ascontiguousarray(signals[:, 1]),
        road_distance_m=distance_map.aligned_distance(signals[:, 2]),
        load_N=_columns(table, [schema.load(w) for w in schema.WHEELS]),
        load_sd_N=(_columns(table, sd_columns) if present.issuperset(sd_columns) else None),
        profile_distance_m=profile[schema.DISTANCE].to_numpy(),
        left_height_m=profile[schema.height("left")].to_numpy(),
        right_height_m=profile[schema.height("right")].to_numpy(),
        sections=sections,
    )


#: Why a drive without road input is not identified.
NOT_IDENTIFIED = (
    "not identified: the drive has no road input, and the car's response is identified from "
    "the road it drove; the road_estimate stage uses the nominal vehicle file"
)


def not_identified(drive_id: str) -> dict:
    """The identification record of a drive without road input (no vehicle YAML beside it)."""
    return {"drive_id": drive_id, "identified": False, "reason": NOT_IDENTIFIED}


def identify_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> Identification:
    """Identify one drive's car (reads, computes, writes nothing)."""
    meta = read_drive_meta(paths, drive_id)
    vehicle = read_vehicle(paths, meta.vehicle_id)
    settings = config.identification or IdentificationSettings()
    return identify(drive_data(paths, drive_id), vehicle, settings, str(paths.params))


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``identify`` for one drive."""
    # --- a drive without road input (issue 21): nothing to identify the dynamics against
    if read_drive_meta(paths, drive_id).road is None:
        write_json(paths.identification_json(drive_id), not_identified(drive_id))
        paths.identification_yaml(drive_id).unlink(missing_ok=True)
        return
    # ---
    result = identify_drive(config, paths, drive_id)
    write_json(paths.identification_json(drive_id), to_json(result, drive_id))
    write_text(
        paths.identification_yaml(drive_id),
        "# Identified from drive "
        + drive_id
        + " by `python -m pipeline identify`\n"
        + yaml.safe_dump(to_vehicle_mapping(result, drive_id), sort_keys=False),
    )
