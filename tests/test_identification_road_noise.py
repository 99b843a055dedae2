"""Noise in the measured road heights (errors in variables), against a generator written here.

The road is a random-phase sum of waves with a 1/n^2 spectrum (not pipeline.synth), the car's
loads come from test_identification's own 7-DOF matrices and scipy.signal.lsim, and the
identification sees the profile sampled at 0.1 m with white noise added.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import scipy.signal
from test_identification import NOMINAL, lsim_loads, truth_car

from pipeline.identification.core import DriveData, identify
from pipeline.identification.model import get_value
from pipeline.identification.road_noise import wiener_profile
from pipeline.identification.settings import IdentificationSettings

TYRES = ("axles.front.tyre_stiffness_N_per_m", "axles.rear.tyre_stiffness_N_per_m")


def random_profile(rng, length_m: float, spacing_m: float, n_max: float = 4.0):
    """(x, left, right): two tracks, waves of 0.02-``n_max`` cycles/m with a one-sided PSD of
    ``64e-6 (n / 0.1)^-2`` m^3 (about ISO 8608 class B), random phases per track (an inverse
    FFT of the amplitudes: cosines of amplitude ``sqrt(2 S dn)``)."""
    size = round(length_m / spacing_m)
    x = np.arange(size) * spacing_m
    n = np.fft.rfftfreq(size, spacing_m)
    dn = 1.0 / (size * spacing_m)
    inside = (n >= 0.02) & (n <= n_max)
    amplitude = np.zeros(n.size)
    amplitude[inside] = np.sqrt(2.0 * 64e-6 * (n[inside] / 0.1) ** -2 * dn)
    tracks = []
    for _ in range(2):
        phase = np.exp(1j * rng.uniform(0, 2 * np.pi, n.size))
        tracks.append(np.fft.irfft(amplitude * phase * size / 2.0, n=size))
    return x, tracks[0], tracks[1]


def test_the_wiener_profile_is_an_unattenuated_regressor():
    """Regression calibration: the true profile regressed on the Wiener estimate has slope 1
    in the wheel-hop band (on the measured profile: S_h / (S_h + N) < 1)."""
    rng = np.random.default_rng(7)
    _, h, _ = random_profile(rng, 3000.0, 0.1, n_max=4.9)
    sd = 0.6e-3
    m = h + sd * rng.standard_normal(h.size)
    estimate = wiener_profile(0.1, m, 2 * sd**2 * 0.1)
    f, s_hm = scipy.signal.csd(h, m, fs=10.0, nperseg=1024)
    _, s_mm = scipy.signal.welch(m, fs=10.0, nperseg=1024)
    _, s_he = scipy.signal.csd(h, estimate, fs=10.0, nperseg=1024)
    _, s_ee = scipy.signal.welch(estimate, fs=10.0, nperseg=1024)
    band = (f >= 1.0) & (f <= 3.0)  # cycles/m: the wheel hop at 40-80 km/h and above
    attenuated = np.mean(s_hm.real[band] / s_mm[band])
    calibrated = np.mean(s_he.real[band] / s_ee[band])
    assert attenuated < 0.9
    assert calibrated == pytest.approx(1.0, abs=0.03)
    # and it is nearer the truth than the measurement
    assert np.mean((estimate - h) ** 2) < 0.8 * np.mean((m - h) ** 2)
    # no noise: unchanged
    np.testing.assert_array_equal(wiener_profile(0.1, m, 0.0), m)


def noisy_road_drive(seed: int, noise_sd_m: float):
    """A drive at 40 then 80 km/h (60 s each, standstills at both ends) of an independent car
    over :func:`random_profile`, its loads by lsim at 1 kHz (every fifth kept); the profile
    the identification sees: every 5th point (0.1 m) plus white noise of ``noise_sd_m``."""
    rng = np.random.default_rng(seed)
    truth = truth_car(rng)
    fine = 0.02
    x, left, right = random_profile(rng, 2400.0, fine)
    dt = 1e-3
    speed = np.concatenate(
        [np.zeros(3000), np.full(60000, 40 / 3.6), np.full(60000, 80 / 3.6), np.zeros(3000)]
    )
    t = np.arange(speed.size) * dt
    distance = 40.0 + np.concatenate([[0.0], np.cumsum(speed[:-1]) * dt])
    wb = truth.wheelbase_m
    w = np.column_stack(
        [
            np.interp(distance, x, left),
            np.interp(distance, x, right),
            np.interp(distance - wb, x, left),
            np.interp(distance - wb, x, right),
        ]
    )
    y = lsim_loads(truth, t, w, np.gradient(w, dt, axis=0))
    keep = slice(None, None, 5)
    load = truth.static_wheel_load_N + y[keep] + rng.normal(0.0, 15.0, y[keep].shape)
    step = round(0.1 / fine)
    noise = noise_sd_m * rng.standard_normal((2, x[::step].size))
    sections = pd.DataFrame(
        {
            "section_id": [0, 1],
            "start_index": [600, 12600],
            "end_index": [12600, 24600],
            "nominal_speed_kmh": [40.0, 80.0],
        }
    )
    data = DriveData(
        time_s=t[keep],
        speed_mps=speed[keep],
        road_distance_m=distance[keep],
        load_N=load,
        load_sd_N=None,
        profile_distance_m=x[::step],
        left_height_m=left[::step] + noise[0],
        right_height_m=right[::step] + noise[1],
        sections=sections,
    )
    return truth, data


@pytest.mark.slow
def test_the_road_noise_is_found_and_the_tyre_stiffness_is_not_attenuated():
    truth, data = noisy_road_drive(31, noise_sd_m=0.6e-3)
    settings = IdentificationSettings(tyre_models=("point",), jackknife_blocks=0)
    exact = identify(data, NOMINAL, replace(settings, road_noise=False))  # heights taken as exact
    calibrated = identify(data, NOMINAL, replace(settings, road_noise=True))
    for name in TYRES:
        true = get_value(truth, name)
        biased = exact.estimates[name].value / true - 1
        fixed = calibrated.estimates[name]
        assert biased < -0.04, (name, biased)  # the noisy input attenuates the wheel hop
        assert abs(fixed.value / true - 1) < 0.01, (name, fixed.value / true - 1)
        assert fixed.interval_95[0] <= true <= fixed.interval_95[1]
    note = next(n for n in calibrated.notes if n.startswith("road heights' noise"))
    level = float(note.split("PSD ")[1].split(" ")[0])
    assert level == pytest.approx(2 * (0.6e-3) ** 2 * 0.1, rel=0.25), note
