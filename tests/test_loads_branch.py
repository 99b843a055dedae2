"""The hysteresis branch of drive data and the stops' warp, against references.

(a) analytic: a sinusoidal load through a relay-hysteresis gauge; the mean-branch inverse's
    fundamental carries ``(4/pi) (h/2) / f'`` in quadrature (closed form), the
    direction-aware one does not;
(b) an independent generator written here (not pipeline/synth): a play (backlash) operator
    with a finite transition between the branches, band-limited random loads, AR(1) noise;
(c) a gauge without hysteresis: the same bytes whichever branch setting;
(d) stops on warped ground with true per-gauge drifts: the loads closer to the truth with the
    warp separated than with the whole stop difference taken for drift.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import signal

from pipeline import schema
from pipeline.calibration.branch import branch_detectable, estimate_branch
from pipeline.calibration.drive_loads import calibrated_loads
from pipeline.calibration.fit import CalibrationFit
from pipeline.calibration.inverse import voltage_to_load
from pipeline.calibration.settings import LoadsSettings
from pipeline.calibration.wheel_loads import stop_warp, warp_pattern
from pipeline.errors import InputError


def _fit(coefficients, hysteresis_V=0.0, residual_sd_V=0.003, scale=8000.0) -> CalibrationFit:
    """A calibration with exactly these coefficients (V/N^k) and a negligible covariance."""
    n = len(coefficients) + (1 if hysteresis_V else 0)
    covariance = tuple(tuple(1e-14 if i == j else 0.0 for j in range(n)) for i in range(n))
    return CalibrationFit(
        gauge_id="G-test",
        session_date=None,
        model={2: "linear", 3: "quadratic", 4: "cubic"}[len(coefficients)],
        order=len(coefficients) - 1,
        hysteresis=bool(hysteresis_V),
        coefficients=tuple(float(c) for c in coefficients),
        hysteresis_V=float(hysteresis_V),
        parameter_names=(),
        covariance=covariance,
        residual_sd_V=residual_sd_V,
        df_resid=50,
        r_squared=1.0,
        linearity_pct_fs=0.0,
        hysteresis_pct_fs=None,
        repeatability_pct_fs=None,
        full_scale_N=scale,
        full_scale_output_V=abs(coefficients[1]) * scale,
        load_scale_N=scale,
        load_range_N=(0.0, scale),
        n_points=54,
        criterion="bic",
    )


def _fundamental(x: np.ndarray, frequency_hz: float, time_s: np.ndarray) -> tuple[float, float]:
    """In-phase (sin) and quadrature (cos) amplitude of ``x`` at one frequency."""
    x = x - x.mean()
    phase = 2 * np.pi * frequency_hz * time_s
    return 2 * np.mean(x * np.sin(phase)), 2 * np.mean(x * np.cos(phase))


@pytest.mark.parametrize("amplitude_N", [30.0, 300.0])
def test_relay_hysteresis_on_a_sine_mean_branch_error_is_the_closed_form_and_removed(
    amplitude_N,
):
    rate, frequency = 1000.0, 5.0  # 200 samples a period, 40 periods
    time = np.arange(0, 8.0, 1 / rate)
    load = 4000.0 + amplitude_N * np.sin(2 * np.pi * frequency * time)
    slope, gap = 8e-4, 0.06  # V/N, V: half gap 37.5 N
    fit = _fit((0.4, slope), hysteresis_V=gap, residual_sd_V=0.002)
    # relay: loading branch while the load rises, unloading while it falls
    direction = np.sign(np.cos(2 * np.pi * frequency * time))
    rng = np.random.default_rng(5)
    voltage = 0.4 + slope * load + gap / 2 * direction + rng.normal(0, 0.002, time.size)

    mean_load, _ = voltage_to_load(fit, voltage)
    in_phase, quadrature = _fundamental(mean_load, frequency, time)
    closed_form = 4 / np.pi * (gap / 2) / slope
    assert quadrature == pytest.approx(closed_form, rel=0.01)
    assert in_phase == pytest.approx(amplitude_N, rel=0.01)

    branch = estimate_branch(fit, voltage, 1 / rate, window_s=0.02, dead_band_sd=5.0)
    aware, sd = voltage_to_load(fit, voltage, branch.direction, branch.uncertain)
    in_phase, quadrature = _fundamental(aware, frequency, time)
    assert abs(quadrature) < 0.02 * closed_form
    assert in_phase == pytest.approx(amplitude_N, rel=0.005)
    # branch right on all but the samples next to a switch; those carry the half gap
    wrong = branch.direction != direction
    assert wrong.mean() < 0.01
    assert np.all(branch.uncertain[wrong])
    assert np.all(sd[branch.uncertain] > (gap / 2) / slope)
    assert np.median(sd) < 0.2 * (gap / 2) / slope


def _play(load: np.ndarray, half_width_N: float) -> np.ndarray:
    """Play (backlash) operator: output follows the load with a dead zone of +-half_width."""
    out = np.empty_like(load)
    y = load[0]
    for k, x in enumerate(load):
        y = min(max(y, x - half_width_N), x + half_width_N)
        out[k] = y
    return out


def _band_gain(truth: np.ndarray, estimate: np.ndarray, rate: float, band) -> float:
    """|H1| = |sum S_xy| / sum S_xx over a band, from Welch spectra."""
    f, sxy = signal.csd(truth, estimate, fs=rate, nperseg=2048)
    _, sxx = signal.welch(truth, fs=rate, nperseg=2048)
    inside = (f >= band[0]) & (f <= band[1])
    return float(np.abs(np.sum(sxy[inside])) / np.sum(sxx[inside]))


@pytest.mark.parametrize(
    ("seed", "play_N", "rate"),
    [(1, 2.0, 500.0), (2, 10.0, 500.0), (3, 40.0, 500.0), (4, 10.0, 250.0), (5, 0.5, 1000.0)],
)
def test_play_operator_gauge_band_limited_load_direction_aware_gain_never_worse(seed, play_N, rate):
    """A different hysteresis: the branch term moves linearly across a load change of
    2 x play_N (a finite transition; cycles smaller than that never reach the other branch),
    on a quadratic gauge, with band-limited random loads and AR(1) reading noise."""
    rng = np.random.default_rng(seed)
    n = int(120 * rate)
    sos = signal.butter(4, (1.0, 25.0), btype="band", fs=rate, output="sos")
    dynamic = signal.sosfiltfilt(sos, rng.standard_normal(n))
    load = 3500.0 + 350.0 * dynamic / dynamic.std()
    coefficients = (0.3, 8.5e-4, -1.2e-9)
    gap = 0.07
    term = (load - _play(load, play_N)) / play_N  # -1 .. +1
    noise = signal.lfilter([1.0], [1.0, -0.6], rng.normal(0, 0.0025, n))  # coloured
    voltage = np.polynomial.polynomial.polyval(load, coefficients) + gap / 2 * term + noise
    fit = _fit(coefficients, hysteresis_V=gap, residual_sd_V=0.0025 / np.sqrt(1 - 0.36))

    mean_load, _ = voltage_to_load(fit, voltage)
    branch = estimate_branch(fit, voltage, 1 / rate, window_s=0.02, dead_band_sd=5.0)
    aware, _ = voltage_to_load(fit, voltage, branch.direction, branch.uncertain)
    for band in ((1.0, 25.0), (8.0, 20.0)):
        error_mean = abs(_band_gain(load, mean_load, rate, band) - 1)
        error_aware = abs(_band_gain(load, aware, rate, band) - 1)
        # never worse than the mean branch by more than 0.3 % of gain
        assert error_aware <= error_mean + 0.003, (band, error_mean, error_aware)
        if play_N <= 10.0:  # near a relay: most of the error is removed
            assert error_aware < 0.35 * error_mean, (band, error_mean, error_aware)


def test_a_gauge_without_hysteresis_reads_the_same_bytes_whatever_the_branch_setting():
    rng = np.random.default_rng(9)
    time = np.arange(0, 60.0, 0.005)
    load = 4000.0 + 200.0 * np.sin(2 * np.pi * 3.0 * time) + rng.normal(0, 20, time.size)
    fit = _fit((0.4, 8e-4, 1e-9))
    tiny = _fit((0.4, 8e-4, 1e-9), hysteresis_V=0.001, residual_sd_V=0.0024)
    assert not branch_detectable(fit) and not branch_detectable(tiny)
    voltage = np.polynomial.polynomial.polyval(load, fit.coefficients) + rng.normal(
        0, 0.003, time.size
    )
    speed = np.where((time < 5) | (time > 55), 0.0, 15.0)
    signals = pd.DataFrame(
        {schema.TIME: time, schema.SPEED: speed, schema.DISTANCE: np.cumsum(speed) * 0.005}
        | {schema.volt(w): voltage for w in schema.WHEELS}
    )
    fits = {"FL": fit, "FR": tiny, "RL": fit, "RR": tiny}
    gauges = {w: f"G-{w}" for w in schema.WHEELS}
    common = dict(
        vehicle_weight_N=16000.0, payload_kg=0.0, strain_unit="V", standstill_speed_mps=0.3
    )
    tables = [
        calibrated_loads(
            signals,
            fits,
            gauges,
            **common,
            settings=LoadsSettings(branch=branch, remove_stop_warp=False),
        )[0]
        for branch in ("estimated", "mean")
    ]
    for column in tables[0].columns:
        assert tables[0][column].to_numpy().tobytes() == tables[1][column].to_numpy().tobytes()


def test_loads_settings_refuse_an_unknown_branch():
    with pytest.raises(InputError, match=r"loads\.branch"):
        LoadsSettings(branch="median")


# --- (d) stops on warped ground -------------------------------------------------------------


def _warped_drive(seed: int, warp_change_N: float, drift_sd_V: float):
    """Four linear gauges, stops at both ends on ground of different warp, true drifts.

    Written here: loads are a static share plus band-limited random motion, the warp at the
    stops follows the equilibrium pattern of the vehicle's half tracks, each gauge's zero
    drifts linearly by its own random amount plus a common one.
    """
    rng = np.random.default_rng(seed)
    rate = 100.0
    time = np.arange(0, 300.0, 1 / rate)
    moving = (time > 10) & (time < 290)
    speed = np.where(moving, 20.0, 0.0)
    pattern = warp_pattern(0.76, 0.75)
    static = np.array([4500.0, 4400.0, 3100.0, 3200.0])
    warp_first = rng.uniform(-60, 60)
    # the car settles on the new ground while it stops
    ramp = np.clip((time - 290.0) / 2.0, 0.0, 1.0)
    truth = static[None, :] + (warp_first + warp_change_N * ramp)[:, None] * pattern[None, :]
    sos = signal.butter(2, (0.5, 15.0), btype="band", fs=rate, output="sos")
    motion = signal.sosfiltfilt(sos, rng.standard_normal((time.size, 4)), axis=0)
    truth = truth + np.where(moving, 1.0, 0.0)[:, None] * 300.0 * motion / motion.std(axis=0)
    slopes = rng.uniform(7e-4, 9e-4, 4)
    drift_V = rng.normal(0, drift_sd_V, 4) + rng.normal(0, drift_sd_V)
    fits, columns = {}, {}
    for k, wheel in enumerate(schema.WHEELS):
        fits[wheel] = _fit((0.3, slopes[k]), residual_sd_V=0.002)
        columns[schema.volt(wheel)] = (
            0.3
            + slopes[k] * truth[:, k]
            + drift_V[k] * (time - time[0]) / (time[-1] - time[0])
            + rng.normal(0, 0.002, time.size)
        )
    signals = pd.DataFrame(
        {schema.TIME: time, schema.SPEED: speed, schema.DISTANCE: np.cumsum(speed) / rate} | columns
    )
    return signals, fits, truth, pattern, warp_change_N * pattern


@pytest.mark.parametrize(
    ("seed", "warp_change_N", "drift_sd_V"),
    [(11, 40.0, 0.008), (12, -110.0, 0.01), (13, 80.0, 0.004), (14, -25.0, 0.005)],
)
def test_stop_warp_separated_from_drift_brings_the_loads_closer_to_the_truth(
    seed, warp_change_N, drift_sd_V
):
    signals, fits, truth, pattern, true_warp = _warped_drive(seed, warp_change_N, drift_sd_V)
    gauges = {w: f"G-{w}" for w in schema.WHEELS}
    common = dict(
        vehicle_weight_N=15200.0, payload_kg=0.0, strain_unit="V", standstill_speed_mps=0.3
    )
    errors = {}
    for remove in (True, False):
        loads, rows = calibrated_loads(
            signals,
            fits,
            gauges,
            **common,
            settings=LoadsSettings(remove_stop_warp=remove),
            warp_pattern=pattern,
        )
        estimate = np.column_stack([loads[schema.load(w)] for w in schema.WHEELS])
        errors[remove] = float(np.sqrt(np.mean((estimate - truth) ** 2)))
        if remove:
            kept = {r.column: r.value for r in rows if r.check == "stop warp kept"}
            found = np.array([kept[schema.load(w)] for w in schema.WHEELS])
    assert errors[True] < errors[False]
    # the warp found is the truth's to within the part of the drifts that looks like warp
    assert np.max(np.abs(found - true_warp)) < 0.25 * abs(warp_change_N) + 12.0
    assert errors[True] < 0.5 * errors[False]


def test_stop_warp_takes_a_pure_common_drift_for_drift():
    pattern = warp_pattern(0.76, 0.75)
    slopes = np.array([8e-4, 7.5e-4, 8.5e-4, 9e-4])
    change = 0.01 / slopes  # 10 mV on every gauge, in N
    assert np.allclose(stop_warp(change, pattern, slopes), 0.0, atol=1e-9)
    assert np.allclose(stop_warp(change + 50 * pattern, pattern, slopes), 50 * pattern)


# --- the compiled branch loops against the array code they replaced (equal to the bit) ---


def _relay_reference(rate: np.ndarray, dead_band: float) -> np.ndarray:
    """The relay as array code (the implementation before the compiled loop)."""
    n = rate.size
    moving = np.abs(rate) > dead_band
    sign = np.sign(rate)
    index = np.arange(n)
    last = np.maximum.accumulate(np.where(moving, index, -1))
    before = np.where(last >= 0, sign[np.maximum(last, 0)], 0.0)
    following = np.minimum.accumulate(np.where(moving, index, n)[::-1])[::-1]
    after = np.where(following < n, sign[np.minimum(following, n - 1)], 0.0)
    turning = ~moving & (before != 0) & (after != 0) & (before != after) & (sign != 0)
    return np.where(turning, sign, before)


def _place_switches_reference(voltage, direction, gamma, reach, passes=30, ran=None):
    """The switch placement as array code, every pass run (the implementation before);
    ``ran`` (a list) gets the number of half passes."""
    second = np.array([1.0, -2.0, 1.0])
    direction = direction.copy()
    n = direction.size
    margin, switch = np.zeros(0), np.zeros(0, dtype=int)
    for iteration in range(2 * passes + 1):
        if ran is not None:
            ran.append(iteration)
        smooth = voltage - gamma * direction
        gradient = np.correlate(np.convolve(smooth, second, mode="full"), second, "valid")
        gradient_sum = np.concatenate([[0.0], np.cumsum(gradient)])
        switch = np.flatnonzero(np.diff(direction))
        previous = np.concatenate([[-1], switch[:-1]])
        following = np.concatenate([switch[1:], [n - 1]])
        before, after = direction[switch], direction[switch + 1]
        movable = (before != 0) & (after != 0)
        best = np.zeros(switch.size)
        best_offset = np.zeros(switch.size, dtype=int)
        near = np.full(switch.size, np.inf)
        for offset in [o for o in range(-reach, reach + 1) if o != 0]:
            if offset > 0:
                first, last = switch + 1, switch + offset
                allowed = last <= following
                step = -gamma * (before - after)
            else:
                first, last = switch + offset + 1, switch
                allowed = first > previous
                step = -gamma * (after - before)
            first = np.clip(first, 0, gradient_sum.size - 2)
            last = np.clip(last, 0, gradient_sum.size - 2)
            block = gradient_sum[last + 1] - gradient_sum[first]
            size = 6.0 if abs(offset) == 1 else 4.0
            cost = 2.0 * step * block + size * step**2
            if abs(offset) == 1:
                near = np.minimum(near, np.where(allowed, cost, np.inf))
            better = allowed & movable & (cost < best)
            best = np.where(better, cost, best)
            best_offset = np.where(better, offset, best_offset)
        margin = np.where(movable, near, np.inf)
        if iteration == 2 * passes:
            break
        parity = np.arange(switch.size) % 2 == iteration % 2
        chosen = np.flatnonzero(parity & (best < 0))
        if chosen.size == 0 and not np.any(best < 0):
            break
        offset = best_offset[chosen]
        start = np.where(offset > 0, switch[chosen] + 1, switch[chosen] + offset + 1)
        length = np.abs(offset)
        value = np.where(offset > 0, before[chosen], after[chosen])
        within = np.arange(int(length.sum())) - np.repeat(np.cumsum(length) - length, length)
        direction[np.repeat(start, length) + within] = np.repeat(value, length)
    return direction, np.stack([margin, switch.astype(float)]) if switch.size else np.zeros((2, 0))


def _square_branch_readings(seed: int, n: int, gamma: float, noise_V: float):
    """Readings of a smooth random load with a branch that flips at random (not pipeline/synth):
    a random walk through a moving average, the branch a random telegraph with a dead start
    (0), uniform (not Gaussian) noise."""
    rng = np.random.default_rng(seed)
    smooth = np.convolve(np.cumsum(rng.standard_normal(n + 40)), np.ones(41) / 41, "valid")
    flips = rng.random(n) < 0.08
    direction = np.where(np.cumsum(flips) % 2 == 0, 1.0, -1.0)
    direction[: rng.integers(0, 30)] = 0.0
    voltage = 0.5 + 0.01 * smooth + gamma * direction + rng.uniform(-1, 1, n) * noise_V
    # the relay's guess: the truth with some switches moved by a few samples
    guess = direction.copy()
    for at in np.flatnonzero(np.diff(direction))[::3]:
        shift = int(rng.integers(-3, 4))
        lo, hi = sorted((at + 1, at + 1 + shift))
        guess[max(lo, 0) : max(hi, 0)] = direction[at] if shift > 0 else direction[at + 1]
    return voltage, guess


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_compiled_relay_equals_the_array_relay_to_the_bit(seed):
    from pipeline.calibration.branch import relay

    rng = np.random.default_rng(seed)
    rate = np.convolve(rng.standard_normal(20000), np.ones(15), "same") * 50.0
    rate[rng.integers(0, rate.size, 50)] = 0.0
    for dead_band in (0.0, 30.0, 120.0, 1e9):
        expected = _relay_reference(rate, dead_band)
        got = relay(rate, dead_band)
        assert got.dtype == expected.dtype
        assert np.array_equal(got, expected), dead_band


@pytest.mark.parametrize(("seed", "reach"), [(0, 1), (1, 3), (2, 5), (3, 9), (4, 2)])
def test_compiled_switch_placement_equals_the_array_code_to_the_bit(seed, reach):
    from pipeline.calibration import branch

    voltage, guess = _square_branch_readings(seed, 6000, 0.004, 0.003 * (1 + seed % 3))
    expected_direction, expected_margin = _place_switches_reference(voltage, guess, 0.004, reach)
    direction, margin = branch.place_switches(voltage, guess, 0.004, reach)
    assert np.array_equal(direction, expected_direction)
    assert np.array_equal(margin, expected_margin)
    # the placement moved something: the test compares more than the relay's guess
    assert not np.array_equal(direction, guess)


def test_switch_placement_cut_short_at_a_cycle_equals_every_pass_run(monkeypatch):
    """A switch that moves to and fro for ever (on the one-hour drive: costs that round to
    below zero both ways) is forced here on one switch; the run cut short at the cycle gives
    the same bits as the run through every pass (periods cleared), in fewer passes."""
    from pipeline.calibration import branch, branch_kernel

    real = branch_kernel.best_moves
    calls = []

    def to_and_fro(gradient_sum, switch, direction, gamma, reach):
        best, best_offset, margin = real(gradient_sum, switch, direction, gamma, reach)
        calls.append(1)
        free = np.flatnonzero(np.diff(switch) > 4)
        pick = free[(free % 2 == 0) & (free > 0) & (np.isin(free - 1, free))][0]
        best[pick] = -1.0
        best_offset[pick] = 1 if switch[pick] % 2 == 0 else -1
        return best, best_offset, margin

    monkeypatch.setattr(branch_kernel, "best_moves", to_and_fro)
    for seed, (gamma, reach) in enumerate([(0.004, 3), (0.002, 1), (0.006, 5)]):
        voltage, guess = _square_branch_readings(seed, 4000, gamma, 0.002)
        calls.clear()
        got = branch.place_switches(voltage, guess, gamma, reach)
        short = len(calls)
        with monkeypatch.context() as patched:
            patched.setattr(branch, "_CYCLES", ())
            calls.clear()
            full = branch.place_switches(voltage, guess, gamma, reach)
        assert len(calls) == 2 * branch.REFINE_PASSES + 1 > short
        assert np.array_equal(got[0], full[0]) and np.array_equal(got[1], full[1]), seed


def test_inversion_in_parts_and_load_only_give_the_same_bits(monkeypatch):
    """Parts that converge in different numbers of Newton steps carry on to the common count:
    the same bits as one part; the load without its uncertainty is the same load."""
    from pipeline.calibration import inverse

    rng = np.random.default_rng(3)
    fit = _fit((0.3, 8.5e-4, -1.2e-9, 3e-14), hysteresis_V=0.02)
    load = np.concatenate([np.full(500, 4000.0), rng.uniform(-500, 14000, 3000)])
    voltage = np.polynomial.polynomial.polyval(load, fit.coefficients)
    voltage[rng.integers(0, voltage.size, 20)] = np.nan
    voltage[rng.integers(0, voltage.size, 20)] = 50.0  # beyond the curve's reach
    direction = np.sign(rng.standard_normal(voltage.size))
    whole, whole_sd = inverse.voltage_to_load(fit, voltage, direction)
    monkeypatch.setattr(inverse, "_CHUNK", 256)
    parted, parted_sd = inverse.voltage_to_load(fit, voltage, direction)
    assert np.array_equal(parted, whole, equal_nan=True)
    assert np.array_equal(parted_sd, whole_sd, equal_nan=True)
    assert np.array_equal(inverse.load_only(fit, voltage, direction), whole, equal_nan=True)
    assert np.isnan(whole).any() and np.isfinite(whole).sum() > 3400
