"""The long ``simulated`` table read one combination at a time, by its rows.

The simulate stage writes each (model, tyre model, car) as one run of consecutive rows. A
filtered read (``read_table(..., filters=...)``) decodes and tests the three key columns of
every row group it touches, about a second per 10^6 rows; :class:`CombinationRows` finds the
runs once - from the key columns' statistics where a row group holds one combination (as the
simulate stage writes them), else from their dictionary indices - and then reads only the
wanted columns of the row groups a run spans. The frames are the filtered read's (same rows,
order, dtypes and values); a combination that is not one run is read by the filter.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from pipeline import schema
from pipeline.io.parquet import read_table, release_arrow_memory

Key = tuple[str, str, str | None]


def write_options(columns: list[str]) -> dict:
    """Parquet encodings of a ``simulated`` table with ``columns``: dictionaries only for the
    key and section columns (few distinct values), the float columns byte-stream-split
    (a dictionary of millions of distinct loads is built and then dropped by the writer;
    split bytes compress better). The values read back are the same."""
    keys = [schema.MODEL, schema.TYRE_MODEL, schema.VEHICLE, schema.SECTION_ID]
    floats = [c for c in columns if c in (schema.TIME, schema.DISTANCE) or c.endswith("_load_N")]
    return {
        "use_dictionary": [c for c in keys if c in columns],
        "column_encoding": {c: "BYTE_STREAM_SPLIT" for c in floats},
    }


def _constant_key(group, positions: list[int], n: int) -> tuple | None:
    """The key values of a row group (its ``pq`` metadata) in which every key column at
    ``positions`` holds one value in all ``n`` rows, by the column statistics (min == max,
    no nulls); None where the statistics do not say so (the group is then decoded)."""
    values = []
    for i in positions:
        stats = group.column(i).statistics
        if (
            stats is None
            or not stats.has_min_max
            or stats.null_count != 0
            or stats.num_values != n
            or stats.min != stats.max
        ):
            return None
        values.append(stats.min)
    return tuple(values)


class CombinationRows:
    """Row runs of each (model, tyre model, vehicle) of a ``simulated`` table at ``path``.

    ``vehicle`` is None in a table without the column.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        file = pq.ParquetFile(self.path)
        names = file.schema_arrow.names
        self.has_vehicle = schema.VEHICLE in names
        keys = [schema.MODEL, schema.TYRE_MODEL] + ([schema.VEHICLE] if self.has_vehicle else [])
        self._offsets = np.cumsum(
            [0] + [file.metadata.row_group(g).num_rows for g in range(file.num_row_groups)]
        )
        self._runs: dict[Key, list[tuple[int, int]]] = {}
        self._order: list[Key] = []
        keyed = pq.ParquetFile(self.path, read_dictionary=keys)
        positions = [names.index(name) for name in keys]
        last: list | None = None
        for group in range(keyed.num_row_groups):
            n, offset = file.metadata.row_group(group).num_rows, int(self._offsets[group])
            if n == 0:
                continue
            constant = _constant_key(file.metadata.row_group(group), positions, n)
            if constant is not None:  # one key in the whole group: nothing to decode
                starts, stops = [0], [n]
                columns = [(np.zeros(1, dtype=np.int64), [value]) for value in constant]
                last = self._extend(last, starts, stops, columns, offset)
                continue
            table = keyed.read_row_group(group, columns=keys)
            change = np.zeros(n, dtype=bool)
            change[0] = True
            columns = []
            for name in keys:
                array = table.column(name).combine_chunks()
                if array.null_count:
                    raise ValueError(f"{self.path}: empty {name} cells")
                indices = array.indices.to_numpy(zero_copy_only=False)
                change[1:] |= indices[1:] != indices[:-1]
                columns.append((indices, array.dictionary.to_pylist()))
            starts = np.flatnonzero(change)
            stops = np.append(starts[1:], n)
            last = self._extend(last, starts.tolist(), stops.tolist(), columns, offset)
        if last is not None:
            self._add(*last)

    def _extend(self, last: list | None, starts, stops, columns, offset: int) -> list | None:
        """Add the runs ``starts[i]:stops[i]`` of one row group (rows from ``offset``; their
        keys from ``columns``: (dictionary indices, values) per key column), continuing the
        open run ``last`` ([key, start, stop]) where the key goes on; the new open run."""
        for start, stop in zip(starts, stops, strict=True):
            key = tuple(values[indices[start]] for indices, values in columns)
            if not self.has_vehicle:
                key = (*key, None)
            if last is not None and last[0] == key and last[2] == offset + start:
                last[2] = offset + stop
                continue
            if last is not None:
                self._add(*last)
            last = [key, offset + start, offset + stop]
        return last

    def _add(self, key: Key, start: int, stop: int) -> None:
        if key not in self._runs:
            self._runs[key] = []
            self._order.append(key)
        self._runs[key].append((start, stop))

    def vehicles(self) -> list[str]:
        """The cars of the table, sorted (none: ``[]``)."""
        return sorted({key[2] for key in self._order if key[2] is not None})

    def combinations(self, vehicle: str | None = None) -> list[tuple[str, str]]:
        """The distinct (model, tyre model) of one car (of every car: ``vehicle`` None),
        sorted as :func:`pipeline.io.parquet.distinct_rows` sorts them."""
        return sorted({(m, t) for m, t, v in self._order if vehicle is None or v == vehicle})

    def read(
        self, columns: list[str], model: str, tyre_model: str, vehicle: str | None = None
    ) -> pd.DataFrame:
        """``read_table(path, columns, filters=combination_filter(model, tyre_model,
        vehicle))``: the rows of one combination (of one car, unless ``vehicle`` is None)."""
        runs = [
            run
            for (m, t, v), found in self._runs.items()
            if m == model and t == tyre_model and (vehicle is None or v == vehicle)
            for run in found
        ]
        if len(runs) != 1:  # absent, or not one run of rows: the filter decides
            filters = schema.combination_filter(model, tyre_model, vehicle)
            return read_table(self.path, columns=columns, filters=filters)
        start, stop = runs[0]
        first = int(np.searchsorted(self._offsets, start, side="right")) - 1
        last = int(np.searchsorted(self._offsets, stop, side="left")) - 1
        table = pq.ParquetFile(self.path).read_row_groups(
            list(range(first, last + 1)), columns=columns
        )
        table = table.slice(start - int(self._offsets[first]), stop - start)
        frame = table.to_pandas(split_blocks=True, self_destruct=True)
        del table
        release_arrow_memory()
        return frame
