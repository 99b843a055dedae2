"""A wheel-load model that knows loads vibrate: a level plus body and wheel-hop resonances.

State ``x = [level_N, body_N, body_rate_N_per_s, hop_N, hop_rate_N_per_s]``, the load is the
sum ``z = level + body + hop + v`` with white measurement noise ``v ~ N(0, R)``::

    d level / dt = w_L                                  E[w_L w_L] = q_L delta     (N^2/s)
    d^2 body / dt^2 + 2 zeta_b omega_b d body / dt + omega_b^2 body = w_b                (N^2/s^3)
    d^2 hop / dt^2  + 2 zeta_h omega_h d hop / dt  + omega_h^2 hop  = w_h

with independent white noises. The level follows the slow changes (static load, load transfer
on braking, drift); the two damped resonances are the sprung-mass (body, ~1-2 Hz) and the
unsprung-mass (wheel-hop, ~10-15 Hz) responses to the road. Each oscillator is parametrised by
its stationary standard deviation ``sigma`` (N) instead of ``q = 4 zeta omega^3 sigma^2``.
``F`` and ``Q`` are the exact discretisation (Van Loan's matrix exponential,
:func:`pipeline.statespace.van_loan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pipeline.errors import InputError
from pipeline.statespace import van_loan

#: Parameter names of :class:`ResonantParameters`, in vector order (for the optimiser).
PARAMETER_NAMES: tuple[str, ...] = (
    "level_noise_N2_per_s",
    "body_frequency_Hz",
    "body_damping_ratio",
    "body_sd_N",
    "hop_frequency_Hz",
    "hop_damping_ratio",
    "hop_sd_N",
)


@dataclass(frozen=True)
class ResonantParameters:
    """Parameters of the level + two-resonance model (see the module docstring)."""

    level_noise_N2_per_s: float
    body_frequency_Hz: float
    body_damping_ratio: float
    body_sd_N: float
    hop_frequency_Hz: float
    hop_damping_ratio: float
    hop_sd_N: float

    def as_vector(self) -> np.ndarray:
        """Values in :data:`PARAMETER_NAMES` order, shape (7,)."""
        return np.array([getattr(self, name) for name in PARAMETER_NAMES])

    @classmethod
    def from_vector(cls, values: np.ndarray) -> ResonantParameters:
        """Inverse of :meth:`as_vector`."""
        return cls(*(float(v) for v in values))


@dataclass(frozen=True)
class LinearModel:
    """A time-invariant linear Gaussian model with one scalar observation.

    Attributes
    ----------
    name : str
    sample_interval_s : float
    transition : numpy.ndarray, shape (d, d)
        F.
    observation : numpy.ndarray, shape (d,)
        H (the load is ``H x``).
    process_covariance : numpy.ndarray, shape (d, d)
        Q.
    n_parameters : int
        Free parameters fitted (for AIC/BIC), not counting the measurement variance.
    """

    name: str
    sample_interval_s: float
    transition: np.ndarray
    observation: np.ndarray
    process_covariance: np.ndarray
    n_parameters: int

    @property
    def state_dimension(self) -> int:
        """d."""
        return self.transition.shape[0]


def _oscillator(frequency_Hz: float, damping: float) -> np.ndarray:
    omega = 2.0 * np.pi * frequency_Hz
    return np.array([[0.0, 1.0], [-(omega**2), -2.0 * damping * omega]])


def oscillator(
    frequency_Hz: float, damping: float, sd_N: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation (F, Q), each shape (2, 2), of one damped resonance.

    The white-noise density is ``4 zeta omega^3 sd^2`` so that the stationary sd is ``sd_N``.
    """
    omega = 2.0 * np.pi * frequency_Hz
    # Q is linear in the noise density: discretised with a unit density and scaled after,
    # so that the matrix exponential's norm stays O(omega dt) (a density of 1e10 N^2/s^3
    # and more made expm square dozens of times: 4 ms instead of 20 us per call in the fit)
    noise = np.zeros((2, 2))
    noise[1, 1] = 1.0
    f, q = van_loan(_oscillator(frequency_Hz, damping), noise, dt)
    return f, q * (4.0 * damping * omega**3 * sd_N**2)


def resonant_model(parameters: ResonantParameters, sample_interval_s: float) -> LinearModel:
    """The discretised level + body + wheel-hop model (module docstring).

    Raises
    ------
    InputError
        For non-finite or non-positive parameters, or a resonance at or above Nyquist.
    """
    p = parameters
    values = p.as_vector()
    if not (np.all(np.isfinite(values)) and np.all(values[1:] > 0) and values[0] >= 0):
        raise InputError("smoothing", "resonant parameters", "finite, positive", repr(p))
    nyquist = 0.5 / sample_interval_s
    if max(p.body_frequency_Hz, p.hop_frequency_Hz) >= nyquist:
        raise InputError(
            "smoothing",
            "resonant frequency",
            f"below the Nyquist frequency {nyquist:g} Hz",
            f"{max(p.body_frequency_Hz, p.hop_frequency_Hz):g} Hz",
        )
    # the level and the two oscillators are independent: F and Q are block diagonal, and each
    # block is the exact discretisation of its own continuous model (Van Loan)
    f = np.zeros((5, 5))
    q = np.zeros((5, 5))
    f[0, 0] = 1.0
    q[0, 0] = p.level_noise_N2_per_s * sample_interval_s
    for block, (f_hz, zeta, sd) in zip(
        (slice(1, 3), slice(3, 5)),
        (
            (p.body_frequency_Hz, p.body_damping_ratio, p.body_sd_N),
            (p.hop_frequency_Hz, p.hop_damping_ratio, p.hop_sd_N),
        ),
        strict=True,
    ):
        f[block, block], q[block, block] = oscillator(f_hz, zeta, sd, sample_interval_s)
    h = np.array([1.0, 1.0, 0.0, 1.0, 0.0])
    return LinearModel("resonant", sample_interval_s, f, h, q, len(PARAMETER_NAMES))


def random_walk_model(name: str, sample_interval_s: float, process_noise: float) -> LinearModel:
    """Local level (``q`` in N^2/s) or local linear trend (N^2/s^3) as a :class:`LinearModel`."""
    from pipeline.smoothing.models import make_model

    m = make_model(name, sample_interval_s, process_noise)
    return LinearModel(
        name, m.sample_interval_s, m.transition, m.observation, m.process_covariance, 1
    )


def stationary_prior(
    model: LinearModel, first_load_N: float, level_sd_N: float
) -> tuple[np.ndarray, np.ndarray]:
    """Prior at the first sample: level ``N(first_load, level_sd^2)``, oscillators stationary.

    For the random-walk models the rate (trend) gets the variance of the level over one second.

    Returns
    -------
    mean : numpy.ndarray, shape (d,)
    covariance : numpy.ndarray, shape (d, d)
    """
    d = model.state_dimension
    mean = np.zeros(d)
    mean[0] = first_load_N
    cov = np.zeros((d, d))
    cov[0, 0] = level_sd_N**2
    if model.name == "resonant":
        osc = slice(1, 5)
        f, q = model.transition[osc, osc], model.process_covariance[osc, osc]
        cov[osc, osc] = scipy.linalg.solve_discrete_lyapunov(f, q)
    elif d == 2:
        cov[1, 1] = level_sd_N**2
    return mean, cov
