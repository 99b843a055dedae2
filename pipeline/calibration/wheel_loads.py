"""Wheel loads from calibrated gauges: standstill detection, drift removal, static check (pure).

A gauge's zero drifts slowly during a drive. The car stands still at the start and at the end
of a drive, and its static wheel loads are the same both times, so a linear drift in time
between the two standstills is removed, anchored at the first standstill:

.. math::  F_c(t) = F(t) - (t - t_0) \\frac{\\bar F_1 - \\bar F_0}{t_1 - t_0}

with :math:`\\bar F_0, \\bar F_1` the mean loads over the first and last standstill and
:math:`t_0, t_1` their mid times. A gauge with hysteresis stands on one branch or the other at
the last stop, so a difference of up to half the branch gap ``a`` is not evidence of drift:
only the excess is removed, :math:`\\Delta = \\operatorname{sign}(\\bar F_1 - \\bar F_0)
\\max(|\\bar F_1 - \\bar F_0| - a, 0)`. The static loads :math:`\\bar F_0` are then checked against
the vehicle's weight.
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


def remove_linear_drift(
    time_s: np.ndarray, load_N: np.ndarray, standstill: np.ndarray, ambiguity_N: float = 0.0
) -> DriftCorrection:
    """Remove the linear drift between the first and the last standstill run.

    With one standstill run only (or none) no drift can be told from the data and the loads are
    returned unchanged; ``static_load_N`` is then the mean over that run (NaN when there is
    none). ``ambiguity_N`` is the part of the difference between the two stops that hysteresis
    can explain (half the branch gap, N); only the excess is taken for drift.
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
    difference = float(np.nanmean(load_N[last])) - static
    difference = float(np.sign(difference)) * max(abs(difference) - ambiguity_N, 0.0)
    rate = difference / (t1 - t0)
    corrected = load_N - rate * (time_s - t0)
    return DriftCorrection(corrected, rate, static, int(standstill.sum()))
