"""One source of a drive (strain, speed, road): its channels on one time base, from CSV,
Parquet, ASAM MDF 3/4 (asammdf) or NI TDMS (npTDMS), with one-line errors.

A *source* is a file plus the drive.yaml keys that say how to read it; its channels are read
by name, each with its own gain, offset and sign, and share one time (or distance) axis:

- CSV / Parquet: ``time`` names the column of the axis; rows are the samples.
- MDF: channels are found by name in any channel group (``group`` picks one when a name occurs
  in several); the axis is the group's master channel (s) unless ``time`` names a channel.
  Channels are read one at a time, so a large file is never loaded whole.
- TDMS: channels are ``group/channel`` (or ``channel`` with ``group``); the axis is a ``time``
  channel of the group, else the waveform timing (``wf_start_offset``, ``wf_increment``).

Units found in the file (MDF channel units, TDMS ``unit_string``, a CSV unit row, a Parquet
field's ``unit``) are checked against the unit drive.yaml declares: a known unit that differs is
refused, naming the key to fix. Rows of MDF and TDMS channels are named by their 0-based sample
index, like Parquet rows.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.io.timestamps import parse_iso8601

FORMATS: dict[str, str] = {
    ".csv": "csv",
    ".txt": "csv",
    ".parquet": "parquet",
    ".pq": "parquet",
    ".mf4": "mdf",
    ".mdf": "mdf",
    ".dat": "mdf",
    ".tdms": "tdms",
    ".erd": "erd",
}

#: Spellings of units found in loggers' files -> the spelling drive.yaml uses.
UNIT_ALIASES: dict[str, str] = {
    "v": "V",
    "volt": "V",
    "volts": "V",
    "mv": "mV",
    "millivolt": "mV",
    "km/h": "km/h",
    "kmh": "km/h",
    "kph": "km/h",
    "km/hr": "km/h",
    "km h-1": "km/h",
    "m/s": "m/s",
    "mps": "m/s",
    "m s-1": "m/s",
    "m/sec": "m/s",
    "mph": "mph",
    "s": "s",
    "sec": "s",
    "ms": "ms",
    "us": "us",
    "µs": "us",
    "ns": "ns",
    "m": "m",
    "mm": "mm",
    "ft": "ft",
    "in": "in",
    "deg": "deg",
    "°": "deg",
    "degree": "deg",
    "degrees": "deg",
    "rad": "rad",
    "radian": "rad",
    "radians": "rad",
}


def canonical_unit(text: str | None) -> str | None:
    """The drive.yaml spelling of a unit found in a file, or None when unknown or empty."""
    if text is None:
        return None
    key = str(text).strip().strip("[]()").strip().lower()
    return UNIT_ALIASES.get(key) if key else None


@dataclass(frozen=True)
class CsvOptions:
    """How a logger wrote its CSV (drive.yaml ``<source>.csv``); line numbers are 1-based."""

    delimiter: str = ","
    decimal: str = "."
    header_line: int = 1
    units_line: int | None = None
    data_line: int | None = None
    comment: str | None = None
    encoding: str = "utf-8"

    @property
    def first_data_line(self) -> int:
        if self.data_line is not None:
            return self.data_line
        return max(self.header_line, self.units_line or 0) + 1


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: its name in the file and the linear correction ``sign * (gain * x + offset)``
    applied before the declared unit is converted to SI."""

    name: str
    key: str
    gain: float = 1.0
    offset: float = 0.0
    sign: float = 1.0

    def apply(self, values: np.ndarray) -> np.ndarray:
        if self.gain == 1.0 and self.offset == 0.0 and self.sign == 1.0:
            return values
        return self.sign * (self.gain * values + self.offset)


@dataclass(frozen=True)
class SourceSpec:
    """Where and how one source is read (the common keys of a drive.yaml source section)."""

    key: str
    file: Path
    format: str
    yaml: str
    time: str | None = None
    time_scale_s: float = 1.0
    time_unit: str = "s"
    time_offset_s: float = 0.0
    epoch: bool = False
    group: str | None = None
    csv: CsvOptions = field(default_factory=CsvOptions)
    #: ``number`` (times in ``time_unit``) or ``iso8601`` (text timestamps, epoch implied)
    time_format: str = "number"
    #: Seconds east of UTC of ISO 8601 timestamps written without a zone (``time_zone``).
    time_zone_s: float = 0.0


@dataclass
class SourceData:
    """The channels of one source on their shared axis.

    ``axis`` is in the file's unit times ``time_scale_s`` for a time axis (s; absolute Unix
    seconds when the source is ``epoch``, before the time offset), raw for a distance column.
    ``rows`` turns a sample index into the row named in errors: an int added to it, or an
    array of CSV line numbers. ``units`` holds the unit the file gives per channel (or None).
    """

    axis: np.ndarray
    values: dict[str, np.ndarray]
    units: dict[str, str | None]
    rows: int | np.ndarray
    axis_name: str
    #: Per channel with any, the samples an MDF file marks invalid (its invalidation bits);
    #: their values are NaN.
    invalid: dict[str, np.ndarray] = field(default_factory=dict)


def row_name(rows: int | np.ndarray, index: int) -> int:
    """The row number of sample ``index`` given a :class:`SourceData` ``rows``."""
    if isinstance(rows, np.ndarray):
        return int(rows[index])
    return int(index) + rows


def check_unit(
    spec: SourceSpec, channel: ChannelSpec, found: str | None, declared: str, unit_key: str
) -> None:
    """Refuse a unit in the file's metadata that differs from the declared one."""
    canonical = canonical_unit(found)
    if canonical is None or canonical == declared:
        return
    raise InputError(
        str(spec.file),
        f"channel {channel.name}",
        f"the unit {declared!r} that {spec.yaml} key {unit_key} declares",
        f"{found!r} in the file's channel metadata (set {unit_key}: {canonical}, "
        "or fix the logger's scaling)",
    )


def read_source(
    spec: SourceSpec, channels: list[ChannelSpec], *, allow_missing: bool = False
) -> SourceData:
    """Read the axis and ``channels`` of one source (values corrected by gain/offset/sign)."""
    if not spec.file.is_file():
        raise InputError(str(spec.file), "", "an existing file", "no such file")
    if spec.format in ("csv", "parquet"):
        data = _read_table(spec, channels, allow_missing)
    elif spec.format == "mdf":
        data = _read_mdf(spec, channels)
    elif spec.format == "tdms":
        data = _read_tdms(spec, channels)
    else:  # pragma: no cover - drive.yaml reading refuses other formats
        raise ValueError(spec.format)
    for channel in channels:
        data.values[channel.name] = channel.apply(data.values[channel.name])
    return data


def _read_table(spec: SourceSpec, channels: list[ChannelSpec], allow_missing: bool) -> SourceData:
    from pipeline.io.tables import read_columns

    if spec.time is None:
        raise InputError(
            spec.yaml, f"key {spec.key}.time", "the name of the time column", "nothing"
        )
    names = [spec.time, *(c.name for c in channels if c.name != spec.time)]
    iso = spec.time_format == "iso8601"
    table = read_columns(
        spec.file,
        names,
        allow_missing=allow_missing,
        options=spec.csv,
        text=(spec.time,) if iso else (),
    )
    values = {c.name: table.values[c.name] for c in channels}
    if iso:
        axis = parse_iso8601(
            table.values[spec.time],
            source=str(spec.file),
            column=spec.time,
            rows=table.rows,
            key=f"{spec.key}.time_format",
            zone_s=spec.time_zone_s,
        )
    else:
        axis = table.values[spec.time] * spec.time_scale_s
    return SourceData(
        axis=axis,
        values=values,
        units={c.name: table.units.get(c.name) for c in channels},
        rows=table.rows,
        axis_name=spec.time,
    )


def _same_axis(spec: SourceSpec, first: str, axis: np.ndarray, name: str, other: np.ndarray):
    if other.shape != axis.shape or not np.allclose(other, axis, rtol=0, atol=1e-9):
        raise InputError(
            str(spec.file),
            f"channel {name}",
            f"the time base of channel {first} ({axis.size} samples), as the channels of "
            f"{spec.yaml} key {spec.key} share one",
            f"{other.size} samples from {other[0]:.6g} s (another group or rate: give it its "
            "own source)",
        )


def _mdf_location(spec: SourceSpec, mdf, name: str, key: str) -> tuple[int, int]:
    found = mdf.channels_db.get(name)
    if not found:
        names = sorted({n for n in mdf.channels_db if not n.startswith("$")})
        raise InputError(
            str(spec.file),
            f"channel {name}",
            f"a channel named {name} ({spec.yaml} key {key})",
            f"channels {names[:20]}{' ...' if len(names) > 20 else ''}",
        )
    if spec.group is not None:
        chosen = [(g, i) for g, i in found if _mdf_group_matches(mdf, g, spec.group)]
        if not chosen:
            raise InputError(
                str(spec.file),
                f"channel {name}",
                f"a channel in group {spec.group} ({spec.yaml} key {spec.key}.group)",
                f"it in groups {[g for g, _ in found]}",
            )
        found = chosen
    if len(found) > 1:
        raise InputError(
            str(spec.file),
            f"channel {name}",
            "a channel name found in one channel group",
            f"it in groups {[g for g, _ in found]} (set {spec.yaml} key {spec.key}.group)",
        )
    return found[0]


def _mdf_group_matches(mdf, index: int, group: str) -> bool:
    if str(index) == str(group):
        return True
    cg = mdf.groups[index].channel_group
    names = {str(getattr(cg, "acq_name", "") or ""), str(getattr(cg, "comment", "") or "")}
    return str(group) in names


def _open_mdf(path: Path):
    from asammdf import MDF

    try:
        return MDF(path)
    except Exception as error:  # asammdf raises many types for a damaged file
        raise InputError(
            str(path), "", "an ASAM MDF 3/4 file", str(error).splitlines()[0][:200]
        ) from None


def _read_mdf(spec: SourceSpec, channels: list[ChannelSpec]) -> SourceData:
    mdf = _open_mdf(spec.file)
    try:
        axis: np.ndarray | None = None
        values: dict[str, np.ndarray] = {}
        units: dict[str, str | None] = {}
        invalid: dict[str, np.ndarray] = {}
        first = ""
        for channel in channels:
            group, index = _mdf_location(spec, mdf, channel.name, channel.key)
            # asammdf drops invalid samples by default, which would shift the time base:
            # keep every sample and its invalidation bit, the value made missing
            signal = mdf.get(channel.name, group=group, index=index, ignore_invalidation_bits=True)
            samples = np.asarray(signal.samples)
            if samples.dtype.kind not in "fiub":
                raise InputError(
                    str(spec.file), f"channel {channel.name}", "numeric samples", str(samples.dtype)
                )
            values[channel.name] = samples.astype(float)
            if signal.invalidation_bits is not None:
                bits = np.asarray(signal.invalidation_bits, dtype=bool)
                if bits.any():
                    values[channel.name][bits] = np.nan
                    invalid[channel.name] = bits
            units[channel.name] = signal.unit
            if spec.time is not None:
                tg, ti = _mdf_location(spec, mdf, spec.time, f"{spec.key}.time")
                time = mdf.get(spec.time, group=tg, index=ti, ignore_invalidation_bits=True)
                bits = time.invalidation_bits
                time = np.asarray(time.samples, dtype=float)
                if bits is not None:
                    time[np.asarray(bits, dtype=bool)] = np.nan  # refused by row
                time = time * spec.time_scale_s
            else:
                time = np.asarray(signal.timestamps, dtype=float)
            if axis is None:
                axis, first = time, channel.name
            else:
                _same_axis(spec, first, axis, channel.name, time)
            del signal
        if spec.epoch and spec.time is None:
            start = mdf.header.start_time
            axis = axis + start.astimezone(dt.UTC).timestamp()
    finally:
        mdf.close()
    return SourceData(axis, values, units, 0, spec.time or "master time", invalid)


def _tdms_channel(spec: SourceSpec, tdms, name: str, key: str):
    if spec.group is not None and "/" not in name:
        group_name, channel_name = spec.group, name
    elif "/" in name:
        group_name, channel_name = name.split("/", 1)
    else:
        raise InputError(
            spec.yaml,
            f"key {key}",
            f"a TDMS channel as group/channel (or set {spec.key}.group)",
            repr(name),
        )
    groups = {g.name: g for g in tdms.groups()}
    if group_name not in groups:
        raise InputError(
            str(spec.file), f"group {group_name}", "a group of the file", f"groups {sorted(groups)}"
        )
    names = [c.name for c in groups[group_name].channels()]
    if channel_name not in names:
        raise InputError(
            str(spec.file),
            f"channel {group_name}/{channel_name}",
            f"a channel of group {group_name} ({spec.yaml} key {key})",
            f"channels {names}",
        )
    return groups[group_name][channel_name]


def _read_tdms(spec: SourceSpec, channels: list[ChannelSpec]) -> SourceData:
    from nptdms import TdmsFile

    try:
        tdms = TdmsFile.open(spec.file)
    except Exception as error:  # npTDMS raises ValueError/KeyError/... for a damaged file
        raise InputError(
            str(spec.file), "", "an NI TDMS file", str(error).splitlines()[0][:200]
        ) from None
    try:
        axis: np.ndarray | None = None
        values: dict[str, np.ndarray] = {}
        units: dict[str, str | None] = {}
        first = ""
        for channel in channels:
            obj = _tdms_channel(spec, tdms, channel.name, channel.key)
            samples = np.asarray(obj[:])
            if samples.dtype.kind not in "fiub":
                raise InputError(
                    str(spec.file), f"channel {channel.name}", "numeric samples", str(samples.dtype)
                )
            values[channel.name] = samples.astype(float)
            units[channel.name] = obj.properties.get("unit_string", obj.properties.get("unit"))
            time = _tdms_time(spec, tdms, obj, channel)
            if axis is None:
                axis, first = time, channel.name
            else:
                _same_axis(spec, first, axis, channel.name, time)
    finally:
        tdms.close()
    return SourceData(axis, values, units, 0, spec.time or "waveform timing")


def _tdms_time(spec: SourceSpec, tdms, obj, channel: ChannelSpec) -> np.ndarray:
    if spec.time is not None:
        name = spec.time if "/" in spec.time else f"{obj.group_name}/{spec.time}"
        time_obj = _tdms_channel(spec, tdms, name, f"{spec.key}.time")
        return np.asarray(time_obj[:], dtype=float) * spec.time_scale_s
    props = obj.properties
    if "wf_increment" not in props:
        raise InputError(
            str(spec.file),
            f"channel {channel.name}",
            f"waveform timing (wf_increment) or a time channel ({spec.yaml} key {spec.key}.time)",
            "neither",
        )
    increment = float(props["wf_increment"])
    start = float(props.get("wf_start_offset", 0.0))
    time = start + increment * np.arange(len(obj), dtype=float)
    if spec.epoch:
        stamp = props.get("wf_start_time")
        if stamp is None:
            raise InputError(
                str(spec.file),
                f"channel {channel.name}",
                f"a wf_start_time property ({spec.yaml} key {spec.key}.epoch is true)",
                "none",
            )
        seconds = np.datetime64(stamp, "ns").astype("int64") / 1e9
        time = time + float(seconds)
    return time
