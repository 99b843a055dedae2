"""Compiled (numba) loops of the hysteresis-branch estimate (:mod:`pipeline.calibration.branch`).

The relay and the per-switch search of the switch placement, with the same float operations
in the same order as the array code they replace (kept in tests/test_loads_branch.py as the
reference), so that the branch is equal to the bit: on a one-hour 1 kHz drive the array code
made some twenty full-length temporaries per relay pass and per placement pass.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def relay(rate: np.ndarray, dead_band: float) -> np.ndarray:
    """Branch from a rate by a relay with a dead band (:func:`pipeline.calibration.branch.relay`).

    Parameters
    ----------
    rate : ndarray, shape (n,)
        Load rate, N/s.
    dead_band : float
        Dead band, N/s.

    Returns
    -------
    ndarray of float, shape (n,)
        +1, -1, or 0 before the first rate beyond the dead band.
    """
    n = rate.shape[0]
    out = np.empty(n)
    # after: sign of the next rate beyond the dead band (0 where none follows)
    after = np.zeros(n)
    current = 0.0
    for i in range(n - 1, -1, -1):
        if abs(rate[i]) > dead_band:
            current = np.sign(rate[i])
        after[i] = current
    before = 0.0
    for i in range(n):
        sign = np.sign(rate[i])
        moving = abs(rate[i]) > dead_band
        if moving:
            before = sign
            out[i] = before
        elif before != 0 and after[i] != 0 and before != after[i] and sign != 0:
            out[i] = sign
        else:
            out[i] = before
    return out


@njit(cache=True)
def switches(direction: np.ndarray) -> np.ndarray:
    """Samples ``j`` after which the branch changes (``direction[j + 1] != direction[j]``)."""
    n = direction.shape[0]
    found = 0
    for j in range(n - 1):
        if direction[j + 1] - direction[j] != 0:
            found += 1
    out = np.empty(found, dtype=np.int64)
    k = 0
    for j in range(n - 1):
        if direction[j + 1] - direction[j] != 0:
            out[k] = j
            k += 1
    return out


@njit(cache=True)
def best_moves(
    gradient_sum: np.ndarray,
    switch: np.ndarray,
    direction: np.ndarray,
    gamma: float,
    reach: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best move of each switch and the margin of a one-sample move (step 2 of the branch).

    Parameters
    ----------
    gradient_sum : ndarray, shape (n + 1,)
        ``0`` then the cumulative sum of ``K^T K W``, V.
    switch : ndarray of int, shape (m,)
        Switch positions (the branch changes after these samples).
    direction : ndarray, shape (n,)
        Current branch.
    gamma : float
        Half the branch gap, V.
    reach : int
        Farthest move, samples.

    Returns
    -------
    best : ndarray, shape (m,)
        Lowest change of the roughness over the allowed moves, V^2 (0: no move lowers it).
    best_offset : ndarray of int, shape (m,)
        The move, samples (0: none).
    margin : ndarray, shape (m,)
        Lowest change of a one-sample move either way (inf where not movable), V^2.
    """
    m = switch.shape[0]
    n = direction.shape[0]
    top = gradient_sum.shape[0] - 2
    best = np.zeros(m)
    best_offset = np.zeros(m, dtype=np.int64)
    margin = np.empty(m)
    for i in range(m):
        at = switch[i]
        previous = switch[i - 1] if i > 0 else -1
        following = switch[i + 1] if i + 1 < m else n - 1
        before = direction[at]
        after = direction[at + 1]
        movable = before != 0 and after != 0
        near = np.inf
        b = 0.0
        b_offset = 0
        for offset in range(-reach, reach + 1):
            if offset == 0:
                continue
            if offset > 0:
                first = at + 1
                last = at + offset
                allowed = last <= following
                step = -gamma * (before - after)
            else:
                first = at + offset + 1
                last = at
                allowed = first > previous
                step = -gamma * (after - before)
            first = min(max(first, 0), top)
            last = min(max(last, 0), top)
            block = gradient_sum[last + 1] - gradient_sum[first]
            size = 6.0 if abs(offset) == 1 else 4.0
            cost = 2.0 * step * block + size * (step * step)
            if abs(offset) == 1:
                near = min(near, cost if allowed else np.inf)
            if allowed and movable and cost < b:
                b = cost
                b_offset = offset
        best[i] = b
        best_offset[i] = b_offset
        margin[i] = near if movable else np.inf
    return best, best_offset, margin


@njit(cache=True)
def apply_moves(
    direction: np.ndarray,
    switch: np.ndarray,
    best: np.ndarray,
    best_offset: np.ndarray,
    parity: int,
) -> int:
    """Move the switches of one parity whose best move lowers the roughness, in place.

    Returns
    -------
    int
        Number of switches moved.
    """
    moved = 0
    for i in range(parity, switch.shape[0], 2):
        if not best[i] < 0:
            continue
        offset = best_offset[i]
        at = switch[i]
        if offset > 0:
            value = direction[at]
            start = at + 1
        else:
            value = direction[at + 1]
            start = at + offset + 1
        for k in range(start, start + abs(offset)):
            direction[k] = value
        moved += 1
    return moved
