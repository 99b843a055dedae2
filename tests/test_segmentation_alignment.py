"""Profile alignment: a known offset between two noisy views of one random road is recovered."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.ndimage import gaussian_filter1d

from pipeline.errors import InputError
from pipeline.segmentation.alignment import (
    apply_offset,
    estimate_distance_map,
    estimate_offset,
    grid_average,
    normalised_correlation,
)

FINE_STEP_M = 0.02
ROAD_START_M, ROAD_END_M = -400.0, 2600.0
NOISE_M = 0.5e-3
SPEED_MPS = 60.0 / 3.6


def iso8608_road(
    seed: int,
    class_gd_m3: float = 256e-6,
    start_m: float = ROAD_START_M,
    end_m: float = ROAD_END_M,
) -> tuple[np.ndarray, np.ndarray]:
    """A random ISO 8608 road on a fine grid: Gd(n) = Gd(n0) (n / 0.1)^-2, 0.01-10 cycles/m."""
    rng = np.random.default_rng(seed)
    x = np.arange(start_m, end_m, FINE_STEP_M)
    n = np.fft.rfftfreq(x.size, FINE_STEP_M)
    band = (n >= 0.01) & (n <= 10.0)
    gd = np.zeros_like(n)
    gd[band] = class_gd_m3 * (n[band] / 0.1) ** -2.0
    amplitude = np.sqrt(2.0 * gd * n[1])
    phases = rng.uniform(0.0, 2.0 * np.pi, n.size)
    heights = np.fft.irfft(amplitude * np.exp(1j * phases) * x.size / 2.0, x.size)
    return x, heights


def views(
    offset_m: float, seed: int = 7, fine_signal: np.ndarray | None = None
) -> tuple[np.ndarray, ...]:
    """Reference: the drive's view at 0.1 m over 0-2000 m. Shifted: the survey at 0.25 m,
    its axis such that shifted(x + offset) = reference(x)."""
    rng = np.random.default_rng(seed + 1)
    fine_x, road = iso8608_road(seed)
    reference_values = road if fine_signal is None else fine_signal
    ref_x = np.arange(0.0, 2000.0, 0.1)
    ref_y = np.interp(ref_x, fine_x, reference_values) + rng.normal(0.0, NOISE_M, ref_x.size)
    sft_x = np.arange(-150.0, 2150.0, 0.25)
    sft_y = np.interp(sft_x - offset_m, fine_x, road) + rng.normal(0.0, NOISE_M, sft_x.size)
    return ref_x, ref_y, sft_x, sft_y


@pytest.mark.parametrize("offset_m", [37.35, -12.61, 0.0])
@pytest.mark.parametrize("resolution_m", [0.1, 0.25])
def test_known_offset_is_recovered_between_two_noisy_profiles(
    offset_m: float, resolution_m: float
) -> None:
    ref_x, ref_y, sft_x, sft_y = views(offset_m)
    estimate = estimate_offset(
        ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=resolution_m
    )
    # One profile sample is 0.25 m; we ask for a fifth of that (about 5 mm is achieved).
    assert estimate.offset_m == pytest.approx(offset_m, abs=0.05)
    assert estimate.peak_correlation > 0.9
    assert not estimate.at_search_limit
    assert estimate.lags_m.shape == estimate.correlation.shape
    assert np.nanmax(estimate.correlation) <= estimate.peak_correlation + 1e-12
    # The peak stands out: 2 m away the band-passed road correlates with itself below 0.5.
    far = np.abs(estimate.lags_m - offset_m) > 2.0
    assert np.nanmax(np.abs(estimate.correlation[far])) < 0.5


def test_offset_convention_and_apply_offset_bring_the_signals_together() -> None:
    offset_m = 37.35
    ref_x, ref_y, sft_x, sft_y = views(offset_m)
    estimate = estimate_offset(ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1)
    on_reference_axis = apply_offset(sft_x, estimate.offset_m)
    np.testing.assert_allclose(on_reference_axis, sft_x - estimate.offset_m, rtol=0, atol=0)
    aligned = np.interp(ref_x, on_reference_axis, sft_y)
    # Raw heights (trend included) agree to the noise once aligned.
    assert np.std(aligned - ref_y) < 3.0 * NOISE_M
    assert np.corrcoef(aligned, ref_y)[0, 1] > 0.99


def test_sign_convention_on_a_hand_made_bump() -> None:
    x = np.arange(0.0, 200.0, 0.1)

    def bump(centre_m: float) -> np.ndarray:
        return np.exp(-0.5 * ((x - centre_m) / 0.5) ** 2)

    # The bump is at 80 m on the reference axis and at 83 m on the shifted axis.
    estimate = estimate_offset(x, bump(80.0), x, bump(83.0), max_offset_m=10.0, resolution_m=0.1)
    assert estimate.offset_m == pytest.approx(3.0, abs=0.01)


def test_smoothed_signal_against_the_raw_road() -> None:
    # A zero-phase smoothed view of the road (sigma 0.3 m) against the raw survey.
    _, road = iso8608_road(7)
    smoothed = gaussian_filter1d(road, sigma=0.3 / FINE_STEP_M)
    ref_x, ref_y, sft_x, sft_y = views(37.35, fine_signal=smoothed)
    estimate = estimate_offset(ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1)
    assert estimate.offset_m == pytest.approx(37.35, abs=0.05)
    assert estimate.peak_correlation > 0.8


def quarter_car_tyre_force(distance_m: np.ndarray, road_m: np.ndarray) -> np.ndarray:
    """Dynamic tyre force in N of the REFERENCE.md Golf corner driven at 60 km/h."""
    ms, mu, ks, kt, cs = 350.0, 40.0, 20e3, 200e3, 1500.0
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-ks / ms, -cs / ms, ks / ms, cs / ms],
            [0.0, 0.0, 0.0, 1.0],
            [ks / mu, cs / mu, -(ks + kt) / mu, -cs / mu],
        ]
    )
    b = np.array([[0.0], [0.0], [0.0], [kt / mu]])
    c = np.array([[0.0, 0.0, -kt, 0.0]])
    d = np.array([[kt]])
    time_s = (distance_m - distance_m[0]) / SPEED_MPS
    _, force, _ = signal.lsim((a, b, c, d), road_m, time_s)
    return force


def test_measured_loads_against_loads_simulated_from_the_survey() -> None:
    # Both are causal responses of the same car, so their delay cancels in the correlation.
    offset_m = 37.35
    rng = np.random.default_rng(11)
    fine_x, road = iso8608_road(9)
    ref_x = np.arange(0.0, 2000.0, 0.1)
    measured = quarter_car_tyre_force(ref_x, np.interp(ref_x, fine_x, road))
    measured += rng.normal(0.0, 0.1 * np.std(measured), ref_x.size)
    sft_x = np.arange(-150.0, 2150.0, 0.25)
    survey = np.interp(sft_x - offset_m, fine_x, road) + rng.normal(0.0, NOISE_M, sft_x.size)
    simulated = quarter_car_tyre_force(sft_x, survey)
    estimate = estimate_offset(
        ref_x, measured, sft_x, simulated, max_offset_m=60.0, resolution_m=0.1
    )
    assert estimate.offset_m == pytest.approx(offset_m, abs=0.05)
    assert estimate.peak_correlation > 0.8
    # Loads against the raw road are not like with like: the low peak says so.
    unlike = estimate_offset(ref_x, measured, sft_x, survey, max_offset_m=60.0, resolution_m=0.1)
    assert unlike.peak_correlation < 0.5


def plain_correlation(
    reference: np.ndarray, shifted: np.ndarray, shifts: np.ndarray, min_overlap: int
) -> np.ndarray:
    """Reference implementation: np.corrcoef on the overlap, one shift at a time."""
    result = np.full(shifts.size, np.nan)
    for j, s in enumerate(shifts):
        i = np.arange(reference.size)
        i = i[(i + s >= 0) & (i + s < shifted.size)]
        if i.size >= min_overlap:
            result[j] = np.corrcoef(reference[i], shifted[i + s])[0, 1]
    return result


@pytest.mark.parametrize(("n", "m"), [(300, 200), (150, 400), (257, 257)])
def test_fft_correlation_matches_the_plain_loop(n: int, m: int) -> None:
    rng = np.random.default_rng(n + m)
    reference = rng.normal(3.0, 2.0, n)  # non-zero mean: the overlap means matter
    shifted = rng.normal(-1.0, 0.5, m) + 0.3 * np.resize(reference, m)
    shifts = np.arange(-n - 20, m + 20)
    fast = normalised_correlation(reference, shifted, shifts, min_overlap=5)
    slow = plain_correlation(reference, shifted, shifts, 5)
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(slow))
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9, equal_nan=True)


def test_grid_average_is_exact_for_a_linear_signal_on_irregular_samples() -> None:
    rng = np.random.default_rng(2)
    x = np.sort(np.concatenate(([0.03, 49.98], rng.uniform(0.03, 49.98, 400))))
    first, averages = grid_average(x, 2.0 + 0.5 * x, 0.25)
    assert first == 1
    centres = (first + np.arange(averages.size)) * 0.25
    assert centres[-1] <= x[-1] < centres[-1] + 0.25
    # The end cells are clipped to the data, so their averages sit off the centre.
    np.testing.assert_allclose(averages[1:-1], 2.0 + 0.5 * centres[1:-1], rtol=0, atol=1e-12)


def test_grid_average_matches_fine_quadrature() -> None:
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.uniform(0.01, 0.3, 300))
    y = rng.normal(size=x.size)
    first, averages = grid_average(x, y, 0.5)
    for k in (3, 10, 40):
        centre = (first + k) * 0.5
        fine = np.linspace(centre - 0.25, centre + 0.25, 200_001)
        expected = np.mean(np.interp(fine, x, y))
        assert averages[k] == pytest.approx(expected, abs=1e-4)


def test_repeated_distances_carry_no_weight() -> None:
    x = np.array([0.0, 1.0, 1.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 1.0, 5.0, 1.0, 2.0, 3.0])  # the stand-still value 5 has no length
    _, averages = grid_average(x, y, 1.0)
    np.testing.assert_allclose(averages, [0.25, 1.0, 2.0, 2.75], atol=1e-12)


def test_offset_outside_the_window_gives_a_low_peak() -> None:
    ref_x, ref_y, sft_x, sft_y = views(37.35)
    estimate = estimate_offset(ref_x, ref_y, sft_x, sft_y, max_offset_m=20.0, resolution_m=0.1)
    assert estimate.peak_correlation < 0.3
    assert abs(estimate.offset_m) <= 20.0


def test_peak_at_the_edge_of_the_window_is_flagged() -> None:
    x = np.arange(0.0, 300.0, 0.1)
    ramp = np.sin(2 * np.pi * x / 20.0) * np.exp(-0.5 * ((x - 150.0) / 20.0) ** 2)
    shifted = np.sin(2 * np.pi * (x - 4.0) / 20.0) * np.exp(-0.5 * ((x - 154.0) / 20.0) ** 2)
    estimate = estimate_offset(x, ramp, x, shifted, max_offset_m=3.0, resolution_m=0.1)
    assert estimate.at_search_limit
    assert estimate.offset_m == pytest.approx(3.0)


def test_rejects_impossible_inputs() -> None:
    x = np.arange(0.0, 100.0, 0.1)
    y = np.sin(x)
    with pytest.raises(InputError, match="band_wavelength_m"):
        estimate_offset(x, y, x, y, max_offset_m=5.0, resolution_m=0.5)
    with pytest.raises(InputError, match="overlap"):
        estimate_offset(x, y, x + 500.0, y, max_offset_m=5.0, resolution_m=0.1)
    with pytest.raises(InputError, match="resolution_m"):
        estimate_offset(x, y, x, y, max_offset_m=5.0, resolution_m=0.0)
    with pytest.raises(InputError, match="distance"):
        estimate_offset(x[::-1], y, x, y, max_offset_m=5.0, resolution_m=0.1)
    with pytest.raises(InputError, match="grid cells"):
        estimate_offset(x[:20], y[:20], x, y, max_offset_m=5.0, resolution_m=0.1)
    with pytest.raises(InputError, match="finite"):
        estimate_offset(x, np.where(x > 50, np.nan, y), x, y, max_offset_m=5.0, resolution_m=0.1)


def wandering_views(seed: int = 11, warp=None) -> tuple[np.ndarray, ...]:
    """Reference: 0-8000 m at 0.1 m. Shifted: a survey at 0.1 m whose axis wanders against the
    reference's, ``shifted(x + warp(x)) = reference(x)``, as distance integrated from a speed
    with a scale error and a slow drift does."""
    rng = np.random.default_rng(seed + 1)
    fine_x, road = iso8608_road(seed, start_m=-100.0, end_m=8500.0)
    ref_x = np.linspace(0.0, 8000.0, 80001)
    ref_y = np.interp(ref_x, fine_x, road) + rng.normal(0.0, NOISE_M, ref_x.size)
    sft_x = np.arange(-50.0, 8200.0, 0.1)
    warp = warp or globals()["warp"]
    x_of_s = np.interp(sft_x, fine_x + warp(fine_x), fine_x)  # warp' << 1: monotone
    sft_y = np.interp(x_of_s, fine_x, road) + rng.normal(0.0, NOISE_M, sft_x.size)
    return ref_x, ref_y, sft_x, sft_y


def warp(x: np.ndarray) -> np.ndarray:
    """Offset in m at reference distance x: 20 m, a 1e-4 scale error and a 0.15 m wander."""
    return 20.0 + 1e-4 * x + 0.15 * np.sin(2.0 * np.pi * x / 12000.0)


def test_distance_map_follows_a_wandering_offset() -> None:
    ref_x, ref_y, sft_x, sft_y = wandering_views()
    found = estimate_distance_map(
        ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1, window_m=1000.0
    )
    assert found.used.size == 8 and found.used.all()
    assert np.all(found.window_correlation > 0.9)
    # each window's offset is the warp at its centre: the window mean of the linear part is
    # exact, the sine's curvature over 1 km contributes < 2 mm
    np.testing.assert_allclose(found.window_offset_m, warp(found.node_distance_m), atol=0.01)
    x = np.linspace(found.node_distance_m[0], found.node_distance_m[-1], 2000)
    # piecewise-linear between nodes 1 km apart: < 5 mm for this warp
    assert np.max(np.abs(found.offset_at(x) - warp(x))) < 0.01
    # one offset for the whole drive is decimetres wrong at its ends
    assert np.max(np.abs(found.global_offset.offset_m - warp(ref_x))) > 0.3
    assert np.all(np.diff(found.window_start_m) > 0)
    np.testing.assert_allclose(found.window_end_m[:-1], found.window_start_m[1:])


def test_distance_map_skips_a_window_without_a_match() -> None:
    ref_x, ref_y, sft_x, sft_y = wandering_views()
    noise = np.random.default_rng(3).normal(0.0, np.std(ref_y), ref_y.size)
    ref_y = np.where((ref_x >= 3000.0) & (ref_x < 4000.0), noise, ref_y)
    found = estimate_distance_map(
        ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1, window_m=1000.0
    )
    assert found.used.tolist() == [True, True, True, False, True, True, True, True]
    assert found.window_correlation[3] < 0.5
    # across the unmatched window the map interpolates between its neighbours 2 km apart: the
    # chord of the sine there departs from it by at most A (2 pi / P)^2 (L / 2)^2 / 2 = 21 mm
    x = np.linspace(3000.0, 4000.0, 101)
    assert np.max(np.abs(found.offset_at(x) - warp(x))) < 0.025


def test_distance_map_without_nodes_is_the_global_offset() -> None:
    ref_x, ref_y, sft_x, sft_y = views(37.35)
    found = estimate_distance_map(
        ref_x,
        ref_y,
        sft_x,
        sft_y,
        max_offset_m=60.0,
        resolution_m=0.1,
        window_m=1000.0,
        min_correlation=1.01,
    )
    assert found.used.size == 1 and not found.used.any()  # 2000 m: fewer than two windows
    np.testing.assert_array_equal(found.offset_at([0.0, 500.0]), found.global_offset.offset_m)
    halves = estimate_distance_map(
        ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1, window_m=900.0
    )
    assert halves.used.tolist() == [True, True]
    np.testing.assert_allclose(halves.window_offset_m, 37.35, atol=0.05)
    with pytest.raises(InputError, match="window_m"):
        estimate_distance_map(
            ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1, window_m=0.0
        )


def test_distance_map_tracks_an_offset_drifting_beyond_the_local_search() -> None:
    # a 0.1 % speed scale error: the offset drifts by 8 m over the drive, far beyond the
    # +-1 m local search around the global offset; each 250 m window moves it by 0.25 m
    def scale_error(x: np.ndarray) -> np.ndarray:
        return 5.0 + 1e-3 * x

    ref_x, ref_y, sft_x, sft_y = wandering_views(warp=scale_error)
    found = estimate_distance_map(ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1)
    assert found.used.size == 32 and found.used.all()
    # 250 m of road, the offset changing by 0.25 m inside each window: about 1 cm sd
    np.testing.assert_allclose(found.window_offset_m, scale_error(found.node_distance_m), atol=0.03)
    x = np.linspace(found.node_distance_m[0], found.node_distance_m[-1], 2000)
    assert np.max(np.abs(found.offset_at(x) - scale_error(x))) < 0.03
    # without tracking, the windows beyond +-1 m of the global offset hit the search limit
    assert abs(found.global_offset.offset_m - scale_error(ref_x)).max() > 3.0


@pytest.mark.parametrize("scale", [0.01, -0.02])
def test_distance_map_finds_a_speed_scale_error_the_correlation_cannot_see(scale: float):
    # a wheel speed 1 % (2 %) off: the offset drifts by 80 m (160 m) over 8 km, the global
    # correlation is smeared below 0.5 and a 250 m window drifts by 2.5 m (5 m) inside itself
    def scale_error(x: np.ndarray) -> np.ndarray:
        return 20.0 + scale * x

    ref_x, ref_y, sft_x, sft_y = wandering_views(warp=scale_error)
    unscaled = estimate_distance_map(
        ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1, max_scale_error=0.0
    )
    assert unscaled.global_offset.peak_correlation < 0.5 and unscaled.used.mean() < 0.1
    found = estimate_distance_map(
        ref_x, ref_y, sft_x, sft_y, max_offset_m=60.0, resolution_m=0.1, max_scale_error=0.03
    )
    # the probe's step is 0.25 m over 1000 m; the windows refine what is left
    assert found.scale == pytest.approx(scale, abs=2.5e-4)
    assert found.used.mean() > 0.9
    np.testing.assert_allclose(
        found.window_offset_m[found.used], scale_error(found.node_distance_m[found.used]), atol=0.03
    )
    x = np.linspace(found.node_distance_m[0], found.node_distance_m[-1], 2000)
    assert np.max(np.abs(found.offset_at(x) - scale_error(x))) < 0.03
    assert found.global_offset.offset_m == pytest.approx(scale_error(4000.0), abs=0.05)
    # beyond the end nodes (125 m from either end) the offset keeps the scale's slope
    ends = np.array([0.0, 8000.0])
    np.testing.assert_allclose(found.offset_at(ends), scale_error(ends), atol=0.05)
