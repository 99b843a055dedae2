"""Stage ``segment``: speed sections and the profile's distance map -> ``processed/sections``,
``processed/alignment`` and the segment quality table. A drive without road input gets its
sections from its distance and speed alone and an alignment table that says why there is none."""

from __future__ import annotations

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.io.drive import NO_ROAD, read_drive_meta
from pipeline.io.parquet import read_table, write_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.quality import quality_frame
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.segmentation.drive_alignment import STAGE, align_profile, alignment_quality
from pipeline.segmentation.sections import split_sections


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``segment`` for one drive."""
    meta = read_drive_meta(paths, drive_id)
    signals = read_table(
        paths.table("signals", drive_id), [schema.TIME, schema.DISTANCE, schema.SPEED]
    )
    sections = split_sections(
        signals[schema.TIME].to_numpy(),
        signals[schema.DISTANCE].to_numpy(),
        signals[schema.SPEED].to_numpy(),
        config.segmentation,
    )
    if meta.road is None:
        # sections from the drive's distance and speed alone; nothing to align
        found = DistanceMap.none(NO_ROAD)
    elif meta.road.axis_is_time:
        found = DistanceMap.none("on-car heights: already in drive coordinates")
    elif not config.alignment.enabled:
        found = DistanceMap.none("alignment disabled in params")
    else:
        found = align_profile(
            read_vehicle(paths, meta.vehicle_id),
            signals,
            read_table(paths.table("smoothed", drive_id), [schema.load("FL")]),
            read_table(paths.table("profile", drive_id)),
            config.alignment,
        )
    write_table(paths.table("sections", drive_id), sections)
    write_table(paths.table("alignment", drive_id), found.to_table())
    write_table(paths.quality(STAGE, drive_id), quality_frame(alignment_quality(found)))
