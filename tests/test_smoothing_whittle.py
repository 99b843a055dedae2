"""The Whittle objective of the resonant fit against independent references.

References: the discretised oscillator's autocovariance ``h F^k P h'`` (discrete Lyapunov,
scipy) against the inverse DFT of the closed-form spectrum; the spectrum against the complex
matrix inverse; the fit against the parameters that simulated the data and against the exact
likelihood.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy import signal

from pipeline.smoothing.channel import fit_resonant
from pipeline.smoothing.general import steady_log_likelihood_pieces
from pipeline.smoothing.resonant import ResonantParameters, oscillator, resonant_model
from pipeline.smoothing.whittle import (
    difference_spectrum,
    oscillator_spectrum,
    periodograms,
)

DT_S = 0.005
TRUE = ResonantParameters(2e3, 1.3, 0.3, 100.0, 12.0, 0.25, 200.0)
R_N2 = 25.0


@pytest.mark.parametrize("f_hz,zeta", [(1.3, 0.3), (12.0, 0.05), (3.0, 1.4)])
def test_oscillator_spectrum_is_the_fourier_transform_of_its_autocovariance(f_hz, zeta):
    f, q = oscillator(f_hz, zeta, 150.0, DT_S)
    p = scipy.linalg.solve_discrete_lyapunov(f, q)
    m = 1 << 16
    omega = 2.0 * np.pi * np.arange(m) / m
    autocovariance = np.fft.ifft(oscillator_spectrum(f, q, omega)).real
    lags = np.arange(50)
    expected = [(np.linalg.matrix_power(f, k) @ p)[0, 0] for k in lags]
    np.testing.assert_allclose(autocovariance[lags], expected, rtol=1e-8, atol=1e-8 * p[0, 0])
    assert p[0, 0] == pytest.approx(150.0**2, rel=1e-9)
    # and the closed form equals the complex matrix inverse
    z = np.exp(-1j * omega[::4096])
    direct = [
        (np.linalg.inv(np.eye(2) - f * zz) @ q @ np.linalg.inv(np.eye(2) - f * zz).conj().T)[0, 0]
        for zz in z
    ]
    np.testing.assert_allclose(
        oscillator_spectrum(f, q, omega[::4096]), np.real(direct), rtol=1e-10
    )


def _simulate(parameters: ResonantParameters, n: int, seed: int) -> np.ndarray:
    model = resonant_model(parameters, DT_S)
    rng = np.random.default_rng(seed)
    chol = np.linalg.cholesky(model.process_covariance + 1e-12 * np.eye(5))
    system = (model.transition, chol, model.observation[None, :], np.zeros((1, 5)), DT_S)
    x0 = np.array([4000.0, 0.0, 0.0, 0.0, 0.0])
    _, y, _ = signal.dlsim(system, rng.normal(size=(n, 5)), x0=x0)
    return y[:, 0] + rng.normal(0.0, np.sqrt(R_N2), n)


def test_difference_spectrum_matches_the_periodogram_of_simulated_data():
    z = _simulate(TRUE, 40_000, seed=1)
    data = periodograms([z[i : i + 4000] for i in range(0, 40_000, 4000)])
    model = difference_spectrum(TRUE, DT_S, R_N2, data.omega)
    # I / S is exponential(1) at each frequency under the model: its mean is 1
    ratio = data.value / model
    assert ratio.mean() == pytest.approx(1.0, abs=0.03)
    # rad/sample: level and body (below 0.6 Hz, then to 3 Hz), wheel hop, the noise floor
    for band in ((0.0, 0.02), (0.02, 0.1), (0.1, 0.5), (0.5, np.pi)):
        inside = (data.omega > band[0]) & (data.omega <= band[1])
        assert ratio[inside].mean() == pytest.approx(1.0, abs=0.15), band
    # untapered, the wheel-hop peak leaks into the lowest frequencies (why the taper)
    raw = []
    for i in range(0, 40_000, 4000):
        y = np.diff(z[i : i + 4000])
        raw.append(np.abs(np.fft.rfft(y)[1 : (y.size - 1) // 2 + 1]) ** 2 / y.size)
    lowest = data.omega <= 0.02
    assert np.mean(np.concatenate(raw)[lowest] / model[lowest]) > 1.5


def test_whittle_fit_recovers_the_simulating_parameters_and_the_exact_likelihood():
    z = _simulate(TRUE, 8 * 3000, seed=2)
    pieces = [z[i : i + 3000] for i in range(0, z.size, 3000)]
    fitted, loglik = fit_resonant(pieces, DT_S, R_N2)
    assert fitted.hop_frequency_Hz == pytest.approx(12.0, rel=0.05)
    assert fitted.hop_damping_ratio == pytest.approx(0.25, rel=0.3)
    assert fitted.hop_sd_N == pytest.approx(200.0, rel=0.15)
    assert fitted.body_frequency_Hz == pytest.approx(1.3, rel=0.3)
    # the value returned is the exact likelihood, and the fit is at least as likely as the
    # truth give or take the Whittle approximation (ML would gain ~k/2 = 3.5 over the truth)
    exact = steady_log_likelihood_pieces(pieces, resonant_model(fitted, DT_S), R_N2, skip=5)
    assert loglik == pytest.approx(exact, rel=1e-12)
    at_truth = steady_log_likelihood_pieces(pieces, resonant_model(TRUE, DT_S), R_N2, skip=5)
    assert loglik > at_truth - 5.0
