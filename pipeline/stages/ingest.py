"""Stage ``ingest``: raw drive files -> ``processed/signals``, ``processed/profile``, quality."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from pipeline import preprocess, schema
from pipeline.config import IngestSettings, PipelineConfig
from pipeline.errors import InputError
from pipeline.io.drive import DriveMeta, read_drive_meta
from pipeline.io.erd import read_erd
from pipeline.io.parquet import write_table
from pipeline.io.tables import read_numeric_columns
from pipeline.paths import Paths
from pipeline.quality import quality_frame

PROFILE_INTERVAL_M = 0.1


@dataclass(frozen=True)
class IngestResult:
    meta: DriveMeta
    signals: pd.DataFrame
    profile: pd.DataFrame
    quality: pd.DataFrame


def _row_offset(path) -> int:
    return 2 if str(path).lower().endswith(".csv") else 0


def ingest_drive(paths: Paths, drive_id: str, settings: IngestSettings) -> IngestResult:
    """Read, validate and convert one raw drive; write nothing."""
    meta = read_drive_meta(paths, drive_id)
    strain, speed, _road = meta.strain, meta.speed, meta.road

    raw = read_numeric_columns(
        strain.file, [strain.time_column, *strain.channels.values()], allow_missing=True
    )
    strain_time = raw[strain.time_column] * strain.time_scale_s
    preprocess.check_time_axis(
        strain_time,
        source=str(strain.file),
        column=strain.time_column,
        row_offset=_row_offset(strain.file),
        max_jitter=settings.max_sample_interval_jitter,
    )
    volts = {}
    for wheel, column in strain.channels.items():
        volts[wheel] = raw[column] * strain.volt_scale_V
        preprocess.check_range(
            volts[wheel],
            settings.max_abs_voltage_V,
            source=str(strain.file),
            column=column,
            row_offset=_row_offset(strain.file),
            what=f"a voltage in V (unit {strain.volt_scale_V:g} V)",
        )
        preprocess.check_dropouts(
            volts[wheel],
            strain_time,
            source=str(strain.file),
            column=column,
            row_offset=_row_offset(strain.file),
            max_dropout_s=settings.max_dropout_s,
        )

    raw_speed = read_numeric_columns(speed.file, [speed.time_column, speed.column])
    speed_time = raw_speed[speed.time_column] * speed.time_scale_s
    preprocess.check_time_axis(
        speed_time,
        source=str(speed.file),
        column=speed.time_column,
        row_offset=_row_offset(speed.file),
        max_jitter=None,
    )
    speed_mps = raw_speed[speed.column] * speed.speed_scale_mps
    preprocess.check_range(
        speed_mps,
        settings.max_speed_mps,
        source=str(speed.file),
        column=speed.column,
        row_offset=_row_offset(speed.file),
        what="a speed in m/s after unit conversion",
        lower=0.0,
    )
    preprocess.check_speed_record(
        speed_time,
        speed_mps,
        strain_time,
        source=str(speed.file),
        time_column=speed.time_column,
        speed_column=speed.column,
        row_offset=_row_offset(speed.file),
        min_overlap=settings.min_speed_overlap,
        max_gap_s=settings.max_speed_gap_s,
        standstill_speed_mps=settings.standstill_speed_mps,
    )

    signals = preprocess.build_signals(
        strain_time,
        volts,
        speed_time,
        speed_mps,
        speed_gap_s=settings.speed_gap_s,
        min_stop_s=settings.min_stop_s,
        standstill_speed_mps=settings.standstill_speed_mps,
    )
    profile = _read_profile(meta, settings, signals.signals)
    quality = quality_frame([*signals.quality, *profile.quality])
    return IngestResult(meta, signals.signals, profile.profile, quality)


def _read_profile(meta: DriveMeta, settings: IngestSettings, signals: pd.DataFrame):
    road = meta.road
    if road.file.suffix.lower() == ".erd":
        erd = read_erd(road.file)
        for track, channel in road.tracks.items():
            if channel not in erd.channels:
                raise InputError(
                    str(meta.source),
                    f"key road.tracks.{track}",
                    f"a channel of {road.file.name}: {sorted(erd.channels)}",
                    repr(channel),
                )
        # an ERD carries its own units: the axis is distance in m after reading
        axis = erd.distance_m
        heights = {t: erd.channels[c] for t, c in road.tracks.items()}
    else:
        raw = read_numeric_columns(
            road.file, [road.axis_column, *road.tracks.values()], allow_missing=True
        )
        axis = raw[road.axis_column] * road.axis_scale
        heights = {t: raw[c] * road.height_scale_m for t, c in road.tracks.items()}
    preprocess.check_time_axis(
        axis,
        source=str(road.file),
        column=road.axis_column,
        row_offset=_row_offset(road.file),
        max_jitter=None,
        quantity="time" if road.axis_is_time else "distance",
        unit="s" if road.axis_is_time else "m",
    )
    for track, column in road.tracks.items():
        preprocess.check_range(
            heights[track],
            settings.max_abs_height_m,
            source=str(road.file),
            column=column,
            row_offset=_row_offset(road.file),
            what="a road height in m after unit conversion",
        )
    if road.axis_is_time:
        return preprocess.profile_from_time_axis(
            axis,
            heights,
            signals,
            sample_interval_m=PROFILE_INTERVAL_M,
            max_gap_m=settings.max_profile_gap_m,
        )
    preprocess.check_profile_coverage(
        axis,
        float(signals[schema.DISTANCE].iloc[-1]),
        source=str(road.file),
        column=road.axis_column,
        min_coverage=settings.min_profile_coverage,
    )
    return preprocess.profile_from_distance_axis(
        axis,
        heights,
        source=str(road.file),
        column=road.axis_column,
        row_offset=_row_offset(road.file),
        max_gap_m=settings.max_profile_gap_m,
    )


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``ingest`` for one drive."""
    result = ingest_drive(paths, drive_id, config.ingest)
    meta = {
        "drive_id": drive_id,
        "vehicle": result.meta.vehicle_id,
        "date": result.meta.date.isoformat(),
    }
    write_table(paths.table("signals", drive_id), result.signals, meta)
    write_table(paths.table("profile", drive_id), result.profile, meta)
    write_table(paths.quality("ingest", drive_id), result.quality, meta)
