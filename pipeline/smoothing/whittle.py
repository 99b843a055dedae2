"""Whittle (frequency-domain) likelihood of the resonant model, the objective of its fit.

The exact likelihood of a stretch costs a Riccati solution, a transfer function and an
``lfilter`` over the stretch per evaluation, and a seven-parameter fit by numerical gradients
needs hundreds of them. The Whittle approximation (Whittle 1953) needs the stretches'
periodograms once and, per evaluation, the model's spectrum at their Fourier frequencies::

    -log L ~ sum_j [ log S(w_j) + I(w_j) / S(w_j) ]   (+ const)

It is asymptotically equivalent to the exact likelihood for a stationary series, so it is
applied to the first differences ``y_k = z_k - z_(k-1)`` (the level is a random walk). Under
the model (:mod:`pipeline.smoothing.resonant`) ``y`` is stationary with spectrum::

    S_y(w) = q_L dt + |1 - e^(-i w)|^2 [ s_body(w) + s_hop(w) + R ]

where ``s(w) = h (I - F e^(-i w))^-1 Q (I - F' e^(i w))^-1 h'`` is the exact spectrum of a
discretised oscillator (``F``, ``Q`` from :func:`pipeline.smoothing.resonant.oscillator``),
``w`` in rad/sample and the periodogram ``I(w_j) = |sum_k t_k y_k e^(-i w_j k)|^2 / sum t_k^2``
with a taper ``t`` (white noise of variance s^2 has ``S = s^2``; Dahlhaus 1988). The fit's
optimum is then scored with the exact likelihood (model choice) and the exact
filter/smoother runs once.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy.signal.windows import tukey

from pipeline.smoothing.resonant import ResonantParameters, oscillator

#: Fraction of each stretch in the cosine tapers of its Tukey window.
TAPER = 0.2
#: Oscillator spectra kept per periodogram set (a gradient's base point and its moves).
_SPECTRA_KEPT = 12


@dataclass(frozen=True)
class Periodograms:
    """Fourier frequencies (rad/sample) and periodogram values of differenced stretches.

    Attributes
    ----------
    omega : numpy.ndarray, shape (m,)
        Frequencies strictly between 0 and pi of every stretch, concatenated.
    value : numpy.ndarray, shape (m,)
        ``|DFT(diff z)|^2 / length`` at those frequencies, N^2.
    """

    omega: np.ndarray
    value: np.ndarray
    cos1: np.ndarray = field(init=False, repr=False)
    cos2: np.ndarray = field(init=False, repr=False)
    #: The last few oscillator spectra at these frequencies, by (frequency, damping, sd, dt):
    #: a numerical gradient moves one parameter at a time, so one of the two resonances'
    #: spectra (and the level's both) is the one already computed, bit for bit.
    spectra: OrderedDict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "cos1", np.cos(self.omega))
        object.__setattr__(self, "cos2", np.cos(2.0 * self.omega))
        object.__setattr__(self, "spectra", OrderedDict())

    def oscillator(self, frequency_Hz: float, damping: float, sd_N: float, dt: float):
        """:func:`oscillator_spectrum` of :func:`pipeline.smoothing.resonant.oscillator` at
        these frequencies, remembered for the next :data:`_SPECTRA_KEPT` distinct calls."""
        key = (frequency_Hz, damping, sd_N, dt)
        found = self.spectra.get(key)
        if found is None:
            f, q = oscillator(frequency_Hz, damping, sd_N, dt)
            found = _oscillator_spectrum(f, q, self.cos1, self.cos2)
            self.spectra[key] = found
            if len(self.spectra) > _SPECTRA_KEPT:
                self.spectra.popitem(last=False)
        else:
            self.spectra.move_to_end(key)
        return found


def periodograms(pieces: list[np.ndarray]) -> Periodograms:
    """Periodograms of the first differences of gap-free stretches (module docstring).

    Frequency 0 (the differences' mean: the level's net change) and pi are left out. Each
    stretch is tapered (Tukey window, :data:`TAPER`, normalised by the sum of its squares):
    untapered, the wheel-hop peak's leakage doubles the periodogram below 0.6 Hz, where the
    level and the body resonance are fitted (tested).
    """
    omegas, values = [], []
    for piece in pieces:
        y = np.diff(np.asarray(piece, dtype=float))
        m = y.size
        if m < 4:
            continue
        j = np.arange(1, (m - 1) // 2 + 1)
        taper = tukey(m, TAPER)
        spectrum = np.fft.rfft(y * taper)[j]
        omegas.append(2.0 * np.pi * j / m)
        values.append((spectrum.real**2 + spectrum.imag**2) / np.dot(taper, taper))
    if not omegas:
        return Periodograms(np.zeros(0), np.zeros(0))
    return Periodograms(np.concatenate(omegas), np.concatenate(values))


def oscillator_spectrum(f: np.ndarray, q: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Spectrum ``h (I - F e^-iw)^-1 Q (I - F' e^iw)^-1 h'`` of ``x_k = F x_k-1 + w_k``, h = [1, 0].

    With ``t = tr F``, ``D = det F`` and ``F = [[a, b], [c, d]]`` this is the real ratio::

        s(w) = (n0 + n1 cos w) / (1 + t^2 + D^2 - 2 t (1 + D) cos w + 2 D cos 2w),
        n0 = Q00 (1 + d^2) + b^2 Q11 - 2 b d Q01,   n1 = 2 (b Q01 - d Q00).

    Parameters
    ----------
    f, q : numpy.ndarray, shape (2, 2)
        Transition and process covariance.
    omega : numpy.ndarray, shape (m,)
        rad/sample.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Integrates to the stationary variance over ``(-pi, pi)`` divided by ``2 pi``.
    """
    return _oscillator_spectrum(f, q, np.cos(omega), np.cos(2.0 * omega))


def _oscillator_spectrum(f, q, cos1, cos2):
    b, d = f[0, 1], f[1, 1]
    t = f[0, 0] + d
    det = f[0, 0] * d - b * f[1, 0]
    n0 = q[0, 0] * (1.0 + d * d) + b * b * q[1, 1] - 2.0 * b * d * q[0, 1]
    n1 = 2.0 * (b * q[0, 1] - d * q[0, 0])
    denominator = 1.0 + t * t + det * det - 2.0 * t * (1.0 + det) * cos1 + 2.0 * det * cos2
    return (n0 + n1 * cos1) / denominator


def difference_spectrum(
    parameters: ResonantParameters, sample_interval_s: float, r: float, omega: np.ndarray
) -> np.ndarray:
    """``S_y(w)`` of the differenced load under the resonant model (module docstring), N^2."""
    return _difference_spectrum(
        parameters, sample_interval_s, r, np.cos(omega), np.cos(2.0 * omega)
    )


def _difference_spectrum(p, dt, r, cos1, cos2, data: Periodograms | None = None):
    total = float(r)
    for f_hz, zeta, sd in (
        (p.body_frequency_Hz, p.body_damping_ratio, p.body_sd_N),
        (p.hop_frequency_Hz, p.hop_damping_ratio, p.hop_sd_N),
    ):
        if data is None:
            f, q = oscillator(f_hz, zeta, sd, dt)
            total = total + _oscillator_spectrum(f, q, cos1, cos2)
        else:
            total = total + data.oscillator(f_hz, zeta, sd, dt)
    return p.level_noise_N2_per_s * dt + 2.0 * (1.0 - cos1) * total


def whittle_objective(
    parameters: ResonantParameters, sample_interval_s: float, r: float, data: Periodograms
) -> float:
    """Mean over the frequencies of ``log S + I / S`` (to be minimised)."""
    s = _difference_spectrum(parameters, sample_interval_s, r, data.cos1, data.cos2, data)
    if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        return np.inf
    return float(np.mean(np.log(s) + data.value / s))
