"""Parquet tables with the unit of every field in its metadata.

Long tables can be written a frame at a time (:class:`TableWriter`) and read a part at a time
(``filters`` and ``columns`` of :func:`read_table`, :func:`distinct_rows`), so that a stage
holds one part in memory, not the whole table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.io.atomic import atomic_path
from pipeline.schema import unit_of

#: Rows per row group: pyarrow's default for ``pq.write_table``, which :class:`TableWriter`
#: reproduces so that a streamed file is byte for byte the one ``write_table`` writes.
ROW_GROUP_ROWS = 1024 * 1024
_WRITE_OPTIONS: dict[str, Any] = {"compression": "zstd", "write_statistics": True}

#: A row filter: ``(column, op, value)`` triples, all of which must hold (pyarrow's DNF form).
Filters = Sequence[tuple[str, str, Any]]


def to_arrow(frame: pd.DataFrame, metadata: dict[str, str] | None = None) -> pa.Table:
    """Convert ``frame`` to an Arrow table with ``unit`` metadata on each field.

    The index is dropped; column order is kept as given.
    """
    table = pa.Table.from_pandas(frame, preserve_index=False)
    fields = [field.with_metadata({"unit": unit_of(field.name)}) for field in table.schema]
    schema = pa.schema(fields, metadata={k: str(v) for k, v in (metadata or {}).items()})
    return table.cast(schema)


def write_table(
    path: str | Path, frame: pd.DataFrame, metadata: dict[str, str] | None = None
) -> None:
    """Write ``frame`` to ``path`` atomically, deterministically, with units per field."""
    table = to_arrow(frame, metadata)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, row_group_size=ROW_GROUP_ROWS, **_WRITE_OPTIONS)


class TableWriter:
    """Write a table to ``path`` one frame at a time, atomically.

    The file is the one :func:`write_table` writes for the concatenation of the frames (same
    row groups, same bytes; unless :meth:`end_row_group` ends one early), while only the
    current frame and less than one row group are in memory. Every frame must have the same
    columns and dtypes. Use as a context manager: the file appears at ``path`` when the block
    ends without an exception, else ``path`` is untouched.

    Examples
    --------
    >>> with TableWriter(path) as writer:  # doctest: +SKIP
    ...     for part in parts:
    ...         writer.write(part)
    """

    def __init__(
        self,
        path: str | Path,
        metadata: dict[str, str] | None = None,
        options: dict[str, Any] | None = None,
    ) -> None:
        self._path = Path(path)
        self._metadata = metadata
        # pyarrow ParquetWriter options beyond the defaults (e.g. per-column encodings)
        self._options = _WRITE_OPTIONS | dict(options or {})
        self._atomic = None
        self._writer: pq.ParquetWriter | None = None
        self._pending: list[pa.Table] = []
        self._pending_rows = 0
        self.n_rows = 0

    def __enter__(self) -> TableWriter:
        self._atomic = atomic_path(self._path)
        self._tmp = self._atomic.__enter__()
        return self

    def write(self, frame: pd.DataFrame) -> None:
        """Append the rows of ``frame``."""
        if self._writer is None:
            # the schema (with its pandas metadata) of the first rows is the file's
            self._writer = pq.ParquetWriter(
                self._tmp, to_arrow(frame.iloc[:0], self._metadata).schema, **self._options
            )
        start = 0
        while start < len(frame):
            # converted in pieces that end on row-group boundaries, so that no pending piece
            # keeps a whole frame's Arrow buffers alive
            take = min(ROW_GROUP_ROWS - self._pending_rows, len(frame) - start)
            self._pending.append(to_arrow(frame.iloc[start : start + take], self._metadata))
            self._pending_rows += take
            start += take
            if self._pending_rows == ROW_GROUP_ROWS:
                self._flush()
        release_arrow_memory()

    def end_row_group(self) -> None:
        """End the current row group here: the next frame's rows start a new one (so that a
        reader of one part of the table, e.g. one combination of ``simulated``, decodes
        only its row groups)."""
        self._flush()

    def write_arrays(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Append rows given as one 1-d array per column, all of one length.

        The same bytes as ``write(pd.DataFrame(arrays))``, without the frame or an Arrow copy
        of it: each row group's slice of a numeric array is wrapped, not copied (NaN written
        as null, as from a frame).
        """
        names = list(arrays)
        n = len(arrays[names[0]]) if names else 0
        if self._writer is None:
            empty = pd.DataFrame({c: np.asarray(arrays[c])[:0] for c in names}, columns=names)
            self._writer = pq.ParquetWriter(
                self._tmp, to_arrow(empty, self._metadata).schema, **self._options
            )
        schema = self._writer.schema
        start = 0
        while start < n:
            take = min(ROW_GROUP_ROWS - self._pending_rows, n - start)
            part = [pa.array(arrays[c][start : start + take], from_pandas=True) for c in names]
            self._pending.append(pa.Table.from_arrays(part, schema=schema))
            self._pending_rows += take
            start += take
            if self._pending_rows == ROW_GROUP_ROWS:
                self._flush()

    def _flush(self) -> None:
        if self._pending_rows:
            table = pa.concat_tables(self._pending)
            self._writer.write_table(table, row_group_size=ROW_GROUP_ROWS)
            self.n_rows += self._pending_rows
        self._pending, self._pending_rows = [], 0

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        try:
            if kind is None:
                if self._writer is None:
                    raise ValueError(f"{self._path}: no frame written (the schema is unknown)")
                self._flush()
            if self._writer is not None:
                self._writer.close()
        except BaseException as error:
            self._atomic.__exit__(type(error), error, error.__traceback__)
            raise
        self._atomic.__exit__(kind, value, traceback)


def read_table(
    path: str | Path, columns: list[str] | None = None, filters: Filters | None = None
) -> pd.DataFrame:
    """Read a Parquet table written by :func:`write_table` into pandas.

    Parameters
    ----------
    columns : list of str, optional
        Only these columns, in this order (default: all, in file order).
    filters : sequence of (column, op, value), optional
        Only the rows for which every condition holds (e.g. ``[("model", "=", "full_car")]``);
        row groups whose statistics exclude a match are not read. The rows keep their file
        order and get a fresh ``RangeIndex``.
    """
    if filters:
        table = pq.read_table(path, columns=columns, filters=list(filters))
    else:
        table = pq.read_table(path, columns=columns)
    # one block per column and each Arrow column freed once converted: the read's peak is
    # about one copy of the table, not two
    frame = table.to_pandas(split_blocks=True, self_destruct=True)
    del table
    release_arrow_memory()
    return frame


def release_arrow_memory() -> None:
    """Hand Arrow's freed buffers back to the system.

    Arrow's allocator keeps freed memory for reuse; numpy allocates elsewhere, so without this
    a stage that converts a large table and then computes holds both at its peak.
    """
    pa.default_memory_pool().release_unused()


def read_column(path: str | Path, name: str, dtype=None) -> np.ndarray:
    """One column of a Parquet table as an array (a long table read a column at a time: the
    read's peak is that column, not a frame of them all); nulls read as NaN, as
    :func:`read_table` gives them."""
    return read_table(path, [name])[name].to_numpy(dtype=dtype)


def distinct_rows(path: str | Path, columns: list[str]) -> list[tuple]:
    """The distinct value tuples of ``columns``, sorted, reading one row group at a time."""
    found: set[tuple] = set()
    parquet = pq.ParquetFile(path)
    for group in range(parquet.metadata.num_row_groups):
        table = parquet.read_row_group(group, columns=columns)
        unique = table.group_by(columns).aggregate([])
        found.update(zip(*(unique[c].to_pylist() for c in columns), strict=True))
    return sorted(found)


def field_units(path: str | Path) -> dict[str, str]:
    """The ``unit`` metadata of each field of a Parquet file."""
    schema = pq.read_schema(path)
    return {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}


def table_metadata(path: str | Path) -> dict[str, str]:
    """The key-value metadata :func:`write_table` wrote with the table (pandas' own left out)."""
    metadata = pq.read_schema(path).metadata or {}
    return {k.decode(): v.decode() for k, v in metadata.items() if k != b"pandas"}
