"""One drive's wheel loads from its gauge voltages and calibrations (the loads stage's compute).

Per wheel: the gauge's calibration (the session valid on the drive date, chosen by the caller)
is inverted (classical calibration estimator, uncertainty propagated from the fit; the mean
branch for a gauge with hysteresis), then the linear zero drift between the first and last
standstill is removed (:mod:`pipeline.calibration.wheel_loads`). A gauge with hysteresis may
stand on either branch at the final stop, so up to half the branch gap between the two stops
is not taken for drift. The sum of the four static loads is checked against the vehicle's
weight and the difference goes into the quality rows.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.calibration.fit import CalibrationFit
from pipeline.calibration.inverse import voltage_to_load
from pipeline.calibration.wheel_loads import remove_linear_drift, standstill_mask
from pipeline.errors import InputError
from pipeline.quality import QualityRow, measured_row, quality_row
from pipeline.units import VOLTAGE_UNITS

STAGE = "loads"


def _first_run(mask: np.ndarray) -> slice:
    """The first run of True in ``mask`` (empty slice if none)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return slice(int(edges[0]), int(edges[1])) if edges.size else slice(0, 0)


def half_branch_gap_N(fit: CalibrationFit, load_N: np.ndarray) -> float:
    """Half the loading/unloading gap of a gauge, in N at its typical load (0 without)."""
    if not fit.hysteresis:
        return 0.0
    typical = float(np.nanmedian(load_N))
    slope = np.polynomial.polynomial.polyval(
        typical, np.polynomial.polynomial.polyder(np.asarray(fit.coefficients, dtype=float))
    )
    return abs(float(fit.hysteresis_V)) / 2.0 / abs(float(slope))


def check_static_sum(
    static_sum_N: float,
    weight_N: float,
    limit: float,
    alternatives: dict[str, float],
    *,
    source: str,
    strain_unit: str,
    payload_kg: float,
) -> None:
    """Refuse a static wheel-load sum further than ``limit`` (a fraction) from the weight.

    ``alternatives`` maps another voltage unit to the static sum it would give; one within the
    limit is named as the likely fix. A sum that differs for another reason (a gauge swapped or
    inverted, a wrong calibration, load on board) gets the list of things to check.
    ``source`` (drive.yaml), ``strain_unit`` (its declared voltage unit) and ``payload_kg``
    are for the message.
    """
    error = (static_sum_N - weight_N) / weight_N
    if not np.isfinite(static_sum_N) or abs(error) <= limit:
        return
    fits = [u for u, total in alternatives.items() if abs(total / weight_N - 1.0) <= limit]
    if fits:
        hint = f"voltages in {fits[0]} declared as {strain_unit}? set strain.unit: {fits[0]}"
    else:
        hint = (
            "check strain.unit, the channel signs and gauges (strain.channels, strain.gauges), "
            "or declare the load on board as payload_kg"
        )
    raise InputError(
        source,
        "key strain.unit",
        f"a static wheel-load sum within {limit:.0%} of the vehicle's weight {weight_N:.0f} N "
        f"(vehicle file + payload_kg {payload_kg:g} kg; params.yaml "
        "ingest.max_static_load_error)",
        f"{static_sum_N:.0f} N ({100 * error:+.0f} %) ({hint})",
    )


def calibrated_loads(
    signals: pd.DataFrame,
    fits: Mapping[str, CalibrationFit],
    gauges: Mapping[str, str],
    *,
    vehicle_weight_N: float,
    payload_kg: float,
    strain_unit: str,
    standstill_speed_mps: float,
    max_static_load_error: float | None = None,
    source: str = "drive.yaml",
) -> tuple[pd.DataFrame, list[QualityRow]]:
    """Wheel loads with their standard uncertainty, and the quality rows, of one drive.

    Parameters
    ----------
    signals : pandas.DataFrame
        The ``signals`` table: time (s), distance (m), speed (m/s), a voltage (V) per wheel.
    fits : mapping
        Wheel -> the calibration of its gauge valid on the drive date.
    gauges : mapping
        Wheel -> its gauge id (drive.yaml), for the quality rows.
    vehicle_weight_N : float
        The vehicle file's total weight, N; ``payload_kg`` (drive.yaml) is added to it.
    payload_kg : float
    strain_unit : str
        The voltage unit drive.yaml declares (the static check names another that would fit).
    standstill_speed_mps : float
        Below it (for at least 1 s) the car stands: the drift anchors and static loads.
    max_static_load_error : float, optional
        With it (a fraction), a static wheel-load sum further from the weight is refused
        (:func:`check_static_sum`).
    source : str
        The drive.yaml path, for messages.

    Returns
    -------
    loads : pandas.DataFrame
        Time (s), distance (m), per wheel its load and load standard uncertainty (N).
    rows : list of QualityRow
    """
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
    alternatives = {unit: 0.0 for unit in VOLTAGE_UNITS if unit != strain_unit}
    first_stop = _first_run(standstill)
    for wheel in schema.WHEELS:
        fit = fits[wheel]
        # drive data do not tell the loading direction: the mean branch, with the hysteresis
        # carried in the uncertainty as a uniform term (pipeline.calibration.inverse)
        volts = signals[schema.volt(wheel)].to_numpy()
        load, load_sd = voltage_to_load(fit, volts)
        for unit in alternatives:
            # the same standstill read in another voltage unit (no drift removal needed)
            scale = VOLTAGE_UNITS[unit] / VOLTAGE_UNITS[strain_unit]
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
                f"gauge {gauges[wheel]}, session {fit.session_date}, "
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
    weight = vehicle_weight_N + payload_kg * schema.GRAVITY_MPS2
    if max_static_load_error is not None:
        check_static_sum(
            static_sum,
            weight,
            max_static_load_error,
            alternatives,
            source=source,
            strain_unit=strain_unit,
            payload_kg=payload_kg,
        )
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
