r"""Augmented-state model of the 7-DOF car with the road under each wheel as states.

Vehicle: the 7-DOF full car of :mod:`pipeline.vehicle.full_car` (all wheels in contact),
``x' = A x + B_w w + B_d w'`` with ``w`` the road height under each wheel (FL FR RL RR), and the
dynamic tyre force (the measured wheel load minus its mean) ``f = C_f x + D_w w + D_d w'``.

Road under each wheel, in the time domain at speed ``v``: white noise through two first-order
lags,

    s' = -beta s + xi,     w' = s - alpha w,     E[xi(t) xi(t')] = q delta(t - t'),

    alpha = 2 pi v / lambda_long,   beta = 2 pi v / lambda_short,
    q = 2 pi^2 beta^2 n0^2 v Gd(n0),

whose one-sided spectrum in spatial frequency n = f / v is ``Gd(n0) (n0 / n)^2`` (ISO 8608,
waviness 2) between ``1 / lambda_long`` and ``1 / lambda_short`` and flattens (long waves) or
falls as ``n^-4`` (short waves) outside: the prior keeps the states stationary, so the long
waves the loads cannot see have a finite prior variance rather than a random walk.

Augmented state ``X = [x (14), w (4), s (4)]`` (22 states), continuous system
``X' = A_c X + G xi`` discretised exactly (zero-order hold of nothing: the only input is the
noise; Van Loan's method for ``Q``). Measurement ``z = H X + v``, ``v ~ N(0, r I)``.

Filtering and smoothing use the steady-state gains (the model is time invariant within a block
of samples): ``P_p`` from the discrete algebraic Riccati equation, ``K = P_p H' S^-1``, the RTS
gain ``J = P_f Phi' P_p^-1`` and the smoothed covariance from the Lyapunov equation
``P_s = J P_s J' + P_f - J P_p J'``. The first samples of a block carry the filter's start-up
transient; the estimator gives every block a margin that is cut off.

Posterior samples (intervals) follow the simulation smoother of Durbin & Koopman (2002): a
path ``X+`` and its loads ``z+`` are simulated from the model, and
``X~ = X^(z) + X+ - X^(z+) = X^(z - z+) + X+`` is a draw from ``p(X | z)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.signal

from pipeline.road.psd import ISO8608_N0_CYCLES_PER_M
from pipeline.statespace import van_loan
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.parameters import VehicleParameters

N_WHEELS = 4
N_VEHICLE = 14
N_STATES = N_VEHICLE + 2 * N_WHEELS
#: Index of the road height state of each wheel (FL FR RL RR) in the augmented state.
ROAD = slice(N_VEHICLE, N_VEHICLE + N_WHEELS)
#: Largest condition number of an eigenvector matrix for the modal (lfilter) recursion.
_MAX_MODAL_CONDITION = 1e7


@dataclass(frozen=True)
class RoadPrior:
    """Road prior per wheel: ISO 8608 level ``gd_n0_m3`` (m^3) between two wavelengths (m)."""

    gd_n0_m3: float
    longest_m: float
    shortest_m: float


@dataclass(frozen=True)
class AugmentedModel:
    """Discrete augmented model (see module docstring); arrays for one sample interval.

    Attributes
    ----------
    transition : ndarray, shape (22, 22)
        Phi.
    process_covariance : ndarray, shape (22, 22)
        Q.
    observation : ndarray, shape (4, 22)
        H: dynamic tyre force per wheel, N per state unit.
    measurement_variance_N2 : float
        r, N^2.
    continuous : ndarray, shape (22, 22)
        A_c (for frequency responses).
    sample_interval_s, speed_mps : float
    prior : RoadPrior
    """

    transition: np.ndarray
    process_covariance: np.ndarray
    observation: np.ndarray
    measurement_variance_N2: float
    continuous: np.ndarray
    noise_input: np.ndarray
    process_intensity: float
    sample_interval_s: float
    speed_mps: float
    prior: RoadPrior


def augmented_model(
    vehicle: VehicleParameters,
    speed_mps: float,
    sample_interval_s: float,
    prior: RoadPrior,
    measurement_variance_N2: float,
) -> AugmentedModel:
    """The discrete augmented model of ``vehicle`` at ``speed_mps`` (module docstring).

    Parameters
    ----------
    vehicle : VehicleParameters
        The car (identified, or nominal).
    speed_mps : float
        Speed the road prior is scaled to, m/s (> 0).
    sample_interval_s : float
        Load sample interval, s.
    prior : RoadPrior
    measurement_variance_N2 : float
        Variance of the load noise per sample, N^2.
    """
    if not speed_mps > 0 or not sample_interval_s > 0:
        raise ValueError("speed and sample interval must be positive")
    car = full_car_model(vehicle)
    a, b = car.state_space()
    bw, bd = b[:, :N_WHEELS], b[:, N_WHEELS : 2 * N_WHEELS]
    cf, df = car.force_output()
    dw, dd = df[:, :N_WHEELS], df[:, N_WHEELS : 2 * N_WHEELS]
    alpha = 2 * np.pi * speed_mps / prior.longest_m
    beta = 2 * np.pi * speed_mps / prior.shortest_m
    eye = np.eye(N_WHEELS)
    ac = np.zeros((N_STATES, N_STATES))
    ac[:N_VEHICLE, :N_VEHICLE] = a
    ac[:N_VEHICLE, ROAD] = bw - alpha * bd
    ac[:N_VEHICLE, N_VEHICLE + N_WHEELS :] = bd
    ac[ROAD, ROAD] = -alpha * eye
    ac[ROAD, N_VEHICLE + N_WHEELS :] = eye
    ac[N_VEHICLE + N_WHEELS :, N_VEHICLE + N_WHEELS :] = -beta * eye
    g = np.zeros((N_STATES, N_WHEELS))
    g[N_VEHICLE + N_WHEELS :] = eye
    n0 = ISO8608_N0_CYCLES_PER_M
    q = 2 * np.pi**2 * beta**2 * n0**2 * speed_mps * prior.gd_n0_m3
    phi, qd = van_loan(ac, q * (g @ g.T), sample_interval_s)
    h = np.zeros((N_WHEELS, N_STATES))
    h[:, :N_VEHICLE] = cf
    h[:, ROAD] = dw - alpha * dd
    h[:, N_VEHICLE + N_WHEELS :] = dd
    return AugmentedModel(
        phi, qd, h, float(measurement_variance_N2), ac, g, q, sample_interval_s, speed_mps, prior
    )


@dataclass(frozen=True)
class SteadyGains:
    """Steady-state Kalman filter and RTS smoother of one :class:`AugmentedModel`."""

    predicted_covariance: np.ndarray  # P_p (22, 22)
    filtered_covariance: np.ndarray  # P_f
    smoothed_covariance: np.ndarray  # P_s
    gain: np.ndarray  # K (22, 4)
    smoother_gain: np.ndarray  # J (22, 22)
    innovation_covariance: np.ndarray  # S (4, 4)


def steady_gains(model: AugmentedModel, smoother: bool = True) -> SteadyGains:
    """Steady-state gains and covariances (Riccati, then Lyapunov for the smoother).

    Both equations are solved by doubling in coordinates scaled by the prior's stationary
    standard deviations (the states span metres to newtons); this is robust where the
    generalised Schur method of :func:`scipy.linalg.solve_discrete_are` fails on the slow,
    nearly unobservable long-wave modes.
    """
    phi, q, h = model.transition, model.process_covariance, model.observation
    r = model.measurement_variance_N2
    scale = np.sqrt(np.clip(np.diag(lyapunov(phi, q)), 1e-300, None))
    phi_s = phi * (1.0 / scale)[:, None] * scale[None, :]
    q_s = q / np.outer(scale, scale)
    h_s = h * scale[None, :] / np.sqrt(r)
    pp_s = riccati(phi_s, h_s, q_s)
    pp = pp_s * np.outer(scale, scale)
    s = h @ pp @ h.T + r * np.eye(N_WHEELS)
    k = np.linalg.solve(s, h @ pp).T
    pf = pp - k @ s @ k.T
    pf = 0.5 * (pf + pf.T)
    if not smoother:
        return SteadyGains(pp, pf, np.full_like(pp, np.nan), k, np.zeros_like(pp), s)
    j = np.linalg.solve(pp, phi @ pf).T  # P_f Phi' P_p^-1 (P symmetric)
    ps = lyapunov(j, pf - j @ pp @ j.T)
    return SteadyGains(pp, pf, 0.5 * (ps + ps.T), k, j, s)


def lyapunov(a: np.ndarray, w: np.ndarray, tolerance: float = 1e-13) -> np.ndarray:
    """``X = A X A' + W`` for a stable ``A``, by doubling: ``X = sum_k A^k W A'^k``.

    Raises
    ------
    ValueError
        ``A`` is not stable (spectral radius >= 1).
    """
    if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0:
        raise ValueError("lyapunov: the matrix is not stable")
    x, ak = w.copy(), a.copy()
    for _ in range(64):
        step = ak @ x @ ak.T
        x = x + step
        ak = ak @ ak
        if np.abs(step).max() <= tolerance * np.abs(x).max():
            break
    return 0.5 * (x + x.T)


def riccati(phi: np.ndarray, h: np.ndarray, q: np.ndarray, tolerance: float = 1e-13) -> np.ndarray:
    """Predicted covariance of the steady Kalman filter, measurement noise ``I``.

    ``P = Phi P Phi' - Phi P H' (H P H' + I)^-1 H P Phi' + Q``, by the structure-preserving
    doubling algorithm (Chu et al. 2004): ``A0 = Phi'``, ``G0 = H' H``, ``X0 = Q``,
    ``A+ = A (I + G X)^-1 A``, ``G+ = G + A (I + G X)^-1 G A'``, ``X+ = X + A' X (I + G X)^-1 A``.
    """
    n = phi.shape[0]
    a, g, x = phi.T.copy(), h.T @ h, q.copy()
    eye = np.eye(n)
    for _ in range(64):
        m = np.linalg.inv(eye + g @ x)
        x_new = x + a.T @ x @ m @ a
        g = g + a @ m @ g @ a.T
        a = a @ m @ a
        done = np.abs(x_new - x).max() <= tolerance * np.abs(x_new).max()
        x = 0.5 * (x_new + x_new.T)
        g = 0.5 * (g + g.T)
        if done:
            break
    return x


def recursion(matrix: np.ndarray, inputs: np.ndarray, reverse: bool = False) -> np.ndarray:
    """``y[k] = M y[k-1] + u[k]`` (``y[-1] = 0``), or backwards ``y[k] = M y[k+1] + u[k]``.

    Parameters
    ----------
    matrix : ndarray, shape (d, d)
        M, stable.
    inputs : ndarray, shape (n, d) or (n, d, m)
        u (m independent columns run at once).
    reverse : bool

    Returns
    -------
    ndarray, the shape of ``inputs``

    Notes
    -----
    Modal form ``M = V diag(lambda) V^-1``: one complex first-order ``lfilter`` per mode when
    ``V`` is well conditioned; a plain loop otherwise.
    """
    u = inputs[::-1] if reverse else inputs
    flat = u.ndim == 2
    u3 = u[:, :, None] if flat else u
    lam, v = np.linalg.eig(matrix)
    if np.linalg.cond(v) < _MAX_MODAL_CONDITION:
        modal = np.tensordot(u3, np.linalg.inv(v), axes=([1], [1]))  # (n, m, d)
        for i, value in enumerate(lam):
            modal[:, :, i] = scipy.signal.lfilter([1.0], [1.0, -value], modal[:, :, i], axis=0)
        y = np.tensordot(modal, v, axes=([2], [1])).real.transpose(0, 2, 1)
    else:
        y = np.empty(u3.shape)
        state = np.zeros(u3.shape[1:])
        for k in range(u3.shape[0]):
            state = matrix @ state + u3[k]
            y[k] = state
    y = y[:, :, 0] if flat else y
    return y[::-1] if reverse else y


def filter_smooth(
    model: AugmentedModel, gains: SteadyGains, z: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state filter then RTS smoother of loads ``z``.

    Parameters
    ----------
    z : ndarray, shape (n, 4) or (n, 4, m)
        Dynamic wheel loads (FL FR RL RR), N; ``m`` independent load sets at once.

    Returns
    -------
    filtered, smoothed : ndarray, shape (n, 22) or (n, 22, m)
    """
    phi, h, k, j = model.transition, model.observation, gains.gain, gains.smoother_gain
    # x_f[k] = (I - K H) Phi x_f[k-1] + K z[k]
    forward = (np.eye(N_STATES) - k @ h) @ phi
    xf = recursion(forward, _apply(k, z))
    # x_s[k] = J x_s[k+1] + (I - J Phi) x_f[k], x_s[n-1] = x_f[n-1]
    inputs = _apply(np.eye(N_STATES) - j @ phi, xf)
    inputs[-1] = xf[-1]
    xs = recursion(j, inputs, reverse=True)
    return xf, xs


def _apply(matrix: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``matrix @ values[k]`` for every row k of ``values`` (n, d) or (n, d, m)."""
    if values.ndim == 2:
        return values @ matrix.T
    return np.tensordot(values, matrix, axes=([1], [1])).transpose(0, 2, 1)


def simulate_prior(
    model: AugmentedModel, n: int, rng: np.random.Generator, columns: int
) -> tuple[np.ndarray, np.ndarray]:
    """``columns`` paths of the augmented state and their noisy loads, from stationarity.

    Returns
    -------
    states : ndarray, shape (n, 22, columns)
    loads : ndarray, shape (n, 4, columns)
    """
    phi, q, h = model.transition, model.process_covariance, model.observation
    stationary = lyapunov(phi, q)
    noise = np.tensordot(rng.standard_normal((n, columns, N_STATES)), _factor(q), axes=([2], [1]))
    noise = np.ascontiguousarray(noise.transpose(0, 2, 1))
    noise[0] = _factor(stationary) @ rng.standard_normal((N_STATES, columns))
    states = recursion(phi, noise)
    loads = np.tensordot(states, h, axes=([1], [1])).transpose(0, 2, 1)
    loads += np.sqrt(model.measurement_variance_N2) * rng.standard_normal(loads.shape)
    return states, loads


def _factor(covariance: np.ndarray) -> np.ndarray:
    """A square root ``L`` with ``L L' = covariance`` (covariance positive semi-definite)."""
    values, vectors = np.linalg.eigh(0.5 * (covariance + covariance.T))
    return vectors * np.sqrt(np.clip(values, 0.0, None))


def transfer_matrix(model: AugmentedModel, frequency_hz: np.ndarray) -> np.ndarray:
    """Dynamic wheel loads per unit road height under each wheel, complex, (nf, 4, 4), N/m.

    ``G[k, i, j]``: load of wheel i per harmonic road height under wheel j at frequency
    ``frequency_hz[k]`` (Hz), from the vehicle part of the model: ``G = C_f (sI - A)^-1 (B_w +
    s B_d) + D_w + s D_d``, ``s = 2 pi i f``.
    """
    ac, h = model.continuous, model.observation
    alpha = 2 * np.pi * model.speed_mps / model.prior.longest_m
    a = ac[:N_VEHICLE, :N_VEHICLE]
    bd = ac[:N_VEHICLE, N_VEHICLE + N_WHEELS :]
    bw = ac[:N_VEHICLE, ROAD] + alpha * bd
    cf = h[:, :N_VEHICLE]
    dd = h[:, N_VEHICLE + N_WHEELS :]
    dw = h[:, ROAD] + alpha * dd
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    lam, v = np.linalg.eig(a)
    if np.linalg.cond(v) < _MAX_MODAL_CONDITION:
        # (sI - A)^-1 = V diag(1 / (s - lambda)) V^-1: a sum over the modes, O(nf) work
        left = cf @ v  # (4, 14)
        right_w, right_d = np.linalg.solve(v, bw), np.linalg.solve(v, bd)  # (14, 4)
        weight = 1.0 / (s[:, None] - lam[None, :])  # (nf, 14)
        # batched matrix products (einsum over three complex operands is unoptimised)
        g = (left[None] * weight[:, None, :]) @ right_w
        g += (left[None] * (weight * s[:, None])[:, None, :]) @ right_d
    else:
        lhs = s[:, None, None] * np.eye(N_VEHICLE)[None] - a[None]
        x = np.linalg.solve(lhs, bw[None] + s[:, None, None] * bd[None])
        g = cf[None] @ x
    return g + dw[None] + s[:, None, None] * dd[None]


def road_psd(model: AugmentedModel, frequency_hz: np.ndarray) -> np.ndarray:
    """Two-sided prior PSD of the road height under one wheel in time, m^2/Hz, shape (nf,).

    ``q / ((omega^2 + alpha^2)(omega^2 + beta^2))`` (module docstring).
    """
    omega2 = (2 * np.pi * np.asarray(frequency_hz, dtype=float)) ** 2
    alpha = 2 * np.pi * model.speed_mps / model.prior.longest_m
    beta = 2 * np.pi * model.speed_mps / model.prior.shortest_m
    return model.process_intensity / ((omega2 + alpha**2) * (omega2 + beta**2))


def grouped_spectra(
    transfer: np.ndarray, unit_prior_psd: np.ndarray, spectrum: np.ndarray, group: int
) -> tuple[np.ndarray, np.ndarray]:
    """Model and periodogram matrices averaged over groups of ``group`` adjacent bins.

    Returns ``M_g``, the mean of ``S~_w(f) G G^H`` (the load spectral matrix of the road for
    Gd(n0) = 1 m^3), and ``P_g``, the mean of ``Z Z^H``, both (ng, 4, 4), over the bins
    0 < f < fs/2. The Whittle likelihood needs only these (the smoothed periodogram form).
    """
    inner = slice(1, spectrum.shape[0] - 1)
    g, z, w = transfer[inner], spectrum[inner], unit_prior_psd[inner]
    ng = g.shape[0] // group
    cut = ng * group
    model = w[:cut, None, None] * (g[:cut] @ np.conj(g[:cut].transpose(0, 2, 1)))
    periodogram = z[:cut, :, None] * np.conj(z[:cut, None, :])
    model = model.reshape(ng, group, N_WHEELS, N_WHEELS).mean(axis=1)
    periodogram = periodogram.reshape(ng, group, N_WHEELS, N_WHEELS).mean(axis=1)
    return model, periodogram


class WhittleEigen:
    """:func:`whittle_log_likelihood` for many ``(Gd(n0), S_v)`` at O(groups) cost each.

    ``M_g = U diag(lambda) U^H`` once per group, so ``S_z = U diag(Gd lambda + S_v) U^H``:
    ``log det S_z = sum log(Gd lambda + S_v)`` and ``tr(S_z^-1 P_g) = sum q / (Gd lambda + S_v)``
    with ``q = diag(U^H P_g U)``; the same value as :func:`whittle_log_likelihood` (to
    rounding) without a 4 x 4 solve per group and evaluation.
    """

    def __init__(self, model_spectra: np.ndarray, periodogram: np.ndarray) -> None:
        values, vectors = np.linalg.eigh(model_spectra)
        self.values = np.clip(values, 0.0, None)
        rotated = np.conj(vectors.transpose(0, 2, 1)) @ periodogram @ vectors
        self.projected = np.real(np.diagonal(rotated, axis1=1, axis2=2))

    def __call__(self, gd_n0_m3: float, noise_psd: float, n: int, sample_rate_hz: float) -> float:
        sz = gd_n0_m3 * self.values + noise_psd
        value = np.log(sz) + self.projected / (sz * (n * sample_rate_hz))
        return float(-value.sum(axis=1).mean())


def whittle_log_likelihood(
    model_spectra: np.ndarray,
    periodogram: np.ndarray,
    gd_n0_m3: float,
    noise_psd: float,
    n: int,
    sample_rate_hz: float,
) -> float:
    """Whittle log-likelihood per bin from :func:`grouped_spectra`.

    Load spectral matrix ``S_z = Gd(n0) M_g + S_v I`` (two-sided, per Hz); the periodogram
    is ``P_g / (n fs)``; ``-mean(log det S_z + tr(S_z^-1 P_g) / (n fs))``.
    """
    sz = gd_n0_m3 * model_spectra + noise_psd * np.eye(N_WHEELS)[None]
    _, logdet = np.linalg.slogdet(sz)
    quad = np.trace(np.linalg.solve(sz, periodogram), axis1=1, axis2=2).real
    return float(-np.mean(logdet.real + quad / (n * sample_rate_hz)))


def posterior_error_draws(
    transfer: np.ndarray,
    prior_psd: np.ndarray,
    noise_psd: float,
    n: int,
    sample_rate_hz: float,
    rng: np.random.Generator,
    count: int,
) -> np.ndarray:
    """Draws of the smoothing error of the four road heights, stationary, (count, n, 4), m.

    The error of the (Wiener = steady RTS) smoother of ``w`` has the spectral matrix
    ``S_e = (S_w^-1 I + G^H G / S_v)^-1`` (two-sided, per Hz); each draw is synthesised on the
    bins of a real FFT of ``2 (nf - 1)`` points (a circular, stationary Gaussian path with that
    spectrum) and cut to its first ``n`` samples.
    """
    g = transfer
    info = np.conj(g.transpose(0, 2, 1)) @ g / noise_psd
    info = info + (1.0 / prior_psd)[:, None, None] * np.eye(N_WHEELS)[None]
    se = np.linalg.inv(info)
    se = 0.5 * (se + np.conj(se.transpose(0, 2, 1)))
    try:
        factor = np.linalg.cholesky(se)  # (nf, 4, 4)
    except np.linalg.LinAlgError:
        values, vectors = np.linalg.eigh(se)
        factor = vectors * np.sqrt(np.clip(values, 0.0, None))[:, None, :]
    nf = g.shape[0]
    # the real then the imaginary parts drawn, as ``(a + 1j * b) / sqrt(2)`` (the same values)
    # without its complex temporaries
    white = np.empty((count, nf, N_WHEELS), dtype=complex)
    white.real = rng.standard_normal((count, nf, N_WHEELS))
    white.imag = rng.standard_normal((count, nf, N_WHEELS))
    white /= np.sqrt(2.0)
    white[:, 0] = white[:, 0].real * np.sqrt(2.0)
    if n % 2 == 0:
        white[:, -1] = white[:, -1].real * np.sqrt(2.0)
    n_fft = 2 * (nf - 1)
    spectrum = factor[None, :, :, 0] * white[:, :, None, 0]
    for j in range(1, N_WHEELS):
        spectrum += factor[None, :, :, j] * white[:, :, None, j]
    del white  # a long section's (count, nf, 4) complex array, not kept through the transform
    spectrum *= np.sqrt(n_fft * sample_rate_hz)
    return scipy.fft.irfft(spectrum, n=n_fft, axis=1)[:, :n]


def load_response(model: AugmentedModel, frequency_hz: np.ndarray) -> np.ndarray:
    """|dynamic load of wheel i / road height under wheel i|, N/m, shape (len(f), 4).

    From the continuous vehicle part of the model (the road states replaced by a harmonic
    height ``w`` with ``w' = i omega w`` under one wheel at a time).
    """
    ac, h = model.continuous, model.observation
    alpha = 2 * np.pi * model.speed_mps / model.prior.longest_m
    a = ac[:N_VEHICLE, :N_VEHICLE]
    bw_eff = ac[:N_VEHICLE, ROAD]
    bd = ac[:N_VEHICLE, N_VEHICLE + N_WHEELS :]
    cf = h[:, :N_VEHICLE]
    dw_eff, dd = h[:, ROAD], h[:, N_VEHICLE + N_WHEELS :]
    out = np.empty((np.size(frequency_hz), N_WHEELS))
    for i, f in enumerate(np.atleast_1d(frequency_hz)):
        s = 2j * np.pi * f
        # w' = s w  <=>  s-state = w' + alpha w = (s + alpha) w
        b = bw_eff + bd * (s + alpha)
        d = dw_eff + dd * (s + alpha)
        x = np.linalg.solve(s * np.eye(N_VEHICLE) - a, b)
        out[i] = np.abs(np.diag(cf @ x + d))
    return out
