"""Stage ``roughness``: IRI, PSD and ISO 8608 class per section and track, and IRI per interval.

One table per drive holds every roughness the drive has, its ``source`` on each row
(:data:`pipeline.road.roughness.SOURCES`): ``survey`` (a profiler's survey) or ``onboard``
(on-car height sensors), computed here from the drive's profile on its own distance axis
(:func:`pipeline.road.roughness.roughness_on_profile_axis`), and ``estimated``, the rows of
the ``road_estimate`` stage (the road from the wheel loads) with their intervals and band,
beside them. A drive without road input has the estimated rows only. Readers choose rows by
source (:func:`pipeline.road.roughness.measured_rows`, :func:`pipeline.road.roughness.
preferred_rows`): an estimate never enters a survey statistic by accident.
"""

from __future__ import annotations

import pandas as pd

from pipeline.config import PipelineConfig
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import read_table, write_table
from pipeline.paths import Paths
from pipeline.road.roughness import (
    ESTIMATED,
    INTERVAL_COLUMNS,
    ROUGHNESS_COLUMNS,
    SOURCE,
    road_source,
    roughness_on_profile_axis,
)
from pipeline.segmentation.distance_map import DistanceMap


def combined(measured: pd.DataFrame | None, estimated: pd.DataFrame, first: tuple) -> pd.DataFrame:
    """The measured rows (``first`` columns and ``source``), then the estimated rows with all
    their columns; a column one side lacks is empty (NaN) on its rows."""
    estimated = estimated.assign(**{SOURCE: ESTIMATED})
    if measured is None:
        frames = [estimated]
    else:
        frames = [measured, estimated] if len(estimated) else [measured]
    out = pd.concat(frames, ignore_index=True, sort=False) if len(frames) > 1 else frames[0]
    order = list(dict.fromkeys([*first, SOURCE]))
    return out[[c for c in order if c in out] + [c for c in out if c not in order]]


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``roughness`` for one drive."""
    meta = read_drive_meta(paths, drive_id)
    by_section = intervals = None
    if meta.road is not None:
        by_section, intervals = roughness_on_profile_axis(
            read_table(paths.table("profile", drive_id)),
            read_table(paths.table("sections", drive_id)),
            DistanceMap.from_table(read_table(paths.table("alignment", drive_id))),
            config.roughness.interval_m,
        )
        source = road_source(meta.road.axis_is_time)
        by_section = by_section.assign(**{SOURCE: source})
        intervals = intervals.assign(**{SOURCE: source})
    estimated = read_table(paths.table("road_estimate_roughness", drive_id))
    estimated_intervals = read_table(paths.table("road_estimate_intervals", drive_id))
    write_table(
        paths.table("roughness", drive_id), combined(by_section, estimated, ROUGHNESS_COLUMNS)
    )
    write_table(
        paths.table("roughness_intervals", drive_id),
        combined(intervals, estimated_intervals, INTERVAL_COLUMNS),
    )
