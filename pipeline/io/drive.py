"""``drive.yaml``: the description of one raw drive and its sources.

Format (units are given per source and converted to SI on reading)::

    drive_id: sample-expressway          # must equal the folder name
    vehicle: sample-sedan                # raw/vehicles/<vehicle>.yaml
    date: 2026-12-01                     # selects the valid gauge calibrations
    road_name: Expressway test stretch   # free text for the report
    strain:
      file: strain.csv                   # CSV or Parquet
      time: time_s                       # time column
      time_unit: s                       # s | ms            (default s)
      unit: V                            # V | mV
      channels: {FL: FL_V, FR: FR_V, RL: RL_V, RR: RR_V}
      gauges: {FL: G-FL-01, FR: G-FR-01, RL: G-RL-01, RR: G-RR-01}
    speed:
      file: speed.csv
      time: time_s
      time_unit: s
      column: speed_kmh
      unit: km/h                         # km/h | m/s | mph
    road:
      file: road.csv                     # CSV, Parquet or ERD
      axis: distance_m                   # distance column, or the time column for on-car sensors
      axis_unit: m                       # m | mm | ft  (a distance axis)  or  s | ms (time axis)
      unit: mm                           # m | mm | ft | in
      tracks: {left: left_mm, right: right_mm}   # columns (ERD: channel names)

The design's example used ``road`` both for the road's name and for its source; the name is
``road_name`` here so that the YAML has no duplicate key.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import InputError, did_you_mean
from pipeline.io.yaml import read_yaml
from pipeline.paths import Paths, check_id
from pipeline.schema import TRACKS, WHEELS

VOLTAGE_UNITS: dict[str, float] = {"V": 1.0, "mV": 1e-3}
SPEED_UNITS: dict[str, float] = {"m/s": 1.0, "km/h": 1 / 3.6, "mph": 0.44704}
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "mm": 1e-3, "ft": 0.3048, "in": 0.0254}
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3}


@dataclass(frozen=True)
class StrainSource:
    file: Path
    time_column: str
    time_scale_s: float
    volt_scale_V: float
    channels: dict[str, str]
    gauges: dict[str, str]


@dataclass(frozen=True)
class SpeedSource:
    file: Path
    time_column: str
    time_scale_s: float
    column: str
    speed_scale_mps: float


@dataclass(frozen=True)
class RoadSource:
    file: Path
    axis_column: str
    axis_is_time: bool
    axis_scale: float
    height_scale_m: float
    tracks: dict[str, str]


@dataclass(frozen=True)
class DriveMeta:
    """A validated ``drive.yaml``; every file path is inside the drive folder."""

    drive_id: str
    vehicle_id: str
    date: dt.date
    road_name: str
    source: Path
    strain: StrainSource
    speed: SpeedSource
    road: RoadSource


_TOP_KEYS = {"drive_id", "vehicle", "date", "road_name", "strain", "speed", "road"}
_STRAIN_KEYS = {"file", "time", "time_unit", "unit", "channels", "gauges"}
_SPEED_KEYS = {"file", "time", "time_unit", "column", "unit"}
_ROAD_KEYS = {"file", "axis", "axis_unit", "unit", "tracks"}


class _Reader:
    def __init__(self, source: Path) -> None:
        self.source = str(source)

    def mapping(self, data: Any, key: str, allowed: set[str], required: set[str]) -> dict:
        if not isinstance(data, dict):
            found = "an empty document" if data is None else type(data).__name__
            raise InputError(self.source, f"key {key}" if key else "top level", "a mapping", found)
        unknown = sorted(set(map(str, data)) - allowed)
        if unknown:
            raise InputError(
                self.source,
                f"key {key + '.' if key else ''}{unknown[0]}",
                f"one of {', '.join(sorted(allowed))}",
                repr(unknown[0]),
            )
        missing = sorted(required - set(data))
        if missing:
            raise InputError(
                self.source, f"key {key + '.' if key else ''}{missing[0]}", "a value", "nothing"
            )
        return data

    def string(self, data: dict, key: str, path: str, default: str | None = None) -> str:
        value = data.get(key, default)
        if not isinstance(value, str) or not value:
            raise InputError(self.source, f"key {path}", "a non-empty string", repr(value))
        return value

    def unit(
        self, data: dict, key: str, path: str, table: dict[str, float], default: str | None = None
    ) -> float:
        value = data.get(key, default)
        if value not in table:
            raise InputError(self.source, f"key {path}", f"a unit in {sorted(table)}", repr(value))
        return table[value]

    def names(self, data: Any, path: str, expected: tuple[str, ...]) -> dict[str, str]:
        if not isinstance(data, dict) or sorted(map(str, data)) != sorted(expected):
            found = sorted(map(str, data)) if isinstance(data, dict) else repr(data)
            raise InputError(
                self.source, f"key {path}", f"entries for {', '.join(expected)}", str(found)
            )
        out = {}
        for name in expected:
            value = data[name]
            if not isinstance(value, str) or not value:
                raise InputError(self.source, f"key {path}.{name}", "a column name", repr(value))
            out[name] = value
        return out


def read_drive_meta(paths: Paths, drive_id: str) -> DriveMeta:
    """Read and validate ``raw/drives/<drive_id>/drive.yaml``."""
    source = paths.drive_yaml(drive_id)
    reader = _Reader(source)
    data = read_yaml(source)
    data = reader.mapping(data, "", _TOP_KEYS, _TOP_KEYS - {"road_name"})
    if str(data["drive_id"]) != drive_id:
        raise InputError(
            str(source), "key drive_id", f"{drive_id!r} (the folder name)", repr(data["drive_id"])
        )
    vehicle_id = check_id(str(data["vehicle"]), str(source), "key vehicle")
    if not paths.vehicle_yaml(vehicle_id).is_file():
        raise InputError(
            str(source),
            "key vehicle",
            f"a vehicle file {paths.vehicle_yaml(vehicle_id).name} in raw/vehicles",
            repr(vehicle_id),
            did_you_mean(vehicle_id, paths.vehicle_ids()),
        )
    date = data["date"]
    if isinstance(date, str):
        try:
            date = dt.date.fromisoformat(date)
        except ValueError:
            date = None
    if not isinstance(date, dt.date):
        raise InputError(str(source), "key date", "a date YYYY-MM-DD", repr(data["date"]))

    strain = reader.mapping(data["strain"], "strain", _STRAIN_KEYS, _STRAIN_KEYS - {"time_unit"})
    speed = reader.mapping(data["speed"], "speed", _SPEED_KEYS, _SPEED_KEYS - {"time_unit"})
    road = reader.mapping(data["road"], "road", _ROAD_KEYS, _ROAD_KEYS - {"axis_unit"})

    gauges = reader.names(strain["gauges"], "strain.gauges", WHEELS)
    for wheel, gauge in gauges.items():
        check_id(gauge, str(source), f"key strain.gauges.{wheel}")
        if not paths.gauge_dir(gauge).is_dir():
            raise InputError(
                str(source),
                f"key strain.gauges.{wheel}",
                "a gauge with calibration sessions in raw/calibration",
                repr(gauge),
                did_you_mean(gauge, paths.gauge_ids()),
            )
    axis_unit = road.get("axis_unit", "m")
    if axis_unit in TIME_UNITS:
        axis_is_time, axis_scale = True, TIME_UNITS[axis_unit]
    elif axis_unit in LENGTH_UNITS:
        axis_is_time, axis_scale = False, LENGTH_UNITS[axis_unit]
    else:
        raise InputError(
            str(source),
            "key road.axis_unit",
            f"a unit in {sorted(LENGTH_UNITS) + sorted(TIME_UNITS)}",
            repr(axis_unit),
        )
    return DriveMeta(
        drive_id=drive_id,
        vehicle_id=vehicle_id,
        date=date,
        road_name=str(data.get("road_name", "")),
        source=source,
        strain=StrainSource(
            file=paths.drive_file(
                drive_id, reader.string(strain, "file", "strain.file"), "strain.file"
            ),
            time_column=reader.string(strain, "time", "strain.time"),
            time_scale_s=reader.unit(strain, "time_unit", "strain.time_unit", TIME_UNITS, "s"),
            volt_scale_V=reader.unit(strain, "unit", "strain.unit", VOLTAGE_UNITS),
            channels=reader.names(strain["channels"], "strain.channels", WHEELS),
            gauges=gauges,
        ),
        speed=SpeedSource(
            file=paths.drive_file(
                drive_id, reader.string(speed, "file", "speed.file"), "speed.file"
            ),
            time_column=reader.string(speed, "time", "speed.time"),
            time_scale_s=reader.unit(speed, "time_unit", "speed.time_unit", TIME_UNITS, "s"),
            column=reader.string(speed, "column", "speed.column"),
            speed_scale_mps=reader.unit(speed, "unit", "speed.unit", SPEED_UNITS),
        ),
        road=RoadSource(
            file=paths.drive_file(drive_id, reader.string(road, "file", "road.file"), "road.file"),
            axis_column=reader.string(road, "axis", "road.axis"),
            axis_is_time=axis_is_time,
            axis_scale=axis_scale,
            height_scale_m=reader.unit(road, "unit", "road.unit", LENGTH_UNITS),
            tracks=reader.names(road["tracks"], "road.tracks", TRACKS),
        ),
    )
