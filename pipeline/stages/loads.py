"""Stage ``loads``: gauge voltages -> wheel loads in N with standard uncertainty.

Per wheel: the gauge's calibration valid on the drive date is inverted (classical calibration
estimator, uncertainty propagated from the fit; the mean branch for a gauge with hysteresis),
then the linear zero drift between the first and last standstill is removed
(:mod:`pipeline.calibration.wheel_loads`). The sum of the four static loads is checked against the
vehicle's weight and the difference goes into the quality table.

A gauge with hysteresis may stand on either branch at the final stop, so up to half the branch
gap between the two stops is not taken for drift.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.calibration.inverse import voltage_to_load
from pipeline.calibration.select import select_fit
from pipeline.calibration.wheel_loads import remove_linear_drift, standstill_mask
from pipeline.config import PipelineConfig
from pipeline.errors import InputError
from pipeline.io.calibration import read_gauge_fits
from pipeline.io.drive import VOLTAGE_UNITS, read_drive_meta
from pipeline.io.parquet import read_table, write_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.quality import QualityRow, measured_row, quality_frame, quality_row

STAGE = "loads"


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``loads`` for one drive."""
    loads, quality = drive_loads(
        paths,
        drive_id,
        config.smoothing.standstill_speed_mps,
        max_static_load_error=config.ingest.max_static_load_error,
    )
    write_table(paths.table("loads", drive_id), loads)
    write_table(paths.quality(STAGE, drive_id), quality_frame(quality))


def _first_run(mask: np.ndarray) -> slice:
    """The first run of True in ``mask`` (empty slice if none)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return slice(int(edges[0]), int(edges[1])) if edges.size else slice(0, 0)


def half_branch_gap_N(fit, load_N: np.ndarray) -> float:
    """Half the loading/unloading gap of a gauge, in N at its typical load (0 without)."""
    if not fit.hysteresis:
        return 0.0
    typical = float(np.nanmedian(load_N))
    slope = np.polynomial.polynomial.polyval(
        typical, np.polynomial.polynomial.polyder(np.asarray(fit.coefficients, dtype=float))
    )
    return abs(float(fit.hysteresis_V)) / 2.0 / abs(float(slope))


def check_static_sum(
    meta,
    static_sum_N: float,
    weight_N: float,
    limit: float,
    alternatives: dict[str, float],
) -> None:
    """Refuse a static wheel-load sum further than ``limit`` (a fraction) from the weight.

    ``alternatives`` maps another voltage unit to the static sum it would give; one within the
    limit is named as the likely fix. A sum that differs for another reason (a gauge swapped or
    inverted, a wrong calibration, load on board) gets the list of things to check.
    """
    error = (static_sum_N - weight_N) / weight_N
    if not np.isfinite(static_sum_N) or abs(error) <= limit:
        return
    fits = [u for u, total in alternatives.items() if abs(total / weight_N - 1.0) <= limit]
    if fits:
        hint = f"voltages in {fits[0]} declared as {meta.strain.unit}? set strain.unit: {fits[0]}"
    else:
        hint = (
            "check strain.unit, the channel signs and gauges (strain.channels, strain.gauges), "
            "or declare the load on board as payload_kg"
        )
    raise InputError(
        str(meta.source),
        "key strain.unit",
        f"a static wheel-load sum within {limit:.0%} of the vehicle's weight {weight_N:.0f} N "
        f"(vehicle file + payload_kg {meta.payload_kg:g} kg; params.yaml "
        "ingest.max_static_load_error)",
        f"{static_sum_N:.0f} N ({100 * error:+.0f} %) ({hint})",
    )


def drive_loads(
    paths: Paths,
    drive_id: str,
    standstill_speed_mps: float,
    *,
    max_static_load_error: float | None = None,
    meta=None,
    signals: pd.DataFrame | None = None,
    fits: dict | None = None,
) -> tuple[pd.DataFrame, list[QualityRow]]:
    """Loads and quality rows of one drive (reads inputs, writes nothing).

    With ``max_static_load_error`` (a fraction) a static wheel-load sum further from the
    vehicle's weight plus ``payload_kg`` is refused (:func:`check_static_sum`). ``meta`` and
    ``signals`` (an ingest result's, e.g. in ``validate``) replace reading them from disk, and
    ``fits`` (gauge id -> its fitted sessions, e.g. fitted in memory) the recorded
    calibrations.
    """
    meta = meta or read_drive_meta(paths, drive_id)
    vehicle = read_vehicle(paths, meta.vehicle_id)
    if signals is None:
        signals = read_table(paths.table("signals", drive_id))
    time = signals[schema.TIME].to_numpy()
    standstill = standstill_mask(
        time, signals[schema.SPEED].to_numpy(), speed_limit_mps=standstill_speed_mps
    )
    frame: dict[str, np.ndarray] = {
        schema.TIME: time,
        schema.DISTANCE: signals[schema.DISTANCE].to_numpy(),
    }
    rows: list[QualityRow] = [
        quality_row(
            STAGE,
            "standstill",
            schema.SPEED,
            standstill,
            "flagged",
            f"speed below {standstill_speed_mps:g} m/s for at least 1 s",
        ),
    ]
    static_sum = 0.0
    alternatives = {unit: 0.0 for unit in VOLTAGE_UNITS if unit != meta.strain.unit}
    first_stop = _first_run(standstill)
    for wheel in schema.WHEELS:
        gauge_id = meta.strain.gauges[wheel]
        json_path = paths.calibration_json(gauge_id)
        if fits is None and not json_path.is_file():
            raise InputError(
                str(meta.source),
                f"key strain.gauges.{wheel}",
                f"a calibration of gauge {gauge_id} in raw/calibration",
                f"none for drive {drive_id}",
            )
        gauge_fits = fits[gauge_id] if fits is not None else read_gauge_fits(json_path)
        fit = select_fit(gauge_fits, meta.date, gauge_id=gauge_id, drive_id=drive_id)
        # drive data do not tell the loading direction: the mean branch, with the hysteresis
        # carried in the uncertainty as a uniform term (pipeline.calibration.inverse)
        volts = signals[schema.volt(wheel)].to_numpy()
        load, load_sd = voltage_to_load(fit, volts)
        for unit in alternatives:
            # the same standstill read in another voltage unit (no drift removal needed)
            scale = VOLTAGE_UNITS[unit] / VOLTAGE_UNITS[meta.strain.unit]
            other, _ = voltage_to_load(fit, volts[first_stop] * scale)
            alternatives[unit] += float(np.nanmean(other)) if other.size else np.nan
        drift = remove_linear_drift(time, load, standstill, half_branch_gap_N(fit, load))
        frame[schema.load(wheel)] = drift.corrected_N
        frame[schema.load_sd(wheel)] = load_sd
        static_sum += drift.static_load_N
        rows.append(
            measured_row(
                STAGE,
                "calibration session",
                schema.load(wheel),
                float(fit.order),
                f"gauge {gauge_id}, session {fit.session_date}, "
                f"model {fit.model}{' + hysteresis' if fit.hysteresis else ''}",
            )
        )
        rows.append(
            measured_row(
                STAGE,
                "zero drift removed",
                schema.load(wheel),
                drift.drift_rate_N_per_s * (time[-1] - time[0]),
                "N over the drive, linear between first and last standstill",
            )
        )
        rows.append(
            measured_row(
                STAGE,
                "static load",
                schema.load(wheel),
                drift.static_load_N,
                "N, mean over the first standstill",
            )
        )
    weight = vehicle.total_weight_N + meta.payload_kg * schema.GRAVITY_MPS2
    if max_static_load_error is not None:
        check_static_sum(meta, static_sum, weight, max_static_load_error, alternatives)
    rows.append(
        measured_row(
            STAGE,
            "static sum minus vehicle weight",
            "all wheels",
            static_sum - weight,
            f"N; measured {static_sum:.0f} N vs vehicle file + payload {weight:.0f} N "
            f"({100 * (static_sum - weight) / weight:+.2f} %)",
        )
    )
    columns = [schema.TIME, schema.DISTANCE]
    for wheel in schema.WHEELS:
        columns += [schema.load(wheel), schema.load_sd(wheel)]
    return pd.DataFrame(frame, columns=columns), rows
