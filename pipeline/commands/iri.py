"""``iri FILE``: IRI of a profile file, per segment and overall, for each height column.

Accepted files:

* CSV (comma, semicolon or tab separated) with a header: the distance is the column whose name
  starts with ``distance`` (case-insensitive), else the first column; every other column is a
  height track named by its header.
* Whitespace-separated text without a header (e.g. the Sorel profiles): first column distance,
  the others heights named ``height`` (one) or ``height_1``, ``height_2``, ...
* ERD (first line starts with ``ERD``): units from its header, tracks named by SHORTNAM.

``--units`` (CSV/text only) gives the height unit; distances are in m, except with ``ft``
where both are in feet. The IRI runs once from ``--start`` (default the first point),
initialised there by the 11 m rule, with the state carried across segment boundaries.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.errors import InputError
from pipeline.units import LENGTH_UNITS

if TYPE_CHECKING:
    import numpy as np


def add_parser(subparsers) -> None:
    """Add the ``iri`` subcommand."""
    parser = subparsers.add_parser(
        "iri",
        help="IRI of a profile file (CSV, text or ERD), per segment and overall",
        description=(
            "International Roughness Index (ASTM E1926) of each height track of a profile "
            "file: CSV with a distance column and one or more height columns, a two-column "
            "whitespace text file, or an ERD file. One run per track from --start, "
            "initialised by the 11 m rule, state carried across segments."
        ),
    )
    parser.add_argument("file", metavar="FILE", help="profile file (.csv, .txt or .erd)")
    parser.add_argument(
        "--segment-length",
        type=float,
        default=None,
        metavar="M",
        help="report segments of M metres from the start (default: one segment)",
    )
    parser.add_argument(
        "--start",
        type=float,
        default=None,
        metavar="M",
        help="distance in m where the run starts (default: the first point)",
    )
    parser.add_argument(
        "--units",
        choices=sorted(LENGTH_UNITS),
        default="m",
        help="height unit of a CSV/text file (ft: distance in feet too); default m",
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.set_defaults(func=run)


def _delimiter(line: str) -> str | None:
    for candidate in (",", ";", "\t"):
        if candidate in line:
            return candidate
    return None


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def read_profile_table(path: Path, units: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Distance (m) and height tracks (m) of a CSV or whitespace text profile."""
    import numpy as np

    source = str(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(source, "", "a readable text profile file", str(error)) from None
    numbered = [(i + 1, line) for i, line in enumerate(lines) if line.strip()]
    if not numbered:
        raise InputError(source, "", "a profile table", "an empty file")
    delimiter = _delimiter(numbered[0][1])

    def split(line: str) -> list[str]:
        parts = line.split(delimiter) if delimiter else line.split()
        return [p.strip() for p in parts]

    first = split(numbered[0][1])
    if all(_is_number(t) for t in first):
        names = ["distance"] + (
            ["height"] if len(first) == 2 else [f"height_{i}" for i in range(1, len(first))]
        )
        body = numbered
    else:
        names = [n.strip().strip('"') for n in first]
        body = numbered[1:]
    if len(names) < 2:
        raise InputError(source, "line 1", "a distance and at least one height column", f"{names}")
    rows = []
    for number, line in body:
        parts = split(line)
        if len(parts) != len(names):
            raise InputError(source, f"line {number}", f"{len(names)} values", f"{len(parts)}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise InputError(source, f"line {number}", "numbers", repr(line.strip())) from None
    if len(rows) < 2:
        raise InputError(source, "", "at least 2 profile rows", f"{len(rows)}")
    data = np.array(rows)
    distance_index = next((i for i, n in enumerate(names) if re.match(r"(?i)^distance", n)), 0)
    distance_factor = LENGTH_UNITS["ft"] if units == "ft" else 1.0
    height_factor = LENGTH_UNITS[units]
    distance = data[:, distance_index] * distance_factor
    tracks = {
        name: data[:, i] * height_factor for i, name in enumerate(names) if i != distance_index
    }
    return distance, tracks


def _check_distance(source: str, distance: np.ndarray) -> None:
    import numpy as np

    steps = np.diff(distance)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        row = int(bad[0]) + 2
        raise InputError(
            source,
            f"data row {row}",
            "strictly increasing distance",
            f"{distance[row - 2]!r} then {distance[row - 1]!r}",
        )


def compute(args: argparse.Namespace) -> dict:
    """The JSON-able result of the ``iri`` command."""
    import numpy as np

    from pipeline.io.erd import read_erd
    from pipeline.road.iri import iri

    path = Path(args.file)
    source = str(path)
    if not path.is_file():
        raise InputError(source, "", "an existing profile file", "no such file")
    with path.open("rb") as handle:
        head = handle.read(3)
    if head.upper() == b"ERD":
        erd = read_erd(path)
        distance, tracks = erd.distance_m, erd.channels
    else:
        distance, tracks = read_profile_table(path, args.units)
    _check_distance(source, distance)
    if args.segment_length is not None and not args.segment_length > 0:
        raise InputError(
            "--segment-length", "", "a positive length in m", repr(args.segment_length)
        )
    if args.start is not None and not (distance[0] - 1e-9 <= args.start < distance[-1]):
        raise InputError(
            "--start", "", f"a distance in [{distance[0]}, {distance[-1]}) m", repr(args.start)
        )
    result = {}
    for name, heights in tracks.items():
        finite = np.isfinite(heights)
        if finite.sum() < 2:
            raise InputError(source, f"column {name}", "at least 2 numeric heights", "none")
        run = iri(distance, heights, segment_length_m=args.segment_length, start_m=args.start)
        segments = [
            {
                "start_m": float(a),
                "end_m": float(b),
                "iri_m_per_km": None if math.isnan(v) else float(v),
            }
            for a, b, v in zip(
                run.segment_start_m, run.segment_end_m, run.segment_iri_m_per_km, strict=True
            )
        ]
        result[name] = {"overall_m_per_km": float(run.overall_m_per_km), "segments": segments}
    return {"tracks": result}


def run(args: argparse.Namespace) -> int:
    """Run the command; prints JSON with ``--json``, else a table. Returns 0."""
    result = compute(args)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
        return 0
    for name, track in result["tracks"].items():
        print(f"{name}: IRI {track['overall_m_per_km']:.3f} m/km")
        print(f"  {'start_m':>10} {'end_m':>10} {'iri_m_per_km':>13}")
        for seg in track["segments"]:
            value = "-" if seg["iri_m_per_km"] is None else f"{seg['iri_m_per_km']:.3f}"
            print(f"  {seg['start_m']:>10.2f} {seg['end_m']:>10.2f} {value:>13}")
    return 0
