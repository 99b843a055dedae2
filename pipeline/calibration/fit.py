"""Calibration fit of one strain gauge session: candidate models, choice, fit statistics.

The gauge voltage is modelled as a function of the known (controlled) load, by ordinary least
squares (statsmodels OLS):

.. math::

    V_i = \\sum_{k=0}^{p} c_k F_i^k + \\gamma\\, d_i + e_i, \\qquad e_i \\sim N(0, \\sigma^2)

with ``F`` the standard load in N, ``d = +1`` for loading ("up") and ``-1`` for unloading
("down") readings and ``gamma`` half the voltage difference between the branches (so the
hysteresis is ``h = 2 gamma``). Candidates: ``p = 1, 2, 3`` each with and without the direction
term. The fit is done on the scaled load ``x = F / F_ref`` (``F_ref`` the largest calibration
load) for conditioning; coefficients and covariance are stored in SI per power of N.
The model is chosen by BIC (default), AIC or leave-one-cycle-out cross-validation; ties go to the
model with fewer parameters. Candidates whose mean curve is not strictly monotone over the
calibrated load range are not eligible (they cannot be inverted).

Loads are recovered from voltages by inverting this curve (:mod:`pipeline.calibration.inverse`),
not by regressing load on voltage.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from pipeline.calibration.session import validate_session
from pipeline.calibration.settings import CalibrationSettings
from pipeline.errors import InputError

MODEL_NAMES: dict[int, str] = {1: "linear", 2: "quadratic", 3: "cubic"}
_POWER_UNITS: tuple[str, ...] = ("V", "V_per_N", "V_per_N2", "V_per_N3")


@dataclass(frozen=True)
class CalibrationFit:
    """Chosen calibration model of one gauge session with its fit statistics.

    Attributes
    ----------
    gauge_id : str
    session_date : datetime.date or None
        Date of the session; the calibration is valid from this date.
    model : {"linear", "quadratic", "cubic"}
    order : int
        Polynomial order p.
    hysteresis : bool
        Whether the chosen model has the direction term.
    coefficients : tuple of float
        Mean-branch voltage as a polynomial in the load in N, constant term first, V/N^k.
    hysteresis_V : float
        Fitted voltage difference loading minus unloading branch (``2 gamma``); 0 without the
        term.
    parameter_names : tuple of str
        Names of the parameter vector ``(c_0 .. c_p[, gamma])`` the covariance refers to.
    covariance : tuple of tuple of float
        Covariance of the parameter vector, in the products of its units.
    residual_sd_V : float
        Residual standard error sigma, V.
    df_resid : int
        Residual degrees of freedom.
    r_squared : float
    linearity_pct_fs : float
        Largest deviation of the level means (all readings at a load level) from their
        least-squares straight line, % of the full-scale output.
    hysteresis_pct_fs : float or None
        Largest |mean up - mean down| over load levels read in both directions, % FSO; None if
        no level was read both ways.
    repeatability_pct_fs : float or None
        Largest range (max - min) across cycles of the readings at one load level and direction,
        % FSO; None if no reading was repeated.
    full_scale_N : float
        Full-scale load the % figures refer to.
    full_scale_output_V : float
        |V(full scale) - V(0)| of the fitted mean branch.
    load_scale_N : float
        Scale of the load inside the fit (largest calibration load).
    load_range_N : tuple of float
        Smallest and largest calibration load.
    n_points : int
    criterion : str
        "bic", "aic" or "cv" (the one used).
    criterion_values : dict
        Criterion of every candidate tried, keyed "quadratic" / "quadratic+hysteresis" etc.
    warnings : tuple of str
        Problems that left the fit usable.
    source : str
        Where the session came from.
    load_N, voltage_V, direction_sign, cycle, residual_V : tuple
        The readings used and their residuals (V), for reports.
    """

    gauge_id: str
    session_date: dt.date | None
    model: str
    order: int
    hysteresis: bool
    coefficients: tuple[float, ...]
    hysteresis_V: float
    parameter_names: tuple[str, ...]
    covariance: tuple[tuple[float, ...], ...]
    residual_sd_V: float
    df_resid: int
    r_squared: float
    linearity_pct_fs: float
    hysteresis_pct_fs: float | None
    repeatability_pct_fs: float | None
    full_scale_N: float
    full_scale_output_V: float
    load_scale_N: float
    load_range_N: tuple[float, float]
    n_points: int
    criterion: str
    criterion_values: dict[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    source: str = ""
    load_N: tuple[float, ...] = ()
    voltage_V: tuple[float, ...] = ()
    direction_sign: tuple[int, ...] = ()
    cycle: tuple[int, ...] = ()
    residual_V: tuple[float, ...] = ()

    @property
    def covariance_matrix(self) -> np.ndarray:
        """Covariance of the parameter vector as an array, shape (n_params, n_params)."""
        return np.asarray(self.covariance, dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (dates as ISO strings, tuples as lists, no NaN)."""
        out = asdict(self)
        out["session_date"] = self.session_date.isoformat() if self.session_date else None
        for key, value in out.items():
            if isinstance(value, tuple):
                out[key] = [list(v) if isinstance(v, tuple) else v for v in value]
        out["criterion_values"] = {
            k: (v if math.isfinite(v) else None) for k, v in self.criterion_values.items()
        }
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CalibrationFit:
        """Inverse of :meth:`to_dict`; ignores keys that are not fields (e.g. validity)."""
        names = {f for f in cls.__dataclass_fields__}
        values = {k: v for k, v in data.items() if k in names}
        date = values.get("session_date")
        values["session_date"] = dt.date.fromisoformat(date) if date else None
        for key in (
            "coefficients",
            "parameter_names",
            "warnings",
            "load_N",
            "voltage_V",
            "residual_V",
            "load_range_N",
        ):
            values[key] = tuple(values.get(key, ()))
        values["direction_sign"] = tuple(int(v) for v in values.get("direction_sign", ()))
        values["cycle"] = tuple(int(v) for v in values.get("cycle", ()))
        values["covariance"] = tuple(tuple(float(x) for x in row) for row in values["covariance"])
        values["criterion_values"] = {
            k: (math.inf if v is None else float(v))
            for k, v in values.get("criterion_values", {}).items()
        }
        return cls(**values)

    def summary(self) -> dict[str, Any]:
        """The headline figures (the ``--json`` output of ``calibrate``)."""
        keys = (
            "gauge_id",
            "model",
            "order",
            "hysteresis",
            "coefficients",
            "hysteresis_V",
            "r_squared",
            "linearity_pct_fs",
            "hysteresis_pct_fs",
            "repeatability_pct_fs",
            "residual_sd_V",
            "full_scale_N",
            "n_points",
            "criterion",
            "criterion_values",
            "warnings",
        )
        data = self.to_dict()
        out = {k: data[k] for k in keys}
        out["session_date"] = data["session_date"]
        out["covariance"] = data["covariance"]
        out["parameter_names"] = data["parameter_names"]
        return out


@dataclass(frozen=True)
class _Candidate:
    order: int
    hysteresis: bool

    @property
    def label(self) -> str:
        return MODEL_NAMES[self.order] + ("+hysteresis" if self.hysteresis else "")

    @property
    def n_params(self) -> int:
        return self.order + 1 + int(self.hysteresis)


def _design(x: np.ndarray, sign: np.ndarray, candidate: _Candidate) -> np.ndarray:
    columns = [x**k for k in range(candidate.order + 1)]
    if candidate.hysteresis:
        columns.append(sign.astype(float))
    return np.column_stack(columns)


def _monotone_on(coefficients_x: np.ndarray, low: float, high: float) -> bool:
    """Whether the polynomial (in scaled x) has a derivative of one strict sign on [low, high]."""
    grid = np.linspace(low, high, 513)
    slope = np.polynomial.polynomial.polyval(grid, np.polynomial.polynomial.polyder(coefficients_x))
    return bool(np.all(slope > 0) or np.all(slope < 0))


def _ols():
    """statsmodels' OLS, imported when a session is fitted: the stages that only read fits
    (loads, report) do not pay for importing statsmodels."""
    from statsmodels.regression.linear_model import OLS

    return OLS


def _cv_score(
    x: np.ndarray, v: np.ndarray, sign: np.ndarray, cycle: np.ndarray, candidate: _Candidate
) -> float:
    """Mean squared error of predicting each held-out cycle from the other cycles."""
    errors = []
    for held in np.unique(cycle):
        train = cycle != held
        if np.unique(x[train]).size < candidate.order + 1 or train.sum() <= candidate.n_params:
            return math.inf
        if candidate.hysteresis and np.unique(sign[train]).size < 2:
            return math.inf
        result = _ols()(v[train], _design(x[train], sign[train], candidate)).fit()
        predicted = _design(x[~train], sign[~train], candidate) @ result.params
        errors.append((v[~train] - predicted) ** 2)
    return float(np.mean(np.concatenate(errors)))


def _level_statistics(
    load: np.ndarray, v: np.ndarray, sign: np.ndarray, cycle: np.ndarray
) -> tuple[float, float | None, float | None]:
    """Linearity (V), hysteresis (V) and repeatability (V) of the data, model-free."""
    frame = pd.DataFrame({"load": load, "v": v, "sign": sign, "cycle": cycle})
    means = frame.groupby("load")["v"].mean()
    levels = means.index.to_numpy(dtype=float)
    line = np.polynomial.polynomial.polyfit(levels, means.to_numpy(), 1)
    linearity = float(
        np.max(np.abs(means.to_numpy() - np.polynomial.polynomial.polyval(levels, line)))
    )
    branch = frame.groupby(["load", "sign"])["v"].mean().unstack("sign")
    hysteresis = None
    if 1 in branch.columns and -1 in branch.columns:
        both = (branch[1] - branch[-1]).dropna()
        if len(both):
            hysteresis = float(np.max(np.abs(both.to_numpy())))
    spread = frame.groupby(["load", "sign"])["v"].agg(["max", "min", "count"])
    spread = spread[spread["count"] >= 2]
    repeatability = float((spread["max"] - spread["min"]).max()) if len(spread) else None
    return linearity, hysteresis, repeatability


def fit_session(
    frame: pd.DataFrame,
    *,
    source: str,
    settings: CalibrationSettings | None = None,
    gauge_id: str = "",
    session_date: dt.date | None = None,
    row_offset: int = 1,
) -> CalibrationFit:
    """Fit the candidate models to one calibration session and keep the chosen one.

    Parameters
    ----------
    frame : pandas.DataFrame
        The session: ``load_kg`` or ``load_N``, ``voltage_V``, ``direction`` (up/down),
        ``cycle``; validated by :func:`pipeline.calibration.session.validate_session`.
    source : str
        Name of the session for messages (file path).
    settings : CalibrationSettings, optional
        Criterion, highest order, full scale, converter limit. Defaults if omitted.
    gauge_id : str
    session_date : datetime.date, optional
    row_offset : int
        How rows are numbered in messages (see
        :func:`~pipeline.calibration.session.validate_session`); 2 for a frame read from a CSV
        file, so that rows are the file's line numbers.

    Returns
    -------
    CalibrationFit

    Raises
    ------
    InputError
        For an unusable session, or when no candidate model can be fitted (fewer points or
        load levels than parameters, or no monotone candidate).
    """
    settings = settings or CalibrationSettings()
    clean, warnings = validate_session(
        frame,
        source=source,
        saturation_V=settings.saturation_V,
        saturation_margin_V=settings.saturation_margin_V,
        row_offset=row_offset,
    )
    session = _Session.of(clean)
    usable = _usable_candidates(session, settings, source, warnings)
    criterion = settings.criterion
    if criterion == "cv" and np.unique(session.cycle).size < 2:
        warnings.append("one cycle only: model chosen by BIC instead of cross-validation")
        criterion = "bic"
    results, scores = _fit_candidates(session, usable, criterion, source, warnings)
    chosen = min(results, key=lambda c: (scores[c.label], c.n_params))
    return _calibration_fit(
        session,
        chosen,
        results[chosen],
        settings,
        criterion=criterion,
        scores=scores,
        warnings=warnings,
        source=source,
        gauge_id=gauge_id,
        session_date=session_date,
    )


@dataclass(frozen=True)
class _Session:
    """A validated session as arrays: load (N), voltage (V), direction sign, cycle, and the
    load scaled by its maximum (``x = load / scale``, for a well-conditioned design)."""

    load: np.ndarray
    v: np.ndarray
    sign: np.ndarray
    cycle: np.ndarray
    scale: float
    x: np.ndarray

    @classmethod
    def of(cls, clean: pd.DataFrame) -> _Session:
        load = clean["load_N"].to_numpy(dtype=float)
        scale = float(load.max())
        return cls(
            load=load,
            v=clean["voltage_V"].to_numpy(dtype=float),
            sign=clean["direction_sign"].to_numpy(dtype=np.int64),
            cycle=clean["cycle"].to_numpy(dtype=np.int64),
            scale=scale,
            x=load / scale,
        )


def _usable_candidates(
    session: _Session, settings: CalibrationSettings, source: str, warnings: list[str]
) -> list[_Candidate]:
    """The candidate models the settings allow and the session can determine."""
    n = session.load.size
    n_levels = np.unique(session.load).size
    both_directions = np.unique(session.sign).size == 2
    candidates = [
        _Candidate(order, hyst)
        for order in range(1, settings.max_order + 1)
        for hyst in ((False, True) if settings.hysteresis and both_directions else (False,))
    ]
    usable = [c for c in candidates if n_levels >= c.order + 1 and n - c.n_params >= 1]
    if not usable:
        raise InputError(
            source,
            "",
            "more readings and load levels than model parameters",
            f"{n} readings at {n_levels} levels",
        )
    if len(usable) < len(candidates):
        skipped = ", ".join(c.label for c in candidates if c not in usable)
        warnings.append(f"too few readings or load levels for: {skipped}")
    return usable


def _fit_candidates(
    session: _Session,
    usable: list[_Candidate],
    criterion: str,
    source: str,
    warnings: list[str],
) -> tuple[dict[_Candidate, Any], dict[str, float]]:
    """OLS fit and criterion score of every candidate monotone over the calibrated loads."""
    x, v, sign, cycle = session.x, session.v, session.sign, session.cycle
    low, high = float(x.min()), float(x.max())
    results: dict[_Candidate, Any] = {}
    scores: dict[str, float] = {}
    for candidate in usable:
        result = _ols()(v, _design(x, sign, candidate)).fit()
        if not _monotone_on(np.asarray(result.params[: candidate.order + 1]), low, high):
            warnings.append(f"{candidate.label} not monotone over the calibrated range: skipped")
            continue
        results[candidate] = result
        if criterion == "cv":
            scores[candidate.label] = _cv_score(x, v, sign, cycle, candidate)
        else:
            scores[candidate.label] = float(getattr(result, criterion))
    if not results:
        raise InputError(
            source,
            "",
            "a monotone relation between load and voltage",
            "no candidate model monotone over the calibrated loads",
        )
    return results, scores


def _calibration_fit(
    session: _Session,
    chosen: _Candidate,
    result: Any,
    settings: CalibrationSettings,
    *,
    criterion: str,
    scores: dict[str, float],
    warnings: list[str],
    source: str,
    gauge_id: str,
    session_date: dt.date | None,
) -> CalibrationFit:
    """The chosen model in physical units (V per N^k) with its statistics and the data."""
    load, v, sign, cycle, scale = (
        session.load,
        session.v,
        session.sign,
        session.cycle,
        session.scale,
    )
    low, high = float(session.x.min()), float(session.x.max())
    n = load.size
    powers = np.array([scale**-k for k in range(chosen.order + 1)] + [1.0] * chosen.hysteresis)
    params = np.asarray(result.params) * powers
    covariance = np.asarray(result.cov_params()) * np.outer(powers, powers)
    coefficients = params[: chosen.order + 1]
    gamma = float(params[-1]) if chosen.hysteresis else 0.0
    names = [f"c{k}_{_POWER_UNITS[k]}" for k in range(chosen.order + 1)]
    if chosen.hysteresis:
        names.append("half_hysteresis_V")

    sigma = float(np.sqrt(result.scale))
    span_V = abs(
        float(
            np.polynomial.polynomial.polyval(high, result.params[: chosen.order + 1])
            - np.polynomial.polynomial.polyval(low, result.params[: chosen.order + 1])
        )
    )
    if span_V < 3.0 * sigma:
        raise InputError(
            source,
            "column voltage_V",
            "a voltage that changes with the load (span > 3 residual sd)",
            f"span {span_V:.3g} V, residual sd {sigma:.3g} V",
        )

    full_scale = float(settings.full_scale_N) if settings.full_scale_N else scale
    polynomial = np.polynomial.polynomial.polyval
    fso = abs(float(polynomial(full_scale, coefficients) - polynomial(0.0, coefficients)))
    linearity, hysteresis, repeatability = _level_statistics(load, v, sign, cycle)

    def pct(value: float | None) -> float | None:
        return None if value is None else 100.0 * value / fso

    return CalibrationFit(
        gauge_id=gauge_id,
        session_date=session_date,
        model=MODEL_NAMES[chosen.order],
        order=chosen.order,
        hysteresis=chosen.hysteresis,
        coefficients=tuple(float(c) for c in coefficients),
        hysteresis_V=2.0 * gamma,
        parameter_names=tuple(names),
        covariance=tuple(tuple(float(c) for c in row) for row in covariance),
        residual_sd_V=float(np.sqrt(result.scale)),
        df_resid=round(float(result.df_resid)),
        r_squared=float(result.rsquared),
        linearity_pct_fs=float(pct(linearity)),
        hysteresis_pct_fs=pct(hysteresis),
        repeatability_pct_fs=pct(repeatability),
        full_scale_N=full_scale,
        full_scale_output_V=fso,
        load_scale_N=scale,
        load_range_N=(float(load.min()), float(load.max())),
        n_points=int(n),
        criterion=criterion,
        criterion_values={k: float(s) for k, s in sorted(scores.items())},
        warnings=tuple(warnings),
        source=source,
        load_N=tuple(float(f) for f in load),
        voltage_V=tuple(float(u) for u in v),
        direction_sign=tuple(int(s) for s in sign),
        cycle=tuple(int(c) for c in cycle),
        residual_V=tuple(float(r) for r in np.asarray(result.resid)),
    )
