"""Channel policy pieces: the noise estimates, the never-worse check, pass-through, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from pipeline.errors import InputError
from pipeline.smoothing import channel as channel_module
from pipeline.smoothing.channel import ChannelSettings, expected_error_ratio, smooth_channel
from pipeline.smoothing.estimate import measurement_noise
from pipeline.smoothing.general import kalman_general
from pipeline.smoothing.noise import estimate_noise, moving_noise_sd, standstill_noise_sd
from pipeline.smoothing.resonant import (
    ResonantParameters,
    random_walk_model,
    resonant_model,
    stationary_prior,
)

DT_S = 0.005


def _stop_with_settling(noise_sd: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """10 s standstill: a 1.5 Hz rocking of 300 N decaying over ~1 s, drift, white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 10.0, DT_S)
    rocking = 300.0 * np.exp(-t / 0.4) * np.sin(2 * np.pi * 1.5 * t)
    load = 3900.0 + rocking + 2.0 * t + rng.normal(0.0, noise_sd, t.size)
    load[500] += 800.0  # a spike at rest
    return load, np.ones(t.size, dtype=bool)


def test_standstill_noise_leaves_the_settling_out():
    load, standstill = _stop_with_settling(3.0)
    sd, n = standstill_noise_sd(load, standstill, DT_S, settle_s=2.0)
    assert sd == pytest.approx(3.0, rel=0.08) and n > 1000
    # differences and the median are robust on their own: even with the settling kept in
    biased, _ = standstill_noise_sd(load, standstill, DT_S, settle_s=0.0, leave_s=0.0)
    assert biased == pytest.approx(3.0, rel=0.15)
    # the scatter about the stop's mean (the former estimate) takes the rocking for noise
    # (the 42 N against a true 2.8 N)
    former = measurement_noise(load, calibration_sd_N=0.0, standstill_mask=standstill)
    assert np.sqrt(former.standstill_variance_N2) > 5 * 3.0


def test_moving_noise_is_the_psd_floor_above_the_load_band():
    rng = np.random.default_rng(4)
    n = 40_000
    sos = signal.butter(6, 25.0, fs=1 / DT_S, output="sos")
    load = 4000.0 + signal.sosfilt(sos, rng.normal(0.0, 300.0, n)) + rng.normal(0.0, 2.5, n)
    sd, count = moving_noise_sd(load, np.ones(n, dtype=bool), DT_S)
    assert sd == pytest.approx(2.5, rel=0.05) and count == n
    both = estimate_noise(load, np.zeros(n, dtype=bool), DT_S)
    assert both.source == "moving" and np.isnan(both.standstill_sd_N)


def _drive_with_stop(noise_sd: float, content_sd: float, seed: int = 6):
    """60 s moving (loads below 25 Hz, plus white content of ``content_sd`` while moving, e.g.
    road texture or aliasing) then a 20 s stop, white noise ``noise_sd`` throughout."""
    rng = np.random.default_rng(seed)
    n_move, n_stop = 12_000, 4_000
    sos = signal.butter(6, 25.0, fs=1 / DT_S, output="sos")
    moving = 4000.0 + signal.sosfilt(sos, rng.normal(0.0, 300.0, n_move))
    moving += rng.normal(0.0, content_sd, n_move)
    load = np.concatenate([moving, np.full(n_stop, 3950.0)]) + rng.normal(0.0, noise_sd, 16_000)
    standstill = np.arange(16_000) >= n_move
    return load, standstill


@pytest.mark.parametrize("content_sd", [0.0, 6.0])
def test_noise_estimates_with_known_noise_and_the_disagreement_warning(content_sd):
    from pipeline.smoothing.drive import noise_warning

    load, standstill = _drive_with_stop(2.5, content_sd)
    noise = estimate_noise(load, standstill, DT_S)
    # the standstill estimate is the noise whatever the moving signal carries
    assert noise.standstill_sd_N == pytest.approx(2.5, rel=0.05)
    assert noise.used_sd_N == noise.standstill_sd_N
    # the moving floor is noise plus whatever content reaches the band near Nyquist
    expected_moving = np.hypot(2.5, content_sd)
    assert noise.moving_sd_N == pytest.approx(expected_moving, rel=0.08)
    warning = noise_warning(noise, "FL_load_N", load.size)
    if content_sd == 0.0:
        assert warning is None
    else:
        assert noise.ratio > 2.0 and warning is not None
        assert warning.value == pytest.approx(noise.ratio)
        assert "content up to Nyquist" in warning.detail and "standstill estimate" in warning.detail


def _resonant_signal(n: int, seed: int):
    model = resonant_model(ResonantParameters(2e3, 1.3, 0.3, 100.0, 12.0, 0.3, 150.0), DT_S)
    rng = np.random.default_rng(seed)
    chol = np.linalg.cholesky(model.process_covariance + 1e-9 * np.eye(5))
    x = np.array([4000.0, 0, 0, 0, 0])
    truth = np.empty(n)
    for k in range(n):
        truth[k] = model.observation @ x
        x = model.transition @ x + chol @ rng.normal(size=5)
    return model, truth, truth + rng.normal(0.0, 5.0, n)


def test_never_worse_check_predicts_whether_smoothing_helps():
    model, truth, z = _resonant_signal(6000, seed=2)
    r = 25.0
    use = np.ones(z.size, dtype=bool)
    x0, p0 = stationary_prior(model, float(z[0]), 100.0)
    good = kalman_general(z, model, r, x0, p0)
    actual_good = np.mean((good.smoothed_load_N - truth) ** 2) / r
    ratio_good = expected_error_ratio(good, z, use)
    assert ratio_good < 1.0 and actual_good < 1.0
    assert ratio_good == pytest.approx(actual_good, rel=0.25)
    # a local level far too stiff for a vibrating wheel smooths the vibration away
    stiff = random_walk_model("local_level", DT_S, 10.0)
    x0, p0 = stationary_prior(stiff, float(z[0]), 100.0)
    bad = kalman_general(z, stiff, r, x0, p0)
    actual_bad = np.mean((bad.smoothed_load_N - truth) ** 2) / r
    ratio_bad = expected_error_ratio(bad, z, use)
    assert ratio_bad > 1.0 and actual_bad > 1.0


def test_channel_passes_through_when_the_check_says_worse(monkeypatch):
    _, _, z = _resonant_signal(4000, seed=3)
    z[1000:1010] = np.nan
    standstill = np.zeros(z.size, dtype=bool)
    settings = ChannelSettings(model="local_level")
    monkeypatch.setattr(channel_module, "expected_error_ratio", lambda *args: 1.3)
    result = smooth_channel(z, DT_S, standstill, ~np.isfinite(z), settings)
    assert result.passed_through and result.error_ratio == 1.3
    observed = np.isfinite(z)
    np.testing.assert_array_equal(result.smoothed_N[observed], z[observed])
    assert np.all(np.isfinite(result.smoothed_N))  # the gap is still bridged


@pytest.mark.parametrize(("field", "value"), [("model", "spline"), ("criterion", "hqic")])
def test_unknown_model_or_criterion_is_a_user_error(field, value):
    z = np.random.default_rng(0).normal(4000.0, 5.0, 1000)
    settings = ChannelSettings(**{field: value})
    with pytest.raises(InputError):
        smooth_channel(
            z, DT_S, np.zeros(z.size, dtype=bool), np.zeros(z.size, dtype=bool), settings
        )


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 400),
    window=st.integers(2, 60),
    nan_share=st.sampled_from([0.0, 0.1, 0.6, 1.0]),
    seed=st.integers(0, 2**16),
)
def test_local_scale_at_samples_is_bit_identical_to_the_rolling_median(n, window, nan_share, seed):
    # the spike search takes the scale only where the unscaled residual is beyond the
    # threshold; those values must be exactly pandas' centred rolling median's
    rng = np.random.default_rng(seed)
    values = rng.standard_normal(n) * rng.uniform(0.1, 10.0)
    if seed % 2:  # many equal values: ties in the medians
        values = np.round(values)
    values[rng.random(n) < nan_share] = np.nan
    full = channel_module.local_scale(values, window)
    at = np.sort(rng.choice(n, size=min(n, 37), replace=False))
    np.testing.assert_array_equal(channel_module.local_scale(values, window, at), full[at])


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(60, 600),
    window=st.sampled_from([5, 11, 51]),
    share=st.floats(0.0, 0.3),
    seed=st.integers(0, 2**16),
)
def test_spike_clusters_are_the_runs_of_the_convolved_candidates(n, window, share, seed):
    rng = np.random.default_rng(seed)
    candidate = rng.random(n) < share
    near = np.convolve(candidate, np.ones(window), mode="same") > 0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(np.int8), [0]])))
    expected = [
        np.flatnonzero(candidate[a:b]) + a for a, b in zip(edges[::2], edges[1::2], strict=True)
    ]
    index = np.flatnonzero(candidate)
    got = [index[m] for m in channel_module.spike_clusters(index, window)]
    assert len(got) == len(expected)
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_array_equal(a, b)
