"""Stage ``smooth``: read the loads and the speed, smooth every wheel, write table and quality.

The compute and its policy (noise, model choice, spikes, never worse) live in
:mod:`pipeline.smoothing.drive` and :mod:`pipeline.smoothing.channel`. The loads are read one
column at a time and the smoothed table is written a row group at a time, so that a long
drive's table is held once (the smoothed columns), not three times (the loads, a frame, its
Arrow copy).
"""

from __future__ import annotations

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.io.parquet import TableWriter, field_units, read_table, write_table
from pipeline.paths import Paths
from pipeline.quality import quality_frame
from pipeline.smoothing.drive import STAGE, smooth_columns

__all__ = ["STAGE", "run_drive"]


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``smooth`` for one drive."""
    source = paths.table("loads", drive_id)
    columns = list(field_units(source))
    speed = read_table(paths.table("signals", drive_id), [schema.SPEED])[schema.SPEED]
    smoothed, rows, _ = smooth_columns(
        lambda name: read_table(source, [name])[name].to_numpy(),
        columns,
        speed.to_numpy(),
        config.smoothing,
    )
    del speed
    # the bytes write_table writes for the whole frame (TableWriter), a row group at a time
    # from the arrays themselves
    with TableWriter(paths.table("smoothed", drive_id)) as writer:
        writer.write_arrays({c: smoothed[c] for c in columns})
    write_table(paths.quality(STAGE, drive_id), quality_frame(rows))
