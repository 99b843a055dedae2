"""CSV dialects as loggers write them, round-tripped: any delimiter, decimal mark, preamble,
unit row, interleaved comment lines and encoding give back the exact numbers, and a bad cell is
named by its line in the file."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.errors import InputError
from pipeline.io.sources import CsvOptions
from pipeline.io.tables import read_columns

finite = st.floats(allow_nan=False, allow_infinity=False, width=64, min_value=-1e12, max_value=1e12)


@st.composite
def dialects(draw):
    delimiter = draw(st.sampled_from([",", ";", "\t", "|"]))
    decimal = draw(st.sampled_from([".", ","])) if delimiter != "," else "."
    n_rows = draw(st.integers(1, 25))
    n_cols = draw(st.integers(1, 4))
    values = np.array(draw(st.lists(finite, min_size=n_rows * n_cols, max_size=n_rows * n_cols)))
    return {
        "delimiter": delimiter,
        "decimal": decimal,
        "preamble": draw(st.integers(0, 3)),
        "units": draw(st.booleans()),
        "comments": draw(st.lists(st.integers(0, n_rows), max_size=3)),
        "encoding": draw(st.sampled_from(["utf-8", "latin-1", "cp1252"])),
        "values": values.reshape(n_rows, n_cols),
        "bad": draw(st.none() | st.tuples(st.integers(0, n_rows - 1), st.integers(0, n_cols - 1))),
    }


def _write(path: Path, d) -> tuple[CsvOptions, list[str], dict]:
    names = [f"c{k}_V" for k in range(d["values"].shape[1])]
    lines = [f"Logger preamble {k} (Süd)" for k in range(d["preamble"])]
    lines.append(d["delimiter"].join(names))
    if d["units"]:
        lines.append(d["delimiter"].join("V" for _ in names))
    line_of_row = {}
    for i, row in enumerate(d["values"]):
        if i in d["comments"]:
            lines.append("# a comment")
        cells = [repr(float(v)).replace(".", d["decimal"]) for v in row]
        if d["bad"] is not None and d["bad"][0] == i:
            cells[d["bad"][1]] = "n/a?"
        lines.append(d["delimiter"].join(cells))
        line_of_row[i] = len(lines)
    path.write_bytes(("\n".join(lines) + "\n").encode(d["encoding"]))
    options = CsvOptions(
        delimiter=d["delimiter"],
        decimal=d["decimal"],
        header_line=d["preamble"] + 1,
        units_line=d["preamble"] + 2 if d["units"] else None,
        comment="#",
        encoding=d["encoding"],
    )
    return options, names, line_of_row


@settings(max_examples=60, deadline=None)
@given(dialects())
def test_dialect_round_trip(d):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "log.csv"
        options, names, line_of_row = _write(path, d)
        if d["bad"] is not None:
            row, col = d["bad"]
            with pytest.raises(InputError) as error:
                read_columns(path, names, options=options)
            # the first bad cell in column order is the one written
            assert f"row {line_of_row[row]}, column {names[col]}" in str(error.value)
            return
        table = read_columns(path, names, options=options)
    for k, name in enumerate(names):
        np.testing.assert_array_equal(table.values[name], d["values"][:, k])
    assert table.rows.tolist() == [line_of_row[i] for i in range(len(d["values"]))]
    if d["units"]:
        assert table.units == dict.fromkeys(names, "V")
