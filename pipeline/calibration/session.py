"""Validation of a static calibration session table (pure: a DataFrame in, a DataFrame out).

A session has one row per reading: ``load_kg`` or ``load_N`` (the standard load), ``voltage_V``,
``direction`` (``up`` while loading, ``down`` while unloading) and ``cycle`` (integer). Row
numbers in messages are the frame's positions plus ``row_offset``: 1 (data rows counted from 1)
for a table built in memory, 2 for a CSV read from a file, so that they are the file's line
numbers (the header is line 1), as in every other input error of the pipeline.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.errors import InputError
from pipeline.schema import GRAVITY_MPS2

REQUIRED_COLUMNS: tuple[str, ...] = ("voltage_V", "direction", "cycle")
LOAD_COLUMNS: tuple[str, ...] = ("load_kg", "load_N")
DIRECTIONS: dict[str, int] = {"up": 1, "down": -1}


def _numeric(frame: pd.DataFrame, column: str, source: str, row_offset: int) -> np.ndarray:
    raw = frame[column]
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        position = int(np.flatnonzero(bad)[0])
        raise InputError(
            source,
            f"row {position + row_offset}, column {column}",
            "a finite number",
            repr(raw.iloc[position]),
        )
    return values


def validate_session(
    frame: pd.DataFrame,
    *,
    source: str,
    saturation_V: float | None = None,
    saturation_margin_V: float = 1e-3,
    row_offset: int = 1,
) -> tuple[pd.DataFrame, list[str]]:
    """Check a calibration session and convert it to SI.

    Errors (raised as :class:`~pipeline.errors.InputError`): missing columns; both or neither
    of ``load_kg``/``load_N``; non-numeric or non-finite loads, voltages or cycles; negative
    loads; non-integer cycles; directions other than up/down; duplicate rows; fewer than two
    distinct load levels; fewer than three usable readings (a straight line has two parameters
    and needs one residual degree of freedom).

    Warnings (returned, the fit stays usable): readings at the converter limit
    ``|V| >= saturation_V - saturation_margin_V`` are dropped; only one direction present.

    Parameters
    ----------
    frame : pandas.DataFrame
        The session as read (strings or numbers).
    source : str
        Name of the session (file) for messages.
    saturation_V : float or None
        Converter limit in V; None skips the saturation check.
    saturation_margin_V : float
        Margin below the limit, in V.
    row_offset : int
        Added to a 0-based frame position to name a row in messages: 1 counts data rows from
        1, 2 gives the line number in a CSV file with one header line.

    Returns
    -------
    frame : pandas.DataFrame
        Columns ``load_N`` (float, N), ``voltage_V`` (float, V), ``direction`` ("up"/"down"),
        ``direction_sign`` (+1 up, -1 down, int), ``cycle`` (int), plus ``load_kg`` when
        given; saturated readings removed; original order; fresh index.
    warnings : list of str
    """
    warnings: list[str] = []
    if len(frame) == 0:
        raise InputError(source, "", "calibration readings", "an empty table")
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(
            source,
            "columns",
            f"columns {', '.join(REQUIRED_COLUMNS)}",
            f"missing {', '.join(missing)}",
        )
    present = [c for c in LOAD_COLUMNS if c in frame.columns]
    if not present:
        raise InputError(source, "columns", "a load column load_kg or load_N", "neither")
    if len(present) == 2:
        in_kg = _numeric(frame, "load_kg", source, row_offset) * GRAVITY_MPS2
        in_N = _numeric(frame, "load_N", source, row_offset)
        if not np.allclose(in_N, in_kg, rtol=1e-9, atol=1e-9):
            raise InputError(
                source,
                "columns",
                "one of load_kg, load_N (or both agreeing)",
                "load_kg and load_N that disagree",
            )
    load_column = present[0]
    load = _numeric(frame, load_column, source, row_offset)
    negative = np.flatnonzero(load < 0)
    if negative.size:
        raise InputError(
            source,
            f"row {negative[0] + row_offset}, column {load_column}",
            "a load >= 0",
            repr(frame[load_column].iloc[negative[0]]),
        )
    voltage = _numeric(frame, "voltage_V", source, row_offset)
    cycle_values = _numeric(frame, "cycle", source, row_offset)
    fractional = np.flatnonzero(cycle_values != np.round(cycle_values))
    if fractional.size:
        raise InputError(
            source,
            f"row {fractional[0] + row_offset}, column cycle",
            "an integer cycle",
            repr(frame["cycle"].iloc[fractional[0]]),
        )
    direction = frame["direction"].astype(str).str.strip().str.lower()
    unknown = np.flatnonzero(~direction.isin(list(DIRECTIONS)).to_numpy())
    if unknown.size:
        raise InputError(
            source,
            f"row {unknown[0] + row_offset}, column direction",
            "'up' or 'down'",
            repr(frame["direction"].iloc[unknown[0]]),
        )
    load_N = load * GRAVITY_MPS2 if load_column == "load_kg" else load
    clean = pd.DataFrame(
        {
            "load_N": load_N,
            "voltage_V": voltage,
            "direction": direction.to_numpy(dtype=object),
            "direction_sign": direction.map(DIRECTIONS).to_numpy(dtype=np.int64),
            "cycle": cycle_values.astype(np.int64),
        }
    )
    if load_column == "load_kg":
        clean.insert(0, "load_kg", load)
    duplicated = np.flatnonzero(
        clean.duplicated(subset=["load_N", "voltage_V", "direction", "cycle"], keep=False)
    )
    if duplicated.size:
        rows = ", ".join(str(i + row_offset) for i in duplicated[:6])
        raise InputError(
            source,
            f"rows {rows}",
            "one row per reading (no duplicate rows)",
            f"{duplicated.size} identical rows",
        )
    if saturation_V is not None:
        saturated = np.abs(voltage) >= saturation_V - saturation_margin_V
        if saturated.all():
            raise InputError(
                source,
                "column voltage_V",
                f"readings below the converter limit +-{saturation_V:g} V",
                "every reading saturated",
            )
        if saturated.any():
            rows = ", ".join(str(i + row_offset) for i in np.flatnonzero(saturated)[:6])
            warnings.append(
                f"{int(saturated.sum())} reading(s) at the converter limit +-{saturation_V:g} V "
                f"dropped (rows {rows})"
            )
            clean = clean[~saturated].reset_index(drop=True)
    levels = np.unique(clean["load_N"].to_numpy())
    if levels.size < 2:
        raise InputError(
            source,
            f"column {load_column}",
            "at least two distinct load levels",
            f"{levels.size} level",
        )
    if len(clean) < 3:
        raise InputError(
            source, "", "at least 3 usable readings (more points than parameters)", f"{len(clean)}"
        )
    if clean["direction"].nunique() < 2:
        only = clean["direction"].iloc[0]
        warnings.append(f"only '{only}' readings: hysteresis cannot be estimated")
    return clean, warnings
