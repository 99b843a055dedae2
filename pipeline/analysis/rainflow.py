"""Load spectra for durability: rainflow counting (ASTM E1049-85), level crossings, Miner damage.

One load record at a time (N, or any unit: the functions never convert); long records are
counted by a compiled loop (numba), the same cycles as the Python loop.

Rainflow counting follows ASTM E1049-85 section 5.4.4 (three-point method with a moving
starting point ``S``). With ``X`` the range of the two most recent turning points and ``Y`` the
range before it:

1. read the next turning point; when there are none left go to 6;
2. with fewer than three points go to 1;
3. if ``X < Y`` go to 1;
4. if ``Y`` contains ``S`` go to 5; otherwise count ``Y`` as one cycle, discard its two points
   and go to 2;
5. count ``Y`` as half a cycle, discard its first point (``S`` moves on) and go to 2;
6. count every range not yet counted as half a cycle.

Miner's rule for an S-N curve ``N(S) = N_ref (S / S_ref)^-m``:
``D = sum_i n_i / N(S_i) = sum_i n_i (S_i / S_ref)^m / N_ref``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RainflowCycles:
    """Counted cycles, one entry per counted range (in the order they were counted).

    Attributes
    ----------
    range : ndarray, shape (k,)
        Peak-to-valley range of each cycle (unit of the input).
    mean : ndarray, shape (k,)
        Mean of the two turning points of each cycle.
    count : ndarray, shape (k,)
        1.0 for a full cycle, 0.5 for a half cycle.
    """

    range: np.ndarray
    mean: np.ndarray
    count: np.ndarray

    @property
    def total_cycles(self) -> float:
        return float(self.count.sum())


def turning_points(values: np.ndarray) -> np.ndarray:
    """The peaks and valleys of ``values``, shape (n,) -> (k,), with both end points.

    Non-finite samples are dropped and plateaus collapse to one point, so consecutive turning
    points strictly alternate in direction.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return x
    keep = np.empty(x.size, dtype=bool)
    keep[0] = True
    keep[1:] = np.diff(x) != 0.0
    x = x[keep]
    if x.size < 3:
        return x
    slope = np.sign(np.diff(x))
    reversal = slope[1:] != slope[:-1]
    inner = np.flatnonzero(reversal) + 1
    return np.concatenate(([x[0]], x[inner], [x[-1]]))


#: Below this many turning points the Python loop is used (no numba import, no compile).
COMPILED_FROM = 2000


def rainflow(values: np.ndarray) -> RainflowCycles:
    """Rainflow-count a load record by ASTM E1049-85 (see the module docstring).

    Long records are counted by the compiled loop
    (:func:`pipeline.analysis.rainflow_kernel.count`), short ones by
    :func:`rainflow_python`; both give the same cycles, to the bit.

    Parameters
    ----------
    values : ndarray, shape (n,)
        The load record; its turning points are extracted first.

    Returns
    -------
    RainflowCycles
        Ranges, means and counts (0.5 or 1.0).
    """
    points = turning_points(values)
    if points.size < COMPILED_FROM:
        return _count_python(points)
    from pipeline.analysis.rainflow_kernel import count

    return RainflowCycles(*count(np.ascontiguousarray(points, dtype=np.float64)))


def rainflow_python(values: np.ndarray) -> RainflowCycles:
    """:func:`rainflow` by the plain Python loop (the reference of the compiled one)."""
    return _count_python(turning_points(values))


def _count_python(points: np.ndarray) -> RainflowCycles:
    ranges: list[float] = []
    means: list[float] = []
    counts: list[float] = []
    stack: list[float] = []
    start = 0  # index in ``stack`` of the starting point S
    for point in points.tolist():
        stack.append(point)
        while len(stack) - start >= 3:
            x = abs(stack[-1] - stack[-2])
            y = abs(stack[-2] - stack[-3])
            if x < y:
                break
            a, b = stack[-3], stack[-2]
            if len(stack) - 3 == start:
                ranges.append(y)
                means.append(0.5 * (a + b))
                counts.append(0.5)
                start += 1
            else:
                ranges.append(y)
                means.append(0.5 * (a + b))
                counts.append(1.0)
                del stack[-3:-1]
    residue = stack[start:]
    for a, b in itertools.pairwise(residue):
        ranges.append(abs(b - a))
        means.append(0.5 * (a + b))
        counts.append(0.5)
    return RainflowCycles(np.array(ranges), np.array(means), np.array(counts))


def range_mean_histogram(
    cycles: RainflowCycles, range_edges: np.ndarray, mean_edges: np.ndarray
) -> np.ndarray:
    """Cycle counts binned by range and mean, shape (len(range_edges)-1, len(mean_edges)-1)."""
    histogram, _, _ = np.histogram2d(
        cycles.range, cycles.mean, bins=(range_edges, mean_edges), weights=cycles.count
    )
    return histogram


def level_crossings(values: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """Number of upward crossings of each level by the record, shape (len(levels),).

    An upward crossing of level ``u`` is a rise between consecutive turning points ``a < b``
    with ``a < u <= b`` (ASTM E1049-85 level-crossing counting, without a reference level).
    """
    points = turning_points(values)
    levels = np.asarray(levels, dtype=float)
    if points.size < 2:
        return np.zeros(levels.size, dtype=np.int64)
    lo, hi = points[:-1], points[1:]
    rising = hi > lo
    lo, hi = lo[rising], hi[rising]
    # count rises with lo < u <= hi via sorted searches: #(lo < u) - #(hi < u)
    below = np.searchsorted(np.sort(lo), levels, side="left")
    passed = np.searchsorted(np.sort(hi), levels, side="left")
    return (below - passed).astype(np.int64)


def miner_damage(
    cycles: RainflowCycles, sn_slope: float, reference_range: float, reference_cycles: float
) -> float:
    """Palmgren-Miner damage ``D = sum n_i (S_i / S_ref)^m / N_ref``.

    Parameters
    ----------
    cycles : RainflowCycles
        Counted ranges ``S_i`` and counts ``n_i``.
    sn_slope : float
        S-N curve exponent ``m`` (about 3-5 for welded steel, 4 for the road-stress law).
    reference_range, reference_cycles : float
        A point of the S-N curve: ``N_ref`` cycles to failure at range ``S_ref``.
    """
    if sn_slope <= 0 or reference_range <= 0 or reference_cycles <= 0:
        raise ValueError("sn_slope, reference_range and reference_cycles must be positive")
    total = float(np.sum(cycles.count * (cycles.range / reference_range) ** sn_slope))
    return total / float(reference_cycles)


def equivalent_range(cycles: RainflowCycles, sn_slope: float, equivalent_cycles: float) -> float:
    """Damage-equivalent range: the constant range that does the same damage in
    ``equivalent_cycles`` cycles, ``(sum n_i S_i^m / N_eq)^(1/m)``; NaN without cycles."""
    if cycles.range.size == 0:
        return float("nan")
    total = float(np.sum(cycles.count * cycles.range**sn_slope))
    return (total / equivalent_cycles) ** (1.0 / sn_slope)
