"""ISO 8601 text timestamps (``2026-12-01T09:30:00.125+01:00``) -> Unix time in s.

A logger that writes its time column as text (drive.yaml ``<source>.time_format: iso8601``)
writes one format per column: date and time separated by ``T`` or a space, an optional
fraction of a second (``.`` or ``,``, up to 9 digits, its length may vary), and either a zone on
every row (``Z``, ``+01:00``, ``+0100``, ``+01``; offsets may change within the column, e.g. at
a daylight-saving switch) or on none (then ``time_zone`` gives it, default UTC). A row that does
not parse, or a column that mixes separators or rows with and without a zone, is refused naming
the row.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from pipeline.errors import InputError

_ISO = (
    r"^\s*(\d{4}-\d{2}-\d{2})([T ])(\d{2}:\d{2}:\d{2})(?:[.,](\d{1,9}))?"
    r"\s*(Z|[+-]\d{2}(?::?\d{2})?)?\s*$"
)
#: A zone offset as drive.yaml's ``time_zone`` gives it.
_ZONE = re.compile(r"^(?:UTC|Z|([+-])(\d{2}):?(\d{2})?)$")
EXAMPLE = "2026-12-01T09:30:00.125+01:00"
_ISO_LIKE = re.compile(r"^\s*\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}")


def looks_like_iso8601(text: str) -> bool:
    """Whether a cell starts like an ISO 8601 date and time (for hints)."""
    return bool(_ISO_LIKE.match(str(text)))


def zone_offset_s(text: str) -> float | None:
    """Seconds east of UTC of ``UTC``, ``Z``, ``+HH:MM``, ``-HHMM`` or ``+HH``; else None."""
    match = _ZONE.match(str(text).strip())
    if match is None:
        return None
    if match.group(1) is None:
        return 0.0
    hours, minutes = int(match.group(2)), int(match.group(3) or 0)
    if hours > 14 or minutes > 59:
        return None
    sign = 1.0 if match.group(1) == "+" else -1.0
    return sign * (hours * 3600.0 + minutes * 60.0)


_DAYS_IN_MONTH = np.array([31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31])


def _number(b: np.ndarray, start: int, stop: int) -> np.ndarray:
    out = np.zeros(b.shape[0], dtype=np.int64)
    for k in range(start, stop):
        out = out * 10 + (b[:, k].astype(np.int64) - 48)
    return out


def _fixed_width(cells: np.ndarray, zone_s: float) -> np.ndarray | None:
    """Unix times of a column whose cells all have the first cell's layout (the usual logger
    output), by byte arithmetic; None when any cell differs (the general path then parses it
    and names a bad row)."""
    if cells.size == 0 or not all(isinstance(c, str) for c in cells[:1]):
        return None
    first = cells[0].strip()
    match = re.match(_ISO, first)
    if match is None:
        return None
    try:
        text = cells.astype(str)
    except (TypeError, ValueError):
        return None
    width = len(first)
    if np.any(np.char.str_len(text) != width):
        return None
    try:
        b = text.astype(f"S{width}").view(np.uint8).reshape(cells.size, width)
    except (UnicodeEncodeError, ValueError):
        return None
    template = np.frombuffer(first.encode("ascii"), dtype=np.uint8)
    digit = (template >= 48) & (template <= 57)
    if np.any((b[:, ~digit] != template[~digit]).any(axis=1)):
        return None
    digits = b[:, digit]
    if np.any((digits < 48) | (digits > 57)):
        return None
    year, month, day = _number(b, 0, 4), _number(b, 5, 7), _number(b, 8, 10)
    hour, minute, second = _number(b, 11, 13), _number(b, 14, 16), _number(b, 17, 19)
    leap = (year % 4 == 0) & ((year % 100 != 0) | (year % 400 == 0))
    if np.any((month < 1) | (month > 12)):
        return None
    dim = _DAYS_IN_MONTH[month - 1] + ((month == 2) & leap)
    if np.any((day < 1) | (day > dim) | (hour > 23) | (minute > 59) | (second > 59)):
        return None
    # days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil)
    y = year - (month <= 2)
    era = np.floor_divide(y, 400)
    yoe = y - era * 400
    doy = (153 * (month + np.where(month > 2, -3, 9)) + 2) // 5 + day - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    days = era * 146097 + doe - 719468
    seconds = days * 86400 + hour * 3600 + minute * 60 + second
    fraction = np.zeros(cells.size)
    if match.group(4):
        start = match.start(4)
        n = len(match.group(4))
        fraction = _number(b, start, start + n) / 10.0**n
    if match.group(5):
        zone = slice(match.start(5), match.end(5))
        if np.any((b[:, zone] != template[zone]).any(axis=1)):
            return None  # offsets change within the column (daylight saving)
        offset = zone_offset_s(match.group(5))
        if offset is None:
            return None
    else:
        offset = zone_s
    return (seconds - offset) + fraction


def _row(rows, index: int) -> int:
    return int(rows[index]) if isinstance(rows, np.ndarray) else int(index) + int(rows)


def parse_iso8601(
    values: np.ndarray,
    *,
    source: str,
    column: str,
    rows,
    key: str,
    zone_s: float = 0.0,
) -> np.ndarray:
    """Unix time (s, float64) of ISO 8601 text timestamps.

    Parameters
    ----------
    values : ndarray of str, shape (n,)
        The column's cells; empty cells give NaN (the time-axis check refuses them by row).
    source, column, rows, key :
        File, column, row numbers (an int added to the 0-based index, or one per cell) and the
        drive.yaml key of the time format, for errors.
    zone_s : float
        Seconds east of UTC of timestamps written without a zone.

    Returns
    -------
    ndarray, shape (n,)
        Seconds since 1970-01-01 UTC; float64 resolves 0.24 us at today's epoch.
    """
    fast = _fixed_width(np.asarray(values, dtype=object), zone_s)
    if fast is not None:
        return fast
    text = pd.Series(np.asarray(values, dtype=object)).fillna("").astype(str)
    empty = (text.str.strip() == "").to_numpy()
    parts = text.str.extract(_ISO)
    bad = parts[0].isna().to_numpy() & ~empty
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            source,
            f"row {_row(rows, i)}, column {column}",
            f"an ISO 8601 timestamp like {EXAMPLE} ({key}: iso8601)",
            f"{text.iloc[i]!r} (fix the row, or set {key}: number for times as numbers)",
        )
    ok = ~empty
    if not ok.any():
        return np.full(text.size, np.nan)
    first = int(np.argmax(ok))
    separator = parts[1].to_numpy()
    zoned = parts[4].notna().to_numpy()
    mixed = ok & ((separator != separator[first]) | (zoned != zoned[first]))
    if mixed.any():
        i = int(np.argmax(mixed))
        what = "a zone" if zoned[first] else "no zone"
        raise InputError(
            source,
            f"row {_row(rows, i)}, column {column}",
            f"one timestamp format per column, like row {_row(rows, first)}'s "
            f"{text.iloc[first].strip()!r} ({what}, {separator[first]!r} before the time)",
            f"{text.iloc[i].strip()!r} (a column mixing formats: rewrite it in one format, "
            "one separator and every row with a zone or none)",
        )
    out = np.full(text.size, np.nan)
    stamp = (parts[0][ok] + "T" + parts[2][ok]).to_numpy(dtype=str)
    try:
        seconds = stamp.astype("datetime64[s]").astype(np.int64)
    except ValueError:
        seconds = None
    if seconds is None:
        for j, cell in enumerate(stamp):
            try:
                np.datetime64(cell, "s")
            except ValueError:
                i = int(np.flatnonzero(ok)[j])
                raise InputError(
                    source,
                    f"row {_row(rows, i)}, column {column}",
                    f"a valid date and time like {EXAMPLE}",
                    f"{text.iloc[i].strip()!r} (no such date or time of day)",
                ) from None
        raise InputError(source, f"column {column}", "ISO 8601 timestamps", "unreadable dates")
    fraction = parts[3][ok].fillna("").str.ljust(9, "0").astype(np.int64).to_numpy()
    if zoned[first]:
        zones = parts[4][ok].to_numpy(dtype=str)
        unique, inverse = np.unique(zones, return_inverse=True)
        offsets = [zone_offset_s(z) for z in unique]
        for z, found in zip(unique, offsets, strict=True):
            if found is None:
                i = int(np.flatnonzero(ok)[int(np.argmax(zones == z))])
                raise InputError(
                    source,
                    f"row {_row(rows, i)}, column {column}",
                    "a zone offset within +-14:00",
                    repr(text.iloc[i].strip()),
                )
        offset = np.asarray(offsets, dtype=float)[inverse]
    else:
        offset = zone_s
    out[ok] = (seconds - offset) + fraction * 1e-9
    return out
