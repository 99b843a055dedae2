"""Display decimation of long records: a min/max envelope per bin of consecutive samples.

A one-hour drive at 1 kHz has 3.6 million samples per channel; a report figure is about a
thousand pixels wide. Drawing the smallest and largest value of each bin of consecutive samples,
in their time order, covers the same pixels as drawing every sample (the line between them
spans the bin's range), with a few thousand points instead of millions, so the figures take
the same memory for any drive length.
"""

from __future__ import annotations

import numpy as np

#: Bins of a full-width figure (about two per pixel column at the report's size and dpi).
DISPLAY_BINS = 2000


def envelope(
    x: np.ndarray, y: np.ndarray, bins: int = DISPLAY_BINS
) -> tuple[np.ndarray, np.ndarray]:
    """Min/max envelope of ``y`` over ``bins`` bins of consecutive samples.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Abscissa (time in s or distance in m), in drawing order.
    y : ndarray, shape (n,)
        Values; NaN samples are ignored, a bin of NaN only gives NaN (a gap in the line).
    bins : int
        Number of bins; records of at most ``2 * bins`` samples are returned unchanged.

    Returns
    -------
    x_out, y_out : ndarray, shape (m,)
        Per bin the samples holding its minimum and its maximum, in their order in the record
        (``m = 2 * bins`` at most); every output point is a sample of the input.
    """
    x = np.asarray(x)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x and y must be 1-D of one shape, got {x.shape} and {y.shape}")
    n = y.size
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    if n <= 2 * bins:
        return x, y
    size = -(-n // bins)  # samples per bin; the last bin may be shorter
    bins = -(-n // size)
    pad = bins * size - n
    values = np.concatenate([y, np.full(pad, np.nan)]).reshape(bins, size)
    missing = np.isnan(values)
    lowest = np.where(missing, np.inf, values).argmin(axis=1)
    highest = np.where(missing, -np.inf, values).argmax(axis=1)
    first = np.minimum(lowest, highest)
    second = np.maximum(lowest, highest)
    start = np.arange(bins) * size
    index = np.column_stack([start + first, start + second]).ravel()
    return x[index], y[index]
