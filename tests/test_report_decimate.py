"""Display envelope of long records: against a plain per-bin loop, and its properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pipeline.report.decimate import envelope


def envelope_loop(x, y, bins):
    """Reference: bins of ceil(n / bins) samples; per bin its min and max sample in order."""
    size = -(-len(y) // bins)
    xs, ys = [], []
    for start in range(0, len(y), size):
        block = y[start : start + size]
        if np.isnan(block).all():
            picks = [start, start]
        else:
            picks = sorted([start + int(np.nanargmin(block)), start + int(np.nanargmax(block))])
        xs += [x[i] for i in picks]
        ys += [y[i] for i in picks]
    return np.array(xs), np.array(ys)


def test_equals_the_loop_on_a_long_noisy_record_with_gaps():
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(size=100_003))
    y[5000:5600] = np.nan  # a dropout longer than a bin
    y[rng.integers(0, y.size, 50)] = np.nan
    x = np.arange(y.size) * 1e-3
    got = envelope(x, y, bins=500)
    want = envelope_loop(x, y, 500)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert got[0].size <= 1000
    assert np.isnan(got[1]).any()  # the long dropout stays a gap


def test_short_records_are_returned_unchanged():
    x = np.arange(10.0)
    y = np.sin(x)
    out = envelope(x, y, bins=5)
    assert out[0] is x and np.array_equal(out[1], y)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError):
        envelope(np.arange(3.0), np.arange(4.0))


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, st.integers(1, 400), elements=st.floats(-1e6, 1e6)),
    st.integers(1, 40),
)
def test_keeps_the_extremes_and_the_order(y, bins):
    x = np.arange(y.size, dtype=float)
    xs, ys = envelope(x, y, bins)
    assert ys.max() == y.max() and ys.min() == y.min()
    assert np.all(np.diff(xs) >= 0)  # drawing order kept
    np.testing.assert_array_equal(ys, y[xs.astype(int)])  # only samples of the input
    assert xs.size <= max(2 * bins, y.size)
