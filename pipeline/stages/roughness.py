"""Stage ``roughness``: IRI, PSD and ISO 8608 class per section and track, and IRI per interval."""

from __future__ import annotations

from pipeline.config import PipelineConfig
from pipeline.io.parquet import read_table, write_table
from pipeline.paths import Paths
from pipeline.road.roughness import roughness_on_profile_axis
from pipeline.segmentation.distance_map import DistanceMap


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``roughness`` for one drive (on the profile's own distance axis, see
    :func:`pipeline.road.roughness.roughness_on_profile_axis`)."""
    by_section, intervals = roughness_on_profile_axis(
        read_table(paths.table("profile", drive_id)),
        read_table(paths.table("sections", drive_id)),
        DistanceMap.from_table(read_table(paths.table("alignment", drive_id))),
        config.roughness.interval_m,
    )
    write_table(paths.table("roughness", drive_id), by_section)
    write_table(paths.table("roughness_intervals", drive_id), intervals)
