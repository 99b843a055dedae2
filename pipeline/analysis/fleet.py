"""Fleet statistics across drives (pure): lazy polars scans of per-drive Parquet outputs.

The per-drive comparison tables are scanned lazily (only the needed columns and the steady
sections of the reference model are read); the cross-drive regressions of the measured dynamic
load coefficient (DLC) on roughness (IRI, m/km) and sqrt(speed) are fitted with statsmodels:
ordinary least squares over all section x wheel rows, and a linear mixed model with a random
intercept per group (vehicle or drive), since rows of one drive or car are not independent.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import statsmodels.formula.api as smf

from pipeline import schema
from pipeline.units import KMH_PER_MPS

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
    written before ``included`` existed count every row as included), and of one car per
    drive: the drive's answer, the identified car where it was simulated, else the nominal
    one (:func:`pipeline.schema.headline_vehicle`; a table without ``vehicle`` is nominal)."""
    keep = (pl.col("model") == model) & (pl.col("tyre_model") == tyre_model) & pl.col("steady")
    names = comparisons.collect_schema().names()
    if "included" in names:
        keep = keep & pl.col("included").fill_null(True)
    if schema.VEHICLE in names:
        vehicle = pl.col(schema.VEHICLE).fill_null(schema.NOMINAL_VEHICLE)
        identified = (vehicle == schema.IDENTIFIED_VEHICLE).any().over("drive_id")
        headline = (
            pl.when(identified)
            .then(pl.lit(schema.IDENTIFIED_VEHICLE))
            .otherwise(pl.lit(schema.NOMINAL_VEHICLE))
        )
        keep = keep & (vehicle == headline)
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
    return rows.assign(sqrt_speed=np.sqrt(rows["mean_speed_kmh"] / KMH_PER_MPS))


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
    """Per drive and speed class (steady included sections): mean DLC (over the vehicle
    file's static load where the tables have it), IRI, peak load, RMSE and, where present,
    the bias-removed RMSE and the measured and simulated lift-off shares.

    ``simulated_car`` says whose simulated DLC it is: ``"identified (<drive>)"``, the car
    identified from that drive, where it was simulated, else ``"nominal (<vehicle file>)"``
    (:func:`reference_rows`)."""
    names = comparisons.collect_schema().names()
    vehicle = (
        pl.col(schema.VEHICLE).fill_null(schema.NOMINAL_VEHICLE)
        if schema.VEHICLE in names
        else pl.lit(schema.NOMINAL_VEHICLE)
    )
    car = (
        pl.when(vehicle.first() == schema.IDENTIFIED_VEHICLE)
        .then(pl.format("identified ({})", pl.col("drive_id").first()))
        .otherwise(pl.format("nominal ({})", pl.col("vehicle_id").first()))
        .alias("simulated_car")
    )
    suffix = "_dlc_vehicle_static" if "measured_dlc_vehicle_static" in names else "_dlc"
    extra = [
        pl.col(column).mean().alias(alias)
        for column, alias in (
            ("rmse_unbiased_N", "rmse_unbiased_N"),
            ("bias_pct", "bias_pct"),
            ("measured_contact_loss_fraction", "liftoff_measured_fraction"),
            ("simulated_airborne_fraction", "liftoff_simulated_fraction"),
        )
        if column in names
    ]
    return (
        comparisons.filter(reference_rows(comparisons, model, tyre_model))
        .group_by(["drive_id", "nominal_speed_kmh"])
        .agg(
            pl.col("iri_m_per_km").mean().alias("iri_m_per_km"),
            pl.col(f"measured{suffix}").mean().alias("dlc_measured"),
            pl.col(f"simulated{suffix}").mean().alias("dlc_simulated"),
            pl.col("measured_peak_N").max().alias("peak_measured_N"),
            pl.col("rmse_N").mean().alias("rmse_N"),
            pl.col("correlation").mean().alias("correlation"),
            car,
            *extra,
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


# models with the section and wheel rows nested in their drive ------------------------------
FORMULA = "dlc ~ iri_m_per_km + sqrt_speed"
TERM_WORDS = {
    "iri_m_per_km": ("IRI", "m/km of IRI"),
    "sqrt_speed": ("sqrt(speed)", "(m/s)^0.5 of sqrt(speed)"),
}


@dataclass(frozen=True)
class FleetModel:
    """One fitted (or refused) fleet model of the DLC.

    ``table`` has :data:`COEFFICIENT_COLUMNS` (empty when the model cannot be estimated,
    ``note`` then says why); ``df`` is the degrees of freedom of the t intervals (NaN for
    Wald z intervals); ``sentences`` say each slope in plain words.
    """

    name: str
    source: str
    table: pd.DataFrame
    n_rows: int
    n_drives: int
    df: float
    note: str
    variances: dict[str, float] = field(default_factory=dict)
    sentences: tuple[str, ...] = ()


def model_rows(comparisons: pl.LazyFrame, model: str, tyre_model: str, source: str) -> pd.DataFrame:
    """Steady included section x wheel rows with ``dlc`` (``source``: measured or simulated,
    over the vehicle file's static load where the table has it), IRI and sqrt(speed)."""
    names = comparisons.collect_schema().names()
    column = (
        f"{source}_dlc_vehicle_static"
        if f"{source}_dlc_vehicle_static" in names
        else f"{source}_dlc"
    )
    rows = (
        comparisons.filter(reference_rows(comparisons, model, tyre_model))
        .select(
            [
                "drive_id",
                "vehicle_id",
                "section_id",
                "wheel",
                pl.col(column).alias("dlc"),
                "iri_m_per_km",
                "mean_speed_kmh",
            ]
        )
        .drop_nulls()
        .filter(
            pl.col("dlc").is_finite()
            & pl.col("iri_m_per_km").is_finite()
            & pl.col("mean_speed_kmh").is_finite()
        )
        .sort(["drive_id", "section_id", "wheel"])
        .collect()
        .to_pandas()
    )
    return rows.assign(sqrt_speed=np.sqrt(rows["mean_speed_kmh"] / KMH_PER_MPS))


def _sentences(table: pd.DataFrame, source: str, df: float) -> tuple[str, ...]:
    out = []
    for row in table.itertuples(index=False):
        if row.term not in TERM_WORDS or not np.isfinite(row.estimate):
            continue
        words, unit = TERM_WORDS[row.term]
        if np.isfinite(row.std_error) and np.isfinite(row.p_value):
            verdict = (
                "differs from zero at the 5 % level"
                if row.p_value < 0.05
                else "cannot be told from zero at the 5 % level"
            )
            basis = f"t with {df:g} degrees of freedom" if np.isfinite(df) else "Wald z"
            out.append(
                f"{source.capitalize()} DLC changes by {row.estimate:+.3g} per {unit} "
                f"(95 % interval {row.ci_low:+.3g} to {row.ci_high:+.3g}, p = "
                f"{row.p_value:.2g}, {basis}): the {words} effect {verdict}."
            )
        else:
            out.append(
                f"{source.capitalize()} DLC changes by {row.estimate:+.3g} per {unit}; "
                "no standard error (see the note), so no interval or test."
            )
    return tuple(out)


def _between_within(rows: pd.DataFrame) -> str:
    """A caveat when IRI hardly varies within drives (its effect then rests on the drives)."""
    within = rows.groupby("drive_id")["iri_m_per_km"].std(ddof=0).mean()
    between = rows.groupby("drive_id")["iri_m_per_km"].mean().std(ddof=0)
    levels = rows["drive_id"].nunique()
    if np.isfinite(within) and np.isfinite(between) and within < 0.25 * between:
        return (
            f" IRI varies within a drive by {within:.2g} m/km (sd) but between drives by "
            f"{between:.2g} m/km: its effect rests on {levels} drive-level values."
        )
    return ""


def cluster_ols(rows: pd.DataFrame, source: str) -> FleetModel:
    """OLS of the DLC with standard errors clustered by drive (statsmodels, small-sample
    corrected; t intervals with G - 1 degrees of freedom for G drives)."""
    name = "OLS, standard errors clustered by drive"
    drives = rows["drive_id"].nunique()
    empty = pd.DataFrame(columns=COEFFICIENT_COLUMNS)
    terms = 3
    if drives <= terms:
        return FleetModel(
            name,
            source,
            empty,
            len(rows),
            drives,
            np.nan,
            f"Not estimable: a covariance clustered by drive has rank at most G - 1 = "
            f"{max(drives - 1, 0)} with G = {drives} drives, fewer than the {terms} "
            "coefficients; more drives are needed.",
        )
    codes = pd.factorize(rows["drive_id"])[0]
    fit = smf.ols(FORMULA, data=rows).fit(
        cov_type="cluster", cov_kwds={"groups": codes}, use_t=True
    )
    df = float(drives - 1)
    table = _coefficients(fit, list(fit.params.index))
    note = (
        f"{len(rows)} section x wheel rows in {drives} drives; the rows of a drive are not "
        f"independent, so the intervals use G - 1 = {df:g} degrees of freedom."
        + _between_within(rows)
    )
    return FleetModel(
        name, source, table, len(rows), drives, df, note, {}, _sentences(table, source, df)
    )


def nested_mixed_model(rows: pd.DataFrame, source: str) -> FleetModel:
    """MixedLM of the DLC: a random intercept per drive and a variance component of the
    section within its drive (the four wheels of a section share it), REML."""
    import warnings

    name = "Mixed model: drive, and section within drive, as random effects"
    drives = rows["drive_id"].nunique()
    empty = pd.DataFrame(columns=COEFFICIENT_COLUMNS)
    if drives < 2 or len(rows) < 8:
        return FleetModel(
            name,
            source,
            empty,
            len(rows),
            drives,
            np.nan,
            f"Not estimable: {drives} drive(s) and {len(rows)} rows; a variance between "
            "drives needs at least two drives.",
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            fit = smf.mixedlm(
                FORMULA,
                data=rows,
                groups=rows["drive_id"],
                re_formula="1",
                vc_formula={"section": "0 + C(section_id)"},
            ).fit(reml=True)
        except (np.linalg.LinAlgError, ValueError) as error:
            return FleetModel(
                name,
                source,
                empty,
                len(rows),
                drives,
                np.nan,
                f"Not estimable: the REML fit failed ({error}).",
            )
        # a singular information matrix gives NaN standard errors: said in the note
        fixed = list(fit.fe_params.index)
        ci = fit.conf_int().loc[fixed]
        table = pd.DataFrame(
            {
                "term": fixed,
                "estimate": fit.fe_params.to_numpy(),
                "std_error": fit.bse_fe.to_numpy(),
                "ci_low": ci[0].to_numpy(),
                "ci_high": ci[1].to_numpy(),
                "p_value": fit.pvalues.loc[fixed].to_numpy(),
            }
        )
    variances = {
        "drive": float(np.asarray(fit.cov_re)[0, 0]),
        "section within drive": float(np.asarray(fit.vcomp)[0]) if len(fit.vcomp) else np.nan,
        "residual": float(fit.scale),
    }
    sections = int(rows.groupby("drive_id")["section_id"].nunique().sum())
    notes = [
        f"{len(rows)} section x wheel rows, {sections} sections in {drives} drives; Wald z "
        "intervals (a mixed model has no exact degrees of freedom)."
    ]
    if not np.all(np.isfinite(table["std_error"])):
        notes.append(
            "Some standard errors are undefined: the estimated covariance of the fixed "
            "effects is not positive definite at the estimate "
            f"(drive variance {variances['drive']:.2g}"
            + (", at its boundary 0" if variances["drive"] < 1e-12 else "")
            + f"), which {drives} drives cannot resolve; read the estimates only."
        )
    if not fit.converged:
        notes.append("The optimiser did not converge.")
    if drives < 5:
        notes.append(
            f"With {drives} drives the variance between drives rests on {drives - 1} degree(s) "
            "of freedom."
        )
    note = " ".join(notes) + _between_within(rows)
    return FleetModel(
        name,
        source,
        table,
        len(rows),
        drives,
        np.nan,
        note,
        variances,
        _sentences(table, source, np.nan),
    )


def fleet_models(comparisons: pl.LazyFrame, model: str, tyre_model: str) -> list[FleetModel]:
    """The cluster-robust OLS and the nested mixed model, for the measured and the simulated
    DLC (the same rows)."""
    out = []
    for source in ("measured", "simulated"):
        rows = model_rows(comparisons, model, tyre_model, source)
        out += [cluster_ols(rows, source), nested_mixed_model(rows, source)]
    return out
