"""Stage ``ingest``: raw drive files -> ``processed/signals``, ``processed/profile``, quality.

The reading, conversion and plausibility checks are :func:`pipeline.ingestion.drive.ingest_drive`.
"""

from __future__ import annotations

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.ingestion import preprocess
from pipeline.ingestion.drive import ingest_drive
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import write_table
from pipeline.paths import Paths

__all__ = ["run_drive", "speed_plan"]


def speed_plan(config: PipelineConfig) -> preprocess.SpeedPlan:
    """The speed plan of ``config`` (its segmentation's classes and class tolerance)."""
    return preprocess.SpeedPlan(
        tuple(config.segmentation.speed_classes_kmh),
        float(config.segmentation.class_tolerance_kmh),
    )


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``ingest`` for one drive."""
    meta = read_drive_meta(paths, drive_id)
    result = ingest_drive(paths, drive_id, config.ingest, plan=speed_plan(config), meta=meta)
    table_meta = {
        "drive_id": drive_id,
        "vehicle": meta.vehicle_id,
        "date": meta.date.isoformat(),
    }
    signals_meta = dict(table_meta)
    if result.gps_gaps_left_out_m:
        signals_meta[schema.GPS_GAPS_KEY] = schema.encode_ranges_m(result.gps_gaps_left_out_m)
    write_table(paths.table("signals", drive_id), result.signals, signals_meta)
    survey = result.survey_range_m
    profile_meta = dict(table_meta)
    if survey is not None:
        profile_meta["survey_covers_from_m"] = f"{survey[0]:.6g}"
        profile_meta["survey_covers_to_m"] = f"{survey[1]:.6g}"
    write_table(paths.table("profile", drive_id), result.profile, profile_meta)
    write_table(paths.quality("ingest", drive_id), result.quality, table_meta)
