"""Statistics of the comparison table with statsmodels (pure: DataFrames in, DataFrames out).

The input is the comparison table of :func:`pipeline.analysis.compare.comparison_table` (one row
per section x wheel x model), optionally of several drives with a ``drive_id`` column. Only
steady sections of one (model, tyre model) are used: :func:`steady_rows`.

- :func:`drive_regressions`: per drive, OLS of the measured DLC and the measured peak load on
  IRI and speed, with 95 % confidence intervals:
  ``measured_dlc ~ iri_m_per_km + speed_mps`` and
  ``measured_peak_N ~ iri_m_per_km + speed_mps + C(wheel)`` (peaks scale with the static load,
  so the wheel enters as a fixed effect).
- :func:`mixed_model`: across drives, the same DLC model with a random intercept per group
  (``drive_id`` or ``vehicle_id``), statsmodels ``MixedLM`` (REML).
- :func:`speed_class_tests`: per nominal speed class, whether measured and simulated differ:
  paired t-test of measured - simulated over the class's section x wheel rows.
- :func:`peak_speed_trend`: the reference experiment's finding "peak load falls as speed rises":
  OLS slope of the section peak on speed (wheel as fixed effect), one-sided p-value for slope < 0.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.stats.weightstats import DescrStatsW
from statsmodels.tools.sm_exceptions import ConvergenceWarning

from pipeline.analysis.compare import vehicle_mask
from pipeline.units import KMH_PER_MPS

COEFFICIENT_COLUMNS = [
    "response",
    "term",
    "estimate",
    "std_error",
    "ci_low",
    "ci_high",
    "p_value",
    "n",
    "r_squared",
]

DLC_FORMULA = "measured_dlc ~ iri_m_per_km + speed_mps"
PEAK_FORMULA = "measured_peak_N ~ iri_m_per_km + speed_mps + C(wheel)"


def steady_rows(
    comparison: pd.DataFrame, model: str, tyre_model: str, vehicle: str | None = None
) -> pd.DataFrame:
    """Steady section x wheel rows of one (model, tyre model) and one car (``vehicle``; by
    default the identified one where simulated, else the nominal one:
    :func:`pipeline.analysis.compare.vehicle_mask`) with ``speed_mps`` added; rows of
    excluded sections (``included`` false: standstill, partial, not covered) never enter."""
    included = (
        comparison["included"].astype(bool) if "included" in comparison else comparison["steady"]
    )
    rows = comparison[
        (comparison["model"] == model)
        & (comparison["tyre_model"] == tyre_model)
        & vehicle_mask(comparison, vehicle)
        & comparison["steady"].astype(bool)
        & included.astype(bool)
    ]
    speed_mps = rows["mean_speed_kmh"].to_numpy() / KMH_PER_MPS
    return rows.assign(speed_mps=speed_mps).reset_index(drop=True)


def _finite(frame: pd.DataFrame, columns: list[str]) -> pd.DataFrame:
    values = frame[columns].to_numpy(dtype=float)
    return frame[np.isfinite(values).all(axis=1)]


def ols_table(frame: pd.DataFrame, formula: str, alpha: float = 0.05) -> pd.DataFrame:
    """OLS fit of ``formula``: one row per term with estimate, std error, CI and p-value.

    Empty (with :data:`COEFFICIENT_COLUMNS`) when there are not more rows than terms plus one,
    or when a regressor does not vary (a singular design would give meaningless intervals).
    """
    response = formula.split("~")[0].strip()
    numeric = [t.strip() for t in formula.split("~")[1].split("+") if "C(" not in t]
    data = _finite(frame, [response, *numeric])
    empty = pd.DataFrame(columns=COEFFICIENT_COLUMNS)
    if len(data) == 0 or any(data[c].nunique() < 2 for c in numeric):
        return empty
    fit = smf.ols(formula, data=data).fit()
    if fit.df_resid < 2 or not np.all(np.isfinite(fit.bse)):
        return empty
    ci = fit.conf_int(alpha=alpha)
    return pd.DataFrame(
        {
            "response": response,
            "term": list(fit.params.index),
            "estimate": fit.params.to_numpy(),
            "std_error": fit.bse.to_numpy(),
            "ci_low": ci[0].to_numpy(),
            "ci_high": ci[1].to_numpy(),
            "p_value": fit.pvalues.to_numpy(),
            "n": int(fit.nobs),
            "r_squared": float(fit.rsquared),
        },
        columns=COEFFICIENT_COLUMNS,
    )


def drive_regressions(comparison: pd.DataFrame, model: str, tyre_model: str) -> pd.DataFrame:
    """DLC and peak load on IRI and speed for one drive (OLS, 95 % CI); see the module doc."""
    rows = steady_rows(comparison, model, tyre_model)
    tables = [t for t in (ols_table(rows, DLC_FORMULA), ols_table(rows, PEAK_FORMULA)) if len(t)]
    if not tables:
        return pd.DataFrame(columns=COEFFICIENT_COLUMNS)
    return pd.concat(tables, ignore_index=True)


def mixed_model(
    comparisons: pd.DataFrame,
    model: str,
    tyre_model: str,
    group: str = "drive_id",
    formula: str = DLC_FORMULA,
) -> pd.DataFrame:
    """Mixed model across drives: ``formula`` with a random intercept per ``group``.

    For the fleet report. ``comparisons`` holds the comparison tables of several drives with a
    ``drive_id`` column (and ``vehicle_id`` to group by vehicle). statsmodels ``MixedLM``
    fitted by REML; Wald 95 % intervals.

    Returns
    -------
    DataFrame
        :data:`COEFFICIENT_COLUMNS` plus ``groups`` and ``converged``; the fixed effects, then a
        row ``term = "group variance"`` (its std error and p-value NaN). Empty with fewer than
        two groups or too few rows.
    """
    columns = [*COEFFICIENT_COLUMNS, "groups", "converged"]
    response = formula.split("~")[0].strip()
    numeric = [t.strip() for t in formula.split("~")[1].split("+") if "C(" not in t]
    rows = steady_rows(comparisons, model, tyre_model)
    if group not in rows:
        return pd.DataFrame(columns=columns)
    data = _finite(rows, [response, *numeric])
    n_groups = data[group].nunique()
    if n_groups < 2 or len(data) < len(numeric) + 3:
        return pd.DataFrame(columns=columns)
    with warnings.catch_warnings():
        # statsmodels warns "MLE on the boundary" by an absolute threshold on the group
        # variance, which DLC (order 0.1) always triggers; ``converged`` reports the optimiser
        warnings.simplefilter("ignore", ConvergenceWarning)
        fit = smf.mixedlm(formula, data=data, groups=data[group]).fit(reml=True)
    converged = bool(fit.converged)
    fixed = fit.fe_params.index
    ci = fit.conf_int().loc[fixed]
    table = pd.DataFrame(
        {
            "response": response,
            "term": list(fixed),
            "estimate": fit.fe_params.to_numpy(),
            "std_error": fit.bse_fe.to_numpy(),
            "ci_low": ci[0].to_numpy(),
            "ci_high": ci[1].to_numpy(),
            "p_value": fit.pvalues.loc[fixed].to_numpy(),
        }
    )
    variance = pd.DataFrame(
        {
            "response": [response],
            "term": ["group variance"],
            "estimate": [float(np.asarray(fit.cov_re)[0, 0])],
            "std_error": [np.nan],
            "ci_low": [np.nan],
            "ci_high": [np.nan],
            "p_value": [np.nan],
        }
    )
    table = pd.concat([table, variance], ignore_index=True)
    return table.assign(n=int(fit.nobs), r_squared=np.nan, groups=n_groups, converged=converged)[
        columns
    ]


SPEED_TEST_COLUMNS = [
    "quantity",
    "nominal_speed_kmh",
    "n",
    "mean_measured",
    "mean_simulated",
    "mean_difference",
    "ci_low",
    "ci_high",
    "t_statistic",
    "p_value",
    "significant",
]


def speed_class_tests(
    comparison: pd.DataFrame,
    model: str,
    tyre_model: str,
    quantities: tuple[str, ...] = ("dlc", "peak_N"),
    alpha: float = 0.05,
) -> pd.DataFrame:
    """Per nominal speed class: do measured and simulated differ? (paired t-test).

    The pairs are the section x wheel rows of the class (``measured_<q>`` vs ``simulated_<q>``);
    statsmodels ``DescrStatsW`` on the differences gives the t statistic, the two-sided p-value
    and the ``1 - alpha`` interval of the mean difference. ``significant`` is ``p < alpha``.
    """
    rows = steady_rows(comparison, model, tyre_model)
    out = []
    for quantity in quantities:
        measured, simulated = f"measured_{quantity}", f"simulated_{quantity}"
        data = _finite(rows, [measured, simulated])
        for speed, group in data.groupby("nominal_speed_kmh", sort=True):
            diff = group[measured].to_numpy() - group[simulated].to_numpy()
            record = {
                "quantity": quantity,
                "nominal_speed_kmh": float(speed),
                "n": int(diff.size),
                "mean_measured": float(group[measured].mean()),
                "mean_simulated": float(group[simulated].mean()),
                "mean_difference": float(diff.mean()),
            }
            if diff.size >= 2 and np.std(diff) > 0:
                described = DescrStatsW(diff)
                t_stat, p_value, _ = described.ttest_mean(0.0)
                low, high = described.tconfint_mean(alpha=alpha)
                record |= {
                    "ci_low": float(low),
                    "ci_high": float(high),
                    "t_statistic": float(t_stat),
                    "p_value": float(p_value),
                    "significant": bool(p_value < alpha),
                }
            else:
                record |= {
                    "ci_low": np.nan,
                    "ci_high": np.nan,
                    "t_statistic": np.nan,
                    "p_value": np.nan,
                    "significant": False,
                }
            out.append(record)
    return pd.DataFrame(out, columns=SPEED_TEST_COLUMNS)


def peak_speed_trend(
    comparison: pd.DataFrame, model: str, tyre_model: str, source: str = "measured"
) -> dict[str, float]:
    """Does the peak load fall as speed rises? OLS ``<source>_peak_N ~ speed_mps + C(wheel)``.

    Returns
    -------
    dict
        ``slope_N_per_mps`` with its 95 % interval (``ci_low``, ``ci_high``), ``t_statistic``,
        ``p_value_falls`` (one-sided, H1: slope < 0, from the t distribution with the residual
        degrees of freedom), ``n`` and ``falls`` (``p_value_falls < 0.05``). NaN without at least
        two speeds.
    """
    rows = steady_rows(comparison, model, tyre_model)
    response = f"{source}_peak_N"
    data = _finite(rows, [response, "speed_mps"])
    nan = {
        "slope_N_per_mps": np.nan,
        "ci_low": np.nan,
        "ci_high": np.nan,
        "t_statistic": np.nan,
        "p_value_falls": np.nan,
        "n": len(data),
        "falls": False,
    }
    if data["speed_mps"].nunique() < 2:
        return nan
    formula = f"{response} ~ speed_mps" + (" + C(wheel)" if data["wheel"].nunique() > 1 else "")
    fit = smf.ols(formula, data=data).fit()
    if fit.df_resid < 1:
        return nan
    t_stat = float(fit.tvalues["speed_mps"])
    p_falls = float(stats.t.cdf(t_stat, fit.df_resid))
    low, high = fit.conf_int().loc["speed_mps"]
    return {
        "slope_N_per_mps": float(fit.params["speed_mps"]),
        "ci_low": float(low),
        "ci_high": float(high),
        "t_statistic": t_stat,
        "p_value_falls": p_falls,
        "n": int(fit.nobs),
        "falls": bool(p_falls < 0.05),
    }


def regression_metrics(
    table: pd.DataFrame, model: str, tyre_model: str, vehicle: str | None = None
) -> dict:
    """The per-drive statistics of one car as a small DVC-metrics dict (speed slopes, tests)."""
    out: dict = {}
    table = table[vehicle_mask(table, vehicle)]
    coefficients = drive_regressions(table, model, tyre_model)
    for response, group in coefficients.groupby("response", sort=True):
        speed = group[group["term"] == "speed_mps"]
        if len(speed):
            row = speed.iloc[0]
            out[f"{response}_per_speed_mps"] = {
                "estimate": float(f"{row['estimate']:.6g}"),
                "ci_low": float(f"{row['ci_low']:.6g}"),
                "ci_high": float(f"{row['ci_high']:.6g}"),
                "p_value": float(f"{row['p_value']:.6g}"),
            }
    trend = peak_speed_trend(table, model, tyre_model)
    out["peak_falls_with_speed"] = {
        "slope_N_per_mps": float(f"{trend['slope_N_per_mps']:.6g}"),
        "p_value": float(f"{trend['p_value_falls']:.6g}"),
    }
    tests = speed_class_tests(table, model, tyre_model, quantities=("dlc",))
    out["dlc_measured_vs_simulated_p_value"] = {
        f"{row.nominal_speed_kmh:g}_kmh": float(f"{row.p_value:.6g}")
        for row in tests.itertuples(index=False)
    }
    return out
