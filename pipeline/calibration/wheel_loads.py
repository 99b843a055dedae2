"""Wheel loads from calibrated gauges: standstill detection, drift removal, static check (pure).

A gauge's zero drifts slowly during a drive. The car stands still at the start and at the end
of a drive, and its static wheel loads are the same both times, so a linear drift in time
between the two standstills is removed, anchored at the first standstill:

.. math::  F_c(t) = F(t) - (t - t_0) \\frac{\\bar F_1 - \\bar F_0}{t_1 - t_0}

with :math:`\\bar F_0, \\bar F_1` the mean loads over the first and last standstill and
:math:`t_0, t_1` their mid times. A gauge with hysteresis stands on one branch or the other at
the last stop, so a difference of up to half the branch gap ``a`` is not evidence of drift:
only the excess is removed, :math:`\\Delta = \\operatorname{sign}(\\bar F_1 - \\bar F_0)
\\max(|\\bar F_1 - \\bar F_0| - a, 0)` (``a = 0`` where the branch at both stops is estimated).
The static loads :math:`\\bar F_0` are then checked against the vehicle's weight.

**Stop warp.** The car does not stand on the same ground at the two stops. Ground that is not
flat under the four wheels twists the car: at rest the four load changes keep the total, the
pitch and the roll moment at zero, which leaves one pattern, the diagonal warp

.. math::  m = (1, -1, -t_f / t_r, t_f / t_r) \\quad (FL, FR, RL, RR),

with :math:`t_f, t_r` the half tracks (whatever the springs: three equilibrium equations on
four loads). The change between the stops :math:`\\delta = \\bar F_1 - \\bar F_0` is modelled
as drift plus warp, :math:`\\delta = c\\,u + w\\,m + e`: a drift of the gauges' zero common to
all four (``c`` V, :math:`u_i = 1 / f_i'` N/V), the warp ``w`` (both with flat priors) and each
gauge's own drift ``e_i`` (zero mean, the same sd in V for every gauge: sd :math:`\\propto 1/f_i'`
in N). Generalised least squares gives :math:`\\hat w`; :math:`\\hat w m` is the warp, real
load at the last stop, and :math:`\\delta - \\hat w m` is the drift (:func:`stop_warp`). A
drift that happens to have the warp's pattern is taken for warp: with independent drifts of
equal size about a quarter of their variance, so removing the warp helps where the warp
change exceeds about half the gauges' drift spread (typical: warps of 5-120 N on a road,
drifts of 5-20 mV, 6-25 N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.schema import STANDSTILL_SPEED_MPS


def standstill_mask(
    time_s: np.ndarray,
    speed_mps: np.ndarray,
    *,
    speed_limit_mps: float = STANDSTILL_SPEED_MPS,
    min_duration_s: float = 1.0,
) -> np.ndarray:
    """Samples in runs of at least ``min_duration_s`` with speed below ``speed_limit_mps``.

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    slow = np.asarray(speed_mps) < speed_limit_mps
    mask = np.zeros(slow.size, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], slow.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if time_s[stop - 1] - time_s[start] >= min_duration_s:
            mask[start:stop] = True
    return mask


@dataclass(frozen=True)
class DriftCorrection:
    """Result of :func:`remove_linear_drift` for one channel."""

    corrected_N: np.ndarray
    drift_rate_N_per_s: float
    static_load_N: float
    n_standstill_samples: int


def stop_means(load_N: np.ndarray, standstill: np.ndarray) -> tuple[float, float]:
    """Mean load over the first and over the last standstill run, N (NaN without two runs)."""
    runs = np.flatnonzero(np.diff(np.concatenate([[0], standstill.astype(np.int8), [0]])))
    starts, stops = runs[::2], runs[1::2]
    if starts.size < 2:
        return float("nan"), float("nan")
    first = float(np.nanmean(load_N[starts[0] : stops[0]]))
    return first, float(np.nanmean(load_N[starts[-1] : stops[-1]]))


def warp_pattern(front_half_track_m: float, rear_half_track_m: float) -> np.ndarray:
    """The diagonal warp of four wheel loads, (FL, FR, RL, RR), FL's change 1."""
    ratio = front_half_track_m / rear_half_track_m
    return np.array([1.0, -1.0, -ratio, ratio])


def stop_warp(change_N: np.ndarray, pattern: np.ndarray, slope_V_per_N: np.ndarray) -> np.ndarray:
    """The warp part of the four wheels' load change between the first and last stop.

    Parameters
    ----------
    change_N : numpy.ndarray
        Last minus first standstill mean load per wheel, N, shape (4,), WHEELS order.
    pattern : numpy.ndarray
        The warp pattern :func:`warp_pattern`, shape (4,).
    slope_V_per_N : numpy.ndarray
        Each gauge's sensitivity at its static load, V/N, shape (4,).

    Returns
    -------
    numpy.ndarray
        The warp ``w m`` per wheel, N, shape (4,): generalised least squares of the change on
        a common zero drift and the warp (module docstring); zeros where a change is not
        finite.
    """
    change = np.asarray(change_N, dtype=float)
    slope = np.abs(np.asarray(slope_V_per_N, dtype=float))
    if not (np.all(np.isfinite(change)) and np.all(np.isfinite(slope)) and np.all(slope > 0)):
        return np.zeros(4)
    design = np.column_stack([1.0 / slope, pattern])
    # weights: each gauge's own drift has the same sd in V, so sd_i in N is ~ 1/slope_i
    weighted = design * slope[:, None]
    coefficients, *_ = np.linalg.lstsq(weighted, change * slope, rcond=None)
    return coefficients[1] * pattern


def remove_linear_drift(
    time_s: np.ndarray,
    load_N: np.ndarray,
    standstill: np.ndarray,
    ambiguity_N: float = 0.0,
    warp_N: float = 0.0,
) -> DriftCorrection:
    """Remove the linear drift between the first and the last standstill run.

    With one standstill run only (or none) no drift can be told from the data and the loads are
    returned unchanged; ``static_load_N`` is then the mean over that run (NaN when there is
    none). ``warp_N`` is the part of the difference between the two stops that the ground's
    warp explains (:func:`stop_warp`, N): real load, not drift. ``ambiguity_N`` is the part
    of the rest that hysteresis can explain (half the branch gap, N); only the excess is taken
    for drift.
    """
    runs = np.flatnonzero(np.diff(np.concatenate([[0], standstill.astype(np.int8), [0]])))
    starts, stops = runs[::2], runs[1::2]
    if starts.size == 0:
        return DriftCorrection(load_N.copy(), 0.0, float("nan"), 0)
    first = slice(starts[0], stops[0])
    static = float(np.nanmean(load_N[first]))
    if starts.size == 1:
        return DriftCorrection(load_N.copy(), 0.0, static, int(standstill.sum()))
    last = slice(starts[-1], stops[-1])
    t0, t1 = float(np.mean(time_s[first])), float(np.mean(time_s[last]))
    difference = float(np.nanmean(load_N[last])) - static - warp_N
    difference = float(np.sign(difference)) * max(abs(difference) - ambiguity_N, 0.0)
    rate = difference / (t1 - t0)
    corrected = load_N - rate * (time_s - t0)
    return DriftCorrection(corrected, rate, static, int(standstill.sum()))
