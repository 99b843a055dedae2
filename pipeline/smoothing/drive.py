"""Smoothing of one drive's wheel loads and its quality rows (the stage's compute).

Per wheel: empty cells are missing; a channel frozen on one value for a spike window while the
car moves is a dropout; both are treated as missing. The rest is
:func:`pipeline.smoothing.channel.smooth_channel`. Every decision goes to the quality table:
both noise estimates and the one used, every model's likelihood and criterion, the chosen
model's parameters, each flagged spike with its size, the never-worse ratio, and a
``warning: ...`` row (action ``flagged``) where the noise estimates disagree by more than a
factor of two or the loads were passed through unsmoothed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.calibration.wheel_loads import standstill_mask
from pipeline.config import SmoothingSettings
from pipeline.quality import QualityRow, measured_row, quality_row
from pipeline.smoothing.channel import (
    ChannelResult,
    ChannelSettings,
    resonant_parameters,
    smooth_channel,
)
from pipeline.smoothing.noise import NoiseEstimate
from pipeline.smoothing.spikes import constant_run_mask, missing_mask

STAGE = "smooth"
#: Noise estimates further apart than this factor get a warning row.
NOISE_DISAGREEMENT = 2.0


def channel_settings(settings: SmoothingSettings) -> ChannelSettings:
    """The channel-level subset of the stage's settings."""
    band = tuple(settings.noise_band)
    if len(band) != 2 or not 0.0 < band[0] < band[1] <= 1.0:
        from pipeline.errors import InputError

        raise InputError(
            "params.yaml",
            "key smoothing.noise_band",
            "[low, high] with 0 < low < high <= 1",
            repr(list(band)),
        )
    return ChannelSettings(
        model=settings.model,
        criterion=settings.criterion,
        spike_threshold=settings.spike_threshold,
        spike_window_s=settings.spike_window_s,
        prescreen_threshold=settings.prescreen_threshold,
        settle_s=settings.settle_s,
        leave_s=settings.leave_s,
        noise_band=(float(band[0]), float(band[1])),
        fit_max_s=settings.fit_max_s,
    )


def smooth_loads(
    loads: pd.DataFrame, speed_mps: np.ndarray, settings: SmoothingSettings
) -> tuple[pd.DataFrame, list[QualityRow], dict[str, ChannelResult]]:
    """Smoothed loads (same rows and columns as ``loads``), quality rows, per-wheel results.

    Parameters
    ----------
    loads : pandas.DataFrame
        The ``loads`` table (time, distance, per wheel load and load sd, N).
    speed_mps : numpy.ndarray, shape (n,)
        Vehicle speed on the same rows, m/s.
    settings : SmoothingSettings
    """
    columns = list(loads.columns)
    frame, rows, results = smooth_columns(
        lambda name: loads[name].to_numpy(), columns, speed_mps, settings
    )
    return pd.DataFrame(frame, columns=columns), rows, results


def smooth_columns(
    column: Callable[[str], np.ndarray],
    columns: list[str],
    speed_mps: np.ndarray,
    settings: SmoothingSettings,
) -> tuple[dict[str, np.ndarray], list[QualityRow], dict[str, ChannelResult]]:
    """:func:`smooth_loads` with the ``loads`` table read one column at a time.

    Parameters
    ----------
    column : callable
        ``column(name)``: that column of the ``loads`` table, shape (n,); asked for once per
        column, so that a long drive's table is never in memory at once.
    columns : list of str
        The table's columns (time, distance, per wheel load and load sd).
    speed_mps : numpy.ndarray, shape (n,)
    settings : SmoothingSettings

    Returns
    -------
    dict
        Column name -> values (n,), the smoothed table's columns (time, distance, per wheel
        the smoothed load and its sd, N).
    list of QualityRow
    dict
        Wheel -> ChannelResult (without the filter moments).
    """
    time = column(schema.TIME)
    interval = float(np.median(np.diff(time)))
    window = max(5, 2 * round(settings.spike_window_s / interval / 2) + 1)
    standstill = standstill_mask(time, speed_mps, speed_limit_mps=settings.standstill_speed_mps)
    channel = channel_settings(settings)
    frame: dict[str, np.ndarray] = {schema.TIME: time, schema.DISTANCE: column(schema.DISTANCE)}
    rows: list[QualityRow] = []
    results: dict[str, ChannelResult] = {}
    warm = None  # the previous wheel's resonant fit, an extra start for the next one
    for wheel in schema.WHEELS:
        name = schema.load(wheel)
        load = np.asarray(column(name), dtype=float)
        missing = missing_mask(load)
        # a frozen channel repeats its last value; a moving car's load never does for 50 ms
        frozen = constant_run_mask(load, min_run=window) & ~missing & ~standstill
        result = smooth_channel(
            load,
            interval,
            standstill,
            missing | frozen,
            channel,
            warm_start=warm,
            keep_output=False,
        )
        del load
        warm = resonant_parameters(result) or warm
        # the filter/smoother moments (~130 bytes per sample) are not kept for four wheels
        results[wheel] = dataclasses.replace(result, output=None)
        frame[name] = result.smoothed_N
        frame[schema.load_sd(wheel)] = result.smoothed_sd_N
        rows += [
            quality_row(
                STAGE,
                "missing",
                name,
                missing,
                "flagged",
                "no load (empty cell upstream); bridged by the smoother",
            ),
            quality_row(
                STAGE,
                "frozen",
                name,
                frozen,
                "flagged",
                f"constant for at least {window} samples while driving; treated as missing",
            ),
        ]
        rows += channel_rows(result, name, time, channel)
    return frame, rows, results


def noise_warning(noise: NoiseEstimate, column: str, n: int) -> QualityRow | None:
    """The ``warning: noise estimates disagree`` row, or None within :data:`NOISE_DISAGREEMENT`.

    The text says which estimate is the larger and what that means. A moving floor above the
    standstill estimate is content of the signal up to Nyquist, not noise: on the sample
    drives (synthetic, truth known) the standstill estimate is within 6 % of the gauges' true
    noise while the moving floor is 4-17x larger, because the true load itself has a floor of
    22-63 N there (the 1 kHz simulation decimated to 200 Hz without an anti-alias filter,
    road texture) and the calibrated load adds 9-29 N of gauge-side content (hysteresis
    switching with the load direction). The warning is then correct: this is not noise a
    smoother could remove.
    """
    if not (np.isfinite(noise.ratio) and noise.ratio > NOISE_DISAGREEMENT):
        return None
    if noise.moving_sd_N > noise.standstill_sd_N:
        meaning = (
            "the moving signal carries load or gauge content up to Nyquist (wheel-hop "
            "harmonics, road texture, aliasing, hysteresis switching), which no smoother can "
            "tell from noise"
        )
    else:
        meaning = (
            "the standstill samples carry more than white noise (vibration at rest, steps, "
            "settling beyond the settle time) or the moving signal is low-pass filtered"
        )
    return QualityRow(
        STAGE,
        "warning: noise estimates disagree",
        column,
        "flagged",
        n,
        n,
        float(noise.ratio),
        f"standstill {noise.standstill_sd_N:.3g} N vs moving {noise.moving_sd_N:.3g} N "
        f"(factor {noise.ratio:.2f} > {NOISE_DISAGREEMENT:g}): {meaning}; the "
        f"{noise.source} estimate is used",
    )


def channel_rows(
    result: ChannelResult, column: str, time_s: np.ndarray, settings: ChannelSettings
) -> list[QualityRow]:
    """Quality rows of one smoothed channel (module docstring)."""
    n = time_s.size
    noise = result.noise
    rows = [
        measured_row(
            STAGE,
            "noise sd (standstill)",
            column,
            noise.standstill_sd_N,
            f"N; robust spread of the differences over {noise.n_standstill} standstill "
            f"samples, {settings.settle_s:g} s after each stop and {settings.leave_s:g} s "
            "before moving off left out",
        ),
        measured_row(
            STAGE,
            "noise sd (moving)",
            column,
            noise.moving_sd_N,
            f"N; PSD floor over {settings.noise_band[0]:g}-{settings.noise_band[1]:g} of "
            f"Nyquist, {noise.n_moving} moving samples",
        ),
        measured_row(
            STAGE,
            "measurement noise sd",
            column,
            noise.used_sd_N,
            f"N; the {noise.source} estimate, used as R",
        ),
    ]
    warning = noise_warning(noise, column, n)
    if warning is not None:
        rows.append(warning)
    criterion = settings.criterion
    for fit in result.fits:
        rows.append(
            measured_row(
                STAGE,
                f"model {criterion}",
                column,
                getattr(fit, criterion),
                f"{fit.name}; log-likelihood {fit.log_likelihood:.1f} over {fit.n_likelihood} "
                f"samples, {fit.model.n_parameters} parameters"
                + ("; chosen" if fit.name == result.chosen else ""),
            )
        )
    chosen = result.fits[0]
    for key, value in chosen.parameters.items():
        rows.append(measured_row(STAGE, f"model parameter {key}", column, value, chosen.name))
    rows.append(
        quality_row(
            STAGE,
            "prescreened",
            column,
            result.prescreened,
            "flagged",
            "gross outliers of a local quadratic fit, kept out of the model fit only",
        )
    )
    if result.spike_index.size:
        for k, size, score in zip(
            result.spike_index, result.spike_size_N, result.spike_score, strict=True
        ):
            rows.append(
                QualityRow(
                    STAGE,
                    "spike",
                    column,
                    "flagged",
                    1,
                    n,
                    float(size),
                    f"N (load minus the model's interpolation); sample {int(k)} at "
                    f"t = {time_s[k]:.3f} s, {score:.1f} model sd > {settings.spike_threshold:g}; "
                    "treated as missing",
                )
            )
    else:
        rows.append(
            quality_row(
                STAGE,
                "spike",
                column,
                np.zeros(n, dtype=bool),
                "flagged",
                f"no leave-one-out residual beyond {settings.spike_threshold:g} model sd",
            )
        )
    rows.append(
        measured_row(
            STAGE,
            "smoothed error / noise variance",
            column,
            result.error_ratio,
            f"{result.chosen}; expected error variance of the smoothed load over R from the "
            "leave-one-out residuals (< 1: smoothing helps)",
        )
    )
    if result.passed_through:
        rows.append(
            QualityRow(
                STAGE,
                "warning: passed through unsmoothed",
                column,
                "flagged",
                n,
                n,
                float(result.error_ratio),
                f"the {result.chosen} model's interpolation is no better than the raw samples "
                "(ratio >= 1); calibrated loads kept, only missing samples and spikes bridged",
            )
        )
    return rows
