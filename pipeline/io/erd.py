"""Read and write UMTRI ERD files (text form), the profile format of ProVAL and RoadRuf.

Layout handled (ERD File Specification, UMTRI Engineering Research Division)::

    ERDFILEV2.00                                   line 1: starts with "ERD"
    NCHAN, NPTS, ITYPE, IKEY, IFORM, DX, X0         line 2: counts and spacing (comma separated)
    TITLE   free text                              keyword lines: 8-character keyword, values
    SHORTNAMLeft    Right                          per-channel short names
    UNITSNAMmm      mm                             per-channel units
    XUNITS  m                                      units of the independent variable
    END                                            end of header
    1.234   2.345                                  data: NPTS rows of NCHAN numbers

Only line 2's NCHAN (1st), NPTS (2nd), DX (6th) and X0 (7th, default 0) are used; distance is
``X0 + k DX``. The independent-variable unit comes from ``XUNITS`` (or ``GENUNITS``; default
the channel unit when all channels share a length unit, else m). Per-channel fields are split
on whitespace, or in 8-character columns when the count does not match. Binary ERD (data in a
``.bin`` file) is not supported. Reading converts every length to m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline import units
from pipeline.errors import InputError
from pipeline.io.atomic import write_text

#: Length units accepted in ERD headers (case-insensitive), factor to m.
LENGTH_UNITS_M: dict[str, float] = {
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "mm": units.M_PER_MM,
    "millimeter": units.M_PER_MM,
    "millimeters": units.M_PER_MM,
    "cm": units.M_PER_CM,
    "km": units.M_PER_KM,
    "in": units.M_PER_IN,
    "inch": units.M_PER_IN,
    "inches": units.M_PER_IN,
    "ft": units.M_PER_FT,
    "feet": units.M_PER_FT,
    "foot": units.M_PER_FT,
    "mil": units.M_PER_MIL,
    "mils": units.M_PER_MIL,
}


def length_factor_m(unit: str, source: str, where: str) -> float:
    """Factor that converts ``unit`` to m; InputError for an unknown unit."""
    key = unit.strip().lower().rstrip(".")
    if key not in LENGTH_UNITS_M:
        raise InputError(
            source, where, f"a length unit ({', '.join(sorted(set(LENGTH_UNITS_M)))})", repr(unit)
        )
    return LENGTH_UNITS_M[key]


@dataclass(frozen=True)
class ErdProfile:
    """A profile read from an ERD file, in SI units.

    Attributes
    ----------
    distance_m : ndarray, shape (n,)
    channels : dict of str to ndarray, shape (n,)
        Heights in m by channel short name, in file order.
    title : str
    units : dict of str to str
        Units found in the header: ``"distance"`` and one per channel.
    """

    distance_m: np.ndarray
    channels: dict[str, np.ndarray]
    title: str = ""
    units: dict[str, str] = field(default_factory=dict)


def _split_fields(text: str, count: int) -> list[str]:
    parts = text.split()
    if len(parts) == count:
        return parts
    columns = [text[i : i + 8].strip() for i in range(0, len(text), 8)]
    columns = [c for c in columns if c]
    return columns if len(columns) == count else parts


def read_erd(path: str | Path) -> ErdProfile:
    """Read a text ERD profile file; lengths converted to m.

    The steps: the file's lines, the counts line (:func:`_erd_counts`), the header keys up to
    END (:func:`_erd_header`), channel names and units (:func:`_erd_channels`), the distance
    unit (:func:`_erd_distance_unit`), the data rows (:func:`_erd_rows`).

    Raises
    ------
    InputError
        Not an ERD file, bad counts line, missing END, unknown unit, wrong number of values
        on a data row, or fewer/more rows than NPTS.
    """
    path = Path(path)
    source = str(path)
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as error:
        raise InputError(source, "", "a readable ERD file", str(error)) from None
    if not lines or not lines[0].lstrip().upper().startswith("ERD"):
        found = repr(lines[0][:40]) if lines else "an empty file"
        raise InputError(source, "line 1", "an ERD header starting with 'ERD'", found)
    nchan, npts, dx, x0 = _erd_counts(lines, source)
    keys, end = _erd_header(lines, source)
    title = keys.get("TITLE", (0, ""))[1].strip()
    names, units, factors = _erd_channels(keys, nchan, source)
    x_unit, x_factor = _erd_distance_unit(keys, units, factors, source)
    data = _erd_rows(lines, end, nchan, npts, source)
    distance = (x0 + dx * np.arange(npts)) * x_factor
    channels = {name: data[:, i] * factors[i] for i, name in enumerate(names)}
    return ErdProfile(
        distance, channels, title, {"distance": x_unit, **dict(zip(names, units, strict=True))}
    )


def _erd_counts(lines: list[str], source: str) -> tuple[int, int, float, float]:
    """NCHAN, NPTS, DX and X0 (0 if absent) from the counts line (line 2)."""
    if len(lines) < 2:
        raise InputError(source, "line 2", "the ERD counts line", "end of file")
    counts = [t.strip() for t in lines[1].replace(",", " ").split()]
    try:
        nchan, npts = int(counts[0]), int(counts[1])
        dx = float(counts[5])
        x0 = float(counts[6]) if len(counts) > 6 else 0.0
    except (IndexError, ValueError):
        raise InputError(
            source, "line 2", "NCHAN, NPTS, ITYPE, IKEY, IFORM, DX[, X0]", repr(lines[1])
        ) from None
    if nchan < 1 or npts < 1 or not dx > 0:
        raise InputError(source, "line 2", "NCHAN >= 1, NPTS >= 1, DX > 0", repr(lines[1]))
    return nchan, npts, dx, x0


def _erd_header(lines: list[str], source: str) -> tuple[dict[str, tuple[int, str]], int]:
    """Header keys (first 8 columns, upper case) -> (line number, rest of the line), and the
    line number of END."""
    keys: dict[str, tuple[int, str]] = {}
    for number, line in enumerate(lines[2:], start=3):
        if line.strip().upper() == "END":
            return keys, number
        key = line[:8].strip().upper()
        if key and key not in keys:
            keys[key] = (number, line[8:].rstrip())
    raise InputError(source, "header", "an END line", "end of file")


def _erd_channels(
    keys: dict[str, tuple[int, str]], nchan: int, source: str
) -> tuple[list[str], list[str], list[float]]:
    """Channel names (SHORTNAM, else channel_1...), units (UNITSNAM) and their factors to m."""
    names = [f"channel_{i + 1}" for i in range(nchan)]
    if "SHORTNAM" in keys:
        number, text = keys["SHORTNAM"]
        parsed = _split_fields(text, nchan)
        if len(parsed) != nchan:
            raise InputError(source, f"line {number}", f"{nchan} channel names", f"{len(parsed)}")
        names = parsed
    if "UNITSNAM" not in keys:
        raise InputError(source, "header", "a UNITSNAM line with the channel units", "none")
    number, text = keys["UNITSNAM"]
    units = _split_fields(text, nchan)
    if len(units) != nchan:
        raise InputError(source, f"line {number}", f"{nchan} channel units", f"{len(units)}")
    factors = [length_factor_m(u, source, f"line {number}") for u in units]
    return names, units, factors


def _erd_distance_unit(
    keys: dict[str, tuple[int, str]], units: list[str], factors: list[float], source: str
) -> tuple[str, float]:
    """The distance unit and its factor to m: XUNITS or GENUNITS, else from the channels'."""
    x_key = "XUNITS" if "XUNITS" in keys else "GENUNITS" if "GENUNITS" in keys else None
    if x_key:
        x_line, x_unit = keys[x_key][0], keys[x_key][1].strip()
        return x_unit, length_factor_m(x_unit, source, f"line {x_line}")
    if len({u.lower() for u in units}) == 1:
        x_unit, x_factor = units[0], factors[0]
        # Profile heights in mm or in come with distances in m or ft in practice.
        if x_unit.lower() in ("mm", "millimeter", "millimeters"):
            return "m", 1.0
        if x_unit.lower() in ("in", "inch", "inches", "mil", "mils"):
            return "ft", units.M_PER_FT
        return x_unit, x_factor
    return "m", 1.0


def _erd_rows(lines: list[str], end: int, nchan: int, npts: int, source: str) -> np.ndarray:
    """The data after END, shape (npts, nchan), in the file's units."""
    rows: list[list[float]] = []
    for number, line in enumerate(lines[end:], start=end + 1):
        text = line.replace(",", " ").split()
        if not text:
            continue
        if len(text) != nchan:
            raise InputError(source, f"line {number}", f"{nchan} values", f"{len(text)}")
        try:
            rows.append([float(t) for t in text])
        except ValueError:
            raise InputError(source, f"line {number}", "numbers", repr(line.strip())) from None
    if len(rows) != npts:
        raise InputError(source, f"line {len(lines)}", f"{npts} data rows (NPTS)", f"{len(rows)}")
    return np.array(rows, dtype=float).reshape(npts, nchan)


def format_erd(
    distance_m: np.ndarray,
    channels: dict[str, np.ndarray],
    *,
    title: str = "",
    height_unit: str = "mm",
) -> str:
    """ERD text for a regularly spaced profile (distance in m, heights written in ``height_unit``).

    Raises
    ------
    ValueError
        Irregular or too short distance, channel length mismatch, unknown unit.
    """
    x = np.asarray(distance_m, dtype=float)
    if x.size < 2:
        raise ValueError("an ERD file needs at least 2 samples")
    dx = (x[-1] - x[0]) / (x.size - 1)
    if np.max(np.abs(np.diff(x) - dx)) > 1e-6 * dx:
        raise ValueError("ERD needs a regular distance axis; resample first")
    factor = LENGTH_UNITS_M.get(height_unit.lower())
    if factor is None:
        raise ValueError(f"unknown height unit {height_unit!r}")
    names = list(channels)
    data = np.column_stack([np.asarray(channels[n], dtype=float) / factor for n in names])
    if data.shape[0] != x.size:
        raise ValueError("every channel needs one value per distance")
    header = [
        "ERDFILEV2.00",
        f"{len(names):6d},{x.size:8d},{1:6d},{1:6d},{-1:6d},{float(dx)!r:>14},{float(x[0])!r:>14}",
        f"TITLE   {title}",
        "SHORTNAM" + "".join(f"{n[:8]:<8}" for n in names),
        "UNITSNAM" + "".join(f"{height_unit:<8}" for _ in names),
        "XUNITS  m",
        "END",
    ]
    body = "\n".join(" ".join(repr(float(v)) for v in row) for row in data)
    return "\n".join(header) + "\n" + body + "\n"


def write_erd(
    path: str | Path,
    distance_m: np.ndarray,
    channels: dict[str, np.ndarray],
    *,
    title: str = "",
    height_unit: str = "mm",
) -> None:
    """Write :func:`format_erd` text to ``path`` atomically."""
    write_text(path, format_erd(distance_m, channels, title=title, height_unit=height_unit))
