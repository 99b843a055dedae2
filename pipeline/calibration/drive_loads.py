"""One drive's wheel loads from its gauge voltages and calibrations (the loads stage's compute).

Per wheel: the gauge's calibration (the session valid on the drive date, chosen by the caller)
is inverted (classical calibration estimator, uncertainty propagated from the fit). A gauge with
hysteresis is inverted on the branch estimated from its own readings
(:mod:`pipeline.calibration.branch`; ``loads.branch: mean``: on the mean branch, and then up
to half the branch gap between the two stops is not taken for drift, since the gauge may stand
on either branch at the final stop). The change of the four loads between the first and the
last standstill is split into the ground's diagonal warp (real load) and the gauges' zero drift
(:func:`pipeline.calibration.wheel_loads.stop_warp`; ``loads.remove_stop_warp``), and the
drift is removed linearly in time (:mod:`pipeline.calibration.wheel_loads`). The sum of the
four static loads is checked against the vehicle's weight and the difference goes into the
quality rows.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.calibration.branch import branch_detectable, estimate_branch
from pipeline.calibration.fit import CalibrationFit
from pipeline.calibration.inverse import voltage_to_load
from pipeline.calibration.settings import LoadsSettings
from pipeline.calibration.wheel_loads import (
    remove_linear_drift,
    standstill_mask,
    stop_means,
    stop_warp,
)
from pipeline.errors import InputError
from pipeline.quality import QualityRow, measured_row, quality_row
from pipeline.units import VOLTAGE_UNITS

STAGE = "loads"


def _first_run(mask: np.ndarray) -> slice:
    """The first run of True in ``mask`` (empty slice if none)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return slice(int(edges[0]), int(edges[1])) if edges.size else slice(0, 0)


def slope_V_per_N(fit: CalibrationFit, load_N: float) -> float:
    """The gauge's sensitivity ``f'(F)`` at a load, V/N."""
    derivative = np.polynomial.polynomial.polyder(np.asarray(fit.coefficients, dtype=float))
    return float(np.polynomial.polynomial.polyval(load_N, derivative))


def half_branch_gap_N(fit: CalibrationFit, load_N: np.ndarray) -> float:
    """Half the loading/unloading gap of a gauge, in N at its typical load (0 without)."""
    if not fit.hysteresis:
        return 0.0
    typical = float(np.nanmedian(load_N))
    return abs(float(fit.hysteresis_V)) / 2.0 / abs(slope_V_per_N(fit, typical))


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
    signals: pd.DataFrame | Callable[[str], np.ndarray],
    fits: Mapping[str, CalibrationFit],
    gauges: Mapping[str, str],
    *,
    vehicle_weight_N: float,
    payload_kg: float,
    strain_unit: str,
    standstill_speed_mps: float,
    max_static_load_error: float | None = None,
    source: str = "drive.yaml",
    settings: LoadsSettings | None = None,
    warp_pattern: np.ndarray | None = None,
) -> tuple[pd.DataFrame, list[QualityRow]]:
    """Wheel loads with their standard uncertainty, and the quality rows, of one drive.

    Parameters
    ----------
    signals : pandas.DataFrame or callable
        The ``signals`` table: time (s), distance (m), speed (m/s), a voltage (V) per wheel;
        or a function of a column name giving that column (read one at a time, as the stage
        does on a long drive).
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
    settings : LoadsSettings, optional
        params.yaml's ``loads`` (default: its defaults).
    warp_pattern : numpy.ndarray, optional
        The vehicle's diagonal warp, shape (4,)
        (:func:`pipeline.calibration.wheel_loads.warp_pattern`); without it no warp is
        separated from the drift.

    Returns
    -------
    loads : pandas.DataFrame
        Time (s), distance (m), per wheel its load and load standard uncertainty (N); one
        block per column, not copied.
    rows : list of QualityRow
    """
    settings = settings or LoadsSettings()
    column = signals if callable(signals) else (lambda name: signals[name].to_numpy())
    time = column(schema.TIME)
    standstill = standstill_mask(time, column(schema.SPEED), speed_limit_mps=standstill_speed_mps)
    interval = float(np.median(np.diff(time))) if time.size > 1 else 1.0
    frame: dict[str, np.ndarray] = {
        schema.TIME: time,
        schema.DISTANCE: column(schema.DISTANCE),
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
    alternatives = {unit: 0.0 for unit in VOLTAGE_UNITS if unit != strain_unit}
    first_stop = _first_run(standstill)
    ambiguity: dict[str, float] = {}
    for wheel in schema.WHEELS:
        fit = fits[wheel]
        volts = column(schema.volt(wheel))
        if settings.branch == "estimated" and branch_detectable(fit):
            branch = estimate_branch(
                fit,
                volts,
                interval,
                window_s=settings.branch_window_s,
                dead_band_sd=settings.branch_dead_band_sd,
                rest=first_stop,
            )
            load, load_sd = voltage_to_load(fit, volts, branch.direction, branch.uncertain)
            # the branch at the stops is estimated: their difference is not hysteresis
            ambiguity[wheel] = 0.0
            rows.append(
                quality_row(
                    STAGE,
                    "hysteresis branch uncertain",
                    schema.load(wheel),
                    branch.uncertain,
                    "flagged",
                    f"branch from the load's direction, {branch.switches} switches, dead band "
                    f"{branch.dead_band_N_per_s:.0f} N/s; uncertainty +- half the gap "
                    f"{half_branch_gap_N(fit, load):.1f} N where flagged",
                )
            )
            del branch
        else:
            # the mean branch (asked for, or a gap within the noise), the hysteresis carried
            # in the uncertainty everywhere
            load, load_sd = voltage_to_load(fit, volts)
            ambiguity[wheel] = half_branch_gap_N(fit, load)
        for unit in alternatives:
            # the same standstill read in another voltage unit (no drift removal needed)
            scale = VOLTAGE_UNITS[unit] / VOLTAGE_UNITS[strain_unit]
            other, _ = voltage_to_load(fit, volts[first_stop] * scale)
            alternatives[unit] += float(np.nanmean(other)) if other.size else np.nan
        del volts
        frame[schema.load(wheel)] = load
        frame[schema.load_sd(wheel)] = load_sd
    means = np.array([stop_means(frame[schema.load(w)], standstill) for w in schema.WHEELS])
    warp = np.zeros(len(schema.WHEELS))
    if settings.remove_stop_warp and warp_pattern is not None:
        slopes = np.array(
            [slope_V_per_N(fits[w], means[k, 0]) for k, w in enumerate(schema.WHEELS)]
        )
        warp = stop_warp(means[:, 1] - means[:, 0], np.asarray(warp_pattern, float), slopes)
    static_sum = 0.0
    for k, wheel in enumerate(schema.WHEELS):
        fit = fits[wheel]
        drift = remove_linear_drift(
            time, frame[schema.load(wheel)], standstill, ambiguity[wheel], float(warp[k])
        )
        frame[schema.load(wheel)] = drift.corrected_N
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
        if settings.remove_stop_warp and warp_pattern is not None:
            rows.append(
                measured_row(
                    STAGE,
                    "stop warp kept",
                    schema.load(wheel),
                    float(warp[k]),
                    "N of the change between first and last standstill: the ground's diagonal "
                    "warp (+,-,-,+), real load, not taken for drift",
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
    return pd.DataFrame(frame, columns=columns, copy=False), rows
