"""What a raw file holds: its channels with unit, rate and length (for ``import``), and the
CSV dialect a logger used (delimiter, decimal mark, unit row), guessed from its first lines."""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.errors import InputError
from pipeline.io.sources import FORMATS, CsvOptions, canonical_unit
from pipeline.io.timestamps import looks_like_iso8601, parse_iso8601

_TIME_NAME = re.compile(r"^(time|t|zeit|timestamp|time_s|time_ms|t_s)(\b|_|\[|$)", re.IGNORECASE)
_UNIT_SUFFIX = re.compile(r"[_\s\[(]([A-Za-z/°µ]+)[\])]?$")


@dataclass(frozen=True)
class ChannelInfo:
    """One channel of a file: ``group`` (MDF group index, TDMS group, None for a table),
    ``name``, ``unit`` (as the file gives it, or guessed from a name suffix like ``_mm``),
    ``rate_hz`` (NaN when unknown), ``length`` (samples) and ``time`` (its axis)."""

    group: str | None
    name: str
    unit: str
    rate_hz: float
    length: int
    time: str | None


@dataclass(frozen=True)
class FileInventory:
    path: Path
    format: str
    channels: list[ChannelInfo]
    csv: CsvOptions | None = None
    time_column: str | None = None
    start_date: str | None = None
    #: ``iso8601`` when the time column holds ISO 8601 text timestamps, else ``number``
    time_format: str = "number"


def unit_from_name(name: str) -> str:
    """A unit told by a column name's suffix (``speed_kmh`` -> km/h), else ''."""
    match = _UNIT_SUFFIX.search(name)
    if not match:
        return ""
    text = match.group(1)
    known = {"kmh": "km/h", "mps": "m/s", "V": "V", "mV": "mV", "mm": "mm", "m": "m"}
    if text in known:
        return known[text]
    return canonical_unit(text) or ""


def _rate(time: np.ndarray) -> float:
    steps = np.diff(np.asarray(time, dtype=float))
    steps = steps[np.isfinite(steps) & (steps > 0)]
    return 1.0 / float(np.median(steps)) if steps.size else float("nan")


def sniff_csv(path: Path) -> CsvOptions:
    """Delimiter, decimal mark and unit row of a CSV, from its first lines."""
    raw = path.read_bytes()[:65536]
    try:
        text = raw.decode("utf-8-sig")
        encoding = "utf-8"
    except UnicodeDecodeError:
        text, encoding = raw.decode("latin-1"), "latin-1"
    lines = [line for line in text.splitlines() if line.strip()][:20]
    if not lines:
        raise InputError(str(path), "line 1", "a header row", "an empty file")
    comment = "#" if lines[0].lstrip().startswith("#") else None
    body = [line for line in lines if not (comment and line.lstrip().startswith(comment))]
    counts = {d: min(line.count(d) for line in body[:5]) for d in ",;\t|"}
    delimiter = max(counts, key=lambda d: counts[d]) if max(counts.values()) else ","
    header_line = text.splitlines().index(body[0]) + 1
    decimal = "."
    if delimiter != "," and any(re.search(r"\d,\d", line) for line in body[1:]):
        decimal = ","
    units_line = None
    if len(body) > 2:
        second = next(csv.reader([body[1]], delimiter=delimiter))
        numeric = sum(_is_number(f, decimal) for f in second)
        if numeric == 0 and any(f.strip() for f in second):
            units_line = text.splitlines().index(body[1]) + 1
    return CsvOptions(
        delimiter=delimiter,
        decimal=decimal,
        header_line=header_line,
        units_line=units_line,
        comment=comment,
        encoding=encoding,
    )


def _is_number(text: str, decimal: str) -> bool:
    try:
        float(text.strip().replace(decimal, "."))
    except ValueError:
        return False
    return True


def inventory(path: str | Path) -> FileInventory:
    """List the channels of a CSV, Parquet, MDF or TDMS file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "", "an existing file", "no such file")
    fmt = FORMATS.get(path.suffix.lower())
    if fmt in ("csv", "parquet"):
        return _table_inventory(path, fmt)
    if fmt == "mdf":
        return _mdf_inventory(path)
    if fmt == "tdms":
        return _tdms_inventory(path)
    raise InputError(
        str(path), "file name", "a .csv, .parquet, .mf4/.mdf/.dat or .tdms file", repr(path.suffix)
    )


def _table_inventory(path: Path, fmt: str) -> FileInventory:
    from pipeline.io.tables import read_columns

    if fmt == "csv":
        options = sniff_csv(path)
        text = path.read_bytes().decode(options.encoding, "replace").splitlines()
        header = next(csv.reader([text[options.header_line - 1]], delimiter=options.delimiter))
        units: dict[str, str] = {}
        if options.units_line:
            row = next(csv.reader([text[options.units_line - 1]], delimiter=options.delimiter))
            units = dict(zip(header, (u.strip() for u in row), strict=False))
    else:
        import pyarrow.parquet as pq

        options = None
        schema = pq.read_schema(path)
        header = schema.names
        units = {
            f.name: (f.metadata or {}).get(b"unit", b"").decode("utf-8", "replace") for f in schema
        }
    time = next((h for h in header if _TIME_NAME.match(h)), header[0])
    columns = read_columns(path, header, allow_missing=True, options=options, text=(time,))
    cells = columns.values[time]
    time_format = "number"
    if cells.size and looks_like_iso8601(str(cells[0])):
        time_format = "iso8601"
        times = parse_iso8601(
            cells, source=str(path), column=time, rows=columns.rows, key="time_format"
        )
    else:
        times = read_columns(path, [time], allow_missing=True, options=options).values[time]
    rate = _rate(times)
    length = len(times)
    channels = [
        ChannelInfo(None, h, units.get(h) or unit_from_name(h), rate, length, time)
        for h in header
        if h != time
    ]
    return FileInventory(path, fmt, channels, options, time, time_format=time_format)


def _mdf_inventory(path: Path) -> FileInventory:
    from pipeline.io.sources import _open_mdf

    mdf = _open_mdf(path)
    channels = []
    try:
        for index, group in enumerate(mdf.groups):
            master = mdf.get_master(index)
            rate = _rate(master) if len(master) > 1 else float("nan")
            label = str(group.channel_group.comment or group.channel_group.acq_name or index)
            master_index = mdf.masters_db.get(index)
            for position, channel in enumerate(group.channels):
                if position == master_index or not channel.name:
                    continue
                channels.append(
                    ChannelInfo(label, channel.name, channel.unit or "", rate, len(master), None)
                )
        start = mdf.header.start_time.date().isoformat()
    finally:
        mdf.close()
    return FileInventory(path, "mdf", channels, start_date=start)


def _tdms_inventory(path: Path) -> FileInventory:
    from nptdms import TdmsFile

    channels = []
    with TdmsFile.open(path) as tdms:
        for group in tdms.groups():
            objs = group.channels()
            time_obj = next((c for c in objs if _TIME_NAME.match(c.name)), None)
            for obj in objs:
                if obj is time_obj:
                    continue
                props = obj.properties
                if "wf_increment" in props:
                    rate, time = 1.0 / float(props["wf_increment"]), None
                elif time_obj is not None:
                    rate, time = _rate(time_obj[:]), f"{group.name}/{time_obj.name}"
                else:
                    rate, time = float("nan"), None
                unit = str(props.get("unit_string", props.get("unit", "")))
                channels.append(
                    ChannelInfo(group.name, f"{group.name}/{obj.name}", unit, rate, len(obj), time)
                )
    return FileInventory(path, "tdms", channels)


def format_inventory(inv: FileInventory) -> str:
    """The channel list of one file as text lines."""
    frame = pd.DataFrame(
        [
            {
                "group": c.group or "",
                "channel": c.name,
                "unit": c.unit,
                "rate_Hz": f"{c.rate_hz:.6g}",
                "samples": c.length,
            }
            for c in inv.channels
        ]
    )
    head = f"{inv.path.name} ({inv.format}, {len(inv.channels)} channels)"
    if inv.time_column:
        head += f", axis column {inv.time_column}"
        if not _TIME_NAME.match(inv.time_column):
            head += " (rate per axis unit)"
    return head + "\n" + (frame.to_string(index=False) if len(frame) else "  (no channels)")
