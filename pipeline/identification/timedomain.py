r"""Time-domain output-error fit: the exact discrete stepping of the car over the road input.

The second estimator, to compare with :mod:`pipeline.identification.frequency`. Each training
section is simulated by :func:`pipeline.vehicle.integrate.simulate_inputs` (the same exact
first-order-hold stepping as the simulate stage, all wheels in contact) from the static
equilibrium ``burn_in_s`` before the section, with the road rate from finite differences;
measured and simulated dynamic loads pass the same zero-phase band-pass (``band_hz``) and the
sum of squared differences is minimised by :func:`scipy.optimize.least_squares`.

The residuals are strongly autocorrelated (a band-limited record), so ``s^2 (J^T J)^-1`` would
be far too small. The covariance is the sandwich ``B^-1 Omega B^-1`` with ``B = J^T J`` and
``Omega`` the Newey-West (Bartlett) long-run covariance of the per-sample scores
``J_t^T r_t`` with ``lags`` lags.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal

from pipeline.identification.frequency import THETA_BOUND
from pipeline.identification.model import ParameterSpace
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.integrate import simulate_inputs


@dataclass(frozen=True)
class SectionRecord:
    """One training section on the time grid (with ``burn_in`` samples before it).

    Attributes
    ----------
    load_N : ndarray, shape (n, 4)
        Measured dynamic loads (static removed), band-passed, N; the first ``burn_in`` rows
        are not fitted.
    road_m : ndarray, shape (n, 4)
        Effective road heights, m.
    sample_interval_s : float
    burn_in : int
    """

    load_N: np.ndarray
    road_m: np.ndarray
    sample_interval_s: float
    burn_in: int


def band_pass(signal: np.ndarray, sample_interval_s: float, band_hz) -> np.ndarray:
    """Zero-phase 4th-order Butterworth band-pass along axis 0."""
    sos = scipy.signal.butter(
        4, list(band_hz), btype="bandpass", fs=1.0 / sample_interval_s, output="sos"
    )
    return scipy.signal.sosfiltfilt(sos, signal, axis=0)


def simulated_dynamic_load(space: ParameterSpace, theta: np.ndarray, record: SectionRecord):
    """Dynamic wheel loads of the car at ``theta`` over ``record``'s road, N, shape (n, 4)."""
    model = full_car_model(space.vehicle(theta))
    response = simulate_inputs(
        model,
        record.sample_interval_s,
        record.road_m,
        lift_off=False,
        accelerations=False,
    )
    return response.contact_force_N - model.static_load_N


@dataclass(frozen=True)
class TimeFit:
    """Result of :func:`fit_time`: ``theta``, its sandwich ``covariance`` (log ratios) and the
    residual sum of squares (N^2)."""

    theta: np.ndarray
    covariance: np.ndarray
    rss_N2: float
    n_evaluations: int
    success: bool


def fit_time(
    space: ParameterSpace,
    records: list[SectionRecord],
    band_hz,
    theta0: np.ndarray | None = None,
    lags: int | None = None,
) -> TimeFit:
    """Output-error least squares over ``space.free`` (see the module docstring).

    ``lags`` defaults to two periods of the band's low edge.
    """
    p = len(space.free)
    theta = np.zeros(p) if theta0 is None else np.asarray(theta0, dtype=float).copy()

    def residuals(t: np.ndarray) -> list[np.ndarray]:
        out = []
        for r in records:
            sim = band_pass(simulated_dynamic_load(space, t, r), r.sample_interval_s, band_hz)
            out.append((r.load_N - sim)[r.burn_in :])
        return out

    def fun(t: np.ndarray) -> np.ndarray:
        return np.concatenate([e.ravel() for e in residuals(t)])

    result = scipy.optimize.least_squares(
        fun,
        theta,
        bounds=(-THETA_BOUND, THETA_BOUND),
        diff_step=1e-5,
        xtol=1e-10,
        ftol=1e-10,
        max_nfev=100,
    )
    theta = result.x
    jac = result.jac
    errors = residuals(theta)
    dt = records[0].sample_interval_s
    if lags is None:
        lags = round(2.0 / band_hz[0] / dt)
    bread = jac.T @ jac
    omega = np.zeros((p, p))
    row = 0
    for e in errors:
        n = e.size
        block = jac[row : row + n].reshape(e.shape[0], e.shape[1], p)
        scores = np.einsum("twp,tw->tp", block, e)
        omega += newey_west(scores, lags)
        row += n
    inverse = np.linalg.pinv(bread)
    return TimeFit(
        theta=theta,
        covariance=inverse @ omega @ inverse,
        rss_N2=float(sum(float(np.sum(e**2)) for e in errors)),
        n_evaluations=int(result.nfev),
        success=bool(result.success),
    )


def newey_west(scores: np.ndarray, lags: int) -> np.ndarray:
    """Bartlett-weighted long-run covariance ``sum_l w_l Gamma_l`` of ``scores`` (n, p).

    ``Gamma_l = sum_t s_t s_{t-l}^T``, ``w_l = 1 - |l| / (lags + 1)``; the autocovariances by
    FFT (``O(n log n)`` for all lags).
    """
    n = scores.shape[0]
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spectrum = np.fft.rfft(scores, n=size, axis=0)
    cross = np.fft.irfft(spectrum[:, :, None].conj() * spectrum[:, None, :], n=size, axis=0)
    # cross[l, i, j] = sum_t s_i(t) s_j(t + l); negative lags at the end
    out = cross[0].copy()
    for lag in range(1, min(lags, n - 1) + 1):
        weight = 1.0 - lag / (lags + 1.0)
        gamma = cross[lag]
        out += weight * (gamma + gamma.T)
    return out
