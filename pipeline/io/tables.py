"""Reading numeric columns from raw CSV and Parquet files, with one-line errors.

Errors name the file, the row (1-based line number in a CSV, counting the header as line 1, or
0-based row index in a Parquet file) or the column, what was expected and what was found.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.errors import InputError
from pipeline.io.sources import CsvOptions, canonical_unit
from pipeline.io.timestamps import looks_like_iso8601

#: Cell texts read as a missing value, like an empty cell.
MISSING_TOKENS: tuple[str, ...] = ("", "NaN", "nan", "NAN", "NA", "N/A")

_DECIMAL_COMMA = re.compile(r"^\s*[-+]?\d+,\d+\s*$")


def decode_utf8(data: bytes, source: str) -> str:
    """Decode ``data`` as UTF-8 (a BOM is dropped); InputError naming the line of a bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        column = error.start - (data.rfind(b"\n", 0, error.start) + 1) + 1
        raise InputError(
            source,
            f"line {line}, character {column}",
            "UTF-8 text",
            f"the byte 0x{data[error.start]:02x}",
        ) from None


def _check_field_counts(
    lines: list[str],
    numbers: np.ndarray,
    header: list[str],
    source: str,
    delimiter: str,
    ends_in_newline: bool,
    n_lines: int,
) -> None:
    """Every data row has as many fields as the header (catches truncation, decimal commas)."""
    if any('"' in line for line in lines):
        counts = [len(row) for row in csv.reader(lines, delimiter=delimiter)]
    else:
        counts = [line.count(delimiter) + 1 for line in lines]
    expected = len(header)
    for number, count, line in zip(numbers.tolist(), counts, lines, strict=True):
        if count == expected:
            continue
        if count < expected:
            last = number == n_lines and not ends_in_newline
            hint = " (the file ends inside this row: truncated?)" if last else ""
        else:
            hint = " (decimal commas?)" if delimiter == "," and re.search(r"\d,\d", line) else ""
        raise InputError(
            source, f"row {number}", f"{expected} fields like the header", f"{count}{hint}"
        )


def _csv_header(lines: list[str], text: str, source: str, number: int, delimiter: str):
    first = lines[number - 1] if number <= len(lines) else ""
    if not first.strip():
        found = "an empty file" if not text.strip() else "an empty line"
        raise InputError(source, f"line {number}", "a header row", found)
    return next(csv.reader([first], delimiter=delimiter))


@dataclass
class Columns:
    """Numeric columns read from a table file.

    ``rows`` names each sample's row in errors: an array of CSV line numbers (the header is
    line 1), or 0 for a Parquet file (0-based row index added to it). ``units`` holds the unit
    the file gives per column (a CSV unit row, a Parquet field's ``unit``), if any.
    """

    values: dict[str, np.ndarray]
    units: dict[str, str]
    rows: int | np.ndarray


def read_numeric_columns(
    path: str | Path, columns: list[str], *, allow_missing: bool = False
) -> dict[str, np.ndarray]:
    """Read ``columns`` of a comma-separated CSV or a Parquet file as float64 arrays
    (:func:`read_columns` with the default CSV options)."""
    return read_columns(path, columns, allow_missing=allow_missing).values


def read_columns(
    path: str | Path,
    columns: list[str],
    *,
    allow_missing: bool = False,
    options: CsvOptions | None = None,
    text: tuple[str, ...] = (),
) -> Columns:
    """Read ``columns`` of a CSV or Parquet file as float64 arrays.

    Parameters
    ----------
    path : path
        ``.csv`` (``.txt``) or ``.parquet`` file.
    columns : list of str
        Columns required, in any order; other columns are ignored.
    allow_missing : bool
        Whether empty cells (NaN) are allowed; they stay NaN for the caller to count. Infinite
        values and text are always errors.
    options : CsvOptions, optional
        Delimiter, decimal mark, header/unit/data lines, comment prefix and encoding of a CSV.
    text : tuple of str
        Columns returned as their text (object arrays, e.g. ISO 8601 timestamps), unconverted.

    Returns
    -------
    Columns
        ``values``: dict of str to ndarray, shape (n,).
    """
    path = Path(path)
    options = options or CsvOptions()
    if not path.is_file():
        raise InputError(str(path), "", "an existing file", "no such file")
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt"):
        frame, rows, units = _read_csv(path, columns, options)
    elif suffix in (".parquet", ".pq"):
        frame, units = _read_parquet(path, columns)
        rows = 0
    else:
        raise InputError(str(path), "file name", "a .csv or .parquet file", repr(path.suffix))
    if len(frame) == 0:
        first = options.first_data_line if suffix != ".parquet" else 2
        raise InputError(str(path), f"line {first}", "at least one data row", "none")

    def name(index: int) -> int:
        return int(rows[index]) if isinstance(rows, np.ndarray) else index + rows

    out: dict[str, np.ndarray] = {}
    for column in columns:
        raw = frame[column]
        if column in text:
            out[column] = raw.to_numpy(dtype=object)
            continue
        text_values = raw
        if options.decimal != "." and not pd.api.types.is_numeric_dtype(raw):
            text_values = raw.str.replace(options.decimal, ".", regex=False)
        values = pd.to_numeric(text_values, errors="coerce").to_numpy(dtype=float)
        bad_text = np.isnan(values) & raw.notna().to_numpy() & (raw.astype(str).str.strip() != "")
        if bad_text.any():
            row = int(np.argmax(bad_text))
            cell = str(raw.iloc[row])
            hint = ""
            if options.decimal == "." and _DECIMAL_COMMA.match(cell):
                hint = " (a decimal comma? set csv.decimal in drive.yaml)"
            elif looks_like_iso8601(cell):
                hint = " (ISO 8601 text? set the source's time_format: iso8601 in drive.yaml)"
            elif suffix in (".csv", ".txt") and row == 0 and canonical_unit(cell) is not None:
                line = name(row)
                hint = f" (a unit row? set csv.units_line: {line} in drive.yaml)"
            raise InputError(
                str(path),
                f"row {name(row)}, column {column}",
                "a number",
                f"{cell!r}{hint}",
            )
        if np.isinf(values).any():
            row = int(np.argmax(np.isinf(values)))
            raise InputError(
                str(path),
                f"row {name(row)}, column {column}",
                "a finite number",
                repr(str(raw.iloc[row])),
            )
        if not allow_missing and np.isnan(values).any():
            row = int(np.argmax(np.isnan(values)))
            raise InputError(
                str(path),
                f"row {name(row)}, column {column}",
                "a number",
                "a missing value (an empty cell or NaN)",
            )
        out[column] = values
    return Columns(out, units, rows)


def _decode(data: bytes, source: str, encoding: str) -> str:
    if encoding.lower().replace("_", "-") in ("utf-8", "utf8", "utf-8-sig"):
        return decode_utf8(data, source)
    try:
        return data.decode(encoding)
    except LookupError:
        raise InputError(source, "encoding", "a known text encoding", repr(encoding)) from None
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise InputError(
            source, f"line {line}", f"{encoding} text", f"the byte 0x{data[error.start]:02x}"
        ) from None


def _read_csv(
    path: Path, columns: list[str], options: CsvOptions
) -> tuple[pd.DataFrame, np.ndarray, dict[str, str]]:
    source = str(path)
    text = _decode(path.read_bytes(), source, options.encoding)
    lines = text.splitlines()
    delimiter = options.delimiter
    header = _csv_header(lines, text, source, options.header_line, delimiter)
    if len(set(header)) != len(header):
        dup = next(c for c in header if header.count(c) > 1)
        raise InputError(source, f"column {dup}", "unique column names", "a duplicate")
    missing = [c for c in columns if c not in header]
    if missing:
        hint = ""
        if len(header) == 1:
            seps = [sep for sep in ",;\t|" if sep in header[0] and sep != delimiter]
            if seps:
                hint = (
                    f" (a single column: is the delimiter {seps[0]!r} instead of "
                    f"{delimiter!r}? set csv.delimiter in drive.yaml)"
                )
        raise InputError(
            source,
            f"column {missing[0]}",
            f"a column named {missing[0]}",
            f"columns {header}{hint}",
        )
    units: dict[str, str] = {}
    if options.units_line is not None and options.units_line <= len(lines):
        row = next(csv.reader([lines[options.units_line - 1]], delimiter=delimiter), [])
        units = {h: u.strip() for h, u in zip(header, row, strict=False) if u.strip()}
    comment = options.comment
    first = options.first_data_line
    # line numbers of the lines that are not data (blank, comments); usually none
    skipped = [
        number
        for number, line in enumerate(lines[first - 1 :], start=first)
        if not line.strip() or (comment and line.lstrip().startswith(comment))
    ]
    rows = np.arange(first, len(lines) + 1, dtype=np.int64)
    if skipped:
        rows = np.setdiff1d(rows, np.asarray(skipped, dtype=np.int64))
        kept = [lines[number - 1] for number in rows.tolist()]
    else:
        kept = lines[first - 1 :]
    _check_field_counts(
        kept, rows, header, source, delimiter, text.endswith(("\n", "\r")), len(lines)
    )
    if options.header_line == 1 and len(kept) == len(lines) - 1:
        body = text  # every line after the header is a data row: parse the text as it is
    else:
        body = "\n".join([lines[options.header_line - 1], *kept])
    del lines, kept
    try:
        frame = pd.read_csv(
            io.StringIO(body),
            sep=delimiter,
            usecols=columns,
            dtype=str,
            keep_default_na=False,
            na_values=list(MISSING_TOKENS),
            skip_blank_lines=False,
        )
    except pd.errors.ParserError as error:
        raise InputError(source, "", "a well-formed CSV", str(error).splitlines()[0]) from None
    return frame, rows, units


def _read_parquet(path: Path, columns: list[str]) -> pd.DataFrame:
    try:
        schema = pq.read_schema(path)
    except (pa.ArrowInvalid, OSError) as error:
        raise InputError(str(path), "", "a Parquet file", str(error).splitlines()[0]) from None
    missing = [c for c in columns if c not in schema.names]
    if missing:
        raise InputError(
            str(path),
            f"column {missing[0]}",
            f"a column named {missing[0]}",
            f"columns {schema.names}",
        )
    try:
        table = pq.read_table(path, columns=columns)
    except (pa.ArrowException, OSError) as error:
        raise InputError(
            str(path), "", "a readable Parquet file", str(error).splitlines()[0]
        ) from None
    units = {}
    for name in columns:
        meta = schema.field(name).metadata or {}
        if b"unit" in meta:
            units[name] = meta[b"unit"].decode("utf-8", "replace")
    return table.to_pandas(), units
