"""Stage ``report``: the per-drive HTML reports and the calibration page."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from pipeline import schema
from pipeline.calibration.select import select_fit
from pipeline.config import PipelineConfig
from pipeline.io.atomic import write_bytes, write_text
from pipeline.io.calibration import read_gauge_fits
from pipeline.io.drive import read_drive_meta
from pipeline.io.hashing import file_hash
from pipeline.io.parquet import distinct_rows, read_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import QUALITY_STAGES, Paths
from pipeline.report import provenance
from pipeline.report.calibration import write_calibration_page
from pipeline.report.columns import ColumnFile
from pipeline.report.drive import DriveTables, build_drive_report
from pipeline.report.road import EstimateFile

#: Links of a drive page to the other pages (relative to reports/drives/<drive>/).
DRIVE_LINKS = {
    "fleet page": "../../fleet/index.html",
    "calibration page": "../../calibration/index.html",
}


def drive_manifests(paths: Paths, drive_id: str) -> list:
    """The manifests whose recorded hashes a drive page shows (compare: every input of the
    comparison and its outputs)."""
    return [paths.manifest("compare", drive_id)]


def read_drive_tables(
    paths: Paths, drive_id: str, reference: tuple[str, str] | None = None
) -> DriveTables:
    """The report's tables of one drive.

    With ``reference`` (model, tyre model), ``simulated`` holds only that combination's rows and
    its identifiers and loads: all the report shows of it (a long drive's whole table would
    not fit in memory).
    """
    meta = read_drive_meta(paths, drive_id)
    quality = pd.concat(
        [read_table(paths.quality(stage, drive_id)) for stage in QUALITY_STAGES], ignore_index=True
    )
    calibrations = {
        wheel: select_fit(
            read_gauge_fits(paths.calibration_json(gauge)),
            meta.date,
            gauge_id=gauge,
            drive_id=drive_id,
        )
        for wheel, gauge in meta.strain.gauges.items()
    }
    loads = [schema.load(w) for w in schema.WHEELS]
    sds = [schema.load_sd(w) for w in schema.WHEELS]
    # only the columns the report shows: a long drive's tables are large
    columns = {"loads": [schema.TIME, *loads], "smoothed": [schema.TIME, *loads, *sds]}
    try:
        weight = float(read_vehicle(paths, meta.vehicle_id).total_weight_N)
    except Exception:  # the loads stage already checked the file; no weight, no warning
        weight = float("nan")
    # the simulated rows first: the filtered read's working memory does not come on top of
    # the other tables (a long drive)
    simulated = read_simulated(paths, drive_id, reference)
    frames = {
        name: read_table(paths.table(name, drive_id), columns.get(name))
        for name in (
            "profile",
            "sections",
            "alignment",
            "roughness",
            "roughness_intervals",
            "comparison",
        )
    }
    # the columns the page needs whole stay in memory, the rest (the voltages, calibrated
    # loads and smoothed sd, each shown as an envelope or a window) is read when drawn
    held = {
        "signals": [schema.TIME, schema.DISTANCE, schema.SPEED],
        "loads": [],
        "smoothed": [schema.TIME, *loads],
    }
    for name, keep in held.items():
        path = paths.table(name, drive_id)
        offered = pq.read_schema(path).names
        wanted = [c for c in columns.get(name, offered) if c in offered]
        frames[name] = ColumnFile.open(path, [c for c in keep if c in offered], wanted)
    share_time_column(frames["signals"].held, frames["smoothed"].held)
    return DriveTables(
        vehicle_weight_N=weight,
        links=dict(DRIVE_LINKS),
        drive_id=drive_id,
        vehicle_id=meta.vehicle_id,
        date=meta.date.isoformat(),
        road_name=meta.road_name,
        **frames,
        simulated=simulated,
        road_estimate=EstimateFile(paths.table("road_estimate", drive_id)),
        quality=quality,
        calibrations=calibrations,
        identification=read_identification(paths, drive_id),
    )


def share_time_column(source: pd.DataFrame, *others: pd.DataFrame) -> None:
    """Point the time column of each of ``others`` at ``source``'s where the two are equal
    (the signals, loads and smoothed tables share one time base: held once, not three times)."""
    if schema.TIME not in source:
        return
    time = source[schema.TIME]
    values = time.to_numpy()
    for frame in others:
        if schema.TIME in frame and np.array_equal(frame[schema.TIME].to_numpy(), values):
            frame[schema.TIME] = time


def read_identification(paths: Paths, drive_id: str) -> dict | None:
    """The identify stage's JSON of the drive, or None when it has none."""
    path = paths.identification_json(drive_id)
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def read_simulated(
    paths: Paths, drive_id: str, reference: tuple[str, str] | None = None
) -> pd.DataFrame:
    """``simulated``, or with ``reference`` only its rows of the drive's answer car (the
    identified one where simulated, else the nominal one), identifiers and loads.

    The identifiers of the reference rows are categorical constants (a long drive has
    millions of rows).
    """
    path = paths.table("simulated", drive_id)
    if reference is None:
        return read_table(path)
    loads = [schema.load(w) for w in schema.WHEELS]
    vehicle = None
    if schema.VEHICLE in pq.read_schema(path).names:
        vehicle = schema.headline_vehicle(v for (v,) in distinct_rows(path, [schema.VEHICLE]))
    frame = read_table(path, loads, filters=schema.combination_filter(*reference, vehicle))
    codes = np.zeros(len(frame), dtype=np.int8)
    if vehicle is not None:
        frame.insert(0, schema.VEHICLE, pd.Categorical.from_codes(codes, [vehicle]))
    frame.insert(0, "tyre_model", pd.Categorical.from_codes(codes, [reference[1]]))
    frame.insert(0, "model", pd.Categorical.from_codes(codes, [reference[0]]))
    return frame


def write_drive_report(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    reference = (config.comparison.reference_model, config.comparison.reference_tyre_model)
    tables = read_drive_tables(paths, drive_id, reference)
    tables = dataclasses.replace(
        tables,
        provenance=provenance.collect(paths.root, paths.params, drive_manifests(paths, drive_id)),
    )
    page, files = build_drive_report(tables, *reference, settings=config.report)
    folder = paths.drive_report_dir(drive_id)
    for name, content in sorted(files.items()):
        write_bytes(folder / name, content)
    write_text(folder / "index.html", page)
    print(f"report: {folder / 'index.html'}")


def write_all_calibrations(config: PipelineConfig, paths: Paths) -> None:
    """``reports/calibration/index.html``: every gauge and session fitted."""
    gauges = sorted(paths.calibration_dir.glob("*.json"))
    fits = {path.stem: read_gauge_fits(path) for path in gauges}
    links = {"fleet page": "../fleet/index.html"} | {
        f"drive {d}": f"../drives/{d}/index.html" for d in config.drives
    }
    made = provenance.collect(paths.root, paths.params, [])
    made = dataclasses.replace(
        made,
        inputs={
            path.resolve().relative_to(paths.root).as_posix(): file_hash(path) for path in gauges
        },
        inputs_source="hashed when the page was written",
    )
    page = write_calibration_page(paths, fits, config.report, made, links)
    print(f"calibration report: {page}")


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``report`` for one drive."""
    write_drive_report(config, paths, drive_id)


def finish(config: PipelineConfig, paths: Paths) -> None:
    """After all drives: the calibration page of every gauge."""
    write_all_calibrations(config, paths)
