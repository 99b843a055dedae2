"""Stage ``identify``: the car identified from its own drive -> ``processed/identification``.

Reads the smoothed loads, the speed, the sections, the alignment and the profile (the car
placed on the aligned profile by the distance map, as in the simulate stage) and the drive's
vehicle file; writes ``<drive>.json`` (parameters with uncertainty, correlation, validation)
and ``<drive>.yaml`` (the identified car in the format of ``raw/vehicles``).
"""

from __future__ import annotations

import yaml

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.identification.core import DriveData, Identification, identify
from pipeline.identification.output import to_json, to_vehicle_mapping
from pipeline.identification.settings import IdentificationSettings
from pipeline.io.atomic import write_json, write_text
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import read_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.segmentation.distance_map import DistanceMap


def drive_data(paths: Paths, drive_id: str, loads: str = "smoothed") -> DriveData:
    """The inputs of identification for one drive, from ``processed/``."""
    signals = read_table(
        paths.table("signals", drive_id), columns=[schema.TIME, schema.SPEED, schema.DISTANCE]
    )
    smoothed = read_table(paths.table(loads, drive_id))
    distance_map = DistanceMap.from_table(read_table(paths.table("alignment", drive_id)))
    profile = distance_map.aligned_profile(
        read_table(paths.table("profile", drive_id)), schema.DISTANCE
    )
    sections = read_table(paths.table("sections", drive_id))
    distance = signals[schema.DISTANCE].to_numpy()
    sd_columns = [schema.load_sd(w) for w in schema.WHEELS]
    return DriveData(
        time_s=signals[schema.TIME].to_numpy(),
        speed_mps=signals[schema.SPEED].to_numpy(),
        road_distance_m=distance_map.aligned_distance(distance),
        load_N=smoothed[[schema.load(w) for w in schema.WHEELS]].to_numpy(),
        load_sd_N=(
            smoothed[sd_columns].to_numpy()
            if all(c in smoothed.columns for c in sd_columns)
            else None
        ),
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
