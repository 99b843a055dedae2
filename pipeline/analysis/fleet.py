"""Fleet statistics across drives (pure): lazy polars scans of per-drive Parquet outputs.

The per-drive comparison tables are scanned lazily (only the needed columns and the steady
sections of the reference model are read); the cross-drive regressions of the measured dynamic
load coefficient (DLC) on roughness (IRI, m/km) and sqrt(speed) are fitted with statsmodels:
ordinary least squares over all section x wheel rows, and a linear mixed model with a random
intercept per group (vehicle or drive), since rows of one drive or car are not independent.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import statsmodels.formula.api as smf

COEFFICIENT_COLUMNS = ["term", "estimate", "std_error", "ci_low", "ci_high", "p_value"]


def scan_comparisons(
    files: Sequence[Path],
    drive_ids: Sequence[str],
    vehicle_ids: Sequence[str] | None = None,
) -> pl.LazyFrame:
    """All drives' comparison tables as one lazy frame with ``drive_id`` (and ``vehicle_id``)."""
    vehicles = vehicle_ids if vehicle_ids is not None else [""] * len(drive_ids)
    frames = [
        pl.scan_parquet(path).with_columns(
            pl.lit(drive_id).alias("drive_id"), pl.lit(vehicle).alias("vehicle_id")
        )
        for path, drive_id, vehicle in zip(files, drive_ids, vehicles, strict=True)
    ]
    return pl.concat(frames, how="diagonal_relaxed")


def reference_rows(comparisons: pl.LazyFrame, model: str, tyre_model: str) -> pl.Expr:
    """Filter of the steady rows of one (model, tyre model) from included sections (tables
    written before ``included`` existed count every row as included)."""
    keep = (pl.col("model") == model) & (pl.col("tyre_model") == tyre_model) & pl.col("steady")
    if "included" in comparisons.collect_schema().names():
        keep = keep & pl.col("included").fill_null(True)
    return keep


def regression_rows(comparisons: pl.LazyFrame, model: str, tyre_model: str) -> pd.DataFrame:
    """Steady section x wheel rows of the reference model with finite DLC, IRI and speed;
    ``sqrt_speed`` in sqrt(m/s)."""
    rows = (
        comparisons.filter(reference_rows(comparisons, model, tyre_model))
        .select(["drive_id", "vehicle_id", "measured_dlc", "iri_m_per_km", "mean_speed_kmh"])
        .drop_nulls()
        .filter(
            pl.col("measured_dlc").is_finite()
            & pl.col("iri_m_per_km").is_finite()
            & pl.col("mean_speed_kmh").is_finite()
        )
        .sort(["drive_id", "iri_m_per_km", "mean_speed_kmh", "measured_dlc"])
        .collect()
        .to_pandas()
    )
    return rows.assign(sqrt_speed=np.sqrt(rows["mean_speed_kmh"] / 3.6))


def _coefficients(fit, names: Sequence[str]) -> pd.DataFrame:
    ci = fit.conf_int()
    names = list(names)
    return pd.DataFrame(
        {
            "term": names,
            "estimate": fit.params[names].to_numpy(),
            "std_error": fit.bse[names].to_numpy(),
            "ci_low": ci.loc[names, 0].to_numpy(),
            "ci_high": ci.loc[names, 1].to_numpy(),
            "p_value": fit.pvalues[names].to_numpy(),
        }
    )


def dlc_mixed_model(
    comparisons: pl.LazyFrame, model: str, tyre_model: str, group: str = "vehicle_id"
) -> tuple[pd.DataFrame, float]:
    """MixedLM ``measured_dlc ~ iri_m_per_km + sqrt_speed`` with a random intercept per
    ``group`` (``vehicle_id`` or ``drive_id``), fitted by REML.

    Returns
    -------
    (DataFrame, float)
        Fixed-effect coefficients (columns of :data:`COEFFICIENT_COLUMNS`) and the variance
        of the random intercept [-]; an empty table and NaN with fewer than 2 groups or 8 rows,
        or when the fit fails.
    """
    import warnings

    rows = regression_rows(comparisons, model, tyre_model)
    if len(rows) < 8 or rows[group].nunique() < 2:
        return pd.DataFrame(columns=COEFFICIENT_COLUMNS), float("nan")
    with warnings.catch_warnings():
        # convergence warnings of a near-zero group variance are reported by the variance
        warnings.simplefilter("ignore")
        try:
            fit = smf.mixedlm(
                "measured_dlc ~ iri_m_per_km + sqrt_speed", data=rows, groups=rows[group]
            ).fit(reml=True)
        except (np.linalg.LinAlgError, ValueError):
            return pd.DataFrame(columns=COEFFICIENT_COLUMNS), float("nan")
    names = ["Intercept", "iri_m_per_km", "sqrt_speed"]
    return _coefficients(fit, names), float(np.asarray(fit.cov_re)[0, 0])


def fleet_summary(comparisons: pl.LazyFrame, model: str, tyre_model: str) -> pd.DataFrame:
    """Per drive and speed class (steady sections): mean DLC, IRI, peak load, RMSE."""
    return (
        comparisons.filter(reference_rows(comparisons, model, tyre_model))
        .group_by(["drive_id", "nominal_speed_kmh"])
        .agg(
            pl.col("iri_m_per_km").mean().alias("iri_m_per_km"),
            pl.col("measured_dlc").mean().alias("dlc_measured"),
            pl.col("simulated_dlc").mean().alias("dlc_simulated"),
            pl.col("measured_peak_N").max().alias("peak_measured_N"),
            pl.col("rmse_N").mean().alias("rmse_N"),
            pl.col("correlation").mean().alias("correlation"),
        )
        .sort(["drive_id", "nominal_speed_kmh"])
        .collect()
        .to_pandas()
    )


def dlc_regression(comparisons: pl.LazyFrame, model: str, tyre_model: str) -> pd.DataFrame:
    """OLS of measured DLC on IRI and sqrt(speed) over all steady section x wheel rows.

    Returns a coefficient table (estimate, std error, 95 % interval, p-value); empty when
    there are too few rows to fit.
    """
    rows = regression_rows(comparisons, model, tyre_model)
    if len(rows) < 5:
        return pd.DataFrame(columns=COEFFICIENT_COLUMNS)
    fit = smf.ols("measured_dlc ~ iri_m_per_km + sqrt_speed", data=rows).fit()
    return _coefficients(fit, list(fit.params.index))
