"""Stage ``loads``: gauge voltages -> wheel loads in N with standard uncertainty.

Reads the signals, the drive's vehicle and the calibration of each gauge valid on the drive
date; the compute (inversion, drift removal, the static check) is
:func:`pipeline.calibration.drive_loads.calibrated_loads`.
"""

from __future__ import annotations

import pandas as pd

from pipeline import schema
from pipeline.calibration.drive_loads import STAGE, calibrated_loads
from pipeline.calibration.select import select_fit
from pipeline.calibration.settings import LoadsSettings
from pipeline.calibration.wheel_loads import warp_pattern
from pipeline.config import PipelineConfig
from pipeline.errors import InputError
from pipeline.io.calibration import read_gauge_fits
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import ROW_GROUP_ROWS, TableWriter, read_column, write_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.quality import QualityRow, quality_frame

__all__ = ["STAGE", "drive_loads", "run_drive"]


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``loads`` for one drive."""
    loads, quality = drive_loads(
        paths,
        drive_id,
        config.ingest.standstill_speed_mps,
        max_static_load_error=config.ingest.max_static_load_error,
        settings=config.loads,
    )
    # the bytes write_table writes for the whole frame (TableWriter), a row group at a time
    with TableWriter(paths.table("loads", drive_id)) as writer:
        for start in range(0, max(len(loads), 1), ROW_GROUP_ROWS):
            writer.write(loads.iloc[start : start + ROW_GROUP_ROWS])
    del loads
    write_table(paths.quality(STAGE, drive_id), quality_frame(quality))


def drive_loads(
    paths: Paths,
    drive_id: str,
    standstill_speed_mps: float,
    *,
    max_static_load_error: float | None = None,
    meta=None,
    signals: pd.DataFrame | None = None,
    fits: dict | None = None,
    settings: LoadsSettings | None = None,
) -> tuple[pd.DataFrame, list[QualityRow]]:
    """Loads and quality rows of one drive (reads inputs, writes nothing).

    With ``max_static_load_error`` (a fraction) a static wheel-load sum further from the
    vehicle's weight plus ``payload_kg`` is refused. ``meta`` and
    ``signals`` (an ingest result's, e.g. in ``validate``) replace reading them from disk (read
    a column at a time otherwise), and
    ``fits`` (gauge id -> its fitted sessions, e.g. fitted in memory) the recorded
    calibrations. ``settings``: params.yaml's ``loads`` (default: its defaults).
    """
    meta = meta or read_drive_meta(paths, drive_id)
    vehicle = read_vehicle(paths, meta.vehicle_id)
    if signals is None:
        source = paths.table("signals", drive_id)

        def signals(name: str):  # one column at a time: a long drive's voltages are large
            return read_column(source, name)

    wheel_fits = {}
    for wheel in schema.WHEELS:
        gauge_id = meta.strain.gauges[wheel]
        json_path = paths.calibration_json(gauge_id)
        if fits is None and not json_path.is_file():
            raise InputError(
                str(meta.source),
                f"key strain.gauges.{wheel}",
                f"a calibration of gauge {gauge_id} in raw/calibration",
                f"none for drive {drive_id}",
            )
        gauge_fits = fits[gauge_id] if fits is not None else read_gauge_fits(json_path)
        wheel_fits[wheel] = select_fit(gauge_fits, meta.date, gauge_id=gauge_id, drive_id=drive_id)
    return calibrated_loads(
        signals,
        wheel_fits,
        meta.strain.gauges,
        vehicle_weight_N=vehicle.total_weight_N,
        payload_kg=meta.payload_kg,
        strain_unit=meta.strain.unit,
        standstill_speed_mps=standstill_speed_mps,
        max_static_load_error=max_static_load_error,
        source=str(meta.source),
        settings=settings,
        warp_pattern=warp_pattern(
            vehicle.axle("front").half_track_m, vehicle.axle("rear").half_track_m
        ),
    )
