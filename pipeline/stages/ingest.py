"""Stage ``ingest``: raw drive files -> ``processed/signals``, ``processed/profile``, quality.

The reading, conversion and plausibility checks are :func:`pipeline.ingestion.drive.ingest_drive`.
"""

from __future__ import annotations

from pipeline.config import PipelineConfig
from pipeline.ingestion.drive import ingest_drive, speed_plan
from pipeline.io.parquet import write_table
from pipeline.paths import Paths

__all__ = ["ingest_drive", "run_drive", "speed_plan"]


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``ingest`` for one drive."""
    result = ingest_drive(paths, drive_id, config.ingest, plan=speed_plan(config))
    meta = {
        "drive_id": drive_id,
        "vehicle": result.meta.vehicle_id,
        "date": result.meta.date.isoformat(),
    }
    write_table(paths.table("signals", drive_id), result.signals, meta)
    survey = result.survey_range_m
    profile_meta = dict(meta)
    if survey is not None:
        profile_meta["survey_covers_from_m"] = f"{survey[0]:.6g}"
        profile_meta["survey_covers_to_m"] = f"{survey[1]:.6g}"
    write_table(paths.table("profile", drive_id), result.profile, profile_meta)
    write_table(paths.quality("ingest", drive_id), result.quality, meta)
