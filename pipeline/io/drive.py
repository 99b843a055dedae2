"""``drive.yaml``: the description of one raw drive and its sources.

The complete reference (every key, unit and default, one example per format) is README.md,
"Raw inputs". In short::

    drive_id: sample-expressway          # must equal the folder name
    vehicle: sample-sedan                # raw/vehicles/<vehicle>.yaml
    date: 2026-12-01                     # selects the valid gauge calibrations
    road_name: Expressway test stretch   # free text for the report
    payload_kg: 0                        # mass on board beyond the vehicle file (driver, kit)
    strain:
      file: strain.csv                   # CSV, Parquet, MDF (.mf4/.mdf/.dat) or TDMS
      time: time_s                       # time column (MDF: master channel when left out;
                                         # TDMS: waveform timing when left out)
      time_unit: s                       # s | ms | us | ns   (default s)
      # time_format: iso8601             # text timestamps (time_zone: +01:00 for zoneless ones)
      unit: V                            # V | mV
      channels: {FL: FL_V, FR: {name: FR_V, sign: -1}, RL: RL_V, RR: RR_V}
      gauges: {FL: G-FL-01, FR: G-FR-01, RL: G-RL-01, RR: G-RR-01}
    speed:
      file: speed.csv
      time: time_s
      column: speed_kmh                  # or latitude/longitude (deg) of a GPS track (a
                                         # Kalman/RTS track smoother gives its speed)
      unit: km/h                         # km/h | m/s | mph
      time_offset_s: 0.0                 # added to this source's times (clock offset)
    road:
      file: road.csv                     # CSV, Parquet, ERD, MDF or TDMS
      axis: distance_m                   # distance column, or the time column for on-car sensors
      axis_unit: m                       # m | mm | ft  (a distance axis)  or  s | ms (time axis)
      unit: mm                           # m | mm | ft | in
      tracks: {left: left_mm, right: right_mm}   # columns (ERD: channel names)

Every source also takes ``format`` (else told by the file's suffix), ``group`` (MDF/TDMS),
``epoch`` (times are Unix time), ``time_offset_s`` and ``csv`` (delimiter, decimal,
header_line, units_line, data_line, comment, encoding). A channel is a name or a mapping
``{name, gain, offset, sign}``: the value used is ``sign * (gain * x + offset)`` in the
declared unit.

``road`` may be left out: a drive without any road input. Its roughness then comes from the
road estimated from its own wheel loads (stage ``road_estimate``, source ``estimated``), and the
simulation and comparison are skipped (a simulation over a road estimated from the same loads
would be circular).

The design's example used ``road`` both for the road's name and for its source; the name is
``road_name`` here so that the YAML has no duplicate key.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import InputError, did_you_mean
from pipeline.io.sources import FORMATS, ChannelSpec, CsvOptions, SourceSpec
from pipeline.io.timestamps import zone_offset_s
from pipeline.io.yaml import read_yaml
from pipeline.paths import Paths, check_id
from pipeline.schema import TRACKS, WHEELS
from pipeline.units import LENGTH_UNITS, SPEED_UNITS, TIME_UNITS, VOLTAGE_UNITS

#: Why a drive without ``road`` in its drive.yaml has an empty profile (the report, the
#: quality table and the stages that need a road say it).
NO_ROAD = "no road input in drive.yaml (no survey, no on-car height sensors)"
#: Why a drive without road input is not simulated (nor compared).
NOT_SIMULATED = (
    "not simulated: the drive has no road input, and a simulation over the road estimated "
    "from the same wheel loads would only return those loads (circular)"
)


@dataclass(frozen=True)
class StrainSource:
    source: SourceSpec
    unit: str
    volt_scale_V: float
    channels: dict[str, ChannelSpec]
    gauges: dict[str, str]

    @property
    def file(self) -> Path:
        return self.source.file


@dataclass(frozen=True)
class SpeedSource:
    """A speed channel, or (``channel`` None) a GPS track of ``latitude``/``longitude``."""

    source: SourceSpec
    channel: ChannelSpec | None
    unit: str
    speed_scale_mps: float
    latitude: ChannelSpec | None = None
    longitude: ChannelSpec | None = None

    @property
    def file(self) -> Path:
        return self.source.file


@dataclass(frozen=True)
class RoadSource:
    source: SourceSpec
    axis: ChannelSpec | None
    axis_is_time: bool
    axis_scale: float
    axis_unit: str
    unit: str
    height_scale_m: float
    tracks: dict[str, ChannelSpec]

    @property
    def file(self) -> Path:
        return self.source.file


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
    #: None: the drive has no road input (no survey, no on-car sensors); its roughness is the
    #: road_estimate stage's, and nothing is simulated over it (that road came from the loads)
    road: RoadSource | None
    payload_kg: float = 0.0


_TOP_KEYS = {
    "drive_id",
    "vehicle",
    "date",
    "road_name",
    "payload_kg",
    "strain",
    "speed",
    "road",
    "guessed",
}
_SOURCE_KEYS = {
    "file",
    "format",
    "time",
    "time_unit",
    "time_format",
    "time_zone",
    "time_offset_s",
    "epoch",
    "group",
    "csv",
}
_STRAIN_KEYS = _SOURCE_KEYS | {"unit", "channels", "gauges"}
_SPEED_KEYS = _SOURCE_KEYS | {"column", "unit", "latitude", "longitude", "smoothing_s"}
_ROAD_KEYS = (_SOURCE_KEYS - {"time", "time_unit", "time_format", "time_zone"}) | {
    "axis",
    "axis_unit",
    "unit",
    "tracks",
}
_CSV_KEYS = {
    "delimiter",
    "decimal",
    "header_line",
    "units_line",
    "data_line",
    "comment",
    "encoding",
}
_CHANNEL_KEYS = {"name", "gain", "offset", "sign"}


class _Reader:
    def __init__(self, source: Path, folder: Path | None = None) -> None:
        self.source = str(source)
        self.folder = folder

    def file(self, paths: Paths, drive_id: str, name: str, key: str) -> Path:
        """A file named at ``key``, confined to the drive's folder."""
        if self.folder is None:
            return paths.drive_file(drive_id, name, key)
        base = self.folder.resolve()
        path = (base / name).resolve()
        if base not in path.parents:
            raise InputError(
                self.source, f"key {key}", "a file inside the drive folder", repr(name)
            )
        return path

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

    def number(self, data: dict, key: str, path: str, default: float) -> float:
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or value != value:
            raise InputError(self.source, f"key {path}", "a number", repr(value))
        return float(value)

    def flag(self, data: dict, key: str, path: str) -> bool:
        value = data.get(key, False)
        if not isinstance(value, bool):
            raise InputError(self.source, f"key {path}", "true or false", repr(value))
        return value

    def line(self, data: dict, key: str, path: str, default: int | None) -> int | None:
        value = data.get(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(
                self.source, f"key {path}", "a line number (1 = the first line)", repr(value)
            )
        return value

    def unit(
        self, data: dict, key: str, path: str, table: dict[str, float], default: str | None = None
    ) -> tuple[str, float]:
        value = data.get(key, default)
        if value not in table:
            raise InputError(self.source, f"key {path}", f"a unit in {sorted(table)}", repr(value))
        return value, table[value]

    def channel(self, value: Any, path: str) -> ChannelSpec:
        if isinstance(value, str) and value:
            return ChannelSpec(value, path)
        if not isinstance(value, dict):
            raise InputError(
                self.source,
                f"key {path}",
                "a channel name or {name, gain, offset, sign}",
                repr(value),
            )
        self.mapping(value, path, _CHANNEL_KEYS, {"name"})
        sign = value.get("sign", 1)
        if sign not in (1, -1) or isinstance(sign, bool):
            raise InputError(self.source, f"key {path}.sign", "1 or -1", repr(sign))
        gain = self.number(value, "gain", f"{path}.gain", 1.0)
        if gain == 0:
            raise InputError(self.source, f"key {path}.gain", "a non-zero gain", "0")
        return ChannelSpec(
            name=self.string(value, "name", f"{path}.name"),
            key=path,
            gain=gain,
            offset=self.number(value, "offset", f"{path}.offset", 0.0),
            sign=float(sign),
        )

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

    def channels(self, data: Any, path: str, expected: tuple[str, ...]) -> dict[str, ChannelSpec]:
        if not isinstance(data, dict) or sorted(map(str, data)) != sorted(expected):
            found = sorted(map(str, data)) if isinstance(data, dict) else repr(data)
            raise InputError(
                self.source, f"key {path}", f"entries for {', '.join(expected)}", str(found)
            )
        return {name: self.channel(data[name], f"{path}.{name}") for name in expected}

    def csv_options(self, data: Any, path: str) -> CsvOptions:
        if data is None:
            return CsvOptions()
        self.mapping(data, path, _CSV_KEYS, set())
        options = CsvOptions(
            delimiter=self._char(data, "delimiter", f"{path}.delimiter", ","),
            decimal=self._char(data, "decimal", f"{path}.decimal", "."),
            header_line=self.line(data, "header_line", f"{path}.header_line", 1),
            units_line=self.line(data, "units_line", f"{path}.units_line", None),
            data_line=self.line(data, "data_line", f"{path}.data_line", None),
            comment=data.get("comment") and self.string(data, "comment", f"{path}.comment"),
            encoding=self.string(data, "encoding", f"{path}.encoding", "utf-8"),
        )
        if options.decimal not in (".", ","):
            raise InputError(
                self.source, f"key {path}.decimal", "'.' or ','", repr(options.decimal)
            )
        if options.decimal == options.delimiter:
            raise InputError(
                self.source,
                f"key {path}.decimal",
                f"a decimal mark other than the delimiter {options.delimiter!r}",
                repr(options.decimal),
            )
        if options.first_data_line <= max(options.header_line, options.units_line or 0):
            raise InputError(
                self.source,
                f"key {path}.data_line",
                "a line after the header and unit lines",
                repr(options.data_line),
            )
        return options

    def _char(self, data: dict, key: str, path: str, default: str) -> str:
        value = data.get(key, default)
        if value == "\\t":
            value = "\t"
        if not isinstance(value, str) or len(value) != 1:
            raise InputError(self.source, f"key {path}", "one character", repr(value))
        return value

    def source_spec(
        self, paths: Paths, drive_id: str, data: dict, key: str, *, time_required: bool
    ) -> SourceSpec:
        name = self.string(data, "file", f"{key}.file")
        file = self.file(paths, drive_id, name, f"{key}.file")
        fmt = data.get("format")
        if fmt is None:
            fmt = FORMATS.get(file.suffix.lower())
            if fmt is None:
                raise InputError(
                    self.source,
                    f"key {key}.file",
                    f"a file ending in one of {', '.join(sorted(FORMATS))} (or {key}.format)",
                    repr(name),
                )
        elif fmt not in set(FORMATS.values()):
            raise InputError(
                self.source,
                f"key {key}.format",
                f"one of {', '.join(sorted(set(FORMATS.values())))}",
                repr(fmt),
            )
        time = data.get("time")
        if time is not None:
            time = self.string(data, "time", f"{key}.time")
        elif time_required and fmt in ("csv", "parquet"):
            raise InputError(self.source, f"key {key}.time", "a value", "nothing")
        group = data.get("group")
        unit, scale = self.unit(data, "time_unit", f"{key}.time_unit", TIME_UNITS, "s")
        time_format, zone, epoch = self.time_format(data, key, fmt)
        return SourceSpec(
            key=key,
            file=file,
            format=fmt,
            yaml=self.source,
            time=time,
            time_scale_s=scale,
            time_unit=unit,
            time_offset_s=self.number(data, "time_offset_s", f"{key}.time_offset_s", 0.0),
            epoch=epoch,
            group=None if group is None else str(group),
            csv=self.csv_options(data.get("csv"), f"{key}.csv"),
            time_format=time_format,
            time_zone_s=zone,
        )

    def time_format(self, data: dict, key: str, fmt: str) -> tuple[str, float, bool]:
        """``time_format``, the zone offset (s) of ``time_zone`` and whether times are epoch."""
        value = data.get("time_format", "number")
        if value not in ("number", "iso8601"):
            raise InputError(
                self.source, f"key {key}.time_format", "'number' or 'iso8601'", repr(value)
            )
        epoch = self.flag(data, "epoch", f"{key}.epoch")
        if value == "number":
            if "time_zone" in data:
                raise InputError(
                    self.source,
                    f"key {key}.time_zone",
                    f"no time_zone: it applies to {key}.time_format: iso8601 only",
                    repr(data["time_zone"]),
                )
            return value, 0.0, epoch
        if fmt not in ("csv", "parquet") or "time" not in data:
            raise InputError(
                self.source,
                f"key {key}.time_format",
                f"iso8601 only for a time column of a CSV or Parquet file ({key}.time)",
                f"format {fmt}" + ("" if "time" in data else f" without {key}.time"),
            )
        if "epoch" in data and not epoch:
            raise InputError(
                self.source,
                f"key {key}.epoch",
                "true or absent: ISO 8601 timestamps are absolute times (delete the key)",
                "false",
            )
        if data.get("time_unit", "s") != "s":
            raise InputError(
                self.source,
                f"key {key}.time_unit",
                "s or absent: ISO 8601 timestamps carry their own unit (delete the key)",
                repr(data["time_unit"]),
            )
        zone_text = data.get("time_zone", "UTC")
        zone = zone_offset_s(str(zone_text))
        if zone is None:
            raise InputError(
                self.source,
                f"key {key}.time_zone",
                "UTC or an offset like +01:00 (of timestamps written without a zone)",
                repr(zone_text),
            )
        return value, zone, True


def read_drive_meta(paths: Paths, drive_id: str) -> DriveMeta:
    """Read and validate ``raw/drives/<drive_id>/drive.yaml``."""
    return read_drive_yaml(paths, drive_id, paths.drive_yaml(drive_id))


def read_drive_yaml(
    paths: Paths, drive_id: str, source: Path, folder: Path | None = None
) -> DriveMeta:
    """Read and validate the drive.yaml at ``source``.

    Its files lie in ``folder`` (default the repository's ``raw/drives/<drive_id>``), so that a
    drive folder fresh from the car can be checked anywhere; the vehicle file is looked up in
    the repository of ``paths``.
    """
    reader = _Reader(source, folder)
    data = read_yaml(source)
    data = reader.mapping(
        data, "", _TOP_KEYS, _TOP_KEYS - {"road_name", "payload_kg", "guessed", "road"}
    )
    _check_guessed(reader, data.get("guessed"))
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
    payload = reader.number(data, "payload_kg", "payload_kg", 0.0)
    if payload < 0:
        raise InputError(str(source), "key payload_kg", "a mass >= 0 kg", repr(payload))

    strain = reader.mapping(
        data["strain"], "strain", _STRAIN_KEYS, {"file", "unit", "channels", "gauges"}
    )
    speed = reader.mapping(data["speed"], "speed", _SPEED_KEYS, {"file"})
    road = (
        reader.mapping(data["road"], "road", _ROAD_KEYS, {"file", "unit", "tracks"})
        if data.get("road") is not None
        else None
    )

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
    strain_unit, volt_scale = reader.unit(strain, "unit", "strain.unit", VOLTAGE_UNITS)
    return DriveMeta(
        drive_id=drive_id,
        vehicle_id=vehicle_id,
        date=date,
        road_name=str(data.get("road_name", "")),
        source=source,
        strain=StrainSource(
            source=reader.source_spec(paths, drive_id, strain, "strain", time_required=True),
            unit=strain_unit,
            volt_scale_V=volt_scale,
            channels=reader.channels(strain["channels"], "strain.channels", WHEELS),
            gauges=gauges,
        ),
        speed=_speed_source(reader, paths, drive_id, speed),
        road=_road_source(reader, paths, drive_id, road) if road is not None else None,
        payload_kg=payload,
    )


def _check_guessed(reader: _Reader, guessed: Any) -> None:
    """``import`` lists what it guessed under ``guessed``; the drive is refused until the list
    is emptied (each mapping checked)."""
    if guessed is None or guessed == []:
        return
    if not isinstance(guessed, list) or not all(isinstance(g, str) for g in guessed):
        raise InputError(reader.source, "key guessed", "a list of keys", repr(guessed))
    raise InputError(
        reader.source,
        "key guessed",
        "no unchecked guesses (check each key, replace FILL-IN values, then delete it from "
        "guessed)",
        f"{len(guessed)} to check: {', '.join(guessed)}",
    )


def _speed_source(reader: _Reader, paths: Paths, drive_id: str, speed: dict) -> SpeedSource:
    spec = reader.source_spec(paths, drive_id, speed, "speed", time_required=True)
    gps = [k for k in ("latitude", "longitude") if k in speed]
    if "column" in speed:
        if gps:
            raise InputError(
                reader.source,
                f"key speed.{gps[0]}",
                "either speed.column (a speed channel) or latitude and longitude (GPS)",
                "both",
            )
        unit, scale = reader.unit(speed, "unit", "speed.unit", SPEED_UNITS)
        return SpeedSource(spec, reader.channel(speed["column"], "speed.column"), unit, scale)
    if len(gps) == 1 or not gps:
        missing = (
            "speed.column" if not gps else f"speed.{({'latitude', 'longitude'} - set(gps)).pop()}"
        )
        raise InputError(
            reader.source,
            f"key {missing}",
            "a speed channel (speed.column) or a GPS track (speed.latitude and speed.longitude)",
            "nothing",
        )
    if "unit" in speed and speed["unit"] != "deg":
        raise InputError(
            reader.source,
            "key speed.unit",
            "'deg' for a GPS track (or leave it out)",
            repr(speed["unit"]),
        )
    if "smoothing_s" in speed:
        # the window of the former Savitzky-Golay speed; the smoother now fits its own noise
        raise InputError(
            reader.source,
            "key speed.smoothing_s",
            "no smoothing window (the GPS speed comes from a Kalman/RTS smoother fitted to the "
            "track's own fix noise; delete the key)",
            repr(speed["smoothing_s"]),
        )
    return SpeedSource(
        spec,
        None,
        "deg",
        1.0,
        latitude=reader.channel(speed["latitude"], "speed.latitude"),
        longitude=reader.channel(speed["longitude"], "speed.longitude"),
    )


def _road_source(reader: _Reader, paths: Paths, drive_id: str, road: dict) -> RoadSource:
    spec = reader.source_spec(paths, drive_id, road, "road", time_required=False)
    axis_unit = road.get("axis_unit", "m" if spec.format in ("csv", "parquet", "erd") else "s")
    if "axis" in road:
        axis = reader.channel(road["axis"], "road.axis")
    elif spec.format in ("csv", "parquet"):
        raise InputError(reader.source, "key road.axis", "a value", "nothing")
    else:
        axis = None
    if axis_unit in TIME_UNITS:
        axis_is_time, axis_scale = True, TIME_UNITS[axis_unit]
    elif axis_unit in LENGTH_UNITS:
        axis_is_time, axis_scale = False, LENGTH_UNITS[axis_unit]
    else:
        raise InputError(
            reader.source,
            "key road.axis_unit",
            f"a unit in {sorted(LENGTH_UNITS) + sorted(TIME_UNITS)}",
            repr(axis_unit),
        )
    if axis is None and spec.format != "erd" and not axis_is_time:
        raise InputError(
            reader.source,
            "key road.axis",
            "the distance channel (without road.axis the axis is the time base)",
            "nothing",
        )
    unit, height_scale = reader.unit(road, "unit", "road.unit", LENGTH_UNITS)
    return RoadSource(
        source=spec,
        axis=axis,
        axis_is_time=axis_is_time,
        axis_scale=axis_scale,
        axis_unit=axis_unit,
        unit=unit,
        height_scale_m=height_scale,
        tracks=reader.channels(road["tracks"], "road.tracks", TRACKS),
    )
