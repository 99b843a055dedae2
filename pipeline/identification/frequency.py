r"""Frequency-domain maximum likelihood (Whittle) fit of the road-to-load response.

Per training section the measured dynamic loads ``y(t)`` (N, four wheels) and the effective
road heights ``w(t)`` (m, four wheels, from the tyre contact model) are mean-removed, tapered
alike (Tukey, ``taper_s`` at each end) and Fourier transformed. For a linear time-invariant
car ``Y(f) = H_theta(f) W(f) + E(f)``, exactly apart from the tapered ends, whatever the speed
does in the section (the road input is already on the time axis). For stationary noise,
coloured or not, the DFT bins ``E(f_k)`` are nearly independent complex normals of variance
``S(f_k)`` (the noise spectrum), so the log likelihood is Whittle's::

    log L = -sum_{sections, wheels, k in band} [ log S(f_k) + |Y_k - H_theta(f_k) W_k|^2 / S(f_k) ]

``S`` is estimated from the residuals themselves (a moving average of ``|E|^2`` over
``smoothing_bandwidth_hz``, per section and wheel) and the fit repeated with it (three
rounds): the weighting that makes strongly autocorrelated residuals count right, so that the
observed information ``J^T J`` of the whitened residuals gives honest standard errors. The
maximisation is :func:`scipy.optimize.least_squares` (trust-region Gauss-Newton with
finite-difference sensitivities) over the log ratios of :class:`ParameterSpace`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.ndimage
import scipy.optimize
import scipy.signal

from pipeline.identification.model import ParameterSpace, predicted_load

#: Bounds of the log ratios: a parameter may move by a factor of e^2 ~ 7.4 from its file value.
THETA_BOUND = 2.0
#: Width of the frequency bands whose scores are summed in the sandwich covariance, Hz.
BAND_HZ = 0.5
#: Largest section delay fitted, ms (10 cm at 40 km/h).
MAX_DELAY_MS = 30.0


@dataclass(frozen=True)
class SectionSpectra:
    """DFTs of one section's dynamic loads and road inputs, on the bins of the band.

    Attributes
    ----------
    section_id : int
    frequency_hz : ndarray, shape (nf,)
    load : ndarray of complex, shape (nf, 4)
        DFT of the tapered, mean-removed loads, N (per bin, unnormalised).
    road : ndarray of complex, shape (nf, 4)
        DFT of the tapered, mean-removed effective road heights, m.
    sample_rate_hz : float
    n_samples : int
    """

    section_id: int
    frequency_hz: np.ndarray
    load: np.ndarray
    road: np.ndarray
    sample_rate_hz: float
    n_samples: int


def section_spectra(
    section_id: int,
    sample_rate_hz: float,
    load_N: np.ndarray,
    road_m: np.ndarray,
    band_hz: tuple[float, float],
    taper_s: float = 1.0,
) -> SectionSpectra:
    """The :class:`SectionSpectra` of one section.

    Parameters
    ----------
    load_N, road_m : ndarray, shape (n, 4)
        Measured wheel loads (N) and effective road heights (m) on a uniform time grid.
    band_hz : (low, high)
        Bins kept, Hz.
    taper_s : float
        Length of each cosine ramp of the Tukey window, s.
    """
    n = len(load_N)
    alpha = min(1.0, 2.0 * taper_s * sample_rate_hz / max(n, 1))
    window = scipy.signal.windows.tukey(n, alpha)[:, None]
    y = np.fft.rfft((load_N - load_N.mean(axis=0)) * window, axis=0)
    w = np.fft.rfft((road_m - road_m.mean(axis=0)) * window, axis=0)
    f = np.fft.rfftfreq(n, 1.0 / sample_rate_hz)
    keep = (f >= band_hz[0]) & (f <= band_hz[1])
    return SectionSpectra(section_id, f[keep], y[keep], w[keep], float(sample_rate_hz), n)


@dataclass(frozen=True)
class FrequencyFit:
    """Result of :func:`fit_frequency`.

    Attributes
    ----------
    theta : ndarray, shape (p,)
        Log ratios at the optimum.
    jacobian : ndarray, shape (m, p)
        Sensitivities of the whitened residuals at the optimum.
    residual : ndarray, shape (m,)
        Whitened residuals (about unit variance each).
    noise_psd : list of ndarray, shape (nf, 4)
        ``S(f)`` per section (units of ``|E|^2``) from the final residuals.
    scale : list of ndarray, shape (nf, 4)
        The weights of the final least-squares round, ``sqrt(S / 2)`` of the round before:
        ``jacobian``, ``residual`` and the covariance belong to them.
    log_likelihood : float
        Whittle log likelihood (up to a constant) at the optimum.
    residual_power : list of ndarray, shape (4,)
        Mean ``|E|^2 / |Y|^2`` per section and wheel: the share of the load spectrum unexplained.
    n_evaluations : int
    success : bool
    """

    theta: np.ndarray
    jacobian: np.ndarray
    residual: np.ndarray
    noise_psd: list[np.ndarray]
    scale: list[np.ndarray]
    log_likelihood: float
    residual_power: list[np.ndarray]
    n_evaluations: int
    success: bool
    delay_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    groups: np.ndarray | None = None  # (m,) band of each residual, for the sandwich

    def covariance(self, kind: str = "sandwich") -> np.ndarray:
        """Covariance of the log ratios (the block of the vehicle parameters: the section
        delays are marginalised).

        ``"information"``: ``s^2 (J^T J)^-1``, ``s^2`` the whitened residual variance; right
        when the residuals are the noise whose spectrum weighted them. ``"sandwich"``
        (default): ``B^-1 Omega B^-1`` with ``B = J^T J`` and ``Omega = sum_g s_g s_g^T`` over
        the scores ``s_g = J_g^T r_g`` summed within each band ``g`` of :data:`BAND_HZ` of each
        section, times ``G / (G - P)``: model error (a contact model, a gauge, the profile)
        is smooth in frequency, so residuals within a band are correlated and the
        information alone would be far too confident.
        """
        jac = self.jacobian
        p = len(self.theta)
        bread = np.linalg.pinv(jac.T @ jac)
        if kind == "information" or self.groups is None:
            dof = max(len(self.residual) - jac.shape[1], 1)
            s2 = float(self.residual @ self.residual) / dof
            return (s2 * bread)[:p, :p]
        scores = jac * self.residual[:, None]
        n_groups = int(self.groups.max()) + 1
        summed = np.zeros((n_groups, jac.shape[1]))
        np.add.at(summed, self.groups, scores)
        meat = summed.T @ summed * n_groups / max(n_groups - jac.shape[1], 1)
        return (bread @ meat @ bread)[:p, :p]


def _errors(
    space: ParameterSpace,
    theta: np.ndarray,
    spectra: list[SectionSpectra],
    delays_s: np.ndarray | None = None,
):
    vehicle = space.vehicle(theta)
    out = []
    for k, s in enumerate(spectra):
        road = s.road
        if delays_s is not None:
            road = road * np.exp(-2j * np.pi * s.frequency_hz * delays_s[k])[:, None]
        out.append(s.load - predicted_load(vehicle, s.frequency_hz, road))
    return out


def _whitened(errors: list[np.ndarray], scale: list[np.ndarray]) -> np.ndarray:
    parts = []
    for e, sd in zip(errors, scale, strict=True):
        z = e / sd
        parts += [z.real.ravel(), z.imag.ravel()]
    return np.concatenate(parts)


def _smoothed_power(error: np.ndarray, bins: int) -> np.ndarray:
    power = np.abs(error) ** 2
    smooth = scipy.ndimage.uniform_filter1d(power, size=max(1, bins), axis=0, mode="nearest")
    floor = 1e-12 * max(float(smooth.max()), 1e-300)
    return np.maximum(smooth, floor)


def fit_frequency(
    space: ParameterSpace,
    spectra: list[SectionSpectra],
    theta0: np.ndarray | None = None,
    smoothing_bandwidth_hz: float = 1.0,
    rounds: int = 3,
    delays: bool = True,
) -> FrequencyFit:
    """Maximise the Whittle likelihood over ``space.free`` (see the module docstring).

    Parameters
    ----------
    space : ParameterSpace
    spectra : list of SectionSpectra
        The training sections.
    theta0 : ndarray, shape (p,), optional
        Start (default 0: the file values).
    smoothing_bandwidth_hz : float
        Width of the moving average that estimates the noise spectrum, Hz.
    rounds : int
        Fits with a re-estimated noise spectrum.
    delays : bool
        Fit a time delay per section (the residual position error of the alignment).
    """
    p = len(space.free)
    theta = np.zeros(p) if theta0 is None else np.asarray(theta0, dtype=float).copy()
    # one delay per section (ms in the fit vector): what the car's position on the profile is
    # still off by after the alignment, a nuisance parameter marginalised in the covariance
    theta = np.concatenate([theta, np.zeros(len(spectra) if delays else 0)])

    def split(full: np.ndarray):
        return full[:p], (full[p:] * 1e-3 if delays else None)

    bounds = np.concatenate([np.full(p, THETA_BOUND), np.full(len(theta) - p, MAX_DELAY_MS)])
    # first round: a flat noise spectrum per section and wheel, scaled to the loads
    scale = [
        np.broadcast_to(np.sqrt(np.mean(np.abs(s.load) ** 2, axis=0) / 2.0), s.load.shape)
        for s in spectra
    ]
    evaluations = 0
    result = None
    for _ in range(max(1, rounds)):
        current = list(scale)

        def fun(t: np.ndarray, current=current) -> np.ndarray:
            vehicle_theta, delay = split(t)
            return _whitened(_errors(space, vehicle_theta, spectra, delay), current)

        if len(theta):
            result = scipy.optimize.least_squares(
                fun,
                theta,
                bounds=(-bounds, bounds),
                x_scale=1.0,
                diff_step=1e-5,
                xtol=1e-10,
                ftol=1e-10,
                max_nfev=200,
            )
            theta = result.x
            evaluations += result.nfev
        errors = _errors(space, split(theta)[0], spectra, split(theta)[1])
        noise = [
            _smoothed_power(e, round(smoothing_bandwidth_hz * s.n_samples / s.sample_rate_hz))
            for e, s in zip(errors, spectra, strict=True)
        ]
        scale = [np.sqrt(n / 2.0) for n in noise]
    # the covariance is that of the last fit's weights; the likelihood uses the final spectrum
    errors = _errors(space, split(theta)[0], spectra, split(theta)[1])
    if len(theta):
        jac = _jacobian(lambda t: fun(t, current), theta)
        residual = _whitened(errors, current)
    else:
        jac, residual = np.zeros((0, 0)), _whitened(errors, current)
    noise = [
        _smoothed_power(e, round(smoothing_bandwidth_hz * s.n_samples / s.sample_rate_hz))
        for e, s in zip(errors, spectra, strict=True)
    ]
    log_l = -sum(
        float(np.sum(np.log(n) + np.abs(e) ** 2 / n)) for e, n in zip(errors, noise, strict=True)
    )
    share = [
        np.mean(np.abs(e) ** 2, axis=0) / np.mean(np.abs(s.load) ** 2, axis=0)
        for e, s in zip(errors, spectra, strict=True)
    ]
    vehicle_theta, delay = split(theta)
    return FrequencyFit(
        theta=vehicle_theta,
        jacobian=jac,
        residual=residual,
        noise_psd=noise,
        scale=current,
        log_likelihood=log_l,
        residual_power=share,
        n_evaluations=evaluations,
        success=bool(result.success) if result is not None else True,
        delay_s=np.zeros(0) if delay is None else delay,
        groups=_groups(spectra),
    )


def _groups(spectra: list[SectionSpectra]) -> np.ndarray:
    """Band index of each whitened residual (the layout of :func:`_whitened`)."""
    parts, offset = [], 0
    for s in spectra:
        band = np.floor((s.frequency_hz - s.frequency_hz[0]) / BAND_HZ).astype(int)
        ids = np.repeat(band + offset, s.load.shape[1])
        parts += [ids, ids]
        offset += int(band.max()) + 1
    return np.concatenate(parts)


def _jacobian(fun, theta: np.ndarray, step: float = 1e-5) -> np.ndarray:
    """Central-difference sensitivities of ``fun`` at ``theta``, shape (m, p)."""
    columns = []
    for j in range(len(theta)):
        up, down = theta.copy(), theta.copy()
        up[j] += step
        down[j] -= step
        columns.append((fun(up) - fun(down)) / (2.0 * step))
    return np.column_stack(columns)
