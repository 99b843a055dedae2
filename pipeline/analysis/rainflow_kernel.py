"""Compiled (numba) rainflow counting of turning points: :func:`count`.

The same steps, in the same order and with the same float operations, as the reference
loop in :func:`pipeline.analysis.rainflow.rainflow_python` (ASTM E1049-85, three-point method
with a moving starting point), so that the cycles are equal to the bit; a one-hour 1 kHz
load has about a million turning points, which the Python loop takes seconds over.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def count(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ranges, means and counts (0.5 or 1.0) of the cycles of ``points`` (turning points).

    Parameters
    ----------
    points : ndarray, shape (n,)
        Turning points (consecutive ones alternate in direction), float64.

    Returns
    -------
    ranges, means, counts : ndarray, shape (k,)
        In the order they are counted (k <= n).
    """
    n = points.shape[0]
    stack = np.empty(n)
    ranges = np.empty(n)
    means = np.empty(n)
    counts = np.empty(n)
    top = 0  # points on the stack
    start = 0  # index in the stack of the starting point S
    c = 0
    for i in range(n):
        stack[top] = points[i]
        top += 1
        while top - start >= 3:
            x = abs(stack[top - 1] - stack[top - 2])
            y = abs(stack[top - 2] - stack[top - 3])
            if x < y:
                break
            a = stack[top - 3]
            b = stack[top - 2]
            ranges[c] = y
            means[c] = 0.5 * (a + b)
            if top - 3 == start:
                counts[c] = 0.5
                start += 1
            else:
                counts[c] = 1.0
                # the two points of Y leave the stack; the latest point stays
                stack[top - 3] = stack[top - 1]
                top -= 2
            c += 1
    for j in range(start, top - 1):
        a = stack[j]
        b = stack[j + 1]
        ranges[c] = abs(b - a)
        means[c] = 0.5 * (a + b)
        counts[c] = 0.5
        c += 1
    return ranges[:c].copy(), means[:c].copy(), counts[:c].copy()
