"""DVC stage ``calibrate``: fit every gauge session under ``raw/calibration``.

Reads ``raw/calibration/<gauge>/<YYYY-MM-DD>.csv``; writes ``processed/calibration/<gauge>.json``
(all sessions of the gauge with their validity) and ``processed/calibration/fits.parquet``.
"""

from __future__ import annotations

import datetime as dt

from pipeline.calibration.fit import CalibrationFit, fit_session
from pipeline.calibration.settings import CalibrationSettings
from pipeline.errors import InputError
from pipeline.io.calibration import (
    SESSION_ROW_OFFSET,
    read_gauge_fits,
    read_session,
    session_date,
    write_fits_table,
    write_gauge_fits,
)
from pipeline.paths import Paths, check_id


def gauge_ids(paths: Paths) -> list[str]:
    """Gauges with a folder under ``raw/calibration``, sorted."""
    if not paths.raw_calibration.is_dir():
        return []
    return sorted(
        check_id(p.name, "gauge id") for p in paths.raw_calibration.iterdir() if p.is_dir()
    )


def fit_gauge(
    paths: Paths, gauge_id: str, settings: CalibrationSettings, *, today: dt.date | None = None
) -> list[CalibrationFit]:
    """Fit every session of one gauge, sorted by date."""
    folder = paths.gauge_dir(gauge_id)
    files = sorted(folder.glob("*.csv")) if folder.is_dir() else []
    if not files:
        raise InputError(str(folder), "", "at least one session <YYYY-MM-DD>.csv", "none")
    fits = []
    for file in files:
        date = session_date(file)
        frame = read_session(paths.calibration_session(gauge_id, date.isoformat()), today=today)
        source = str(file.relative_to(paths.root)) if file.is_relative_to(paths.root) else str(file)
        fits.append(
            fit_session(
                frame,
                source=source,
                settings=settings,
                gauge_id=gauge_id,
                session_date=date,
                row_offset=SESSION_ROW_OFFSET,
            )
        )
    return fits


def run(
    paths: Paths,
    settings: CalibrationSettings,
    *,
    gauges: list[str] | None = None,
    today: dt.date | None = None,
) -> dict[str, list[CalibrationFit]]:
    """Fit all gauges (or only ``gauges``) and write their JSON and the fits table.

    With ``gauges`` given, the other gauges' JSON files are kept and the fits table is rebuilt
    from all of them. Without, JSON files of gauges that no longer exist are removed.

    Returns
    -------
    dict
        Gauge id -> its fits sorted by date (all gauges in the table).
    """
    all_gauges = gauge_ids(paths)
    selected = all_gauges if gauges is None else [check_id(g, "gauge id") for g in gauges]
    for gauge_id in selected:
        if gauge_id not in all_gauges:
            raise InputError(
                str(paths.raw_calibration),
                f"gauge {gauge_id}",
                "a folder raw/calibration/<gauge>",
                "none",
            )
    fitted = {g: fit_gauge(paths, g, settings, today=today) for g in selected}
    for gauge_id, fits in fitted.items():
        write_gauge_fits(paths.calibration_json(gauge_id), gauge_id, fits)
    if gauges is None and paths.calibration_dir.is_dir():
        for stale in paths.calibration_dir.glob("*.json"):
            if stale.stem not in fitted:
                stale.unlink()
    everything = {}
    for gauge_id in all_gauges:
        if gauge_id in fitted:
            everything[gauge_id] = fitted[gauge_id]
        elif paths.calibration_json(gauge_id).is_file():
            everything[gauge_id] = read_gauge_fits(paths.calibration_json(gauge_id))
    write_fits_table(paths.calibration_fits, everything)
    return everything
