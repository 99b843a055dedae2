"""Stage ``smooth``: read the loads and the speed, smooth every wheel, write table and quality.

The compute and its policy (noise, model choice, spikes, never worse) live in
:mod:`pipeline.smoothing.drive` and :mod:`pipeline.smoothing.channel`.
"""

from __future__ import annotations

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.io.parquet import read_table, write_table
from pipeline.paths import Paths
from pipeline.quality import quality_frame
from pipeline.smoothing.drive import STAGE, smooth_loads

__all__ = ["STAGE", "run_drive"]


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``smooth`` for one drive."""
    loads = read_table(paths.table("loads", drive_id))
    speed = read_table(paths.table("signals", drive_id), [schema.SPEED])[schema.SPEED]
    smoothed, rows, _ = smooth_loads(loads, speed.to_numpy(), config.smoothing)
    write_table(paths.table("smoothed", drive_id), smoothed)
    write_table(paths.quality(STAGE, drive_id), quality_frame(rows))
