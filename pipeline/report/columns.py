"""A frame-like view of a Parquet table whose large columns stay on disk until asked for.

The drive page needs a long drive's calibrated loads, gauge voltages and smoothed standard
deviations only one column at a time (an envelope, a window, the largest correction):
:class:`ColumnFile` holds the columns asked to be held and reads any other one from the file
when it is indexed, so that a one-hour drive's page does not hold them all at once.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from pipeline.io.parquet import read_table

#: Tables shorter than this (rows) are held whole: a 10 km drive at 200 Hz has about 10^5
#: samples, a one-hour drive at 1 kHz 3.6 x 10^6.
HOLD_BELOW_ROWS = 1_000_000


class ColumnFile:
    """``frame[name]`` (a Series), ``len(frame)`` and ``name in frame`` of a Parquet table:
    the ``held`` columns from memory, the others read from ``path`` each time."""

    def __init__(self, path: Path, held: pd.DataFrame, names: list[str], rows: int) -> None:
        self.path = Path(path)
        self.held = held
        self.names = list(names)
        self.rows = int(rows)

    @classmethod
    def open(
        cls, path: Path, held: list[str], names: list[str], hold_below: int = HOLD_BELOW_ROWS
    ) -> ColumnFile:
        """The table at ``path`` with the columns ``held`` read now, the rest of ``names``
        (the columns it offers) when asked; a table of fewer than ``hold_below`` rows is
        held whole (reading a column again costs more than holding it)."""
        import pyarrow.parquet as pq

        rows = pq.ParquetFile(path).metadata.num_rows
        frame = read_table(path, names if rows < hold_below else held)
        return cls(path, frame, names, rows)

    @property
    def columns(self) -> list[str]:
        return list(self.names)

    def __len__(self) -> int:
        return self.rows

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __getitem__(self, name: str) -> pd.Series:
        if name in self.held:
            return self.held[name]
        if name not in self.names:
            raise KeyError(name)
        return read_table(self.path, [name])[name]
