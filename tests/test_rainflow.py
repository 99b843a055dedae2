"""Rainflow counting (ASTM E1049-85), level crossings and Miner damage."""

from __future__ import annotations

import itertools
from collections import defaultdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.analysis.rainflow import (
    COMPILED_FROM,
    RainflowCycles,
    equivalent_range,
    level_crossings,
    miner_damage,
    rainflow,
    rainflow_python,
    range_mean_histogram,
    turning_points,
)

ASTM_SERIES = np.array([-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0])


def _by_range(cycles: RainflowCycles) -> dict[float, float]:
    out: dict[float, float] = defaultdict(float)
    for r, n in zip(cycles.range, cycles.count, strict=True):
        out[round(float(r), 9)] += float(n)
    return dict(out)


def test_astm_e1049_example_exactly():
    # REFERENCE.md 3: ranges 3 (0.5), 4 (1.5), 6 (0.5), 8 (1.0), 9 (0.5)
    cycles = rainflow(ASTM_SERIES)
    assert _by_range(cycles) == {3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5}
    assert cycles.total_cycles == 4.0
    # means read off the ASTM figure: half -2..1, half 1..-3, full -1..3, half -3..5,
    # half 5..-4, half -4..4, half 4..-2
    pairs = sorted(zip(cycles.range, cycles.mean, cycles.count, strict=True))
    assert pairs == sorted(
        [
            (3, -0.5, 0.5),
            (4, -1, 0.5),
            (4, 1, 1),
            (8, 1, 0.5),
            (9, 0.5, 0.5),
            (8, 0, 0.5),
            (6, 1, 0.5),
        ]
    )


def _four_point_reference(values: np.ndarray) -> list[tuple[float, float, float]]:
    """Independent method: four-point counting of closed cycles on a list, then the residue's
    consecutive ranges as half cycles (equivalent to ASTM E1049-85 three-point counting)."""
    # turning points by a plain loop
    pts: list[float] = []
    for v in values.tolist():
        if pts and v == pts[-1]:
            continue
        if len(pts) >= 2 and (pts[-1] - pts[-2]) * (v - pts[-1]) > 0:
            pts[-1] = v
        else:
            pts.append(v)
    out = []
    residue: list[float] = []
    for p in pts:
        residue.append(p)
        while len(residue) >= 4:
            a, b, c, d = residue[-4:]
            inner = abs(c - b)
            if inner <= abs(b - a) and inner <= abs(d - c):
                out.append((inner, 0.5 * (b + c), 1.0))
                del residue[-3:-1]
            else:
                break
    for a, b in itertools.pairwise(residue):
        out.append((abs(b - a), 0.5 * (a + b), 0.5))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_four_point_reference_on_random_series(seed):
    rng = np.random.default_rng(seed)
    values = np.round(np.cumsum(rng.normal(size=3000)), 3)  # rounding makes ties and plateaus
    cycles = rainflow(values)
    ours = sorted(
        (round(r, 9), round(m, 9), n)
        for r, m, n in zip(cycles.range, cycles.mean, cycles.count, strict=True)
    )
    reference = sorted((round(r, 9), round(m, 9), n) for r, m, n in _four_point_reference(values))
    assert ours == reference


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-20, 20), min_size=0, max_size=60))
def test_every_reversal_is_counted_once(values):
    # each of the k-1 ranges between turning points is a half cycle of some counted range:
    # full cycles consume two, half cycles one, so 2*full + half = k - 1
    points = turning_points(np.array(values, dtype=float))
    cycles = rainflow(np.array(values, dtype=float))
    full = int(np.sum(cycles.count == 1.0))
    half = int(np.sum(cycles.count == 0.5))
    assert 2 * full + half == max(points.size - 1, 0)
    assert np.all(cycles.range > 0)


def test_turning_points_drop_plateaus_and_nan():
    values = np.array([0.0, 1.0, 1.0, 2.0, np.nan, 2.0, -1.0, -1.0, 3.0, 3.0])
    np.testing.assert_array_equal(turning_points(values), [0.0, 2.0, -1.0, 3.0])
    assert rainflow(np.array([1.0, 1.0])).range.size == 0


def test_level_crossings_against_a_sample_loop():
    rng = np.random.default_rng(5)
    values = np.cumsum(rng.normal(size=2000))
    levels = np.linspace(values.min() - 1, values.max() + 1, 41)
    brute = [int(np.sum((values[:-1] < u) & (values[1:] >= u))) for u in levels]
    np.testing.assert_array_equal(level_crossings(values, levels), brute)
    np.testing.assert_array_equal(level_crossings(ASTM_SERIES, [-3.5, 0.0, 4.5]), [1, 4, 1])


def test_range_mean_histogram_keeps_every_cycle():
    cycles = rainflow(ASTM_SERIES)
    hist = range_mean_histogram(cycles, np.arange(0, 11, 1.0), np.arange(-2, 3, 1.0))
    assert hist.sum() == pytest.approx(4.0)
    assert hist[4, 3] == pytest.approx(1.0)  # the full cycle: range 4, mean 1


def test_miner_damage_of_constant_amplitude_loading():
    # 0, +A, -A, +A, ... : (k - 1)/2 full cycles of range 2A plus half cycles at both ends
    amplitude, m, s_ref, n_ref = 300.0, 4.0, 1000.0, 2.0e6
    series = np.array([0.0] + [amplitude, -amplitude] * 50 + [0.0])
    cycles = rainflow(series)
    # 99 swings of 2A (49.5 cycles) and the two end swings of A (half cycles)
    expected = (49.5 * (2 * amplitude / s_ref) ** m + 2 * 0.5 * (amplitude / s_ref) ** m) / n_ref
    assert miner_damage(cycles, m, s_ref, n_ref) == pytest.approx(expected, rel=1e-12)
    assert cycles.count[np.isclose(cycles.range, 2 * amplitude)].sum() == 49.5
    # scaling the load by 2 multiplies damage by 2^m
    doubled = miner_damage(rainflow(2 * series), m, s_ref, n_ref)
    assert doubled == pytest.approx(2**m * miner_damage(cycles, m, s_ref, n_ref), rel=1e-12)
    # the equivalent range does the same damage in N_eq cycles
    s_eq = equivalent_range(cycles, m, 1e6)
    assert 1e6 * (s_eq / s_ref) ** m / n_ref == pytest.approx(
        miner_damage(cycles, m, s_ref, n_ref), rel=1e-12
    )
    with pytest.raises(ValueError):
        miner_damage(cycles, 0.0, s_ref, n_ref)


# --- the compiled loop (long records) -------------------------------------------------------
def _kernel(values) -> RainflowCycles:
    from pipeline.analysis.rainflow_kernel import count

    return RainflowCycles(*count(turning_points(np.asarray(values, dtype=float))))


def test_compiled_loop_counts_the_astm_example_exactly():
    assert _by_range(_kernel(ASTM_SERIES)) == _by_range(rainflow(ASTM_SERIES))
    assert _by_range(_kernel(ASTM_SERIES)) == {3.0: 0.5, 4.0: 1.5, 8.0: 1.0, 9.0: 0.5, 6.0: 0.5}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-20, 20), min_size=0, max_size=80))
def test_compiled_loop_gives_the_python_loops_cycles_to_the_bit(values):
    fast, slow = _kernel(values), rainflow_python(np.array(values, dtype=float))
    for name in ("range", "mean", "count"):
        assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes()


def test_a_long_record_takes_the_compiled_loop_and_matches_the_four_point_reference():
    rng = np.random.default_rng(5)
    values = np.round(np.cumsum(rng.normal(size=40_000)), 3)
    assert turning_points(values).size >= COMPILED_FROM
    cycles = rainflow(values)
    slow = rainflow_python(values)
    assert cycles.range.tobytes() == slow.range.tobytes()
    assert cycles.mean.tobytes() == slow.mean.tobytes()
    ours = sorted(
        (round(r, 9), round(m, 9), n)
        for r, m, n in zip(cycles.range, cycles.mean, cycles.count, strict=True)
    )
    reference = sorted((round(r, 9), round(m, 9), n) for r, m, n in _four_point_reference(values))
    assert ours == reference
