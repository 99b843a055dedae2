"""A raw drive read into SI signals, a profile and quality rows (stage ``ingest``'s compute).

Each source (strain, speed, road) is read through :mod:`pipeline.io.sources` (CSV, Parquet,
MDF, TDMS; ERD for a road), its channels corrected by their gain/offset/sign and converted to
SI, its times put on the strain logger's clock (epoch times referred to the strain record's
first sample, then ``time_offset_s`` added), and checked for physical plausibility. A drive
without ``road`` gets a profile without rows (:func:`no_profile`) and a flagged quality row.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.config import IngestSettings
from pipeline.errors import InputError
from pipeline.ingestion import preprocess
from pipeline.ingestion.gps import (
    DEG_PER_RAD,
    MAX_INNOVATION_CORRELATION,
    GpsSpeed,
    check_angle_unit,
    gps_track_speed,
)
from pipeline.io.drive import NO_ROAD, DriveMeta, read_drive_meta
from pipeline.io.erd import read_erd
from pipeline.io.sources import SourceSpec, canonical_unit, check_unit, read_source, row_name
from pipeline.paths import Paths
from pipeline.quality import QualityRow, measured_row, quality_frame, quality_row
from pipeline.units import SPEED_UNITS, TIME_UNITS

PROFILE_INTERVAL_M = 0.1
STAGE = preprocess.STAGE


@dataclass(frozen=True)
class IngestResult:
    meta: DriveMeta
    signals: pd.DataFrame
    profile: pd.DataFrame
    quality: pd.DataFrame
    #: Drive distance ranges (m, before alignment) of GPS gaps longer than
    #: ``ingest.max_gps_gap_s``: the speed there is the smoother's guess, the sections over
    #: them are not to be used (written as signals metadata ``gps_gaps_left_out_m``).
    gps_gaps_left_out_m: tuple[tuple[float, float], ...] = ()

    @property
    def survey_range_m(self) -> tuple[float, float] | None:
        """Drive distance (m, before alignment) the survey covers; None for on-car heights."""
        rows = self.quality.set_index("check")["value"]
        if "survey covers from" not in rows.index:
            return None
        return float(rows["survey covers from"]), float(rows["survey covers to"])


def _time_unit_check(spec: SourceSpec, key: str) -> tuple[str, str, dict[str, float]]:
    """Key, declared value and alternatives of a source's time unit for the interval check
    (ISO 8601 timestamps carry their unit: no other unit is offered)."""
    if spec.time_format == "iso8601":
        return f"{key}.time_format", "iso8601", {"iso8601": 1.0}
    return f"{key}.time_unit", spec.time_unit, TIME_UNITS


def _relative_time(time: np.ndarray, spec: SourceSpec, reference: float | None, yaml: str):
    """Times of a source on the strain clock: epoch times minus the reference (the strain
    record's first epoch time), plus the source's offset."""
    if spec.epoch:
        if reference is None:
            raise InputError(
                yaml,
                f"key {spec.key}.epoch",
                "epoch times in the strain source too (strain.epoch: true), so that the clocks "
                "can be matched",
                "strain times relative to its start",
            )
        time = time - reference
    elif reference is not None:
        raise InputError(
            yaml,
            f"key {spec.key}.epoch",
            "true (the strain source's times are epoch times; set time_offset_s for a "
            "relative clock)",
            "false",
        )
    if spec.time_offset_s:
        time = time + spec.time_offset_s
    return time


def ingest_drive(
    paths: Paths,
    drive_id: str,
    settings: IngestSettings,
    *,
    plan: preprocess.SpeedPlan,
    meta: DriveMeta | None = None,
) -> IngestResult:
    """Read, validate and convert one raw drive; write nothing.

    ``plan`` is the speed plan the declared speed unit is checked against
    (:func:`speed_plan` of the config).
    """
    meta = meta or read_drive_meta(paths, drive_id)
    yaml = str(meta.source)
    strain, speed = meta.strain, meta.speed

    spec = strain.source
    data = read_source(spec, list(strain.channels.values()), allow_missing=True)
    reference = float(data.axis[0]) if spec.epoch else None
    strain_time = _relative_time(data.axis, spec, reference, yaml)
    strain_file = str(spec.file)
    preprocess.check_time_axis(
        strain_time,
        source=strain_file,
        column=data.axis_name,
        row_offset=data.rows,
        max_jitter=settings.max_sample_interval_jitter,
        intervals=preprocess.IntervalCheck(
            1.0 / settings.max_strain_rate_hz,
            1.0 / settings.min_strain_rate_hz,
            "strain",
            *_time_unit_check(spec, "strain"),
        )
        if spec.time is not None
        else None,
    )
    volts = {}
    invalid = {
        w: data.invalid[c.name] for w, c in strain.channels.items() if c.name in data.invalid
    }
    for wheel, channel in strain.channels.items():
        check_unit(spec, channel, data.units.get(channel.name), strain.unit, "strain.unit")
        volts[wheel] = data.values.pop(channel.name) * strain.volt_scale_V
        preprocess.check_range(
            volts[wheel],
            settings.max_abs_voltage_V,
            source=strain_file,
            column=channel.name,
            row_offset=data.rows,
            what=f"a voltage in V (unit {strain.volt_scale_V:g} V)",
        )
        preprocess.check_dropouts(
            volts[wheel],
            strain_time,
            source=strain_file,
            column=channel.name,
            row_offset=data.rows,
            max_dropout_s=settings.max_dropout_s,
        )
    del data

    speed_time, speed_mps, speed_data, speed_column, gps, speed_rows = _read_speed(
        meta, settings, reference, strain_time, plan
    )
    preprocess.check_speed_plan(
        speed_mps,
        source=str(speed.file),
        column=speed_column,
        unit_key="speed.unit",
        declared=speed.unit,
        units=SPEED_UNITS,
        classes_kmh=plan.classes_kmh if speed.channel is not None else (),
        tolerance_kmh=plan.tolerance_kmh,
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
        invalid_V=invalid,
    )
    del volts, speed_data
    gps_rows = [] if gps is None else gps_quality(gps, signals.signals, settings.max_gps_gap_s)
    profile = _read_profile(meta, settings, signals.signals, reference)
    quality = quality_frame([*signals.quality, *speed_rows, *gps_rows, *profile.quality])
    left_out = () if gps is None else gaps_left_out_m(gps, signals.signals, settings.max_gps_gap_s)
    return IngestResult(meta, signals.signals, profile.profile, quality, left_out)


def _read_speed(meta: DriveMeta, settings: IngestSettings, reference, strain_time, plan):
    speed = meta.speed
    spec = speed.source
    channels = [speed.channel] if speed.channel is not None else [speed.latitude, speed.longitude]
    # a GPS track may lack fixes (empty cells, invalid samples): a gap the smoother bridges
    data = read_source(spec, channels, allow_missing=speed.channel is None)
    speed_time = _relative_time(data.axis, spec, reference, str(meta.source))
    rows = data.rows
    quality = []
    if speed.channel is not None and speed.channel.name in data.invalid:
        # samples an MDF file marks invalid leave the speed record (a gap, checked below)
        bad = data.invalid[speed.channel.name]
        quality.append(
            quality_row(
                STAGE,
                "invalid speed sample",
                schema.SPEED,
                bad,
                "dropped",
                "speed samples the MDF file marks invalid (invalidation bits), left out of the "
                "speed record (speed interpolated across them)",
            )
        )
        kept = np.flatnonzero(~bad)
        speed_time = speed_time[kept]
        data.values[speed.channel.name] = data.values[speed.channel.name][kept]
        rows = np.asarray([row_name(data.rows, int(i)) for i in kept], dtype=np.int64)
    for channel in (speed.latitude, speed.longitude):
        if channel is not None and channel.name in data.invalid:
            quality.append(
                quality_row(
                    STAGE,
                    "invalid GPS fix",
                    schema.SPEED,
                    data.invalid[channel.name],
                    "dropped",
                    f"GPS samples of {channel.name} the MDF file marks invalid (invalidation "
                    "bits): missing fixes, bridged by the track smoother as gaps",
                )
            )
    preprocess.check_time_axis(
        speed_time,
        source=str(spec.file),
        column=data.axis_name,
        row_offset=rows,
        max_jitter=None,
        intervals=preprocess.IntervalCheck(
            settings.min_speed_interval_s,
            settings.max_speed_interval_s,
            "speed",
            *_time_unit_check(spec, "speed"),
        )
        if spec.time is not None
        else None,
    )
    gps = None
    if speed.channel is not None:
        column = speed.channel.name
        check_unit(spec, speed.channel, data.units.get(column), speed.unit, "speed.unit")
        speed_mps = data.values[column] * speed.speed_scale_mps
    else:
        column = speed.latitude.name
        for channel in channels:
            found = data.units.get(channel.name)
            if canonical_unit(found) == "rad" and channel.gain == 1.0:
                raise InputError(
                    str(spec.file),
                    f"channel {channel.name}",
                    f"a {channel.key.split('.')[-1]} in degrees",
                    f"the unit {found!r} in the file's channel metadata (set {channel.key}: "
                    f"{{name: {channel.name}, gain: {DEG_PER_RAD:.10g}}})",
                )
            if canonical_unit(found) != "rad":
                check_unit(spec, channel, found, "deg", f"{channel.key}")
        gps = gps_track_speed(
            speed_time,
            data.values[speed.latitude.name],
            data.values[speed.longitude.name],
            source=str(spec.file),
            columns=(speed.latitude.name, speed.longitude.name),
            rows=rows,
        )
        check_angle_unit(
            gps,
            data.axis,
            data.values[speed.latitude.name],
            data.values[speed.longitude.name],
            classes_kmh=plan.classes_kmh,
            tolerance_kmh=plan.tolerance_kmh,
            standstill_speed_mps=settings.standstill_speed_mps,
            source=str(spec.file),
            columns=(speed.latitude.name, speed.longitude.name),
            keys=("speed.latitude", "speed.longitude"),
        )
        speed_time, speed_mps = gps.time_s, gps.speed_mps
        rows = np.asarray([row_name(rows, int(i)) for i in gps.record_index], dtype=np.int64)
    preprocess.check_range(
        speed_mps,
        settings.max_speed_mps,
        source=str(spec.file),
        column=column,
        row_offset=rows,
        what="a speed in m/s after unit conversion",
        lower=0.0,
    )
    preprocess.check_speed_record(
        speed_time,
        speed_mps,
        strain_time,
        source=str(spec.file),
        time_column=data.axis_name,
        speed_column=column,
        row_offset=rows,
        min_overlap=settings.min_speed_overlap,
        max_gap_s=settings.max_speed_gap_s,
        standstill_speed_mps=settings.standstill_speed_mps,
    )
    return speed_time, speed_mps, data, column, gps, quality


def gaps_left_out_m(
    gps: GpsSpeed, signals: pd.DataFrame, max_gap_s: float
) -> tuple[tuple[float, float], ...]:
    """Drive distance ranges (m) of the GPS gaps longer than ``max_gap_s`` (s)."""
    time = signals[schema.TIME].to_numpy()
    distance = signals[schema.DISTANCE].to_numpy()
    out = []
    for gap in gps.gaps:
        if gap.duration_s > max_gap_s:
            d0, d1 = np.interp([gap.start_s, gap.stop_s], time, distance)
            out.append((float(d0), float(d1)))
    return tuple(out)


def gps_quality(gps: GpsSpeed, signals: pd.DataFrame, max_gap_s: float) -> list[QualityRow]:
    """Quality rows of a GPS speed: the fitted fix noise, and the strain samples inside gaps
    (fixes lost, e.g. in a tunnel), bridged up to ``max_gap_s`` (s) and beyond it listed with
    their drive distance so that the sections over them can be left out."""
    time = signals[schema.TIME].to_numpy()
    distance = signals[schema.DISTANCE].to_numpy()
    bridged = np.zeros(time.size, dtype=bool)
    beyond = np.zeros(time.size, dtype=bool)
    short, listed = [], []
    for gap in gps.gaps:
        inside = (time > gap.start_s) & (time < gap.stop_s)
        if gap.duration_s <= max_gap_s:
            bridged |= inside
            short.append(gap)
            continue
        beyond |= inside
        d0, d1 = np.interp([gap.start_s, gap.stop_s], time, distance)
        listed.append(
            f"{gap.start_s:.6g}-{gap.stop_s:.6g} s ({gap.duration_s:.3g} s, drive distance "
            f"{d0:.6g}-{d1:.6g} m, {gap.chord_m:.4g} m straight line)"
        )
    longest = max(short, key=lambda g: g.duration_s) if short else None
    correlated = bool(
        max(map(abs, gps.innovation_autocorrelation), default=0.0) > MAX_INNOVATION_CORRELATION
    )
    rows = [
        measured_row(
            STAGE,
            "GPS fix noise",
            schema.SPEED,
            gps.fix_noise_m,
            f"sd of the fix noise (m) fitted by the speed smoother (acceleration noise "
            f"{gps.accel_noise:.3g} m^2/s^3)",
        ),
        measured_row(
            STAGE,
            "GPS position sd",
            schema.DISTANCE,
            gps.position_sd_m,
            "median sd (m) of the smoothed track's position",
        ),
        quality_row(
            STAGE,
            "distance from a GPS track",
            schema.DISTANCE,
            np.ones(time.size, dtype=bool),
            "flagged",
            f"the drive distance comes from a GPS track and wanders by about "
            f"{gps.position_sd_m:.2g} m over a few seconds (the smoothed position's sd): "
            "load statistics are unaffected, but the sample-by-sample alignment with the "
            "survey, the measured-vs-simulated correlation and the identified car are degraded "
            "at wavelengths of a few times that (wheel hop); a wheel-speed or Doppler speed "
            "channel (speed.column) does not wander",
        ),
        quality_row(
            STAGE,
            "GPS fix noise correlated",
            schema.SPEED,
            np.full(time.size, correlated),
            "flagged",
            "the track smoother's innovations have autocorrelation "
            f"{' / '.join(f'{c:.2f}' for c in gps.innovation_autocorrelation)} at lags of 1 / 2 "
            "fixes (white fix noise, as the smoother assumes: within "
            f"+-{MAX_INNOVATION_CORRELATION:g}); correlated fix errors are taken partly for "
            "motion, so standstills may read as moving and the distance runs long: use the "
            "receiver's Doppler speed as speed.column if it logs one",
        ),
        quality_row(
            STAGE,
            "GPS gap bridged",
            schema.SPEED,
            bridged,
            "flagged",
            f"strain samples in {len(short)} GPS gaps of at most {max_gap_s:g} s "
            "(ingest.max_gps_gap_s), speed interpolated by the track smoother"
            + (
                f"; longest {longest.duration_s:.3g} s, {longest.chord_m:.4g} m straight line"
                if longest
                else ""
            ),
        ),
        quality_row(
            STAGE,
            "GPS gap beyond limit",
            schema.SPEED,
            beyond,
            "flagged",
            f"strain samples in GPS gaps longer than {max_gap_s:g} s (ingest.max_gps_gap_s), "
            "not to be used (distance across them is the smoother's guess): "
            + ("; ".join(listed) if listed else "none"),
        ),
    ]
    return rows


def _read_road(meta: DriveMeta, reference):
    """The road source's axis (s or m) and heights (m), with the rows for errors."""
    road = meta.road
    spec = road.source
    if spec.format == "erd":
        erd = read_erd(road.file)
        for track, channel in road.tracks.items():
            if channel.name not in erd.channels:
                raise InputError(
                    str(meta.source),
                    f"key road.tracks.{track}",
                    f"a channel of {road.file.name}: {sorted(erd.channels)}",
                    repr(channel.name),
                )
        # an ERD carries its own units: the axis is distance in m after reading
        heights = {t: c.apply(erd.channels[c.name]) for t, c in road.tracks.items()}
        return erd.distance_m, heights, 0, road.axis.name if road.axis else "distance"
    channels = list(road.tracks.values())
    if spec.format in ("csv", "parquet"):
        axis_spec = road.axis
        spec = dataclasses.replace(spec, time=axis_spec.name, time_scale_s=1.0)
    elif road.axis is not None:
        channels.append(road.axis)
    data = read_source(spec, channels, allow_missing=True)
    for channel in road.tracks.values():
        check_unit(spec, channel, data.units.get(channel.name), road.unit, "road.unit")
    if spec.format in ("csv", "parquet"):
        axis = road.axis.apply(data.axis) * road.axis_scale
        name = road.axis.name
    elif road.axis is not None:
        axis = data.values[road.axis.name] * road.axis_scale
        name = road.axis.name
    else:
        axis, name = data.axis, data.axis_name
    if road.axis_is_time:
        axis = _relative_time(axis, spec, reference, str(meta.source))
    heights = {t: data.values[c.name] * road.height_scale_m for t, c in road.tracks.items()}
    return axis, heights, data.rows, name


def no_profile() -> preprocess.ProfileResult:
    """The profile of a drive without road input: no rows, the profile's columns.

    Written (not left out) so that every stage reads the same tables; the stages that need a
    road check ``DriveMeta.road`` and say why they do without it.
    """
    frame = pd.DataFrame(
        {
            schema.DISTANCE: np.array([], dtype=float),
            **{schema.height(t): np.array([], dtype=float) for t in schema.TRACKS},
        }
    )
    row = QualityRow("ingest", "road input", "road", "flagged", 0, 0, detail=NO_ROAD)
    return preprocess.ProfileResult(frame, [row])


def _read_profile(meta: DriveMeta, settings: IngestSettings, signals: pd.DataFrame, reference):
    road = meta.road
    if road is None:
        return no_profile()
    axis, heights, rows, axis_name = _read_road(meta, reference)
    preprocess.check_time_axis(
        axis,
        source=str(road.file),
        column=axis_name,
        row_offset=rows,
        max_jitter=None,
        quantity="time" if road.axis_is_time else "distance",
        unit="s" if road.axis_is_time else "m",
    )
    for track, channel in road.tracks.items():
        preprocess.check_range(
            heights[track],
            settings.max_abs_height_m,
            source=str(road.file),
            column=channel.name,
            row_offset=rows,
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
    drive_distance = signals[schema.DISTANCE].to_numpy()
    if meta.speed.channel is not None:
        preprocess.check_drive_length(
            axis,
            float(drive_distance[-1]),
            source=str(meta.speed.file),
            column=meta.speed.channel.name,
            unit_key="speed.unit",
            declared=meta.speed.unit,
            units=SPEED_UNITS,
        )
    preprocess.check_profile_coverage(
        axis,
        float(drive_distance[-1]),
        source=str(road.file),
        column=axis_name,
        min_coverage=settings.min_profile_coverage,
    )
    result = preprocess.profile_from_distance_axis(
        axis,
        heights,
        source=str(road.file),
        column=axis_name,
        row_offset=rows,
        max_gap_m=settings.max_profile_gap_m,
    )
    coverage = preprocess.profile_coverage_rows(axis[np.isfinite(axis)], drive_distance)
    return preprocess.ProfileResult(result.profile, [*result.quality, *coverage])
