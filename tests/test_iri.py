"""IRI against ASTM E1926 / WTP-46 published values, real data and the loop reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.road.iri import (
    golden_car_discrete,
    golden_car_modes,
    golden_car_rectified_slope,
    golden_car_rectified_slope_loop,
    hri,
    iri,
    iri_by_sections,
    iri_reference_loop,
    mri,
)

REFERENCE = Path(__file__).resolve().parent / "data" / "road"

PUBLISHED_ST = np.array(
    [
        [0.9966071, 0.01091514, -0.002083274, 0.0003190145],
        [-0.5563044, 0.9438768, -0.8324718, 0.05064701],
        [0.02153176, 0.002126763, 0.7508714, 0.008221888],
        [3.335013, 0.3376467, -39.12762, 0.4347564],
    ]
)
PUBLISHED_PR = np.array([0.005476107, 1.388776, 0.2275968, 35.79262])


def _sorel(name: str) -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(REFERENCE / name)
    return data[:, 0], data[:, 1]


def test_discrete_matrices_match_published_values():
    st_, pr = golden_car_discrete(0.25)
    # The published 7-digit values: ST agrees to 4e-7 relative (last-digit rounding of the
    # 1986 single-precision program); PR[0] differs by 1.8e-5 relative (0.005476107 published
    # vs 0.005476206 exact), the others by < 1e-6.
    np.testing.assert_allclose(st_, PUBLISHED_ST, rtol=5e-7, atol=1e-9)
    np.testing.assert_allclose(pr[1:], PUBLISHED_PR[1:], rtol=1e-6)
    np.testing.assert_allclose(pr[0], PUBLISHED_PR[0], rtol=2e-5)


def test_golden_car_modes():
    modes = golden_car_modes()
    np.testing.assert_allclose(modes.frequency_hz, [1.236, 10.755], atol=5e-4)
    np.testing.assert_allclose(modes.damping_ratio, [0.333, 0.302], atol=5e-4)


def test_wtp46_running_iri_table():
    bump = np.loadtxt(REFERENCE / "wtp46_bump_profile.csv", delimiter=",", skiprows=1)
    table = np.loadtxt(REFERENCE / "wtp46_expected_running_iri.csv", delimiter=",", skiprows=1)
    result = iri(bump[:, 0], bump[:, 1] / 1000.0, moving_average=False, initialisation="zero")
    running = result.running_iri_m_per_km()
    # Step k covers [0.25 k, 0.25 (k+1)); the value at L is the mean of the first L/0.25 steps.
    np.testing.assert_allclose(result.step_start_m + 0.25, table[:, 0], atol=1e-12)
    np.testing.assert_allclose(running, table[:, 1], atol=1e-4, rtol=0)
    assert running[np.argmax(running)] == pytest.approx(7.84294, abs=1e-4)
    assert table[np.argmax(running), 0] == 4.75


def test_sorel_profile_published_iri():
    distance, height = _sorel("sorel_profile_1.txt")
    result = iri(distance, height, moving_average=False, initialisation="11m")
    assert result.overall_m_per_km == pytest.approx(3.3355, abs=1e-4)
    # dx = 0.25 m: the moving average is a no-op, so the default gives the same number.
    assert iri(distance, height).overall_m_per_km == pytest.approx(3.3355, abs=1e-4)
    # Starting from slope 0 does not reproduce the published value.
    zero = iri(distance, height, moving_average=False, initialisation="zero")
    assert abs(zero.overall_m_per_km - 3.3355) > 0.02


def test_irregular_profile_close_to_regular_one():
    regular = iri(*_sorel("sorel_profile_1.txt")).overall_m_per_km
    distance, height = _sorel("sorel_profile_2_irregular.txt")
    irregular = iri(distance, height)
    assert irregular.resampled
    assert irregular.sample_interval_m == pytest.approx(0.05)
    # A different (irregularly resampled, 0.025-0.49 m) signal that has lost short waves:
    # observed 5.8 % lower (4.7 % without the moving average); allowed 8 %.
    assert abs(irregular.overall_m_per_km / regular - 1) < 0.08
    no_ma = iri(distance, height, moving_average=False).overall_m_per_km
    assert abs(no_ma / regular - 1) < 0.06
    # The resampling grid has converged: 0.05 m vs 0.0125 m agree to 0.2 %.
    fine = iri(distance, height, resample_interval_m=0.0125).overall_m_per_km
    assert irregular.overall_m_per_km == pytest.approx(fine, rel=2e-3)


@pytest.mark.parametrize("dx", [0.25, 0.05, 0.01])
def test_fast_path_matches_loop(dx):
    rng = np.random.default_rng(7)
    n = 4001
    distance = 100.0 + dx * np.arange(n)
    height = np.cumsum(rng.standard_normal(n)) * 1e-3 * np.sqrt(dx)
    fast = iri(distance, height, segment_length_m=7.3)
    slow = iri_reference_loop(distance, height, segment_length_m=7.3)
    np.testing.assert_allclose(fast.rectified_slope, slow.rectified_slope, rtol=0, atol=1e-13)
    np.testing.assert_allclose(
        fast.segment_iri_m_per_km, slow.segment_iri_m_per_km, rtol=0, atol=1e-10
    )
    assert fast.overall_m_per_km == pytest.approx(slow.overall_m_per_km, abs=1e-10)
    np.testing.assert_allclose(fast.final_state, slow.final_state, rtol=1e-10, atol=1e-13)
    np.testing.assert_array_equal(fast.segment_start_m, slow.segment_start_m)


@settings(max_examples=25, deadline=None)
@given(
    split=st.integers(min_value=0, max_value=300),
    seed=st.integers(min_value=0, max_value=2**31),
)
def test_chunked_run_equals_single_run(split, seed):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(300) * 1e-3
    x0 = rng.standard_normal(4) * 1e-3
    whole, xf = golden_car_rectified_slope(u, 0.1, x0)
    first, xm = golden_car_rectified_slope(u[:split], 0.1, x0)
    second, xf2 = golden_car_rectified_slope(u[split:], 0.1, xm)
    np.testing.assert_allclose(np.concatenate([first, second]), whole, rtol=0, atol=1e-15)
    np.testing.assert_allclose(xf2, xf, rtol=0, atol=1e-14)
    loop, xl = golden_car_rectified_slope_loop(u, 0.1, x0)
    np.testing.assert_allclose(whole, loop, rtol=0, atol=1e-15)
    np.testing.assert_allclose(xf, xl, rtol=0, atol=1e-14)


def test_segments_carry_state_and_partition_the_run():
    distance, height = _sorel("sorel_profile_1.txt")
    result = iri(distance, height, segment_length_m=100.0, start_m=500.0)
    np.testing.assert_allclose(result.segment_start_m, 500.0 + 100.0 * np.arange(6))
    assert result.segment_end_m[-1] == pytest.approx(1022.0)
    # Segments from one run: their step-weighted mean is the overall IRI.
    n = np.diff(np.searchsorted(result.step_start_m, [*result.segment_start_m, 1022.0]))
    weighted = np.sum(result.segment_iri_m_per_km * n) / n.sum()
    assert weighted == pytest.approx(result.overall_m_per_km, rel=1e-12)
    # The same segment from a run started at 478 m differs only by the start-up transient.
    by_sections = iri_by_sections(distance, height, [600.0], [700.0])
    assert by_sections[0] == pytest.approx(result.segment_iri_m_per_km[1], rel=0.02)


def test_iri_by_sections_matches_segments_of_one_run():
    distance, height = _sorel("sorel_profile_1.txt")
    run = iri(distance, height, segment_length_m=50.0)
    values = iri_by_sections(distance, height, run.segment_start_m, run.segment_end_m)
    np.testing.assert_allclose(values, run.segment_iri_m_per_km, rtol=1e-12)
    outside = iri_by_sections(distance, height, [0.0, 2000.0], [100.0, 2100.0])
    assert np.all(np.isnan(outside))


def test_straight_grade_has_zero_iri_and_scales_linearly():
    distance = np.arange(0.0, 200.0, 0.1)
    assert iri(distance, 0.03 * distance).overall_m_per_km == pytest.approx(0.0, abs=1e-9)
    bumpy = 0.002 * np.sin(2 * np.pi * distance / 5.0)
    one = iri(distance, bumpy).overall_m_per_km
    assert iri(distance, 3 * bumpy + 0.01 * distance).overall_m_per_km == pytest.approx(
        3 * one, rel=1e-9
    )


def test_sinusoid_against_frequency_response():
    """Steady-state IRI of a sinusoid from the analytic gain of the continuous model."""
    from pipeline.road.iri import golden_car_state_space

    wavelength, amplitude, dx = 8.0, 0.005, 0.01
    distance = np.arange(0.0, 2000.0, dx)
    height = amplitude * np.sin(2 * np.pi * distance / wavelength)
    result = iri(distance, height, moving_average=False)
    a, b = golden_car_state_space()
    omega = 2 * np.pi * (80 / 3.6) / wavelength
    response = np.linalg.solve(1j * omega * np.eye(4) - a, b)
    gain = abs(response[2] - response[0])
    slope_amplitude = amplitude * 2 * np.pi / wavelength
    expected = gain * slope_amplitude * 2 / np.pi * 1000
    steady = result.rectified_slope[result.step_start_m > 200.0]
    # Zero-order hold of the slope at dx = 1 cm: within 1e-3 relative.
    assert np.mean(steady) * 1000 == pytest.approx(expected, rel=1e-3)


def test_mri_and_hri():
    distance = np.arange(0.0, 300.0, 0.25)
    rng = np.random.default_rng(3)
    left = np.cumsum(rng.standard_normal(distance.size)) * 5e-4
    right = np.cumsum(rng.standard_normal(distance.size)) * 5e-4
    il = iri(distance, left).overall_m_per_km
    ir = iri(distance, right).overall_m_per_km
    assert mri(distance, left, right) == pytest.approx(0.5 * (il + ir), rel=1e-12)
    assert hri(distance, left, left) == pytest.approx(il, rel=1e-12)
    assert hri(distance, left, right) < 0.5 * (il + ir)


def test_bad_arguments():
    with pytest.raises(ValueError):
        iri(np.array([0.0, 1.0]), np.array([0.0]))
    with pytest.raises(ValueError):
        iri(np.array([0.0, 0.0, 1.0]), np.zeros(3))
    with pytest.raises(ValueError):
        iri(np.arange(10.0), np.zeros(10), initialisation="bogus")
