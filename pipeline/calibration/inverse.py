"""Loads from gauge voltages: the classical calibration estimator with propagated uncertainty.

The fitted curve ``V = f(F; c) + gamma d`` (see :mod:`pipeline.calibration.fit`) is solved for
the load ``F`` given a measured voltage ``V0``:

.. math::

    f(\\hat F; \\hat c) = V_0 - \\hat\\gamma d

by a dense monotone lookup table followed by Newton steps
``F <- F - (f(F) + gamma d - V0) / f'(F)`` until the step is below 1e-10 N.

Standard uncertainty of the recovered load (delta method through the inverse, i.e. the
prediction interval of a new reading mapped through the curve):

.. math::

    u^2(\\hat F) = \\frac{\\sigma^2 + g^T \\Sigma g + u_h^2}{f'(\\hat F)^2}, \\qquad
    g = (1, \\hat F, \\dots, \\hat F^p, d)

with ``sigma`` the residual standard error (noise of the new reading), ``Sigma`` the parameter
covariance (uncertainty of the curve) and ``u_h`` the direction term below.

Unknown direction: the mean branch ``d = 0`` is used. A reading is on the loading or the
unloading branch, never in between, so the hysteresis is a two-point distribution at ``+-h/2``
about the mean branch, added in quadrature: ``u_h = h/2`` (a uniform distribution over the gap,
``(h/2)/sqrt(3)``, would understate it: drive loads sit at the gap's ends). With a known
direction ``u_h = 0``; with an estimated one (drive data, :mod:`pipeline.calibration.branch`)
``u_h = h/2`` where the estimate marks the branch uncertain and 0 elsewhere.

Voltages outside the range the curve reaches on its monotone interval (searched from -0.5 to
3 times the largest calibration load, never past a turning point) and non-finite voltages give
NaN load and NaN uncertainty.
"""

from __future__ import annotations

import numpy as np

from pipeline.calibration.fit import CalibrationFit

_P = np.polynomial.polynomial
_GRID_POINTS = 4097
_SEARCH_RANGE = (-0.5, 3.0)  # in units of the largest calibration load
_CHUNK = 1 << 18  # samples per part of the uncertainty's design rows


def _scaled(fit: CalibrationFit) -> tuple[np.ndarray, np.ndarray, float]:
    """Coefficients and covariance in the scaled load x = F / load_scale_N."""
    scale = fit.load_scale_N
    powers = np.array([scale**k for k in range(fit.order + 1)] + [1.0] * fit.hysteresis)
    coefficients = np.asarray(fit.coefficients) * powers[: fit.order + 1]
    covariance = fit.covariance_matrix * np.outer(powers, powers)
    return coefficients, covariance, scale


def _monotone_domain(coefficients: np.ndarray, low: float, high: float) -> tuple[float, float]:
    """Largest interval around [low, high] inside the search range without a turning point."""
    lo, hi = _SEARCH_RANGE
    roots = _P.polyroots(_P.polyder(coefficients)) if coefficients.size > 2 else np.array([])
    for root in roots:
        if abs(root.imag) > 1e-12:
            continue
        r = root.real
        if r <= low:
            lo = max(lo, r)
        elif r >= high:
            hi = min(hi, r)
    return lo, hi


def voltage_to_load(
    fit: CalibrationFit,
    voltage_V: np.ndarray,
    direction: np.ndarray | float | None = None,
    uncertain: np.ndarray | None = None,
    *,
    _with_sd: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Recover loads from voltages by inverting the fitted calibration curve.

    Parameters
    ----------
    fit : CalibrationFit
        The gauge's calibration.
    voltage_V : numpy.ndarray
        Measured voltages in V, any shape.
    direction : numpy.ndarray, float or None
        +1 loading, -1 unloading, 0 mean branch, broadcast against ``voltage_V``; None means
        unknown (mean branch plus the hysteresis term, see the module docstring).
    uncertain : numpy.ndarray of bool, optional
        With ``direction``: where the branch is not known (an estimated branch); there the
        uncertainty carries the half gap ``h/2``. Shape of ``voltage_V``.

    Returns
    -------
    load_N : numpy.ndarray
        Recovered load in N, shape of ``voltage_V``; NaN where the curve does not reach the
        voltage.
    load_sd_N : numpy.ndarray
        Standard uncertainty of each load in N, same shape.
    """
    with_sd = _with_sd
    voltage = np.asarray(voltage_V, dtype=float)
    coefficients, covariance, scale = _scaled(fit)
    gamma = fit.hysteresis_V / 2.0
    flat_voltage = voltage.reshape(-1)
    if direction is None:
        sign = None
        u_h2 = gamma**2 if fit.hysteresis else 0.0
    else:
        sign = np.broadcast_to(np.asarray(direction, dtype=float), voltage.shape).reshape(-1)
        u_h2 = 0.0
    flat_uncertain = (
        np.broadcast_to(np.asarray(uncertain, dtype=bool), voltage.shape).reshape(-1)
        if direction is not None and uncertain is not None and fit.hysteresis
        else None
    )

    low, high = (r / scale for r in fit.load_range_N)
    lo, hi = _monotone_domain(coefficients, low, high)
    grid = np.linspace(lo, hi, _GRID_POINTS)
    values = _P.polyval(grid, coefficients)
    if values[-1] < values[0]:
        grid, values = grid[::-1], values[::-1]
    derivative = _P.polyder(coefficients)

    def target_of(part: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        part_sign = np.zeros(part.stop - part.start) if sign is None else sign[part]
        target = flat_voltage[part] - gamma * part_sign
        inside = (target >= values[0]) & (target <= values[-1])
        return part_sign, target, inside

    def newton_steps(xi: np.ndarray, ti: np.ndarray) -> tuple[int, np.ndarray]:
        """Steps until no reading moves by more than 1e-10 N (at most 30), and ``xi`` then."""
        for count in range(1, 31):
            step = (_P.polyval(xi, coefficients) - ti) / _P.polyval(xi, derivative)
            xi = xi - step
            if not np.any(np.abs(step) * scale > 1e-10):
                return count, xi
        return 30, xi

    # Newton's steps stop when every reading has converged: the parts (which keep a long
    # drive's temporaries small) first find how many steps the whole takes, then all take them
    # (each part carried on from its own count: the same bits as starting again, every
    # operation being per reading)
    parts = [
        slice(i, min(i + _CHUNK, flat_voltage.size)) for i in range(0, flat_voltage.size, _CHUNK)
    ]
    steps = 1
    started = []
    load = np.empty(flat_voltage.size)  # holds the scaled loads x until the end
    for part in parts:
        _, target, inside = target_of(part)
        x = np.interp(np.where(inside, target, values[0]), values, grid)
        done, xi = newton_steps(x[inside], target[inside])
        x[inside] = xi
        load[part] = x
        steps = max(steps, done)
        started.append(done)
    load_sd = np.empty(0 if not with_sd else flat_voltage.size)
    for part, done in zip(parts, started, strict=True):
        part_sign, target, inside = target_of(part)
        x = load[part]
        if done < steps:
            xi = x[inside]
            ti = target[inside]
            for _ in range(steps - done):
                xi = xi - (_P.polyval(xi, coefficients) - ti) / _P.polyval(xi, derivative)
            x[inside] = xi
        if not with_sd:
            load[part] = np.where(inside, x * scale, np.nan)
            continue
        columns = [x**k for k in range(fit.order + 1)] + ([part_sign] if fit.hysteresis else [])
        g = np.stack(columns, -1)
        curve_var = np.einsum("...i,ij,...j->...", g, covariance, g)
        part_u_h2 = (
            u_h2 if flat_uncertain is None else np.where(flat_uncertain[part], gamma**2, 0.0)
        )
        voltage_var = fit.residual_sd_V**2 + curve_var + part_u_h2
        slope_V_per_N = _P.polyval(x, derivative) / scale
        load[part] = np.where(inside, x * scale, np.nan)
        load_sd[part] = np.where(inside, np.sqrt(voltage_var) / np.abs(slope_V_per_N), np.nan)
    if not with_sd:
        return load.reshape(voltage.shape), load_sd
    return load.reshape(voltage.shape), load_sd.reshape(voltage.shape)


def load_only(
    fit: CalibrationFit, voltage_V: np.ndarray, direction: np.ndarray | float
) -> np.ndarray:
    """The load of :func:`voltage_to_load` (the same bits) without its uncertainty, in N."""
    load, _ = voltage_to_load(fit, voltage_V, direction, _with_sd=False)
    return load


def load_interval(
    fit: CalibrationFit,
    voltage_V: np.ndarray,
    direction: np.ndarray | float | None = None,
    *,
    confidence: float = 0.95,
) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided interval of the load for a reading: ``F +- t(df_resid) u(F)``, in N."""
    from scipy import stats  # here: the loads stage inverts without importing scipy.stats

    load, sd = voltage_to_load(fit, voltage_V, direction)
    t = stats.t.ppf(0.5 + confidence / 2.0, max(fit.df_resid, 1))
    return load - t * sd, load + t * sd


def predict_voltage(
    fit: CalibrationFit,
    load_N: np.ndarray,
    direction: np.ndarray | float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fitted voltage at given loads with the standard errors of the curve and of a reading.

    Parameters
    ----------
    fit : CalibrationFit
    load_N : numpy.ndarray
        Loads in N, any shape.
    direction : numpy.ndarray, float or None
        +1, -1 or 0 (None: mean branch, 0).

    Returns
    -------
    voltage_V : numpy.ndarray
        ``f(F) + gamma d``.
    curve_sd_V : numpy.ndarray
        ``sqrt(g^T Sigma g)``: standard error of the fitted curve.
    reading_sd_V : numpy.ndarray
        ``sqrt(sigma^2 + g^T Sigma g)``: standard error of a new reading (prediction).
    """
    load = np.asarray(load_N, dtype=float)
    coefficients, covariance, scale = _scaled(fit)
    sign = np.broadcast_to(np.asarray(0.0 if direction is None else direction, float), load.shape)
    x = load / scale
    voltage = _P.polyval(x, coefficients) + fit.hysteresis_V / 2.0 * sign
    g = np.stack([x**k for k in range(fit.order + 1)] + ([sign] if fit.hysteresis else []), -1)
    curve_var = np.einsum("...i,ij,...j->...", g, covariance, g)
    return voltage, np.sqrt(curve_var), np.sqrt(curve_var + fit.residual_sd_V**2)
