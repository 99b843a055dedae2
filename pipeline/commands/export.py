"""``export --drive ID --format mdf4|csv|parquet``: wheel loads for the next tool in the chain.

One table per drive, one row per strain sample: ``time_s``, ``distance_m``, per wheel the
calibrated load and its standard uncertainty (``{w}_load_N``, ``{w}_load_sd_N``, stage loads)
and the Kalman-smoothed ones (``{w}_smoothed_load_N``, ``{w}_smoothed_load_sd_N``); with
``--simulated MODEL/TYRE[/VEHICLE]`` (repeatable) also the simulated loads of that model and
tyre model, of the nominal car or (``/identified``) the car identified from the drive
(``{w}_<model>_<tyre>_load_N``, ``{w}_<model>_<tyre>_identified_load_N``; NaN where the
simulation has no sample). Units are in the
column names (CSV), in each field's ``unit`` metadata (Parquet) and in each channel's unit
(MDF4, one channel group with the drive, vehicle, date and source files in its comment and
source description). Written atomically to ``--output`` (default
``exports/<ID>_loads.<ext>``).

RPC III (MTS test rigs) is not written: the only PyPI reader, ``rpc3-file``, has had
pre-releases only (1.0.0rc4-rc6), so nothing maintained could read back and check what we
would write.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from pipeline import schema
from pipeline.errors import InputError
from pipeline.paths import Paths, check_id

EXTENSIONS = {"mdf4": ".mf4", "csv": ".csv", "parquet": ".parquet"}


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "export",
        help="export calibrated, smoothed (and simulated) wheel loads as MDF4, CSV or Parquet",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--drive", required=True, help="drive id (processed by run or repro)")
    parser.add_argument(
        "--format", required=True, choices=sorted(EXTENSIONS), help="the output file's format"
    )
    parser.add_argument(
        "--simulated",
        action="append",
        default=[],
        metavar="MODEL/TYRE[/VEHICLE]",
        help="add the simulated loads of this model and tyre model, e.g. full_car/point "
        "(the nominal car) or full_car/point/identified (the identified car)",
    )
    parser.add_argument("--output", help="output file (default exports/<ID>_loads.<ext>)")
    parser.set_defaults(func=run)


def _require(path: Path, what: str, drive_id: str) -> Path:
    if not path.is_file():
        raise InputError(
            str(path), "", f"the {what} of drive {drive_id} (run `run --drive {drive_id}`)", "none"
        )
    return path


def export_table(paths: Paths, drive_id: str, simulated: list[str]) -> pd.DataFrame:
    """The export table of one drive (see the module docstring)."""
    from pipeline.io.parquet import read_table

    loads = read_table(_require(paths.table("loads", drive_id), "loads", drive_id))
    smoothed = read_table(_require(paths.table("smoothed", drive_id), "smoothed loads", drive_id))
    if len(smoothed) != len(loads) or not np.array_equal(
        smoothed[schema.TIME].to_numpy(), loads[schema.TIME].to_numpy()
    ):
        raise InputError(
            str(paths.table("smoothed", drive_id)),
            f"column {schema.TIME}",
            "the samples of the loads table",
            "other samples (rerun the drive)",
        )
    out = {schema.TIME: loads[schema.TIME].to_numpy(), schema.DISTANCE: loads[schema.DISTANCE]}
    for wheel in schema.WHEELS:
        out[schema.load(wheel)] = loads[schema.load(wheel)].to_numpy()
        out[schema.load_sd(wheel)] = loads[schema.load_sd(wheel)].to_numpy()
    for wheel in schema.WHEELS:
        out[f"{wheel}_smoothed_load_N"] = smoothed[schema.load(wheel)].to_numpy()
        out[f"{wheel}_smoothed_load_sd_N"] = smoothed[schema.load_sd(wheel)].to_numpy()
    frame = pd.DataFrame(out)
    for item in simulated:
        model, _, rest = item.partition("/")
        tyre, _, vehicle = rest.partition("/")
        if not model or not tyre or (vehicle and vehicle not in schema.VEHICLES):
            raise InputError(
                "--simulated",
                "",
                "MODEL/TYRE[/VEHICLE], e.g. full_car/point or full_car/point/identified",
                repr(item),
            )
        path = _require(paths.table("simulated", drive_id), "simulated loads", drive_id)
        columns = [schema.TIME, *(schema.load(w) for w in schema.WHEELS)]
        has_vehicle = schema.VEHICLE in pq.read_schema(path).names
        sim = read_table(
            path,
            columns=columns,
            filters=schema.combination_filter(
                model, tyre, (vehicle or schema.NOMINAL_VEHICLE) if has_vehicle else None
            ),
        )
        if sim.empty:
            raise InputError(
                str(path), "columns model, tyre_model", "a simulation of that model", repr(item)
            )
        suffix = f"_{vehicle}" if vehicle and vehicle != schema.NOMINAL_VEHICLE else ""
        sim = sim.rename(
            columns={schema.load(w): f"{w}_{model}_{tyre}{suffix}_load_N" for w in schema.WHEELS}
        )
        frame = frame.merge(sim, on=schema.TIME, how="left")
    return frame


def write_mdf4(path: Path, frame: pd.DataFrame, comment: str) -> None:
    """One MDF4 channel group, master ``time_s`` (s), one channel per other column."""
    from asammdf import MDF, Signal
    from asammdf.blocks.source_utils import Source

    from pipeline.io.atomic import atomic_path

    source = Source(
        name="drive-pipeline",
        path="pipeline export",
        comment=comment,
        source_type=Source.SOURCE_TOOL,
        bus_type=Source.BUS_TYPE_NONE,
    )
    time = frame[schema.TIME].to_numpy(dtype=float)
    signals = [
        Signal(
            frame[c].to_numpy(dtype=float),
            time,
            name=c,
            unit=schema.unit_of(c),
            comment=f"{c} from drive-pipeline",
            source=source,
        )
        for c in frame.columns
        if c != schema.TIME
    ]
    mdf = MDF(version="4.10")
    mdf.header.comment = comment
    mdf.append(signals, comment=comment, common_timebase=True)
    with atomic_path(path) as tmp:
        # asammdf picks the suffix of what it writes: save beside, then move onto the temporary
        saved = Path(mdf.save(tmp.with_name(tmp.name + ".mf4"), overwrite=True))
        mdf.close()
        os.replace(saved, tmp)


def run(args: argparse.Namespace) -> int:
    from pipeline.io.atomic import atomic_path
    from pipeline.io.drive import read_drive_meta
    from pipeline.io.parquet import write_table

    paths = Paths.at(args.root)
    drive_id = check_id(args.drive, "--drive")
    meta = read_drive_meta(paths, drive_id)
    frame = export_table(paths, drive_id, args.simulated)
    output = (
        Path(args.output)
        if args.output
        else (paths.root / "exports" / f"{drive_id}_loads{EXTENSIONS[args.format]}")
    )
    files = {meta.strain.file.name, meta.speed.file.name}
    files |= {meta.road.file.name} if meta.road is not None else set()
    sources = ", ".join(sorted(files))
    comment = (
        f"drive {drive_id}, vehicle {meta.vehicle_id}, date {meta.date.isoformat()}; "
        f"wheel loads calibrated (stage loads) and Kalman-smoothed (stage smooth) by "
        f"drive-pipeline from {sources}"
    )
    if args.format == "csv":
        with atomic_path(output) as tmp:
            frame.to_csv(tmp, index=False, lineterminator="\n")
    elif args.format == "parquet":
        write_table(output, frame, {"description": comment})
    else:
        write_mdf4(output, frame, comment)
    print(f"wrote {output} ({len(frame)} samples, {len(frame.columns) - 1} channels)")
    return 0
