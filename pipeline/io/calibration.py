"""Calibration files: raw session CSVs, per-gauge fit JSON, the fits table."""

from __future__ import annotations

import datetime as dt
import io
import json
from pathlib import Path

import pandas as pd

from pipeline.calibration.fit import CalibrationFit
from pipeline.calibration.select import validity
from pipeline.errors import InputError
from pipeline.io.atomic import write_json
from pipeline.io.parquet import write_table
from pipeline.io.tables import decode_utf8

#: Row numbers in messages about a session CSV are its line numbers: data starts on line 2.
SESSION_ROW_OFFSET: int = 2

#: Columns of ``processed/calibration/fits.parquet``, in order.
FITS_COLUMNS: tuple[str, ...] = (
    "gauge_id",
    "session_date",
    "valid_from",
    "valid_until",
    "model",
    "order",
    "hysteresis",
    "c0_V",
    "c1_V_per_N",
    "c2_V_per_N2",
    "c3_V_per_N3",
    "hysteresis_V",
    "residual_sd_V",
    "r_squared",
    "linearity_pct_fs",
    "hysteresis_pct_fs",
    "repeatability_pct_fs",
    "full_scale_N",
    "n_points",
    "criterion",
    "n_warnings",
)


def session_date(path: str | Path) -> dt.date:
    """Date of a session from its file name ``<YYYY-MM-DD>.csv``."""
    path = Path(path)
    try:
        return dt.date.fromisoformat(path.stem)
    except ValueError:
        raise InputError(
            str(path), "file name", "a session named YYYY-MM-DD.csv", repr(path.name)
        ) from None


def check_session_date(date: dt.date, source: str, today: dt.date | None = None) -> None:
    """Reject a session dated after ``today`` (default: the current date)."""
    today = today or dt.date.today()
    if date > today:
        raise InputError(
            source, "session date", f"a date on or before {today.isoformat()}", date.isoformat()
        )


def read_session(path: str | Path, *, today: dt.date | None = None) -> pd.DataFrame:
    """Read a calibration session CSV: the file-level checks, not the readings' content.

    Checked here: the file exists, is UTF-8 and a comma-separated table with a header row and
    at least three data rows, and (for a file named by its date) is not dated in the future.
    The readings themselves (columns, numbers, directions, cycles, saturation) are validated
    once, by :func:`pipeline.calibration.fit.fit_session` (through
    :func:`pipeline.calibration.session.validate_session`): pass it
    ``row_offset=SESSION_ROW_OFFSET`` so that its messages name the file's lines.

    Parameters
    ----------
    path : path
        ``raw/calibration/<gauge>/<YYYY-MM-DD>.csv`` (or any CSV when the name is not a date:
        then no date check is made).
    today : datetime.date, optional
        Reference for the "not in the future" check; the current date by default.

    Returns
    -------
    pandas.DataFrame
        The session table as read: every cell a string, column names stripped.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "", "a calibration session CSV file", "no such file")
    try:
        date = dt.date.fromisoformat(path.stem)
    except ValueError:
        date = None
    if date is not None:
        check_session_date(date, str(path), today)
    text = decode_utf8(path.read_bytes(), str(path))
    if not text.strip():
        raise InputError(str(path), "line 1", "a CSV table with a header row", "an empty file")
    try:
        raw = pd.read_csv(
            io.StringIO(text), dtype=str, keep_default_na=False, skipinitialspace=True
        )
    except pd.errors.ParserError as error:
        raise InputError(
            str(path), "", "a well-formed CSV table", str(error).splitlines()[0]
        ) from None
    raw.columns = [str(c).strip() for c in raw.columns]
    if len(raw) < 3:
        # a line has two parameters and needs a residual degree of freedom
        raise InputError(
            str(path),
            f"lines 2-{len(raw) + 1}" if len(raw) else "line 2",
            "at least 3 calibration readings",
            f"{len(raw)}",
        )
    if len(raw.columns) == 1 and any(sep in raw.columns[0] for sep in ";\t|"):
        raise InputError(
            str(path),
            "line 1",
            "comma-separated columns load_kg (or load_N), voltage_V, direction, cycle",
            f"one column {raw.columns[0]!r} (is the delimiter not a comma?)",
        )
    return raw


def gauge_payload(gauge_id: str, fits: list[CalibrationFit]) -> dict:
    """JSON content of ``processed/calibration/<gauge>.json``: all sessions, sorted by date."""
    sessions = []
    for fit, valid_from, valid_until in validity(fits):
        entry = fit.to_dict()
        entry["valid_from"] = valid_from.isoformat()
        entry["valid_until"] = valid_until.isoformat() if valid_until else None
        sessions.append(entry)
    return {"gauge_id": gauge_id, "sessions": sessions}


def write_gauge_fits(path: str | Path, gauge_id: str, fits: list[CalibrationFit]) -> None:
    """Write all sessions' fits of one gauge (atomic, deterministic JSON)."""
    write_json(path, gauge_payload(gauge_id, fits))


def read_gauge_fits(path: str | Path) -> list[CalibrationFit]:
    """Read the fits of one gauge written by :func:`write_gauge_fits`, sorted by date."""
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "", "a gauge calibration (run 'calibrate fit')", "no such file")
    try:
        payload = json.loads(path.read_text(encoding="utf-8"))
        return [CalibrationFit.from_dict(entry) for entry in payload["sessions"]]
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise InputError(
            str(path),
            "",
            "a calibration JSON written by 'calibrate fit'",
            f"{type(error).__name__}: {error}",
        ) from None


def fits_table(fits_by_gauge: dict[str, list[CalibrationFit]]) -> pd.DataFrame:
    """One row per gauge x session, sorted by gauge and date, columns :data:`FITS_COLUMNS`."""
    rows = []
    for gauge_id in sorted(fits_by_gauge):
        for fit, valid_from, valid_until in validity(fits_by_gauge[gauge_id]):
            c = list(fit.coefficients) + [None] * (4 - len(fit.coefficients))
            rows.append(
                {
                    "gauge_id": gauge_id,
                    "session_date": fit.session_date.isoformat() if fit.session_date else None,
                    "valid_from": valid_from.isoformat(),
                    "valid_until": valid_until.isoformat() if valid_until else None,
                    "model": fit.model,
                    "order": fit.order,
                    "hysteresis": fit.hysteresis,
                    "c0_V": c[0],
                    "c1_V_per_N": c[1],
                    "c2_V_per_N2": c[2],
                    "c3_V_per_N3": c[3],
                    "hysteresis_V": fit.hysteresis_V,
                    "residual_sd_V": fit.residual_sd_V,
                    "r_squared": fit.r_squared,
                    "linearity_pct_fs": fit.linearity_pct_fs,
                    "hysteresis_pct_fs": fit.hysteresis_pct_fs,
                    "repeatability_pct_fs": fit.repeatability_pct_fs,
                    "full_scale_N": fit.full_scale_N,
                    "n_points": fit.n_points,
                    "criterion": fit.criterion,
                    "n_warnings": len(fit.warnings),
                }
            )
    frame = pd.DataFrame(rows, columns=list(FITS_COLUMNS))
    for column in (
        "c0_V",
        "c1_V_per_N",
        "c2_V_per_N2",
        "c3_V_per_N3",
        "hysteresis_pct_fs",
        "repeatability_pct_fs",
    ):
        frame[column] = frame[column].astype(float)
    for column in ("gauge_id", "session_date", "valid_from", "valid_until", "model", "criterion"):
        frame[column] = frame[column].astype(object)
    return frame


def write_fits_table(path: str | Path, fits_by_gauge: dict[str, list[CalibrationFit]]) -> None:
    """Write ``processed/calibration/fits.parquet`` atomically."""
    write_table(path, fits_table(fits_by_gauge))
