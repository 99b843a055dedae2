r"""The road profile of both tracks estimated from the four wheel loads of a drive.

Per section (a block of samples in time, the section plus ``margin_s`` either side):

1. Dynamic loads: each wheel's load minus its mean over the block, N.
2. Hyperparameters by maximum likelihood: the road level ``Gd(n0)`` (m^3) of the prior and the
   load noise variance ``r`` (N^2), maximising the Whittle (frequency-domain) likelihood of the
   block's loads under the model (Nelder-Mead in log space). This is the regularisation of the
   inverse problem chosen from the data.
3. Augmented-state Kalman filter + RTS smoother (:mod:`pipeline.road_estimate.model`) of the
   7-DOF car with the road height under each wheel as a state, at the section's median speed.
4. Front and rear wheels of a track see the same road a wheelbase apart: the rear wheel's
   estimate is placed ``wheelbase_m`` behind the front axle's distance, both are put on a
   regular distance grid and combined with inverse-variance weights (the smoother's per-point
   variances; the combined sd treats the two as independent).
5. The recoverable band (:func:`recoverable_band`) is kept, explicitly: a zero-phase band-pass
   (4th-order Butterworth run forwards and backwards, half amplitude at both edges) between
   ``band_longest_m`` and ``band_shortest_m``. Outside the band the loads do not carry the
   road (long waves: the whole car follows them; short waves: the contact patch averages them,
   the sampling cannot resolve them), so neither the estimate nor any comparison with a survey
   contains them: compare a survey with the estimate only after :func:`band_limit` with the
   same band (the stage does so).
6. Posterior draws (``posterior_samples`` per section): the smoothed heights plus stationary
   draws of the smoother's error, synthesised in the frequency domain from the posterior
   spectral matrix of the same model (:func:`pipeline.road_estimate.model.posterior_error_draws`;
   its per-point variance is the steady smoother covariance), treated the same way as the
   estimate, give the intervals of every derived value (IRI, Gd(n0)) as draw quantiles.

Loads sampled faster than ``max_sample_rate_hz`` are first decimated by the smallest whole
factor that brings them to it or below (anti-alias FIR, zero phase): the band the loads carry
ends far below that Nyquist frequency, and the filter's cost and memory grow with the rate.

Samples below ``min_speed_mps`` are not placed on the distance grid (the car does not move
along the road); a section with too few moving samples gets no estimate.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import scipy.fft
import scipy.ndimage
import scipy.optimize
import scipy.signal
import scipy.sparse

from pipeline.config import RoadEstimateSettings
from pipeline.road.iri import iri
from pipeline.road.psd import (
    ISO8608_N0_CYCLES_PER_M,
    ProfilePsd,
    default_segment_samples,
    fit_iso8608,
    iso8608_class,
)
from pipeline.road.roughness import MEAN_TRACK
from pipeline.road_estimate.model import (
    ROAD,
    AugmentedModel,
    RoadPrior,
    WhittleEigen,
    augmented_model,
    filter_smooth,
    grouped_spectra,
    load_response,
    posterior_error_draws,
    road_psd,
    steady_gains,
    transfer_matrix,
)
from pipeline.road_estimate.uncertainty import (
    ParameterCovariance,
    golden_car_weight,
    iri_sensitivities,
    relative_sd,
)
from pipeline.schema import SECTION_ID, TRACKS
from pipeline.vehicle.parameters import VehicleParameters
from pipeline.vehicle.tyre import contact_length_m, static_deflection_m

#: Wheel columns (FL FR RL RR) of each track: (front, rear).
TRACK_WHEELS: dict[str, tuple[int, int]] = {"left": (0, 2), "right": (1, 3)}
#: Fewest moving samples for a section to be estimated.
MIN_BLOCK_SAMPLES = 2000
#: The ISO 8608 fit of an estimate uses the band moved inside by this factor at both ends, away
#: from the band-pass edges.
FIT_BAND_MARGIN = 1.5
#: Bins per group of the smoothed periodogram in the Whittle likelihood.
WHITTLE_GROUP = 16
#: Butterworth order of the band-pass (run twice: zero phase, half amplitude at the edges).
BAND_ORDER = 4


@dataclass(frozen=True)
class Band:
    """Recoverable wavelength band of one section, m, and the reasons for its edges."""

    shortest_m: float
    longest_m: float
    shortest_reason: str
    longest_reason: str


@dataclass(frozen=True)
class SectionFit:
    """Hyperparameters and model of one section."""

    section_id: int
    speed_mps: float
    gd_n0_m3: float
    noise_sd_N: float
    band: Band
    model: AugmentedModel
    n_samples: int
    #: Relative sd of each track's IRI (left, right, mean) from the car's parameters and the
    #: loads' gains (:mod:`pipeline.road_estimate.uncertainty`); 0 where neither is given.
    parameter_relative_sd: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class RoadEstimate:
    """The estimate of one drive.

    Attributes
    ----------
    distance_m : ndarray, shape (p,)
        Regular grid, drive distance (front axle), m.
    section_id : ndarray of int, shape (p,)
        Section of each point (-1: outside every estimated section).
    height_m, height_sd_m : dict track -> ndarray, shape (p,)
        Band-limited estimate and its sd per point (smoother covariance of the fused heights;
        NaN outside the estimated sections), m.
    samples_m : dict track -> ndarray of float32, shape (s, p)
        Band-limited posterior draws, m.
    fits : list of SectionFit
    lift_off_samples : int
        Samples with a measured wheel load below 5 % of its mean (the linear model does not
        hold there), counted for the quality table.
    slow_samples : int
        Samples inside the blocks not placed on the road (slower than ``min_speed_mps``).
    axle_height_m : dict track -> ndarray, shape (2, p)
        The front and the rear wheel's own estimate of the track (rows 0, 1), band-limited
        the same way (NaN where that wheel did not reach), m: two estimates of one road whose
        errors differ (each wheel's gauge, each axle's parameters), see
        :func:`axle_allowance`.
    height_band_sd_m : dict track -> ndarray, shape (p,)
        The sd of the estimate's error in the recoverable band, per section, m (the
        smoother's per-point sd ``height_sd_m`` is dominated by the long waves outside the
        band, which the band limit removes): the spread of the band-limited posterior draws
        about the band-limited estimate, pooled over the section's points, and, as the IRI's
        allowance (:func:`axle_allowance`), what the posterior cannot see from the
        disagreement ``d`` of the front and the rear wheel's own band-limited estimates:
        ``u^2 / 2 + u^2`` with ``u^2 = mean(d^2) / 2``. The posterior part alone is 5-25 times
        smaller than the real in-band error on the synthetic and the independent drives of
        tests/test_road_estimate.py; with the axle part the two agree within a factor 2.
    """

    distance_m: np.ndarray
    section_id: np.ndarray
    height_m: dict[str, np.ndarray]
    height_sd_m: dict[str, np.ndarray]
    samples_m: dict[str, np.ndarray]
    fits: list[SectionFit]
    lift_off_samples: int
    slow_samples: int
    axle_height_m: dict[str, np.ndarray] = field(default_factory=dict)
    height_band_sd_m: dict[str, np.ndarray] = field(default_factory=dict)


def recoverable_band(
    model: AugmentedModel,
    speed_low_mps: float,
    speed_high_mps: float,
    sample_rate_hz: float,
    contact_m: float,
    settings: RoadEstimateSettings,
) -> Band:
    """The wavelength band the wheel loads carry, m.

    Short edge, the largest of: ``shortest_wavelength_m``; twice the static contact length
    (the patch averages shorter waves); 2.5 load samples at the section's fast speed (the
    band below Nyquist that sampling resolves). Long edge, the smallest of:
    ``longest_wavelength_m``; ``v_low / f_low`` where ``f_low`` is the lowest frequency at which
    the prior road's load spectrum ``|H_ii(f)|^2 Gd(n0) n0^2 v / f^2`` is ``min_snr`` times the
    load noise spectrum ``2 r dt`` (the front wheels' response, the weaker end; long waves move
    the whole car and leave the load); a tenth of the section is not reached by 2000 m sections.
    """
    shortest = {
        "settings": settings.shortest_wavelength_m,
        "contact patch": 2.0 * contact_m,
        "sampling": 2.5 * speed_high_mps / sample_rate_hz,
    }
    short_reason = max(shortest, key=shortest.get)
    f = np.geomspace(0.005, 5.0, 200)
    v = model.speed_mps
    h2 = load_response(model, f)[:, :2].min(axis=1) ** 2
    n0 = ISO8608_N0_CYCLES_PER_M
    road = model.prior.gd_n0_m3 * n0**2 * v / f**2
    noise = 2.0 * model.measurement_variance_N2 * model.sample_interval_s
    seen = h2 * road >= settings.min_snr * noise
    f_low = float(f[np.argmax(seen)]) if seen.any() else float("inf")
    longest = {"settings": settings.longest_wavelength_m, "load noise": speed_low_mps / f_low}
    long_reason = min(longest, key=longest.get)
    return Band(shortest[short_reason], longest[long_reason], short_reason, long_reason)


def band_response(
    frequency_cycles_per_m: np.ndarray, band: Band, contact_m: float = 0.0
) -> np.ndarray:
    """Zero-phase response of :func:`band_limit` at spatial frequencies n (cycles/m).

    ``|B(n)|^2 / sinc(n L)``: ``B`` the 4th-order Butterworth band-pass between
    ``1 / band.longest_m`` and ``1 / band.shortest_m`` (squared: half amplitude at both edges,
    as a forward-backward run), divided inside the band by the line-contact average of length
    ``L = contact_m`` (``sinc(n L) = sin(pi n L) / (pi n L)``; the tyre's static contact averages
    the road it rolls on, and the loads carry that average). Beyond the band the response is
    the Butterworth's alone, so the division never amplifies what the loads cannot see.
    """
    n = np.abs(np.asarray(frequency_cycles_per_m, dtype=float))
    low, high = 1.0 / band.longest_m, 1.0 / band.shortest_m
    with np.errstate(divide="ignore", invalid="ignore"):
        # analogue Butterworth band-pass magnitude squared, bilinear effects avoided
        ratio = np.where(n > 0, (n**2 - low * high) / (n * (high - low)), np.inf)
    response = 1.0 / (1.0 + ratio ** (2 * BAND_ORDER))  # |B|^2: forward and backward
    if contact_m > 0:
        inside = (n >= low) & (n <= high)
        response = np.where(inside, response / np.sinc(n * contact_m), response)
    return response


def band_limit(
    height_m: np.ndarray, interval_m: float, band: Band, contact_m: float = 0.0
) -> np.ndarray:
    """Band-limit a regular profile (or rows of profiles, last axis) with :func:`band_response`.

    Applied in the frequency domain to the profile extended by its mirror image (no jump at the
    ends of the circular transform); ``height_m`` must be finite. The transform of the mirror
    extension ``[h, h[::-1]]`` (length ``2 m``) is the DCT-II of ``h`` at the frequencies
    ``k / (2 m dx)``, and a real even response keeps the extension even, so the filter is a
    DCT-II, a product and a DCT-III of the profile itself: the same result (to rounding) as the
    explicit extension's rfft / irfft, without the doubled complex arrays.
    """
    h = np.asarray(height_m, dtype=float)
    m = h.shape[-1]
    # held at the end value up to a fast transform length (a few samples beyond the data)
    m_fast = m
    while scipy.fft.next_fast_len(2 * m_fast, real=True) != 2 * m_fast:
        m_fast += 1
    padded = np.concatenate([h, np.repeat(h[..., -1:], m_fast - m, axis=-1)], axis=-1)
    n = np.arange(m_fast) / (2 * m_fast * interval_m)
    coefficients = scipy.fft.dct(padded, type=2, axis=-1) * band_response(n, band, contact_m)
    return scipy.fft.idct(coefficients, type=2, axis=-1)[..., :m]


def fit_hyperparameters(
    transfer: np.ndarray,
    unit_prior_psd: np.ndarray,
    spectrum: np.ndarray,
    n: int,
    sample_rate_hz: float,
    noise_floor_N2: float = 1.0,
) -> tuple[float, float]:
    """Maximum-likelihood ``Gd(n0)`` (m^3) and load noise variance ``r`` (N^2) per sample.

    Whittle likelihood of the loads' DFT ``spectrum`` (nf, 4) of ``n`` samples, the
    periodogram averaged over groups of ``WHITTLE_GROUP`` bins; the prior PSD is
    ``Gd(n0) * unit_prior_psd`` (the PSD for Gd(n0) = 1 m^3), the noise PSD ``r / fs``.
    Nelder-Mead on ``(log Gd, log (r - noise_floor_N2))`` from ISO class C and the loads'
    high-frequency level: ``r`` never falls below ``noise_floor_N2`` (the loads' own stated
    variance; smoothed loads have little high-frequency noise left, and a filter that trusts
    them exactly is ill-conditioned).
    """
    likelihood = WhittleEigen(*grouped_spectra(transfer, unit_prior_psd, spectrum, WHITTLE_GROUP))
    top = spectrum[-max(spectrum.shape[0] // 20, 2) :]
    r0 = max(float(np.mean(np.abs(top) ** 2)) / n, 1e-6)

    def cost(theta: np.ndarray) -> float:
        value = likelihood(
            float(np.exp(theta[0])),
            (noise_floor_N2 + float(np.exp(theta[1]))) / sample_rate_hz,
            n,
            sample_rate_hz,
        )
        return -value if np.isfinite(value) else 1e30

    start = np.array([np.log(256e-6), np.log(r0)])
    result = scipy.optimize.minimize(
        cost, start, method="Nelder-Mead", options={"xatol": 0.01, "fatol": 1e-7, "maxiter": 200}
    )
    return float(np.exp(result.x[0])), noise_floor_N2 + float(np.exp(result.x[1]))


def _fast_length_below(n: int) -> int:
    """The largest length <= n that :func:`scipy.fft.next_fast_len` accepts (within 10 %)."""
    for m in range(n, int(0.9 * n), -1):
        if scipy.fft.next_fast_len(m, real=True) == m:
            return m
    return n


def _spline_at(values: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Interpolating cubic B-spline through equally spaced samples, at fractional indices.

    Parameters
    ----------
    values : ndarray, shape (n, ...)
        Samples at indices 0 .. n-1 (equal steps in time: the load samples).
    position : ndarray, shape (p,)
        Fractional sample index of each output point; NaN, or outside ``[0, n - 1]``: NaN out.

    Returns
    -------
    ndarray, shape (p, ...)

    Notes
    -----
    Cubic, not linear: linear interpolation of samples spaced ``d`` apart attenuates a wave of
    length ``lambda`` by ``sinc^2(d / lambda)`` (10 % at 0.6 m from 0.14 m spacing, i.e. at
    100 km/h and 200 Hz); the interpolating cubic spline passes 99 % there. On equal steps its
    coefficients come from one recursive prefilter (:func:`scipy.ndimage.spline_filter1d`,
    mirror ends) and each point from four of them, a local sum: no banded solve per column as
    :class:`scipy.interpolate.CubicSpline` on the distances makes (which cost most of the
    stage's time). Distance along the samples is smooth (the speed changes slowly), so placing
    the grid on the sample index by linear interpolation of the distances moves a point by at
    most ``a dt^2 / 8`` (micrometres).
    """
    n = values.shape[0]
    coefficients = scipy.ndimage.spline_filter1d(values, order=3, axis=0, mode="mirror")
    # mirror-padded: index k of the samples is row k + 1
    padded = np.concatenate(
        [coefficients[1:2], coefficients, coefficients[n - 2 : n - 1], coefficients[n - 3 : n - 2]]
    )
    u = np.asarray(position, dtype=float)
    ok = np.isfinite(u) & (u >= 0.0) & (u <= n - 1)
    out = np.full((u.size, *values.shape[1:]), np.nan)
    base = np.floor(u[ok]).astype(np.int64)
    t = u[ok] - base
    weights = np.column_stack(
        [
            (1.0 - t) ** 3 / 6.0,
            (3.0 * t**3 - 6.0 * t**2 + 4.0) / 6.0,
            (-3.0 * t**3 + 3.0 * t**2 + 3.0 * t + 1.0) / 6.0,
            t**3 / 6.0,
        ]
    )
    # four coefficients per point: a sparse (points x coefficients) product, one pass in C
    columns = base[:, None] + np.arange(4)[None, :]
    rows = np.arange(0, 4 * base.size + 1, 4)
    select = scipy.sparse.csr_matrix(
        (weights.ravel(), columns.ravel(), rows), shape=(base.size, padded.shape[0])
    )
    out[ok] = (select @ padded.reshape(padded.shape[0], -1)).reshape(-1, *values.shape[1:])
    return out


def _fuse(front: np.ndarray, rear: np.ndarray, var_front: float, var_rear: float):
    """Inverse-variance combination where both exist, the one that exists elsewhere."""
    wf, wr = 1.0 / var_front, 1.0 / var_rear
    out = (wf * front + wr * rear) / (wf + wr)
    missing = np.isnan(out)
    if missing.any():
        out[missing] = np.where(np.isfinite(front[missing]), front[missing], rear[missing])
    f0, r0 = (front[:, 0], rear[:, 0]) if front.ndim > 1 else (front, rear)
    both = np.isfinite(f0) & np.isfinite(r0)
    var = np.where(both, 1.0 / (wf + wr), np.where(np.isfinite(f0), var_front, var_rear))
    return out, var


def _parameter_relative_sd(
    vehicle: VehicleParameters,
    frequency_hz: np.ndarray,
    spectrum: np.ndarray,
    unit: AugmentedModel,
    gd_n0_m3: float,
    noise_psd: float,
    speed_mps: float,
    band: Band,
    contact_m: float,
    road_var: np.ndarray,
    parameters: ParameterCovariance | None,
    load_gain_sd: float,
) -> dict[str, float]:
    """Relative sd of each track's IRI (and their mean) from the car and the gains.

    The loads' periodogram and the prior are averaged over the Whittle likelihood's groups of
    bins; the sensitivities (:func:`pipeline.road_estimate.uncertainty.iri_sensitivities`) of a
    track's fused estimate are its wheels' with the fusion weights.
    """
    if parameters is None and not load_gain_sd > 0:
        return {track: 0.0 for track in (*TRACKS, MEAN_TRACK)}
    inner = slice(1, spectrum.shape[0] - 1)
    f, z = frequency_hz[inner], spectrum[inner]
    ng = f.size // WHITTLE_GROUP
    cut = ng * WHITTLE_GROUP
    centre = f[:cut].reshape(ng, WHITTLE_GROUP).mean(axis=1)
    periodogram = (
        (z[:cut, :, None] * np.conj(z[:cut, None, :])).reshape(ng, WHITTLE_GROUP, 4, 4).mean(axis=1)
    )
    n = centre / speed_mps
    weight = golden_car_weight(n) * band_response(n, band, contact_m) ** 2
    sensitivity, correlation = iri_sensitivities(
        vehicle,
        centre,
        gd_n0_m3 * road_psd(unit, centre),
        noise_psd,
        periodogram,
        weight,
        parameters,
        load_gain_sd,
    )
    track_rows = {}
    for track, (front, rear) in TRACK_WHEELS.items():
        wf, wr = 1.0 / road_var[front], 1.0 / road_var[rear]
        track_rows[track] = (wf * sensitivity[front] + wr * sensitivity[rear]) / (wf + wr)
    track_rows[MEAN_TRACK] = 0.5 * (track_rows["left"] + track_rows["right"])
    return {track: relative_sd(row, correlation) for track, row in track_rows.items()}


def estimate_road(
    time_s: np.ndarray,
    distance_m: np.ndarray,
    speed_mps: np.ndarray,
    load_N: np.ndarray,
    sections: pd.DataFrame,
    vehicle: VehicleParameters,
    settings: RoadEstimateSettings,
    load_sd_N: np.ndarray | None = None,
    parameters: ParameterCovariance | None = None,
    load_gain_sd: float = 0.0,
) -> RoadEstimate:
    """Estimate both tracks' profile from the wheel loads (module docstring).

    Parameters
    ----------
    time_s, distance_m, speed_mps : ndarray, shape (n,)
        Uniform time base (s), front-axle distance (m) and speed (m/s) of the load samples.
    load_N : ndarray, shape (n, 4)
        Wheel loads FL FR RL RR (smoothed), N; finite.
    sections : DataFrame
        ``section_id``, ``start_m``, ``end_m``, ``start_index``, ``end_index`` (drive axis).
    vehicle : VehicleParameters
        The car the loads were measured on.
    settings : RoadEstimateSettings
    load_sd_N : ndarray, shape (n, 4), optional
        Stated sd of the loads (the smoother's); their mean variance over a block is the
        floor of the load noise variance (default 1 N^2).
    parameters : ParameterCovariance, optional
        The identified car's parameter sd and correlation, propagated to each section's IRI
        (:func:`pipeline.road_estimate.uncertainty.iri_sensitivities`).
    load_gain_sd : float
        Relative sd of each wheel's dynamic load gain, propagated the same way.

    Returns
    -------
    RoadEstimate
    """
    loads = np.asarray(load_N, dtype=float)
    if loads.ndim != 2 or loads.shape[1] != 4:
        raise ValueError("time, distance, speed (n,) and loads (n, 4) must agree")
    inputs = rate_limited(
        time_s,
        distance_m,
        speed_mps,
        (loads[:, j] for j in range(4)),
        sections,
        settings,
        None if load_sd_N is None else (np.asarray(load_sd_N)[:, j] for j in range(4)),
    )
    return estimate_rate_limited(inputs, vehicle, settings, parameters, load_gain_sd)


@dataclass(frozen=True)
class RateLimited:
    """A drive's loads and time base at the estimate's rate (module docstring).

    Attributes
    ----------
    time_s, distance_m, speed_mps : ndarray, shape (m,)
    load_N : ndarray, shape (m, 4)
        Wheel loads FL FR RL RR, N (decimated where the drive is faster than
        ``max_sample_rate_hz``).
    load_sd_N : ndarray, shape (m, 4), or None
    sections : DataFrame
        The sections with ``start_index`` / ``end_index`` at this rate.
    sample_interval_s : float
    lift_off_samples, slow_samples : int
        Counted at the loads' own rate (:class:`RoadEstimate`).
    """

    time_s: np.ndarray
    distance_m: np.ndarray
    speed_mps: np.ndarray
    load_N: np.ndarray
    load_sd_N: np.ndarray | None
    sections: pd.DataFrame
    sample_interval_s: float
    lift_off_samples: int
    slow_samples: int


def rate_limited(
    time_s: np.ndarray,
    distance_m: np.ndarray,
    speed_mps: np.ndarray,
    load_columns: Iterable[np.ndarray],
    sections: pd.DataFrame,
    settings: RoadEstimateSettings,
    load_sd_columns: Iterable[np.ndarray] | None = None,
) -> RateLimited:
    """The inputs of :func:`estimate_rate_limited`, one wheel's column at a time.

    Parameters
    ----------
    time_s, distance_m, speed_mps : ndarray, shape (n,)
        As :func:`estimate_road`.
    load_columns : iterable of ndarray, shape (n,)
        The four wheels' loads FL FR RL RR, N, finite; taken one at a time (e.g. read from a
        file as they are asked for), so that a long drive's loads are never held at their own
        rate all at once.
    sections : DataFrame
    settings : RoadEstimateSettings
    load_sd_columns : iterable of ndarray, shape (n,), optional
        The four wheels' stated sd, N, the same way.

    Returns
    -------
    RateLimited
        The same values as decimating the (n, 4) table at once.
    """
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(distance_m, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    if x.shape != t.shape or v.shape != t.shape:
        raise ValueError("time, distance, speed (n,) and loads (n, 4) must agree")
    dt = float(np.median(np.diff(t)))
    step = max(int(np.ceil(1.0 / (dt * settings.max_sample_rate_hz) - 1e-9)), 1)

    def at_rate(values: np.ndarray) -> np.ndarray:
        if step == 1:
            return values
        # the band the loads carry lies far below the decimated Nyquist frequency (the short
        # edge is at least 2.5 samples at the fast speed, recoverable_band): an anti-alias FIR
        # run forwards and backwards, then every step-th sample
        return scipy.signal.decimate(values, step, ftype="fir", zero_phase=True)

    lifted = np.zeros(t.size, dtype=bool)
    columns = []
    for wheel, column in enumerate(load_columns):
        load = np.asarray(column, dtype=float)
        if load.shape != t.shape or wheel >= 4:
            raise ValueError("time, distance, speed (n,) and loads (n, 4) must agree")
        if not np.isfinite(load).all():
            raise ValueError("loads must be finite (the smoothed loads are)")
        # the sequential sum of a (n, 4) table's mean over its rows, so that the count is
        # the one of the table (a 1-d mean sums pairwise, a few ulp apart)
        mean = np.cumsum(load)[-1] / load.size
        # counted at the loads' own rate, before any decimation
        lifted |= load < 0.05 * np.abs(mean)
        columns.append(at_rate(load))
        del load, column
    if len(columns) != 4:
        raise ValueError("time, distance, speed (n,) and loads (n, 4) must agree")
    lift_off = int(lifted.sum())
    del lifted
    slow = sum(
        int((v[int(a) : int(b)] < settings.min_speed_mps).sum())
        for a, b in zip(sections["start_index"], sections["end_index"], strict=True)
    )
    loads = np.column_stack(columns)
    del columns
    load_sd = None
    if load_sd_columns is not None:
        load_sd = np.column_stack(
            [np.asarray(column, dtype=float)[::step].copy() for column in load_sd_columns]
        )
    if step > 1:
        t, x, v = t[::step].copy(), x[::step].copy(), v[::step].copy()
        sections = sections.assign(
            start_index=-(-sections["start_index"].astype(np.int64) // step),
            end_index=-(-sections["end_index"].astype(np.int64) // step),
        )
        dt *= step
    return RateLimited(t, x, v, loads, load_sd, sections, dt, lift_off, slow)


def estimate_rate_limited(
    inputs: RateLimited,
    vehicle: VehicleParameters,
    settings: RoadEstimateSettings,
    parameters: ParameterCovariance | None = None,
    load_gain_sd: float = 0.0,
) -> RoadEstimate:
    """:func:`estimate_road` on inputs already at the estimate's rate (:func:`rate_limited`)."""
    t, x, v = inputs.time_s, inputs.distance_m, inputs.speed_mps
    loads, load_sd_N = inputs.load_N, inputs.load_sd_N
    sections, dt = inputs.sections, inputs.sample_interval_s
    lift_off, slow = inputs.lift_off_samples, inputs.slow_samples
    wheelbase = vehicle.wheelbase_m
    contacts = [
        float(
            contact_length_m(
                static_deflection_m(
                    float(vehicle.static_wheel_load_N[0 if axle == "front" else 2]),
                    vehicle.axle(axle).tyre_stiffness_N_per_m,
                ),
                vehicle.axle(axle).tyre_radius_m,
            )
        )
        for axle in ("front", "rear")
    ]
    contact = float(np.mean(contacts))
    dx = settings.grid_interval_m
    origin = float(sections["start_m"].min())
    end = float(sections["end_m"].max())
    grid = origin + dx * np.arange(int(np.floor((end - origin) / dx)) + 1)
    height = {tr: np.full(grid.size, np.nan) for tr in TRACKS}
    sd = {tr: np.full(grid.size, np.nan) for tr in TRACKS}
    # single precision: the draws are the largest arrays of a long drive (2 x 24 values per
    # 5 cm), and their IRI quantiles need no more than 7 digits
    draws = {
        tr: np.full((settings.posterior_samples, grid.size), np.nan, dtype=np.float32)
        for tr in TRACKS
    }
    axle = {tr: np.full((2, grid.size), np.nan) for tr in TRACKS}
    band_sd = {tr: np.full(grid.size, np.nan) for tr in TRACKS}
    section_of = np.full(grid.size, -1, dtype=np.int64)
    fits: list[SectionFit] = []
    rng = np.random.default_rng(settings.seed)
    margin = round(settings.margin_s / dt)
    for row in sections.itertuples(index=False):
        lo = max(int(row.start_index) - margin, 0)
        hi = min(int(row.end_index) + margin, t.size)
        inside = slice(int(row.start_index), int(row.end_index))
        moving_inside = v[inside] >= settings.min_speed_mps
        if moving_inside.sum() < MIN_BLOCK_SAMPLES:
            continue
        block = slice(lo, hi)
        z = loads[block] - loads[block].mean(axis=0)
        vb, xb = v[block], x[block]
        moving = vb >= settings.min_speed_mps
        speed = float(np.median(v[inside][moving_inside]))
        noise_floor = 1.0
        if load_sd_N is not None:
            noise_floor = max(float(np.nanmean(np.asarray(load_sd_N)[block] ** 2)), 1.0)
        n = z.shape[0]
        n_fft = scipy.fft.next_fast_len(n, real=True)
        frequency = np.fft.rfftfreq(n_fft, dt)
        unit = augmented_model(
            vehicle,
            speed,
            dt,
            RoadPrior(1.0, settings.longest_wavelength_m, settings.shortest_wavelength_m),
            1.0,
        )
        transfer = transfer_matrix(unit, frequency)
        unit_psd = road_psd(unit, frequency)
        # ML on the transform of the block itself (no zero padding): its own fast length
        n_ml = _fast_length_below(n)
        f_ml = np.fft.rfftfreq(n_ml, dt)
        spectrum_ml = scipy.fft.rfft(z[:n_ml], axis=0)
        gd, r = fit_hyperparameters(
            transfer_matrix(unit, f_ml),
            road_psd(unit, f_ml),
            spectrum_ml,
            n_ml,
            1.0 / dt,
            noise_floor,
        )
        prior = RoadPrior(gd, settings.longest_wavelength_m, settings.shortest_wavelength_m)
        model = augmented_model(vehicle, speed, dt, prior, r)
        band = recoverable_band(
            model,
            float(np.percentile(v[inside][moving_inside], 5)),
            float(np.percentile(v[inside][moving_inside], 95)),
            1.0 / dt,
            max(contacts),
            settings,
        )
        gains = steady_gains(model)
        _, xs = filter_smooth(model, gains, z)
        road = xs[:, ROAD]  # (nb, 4)
        road_var = np.diag(gains.smoothed_covariance)[ROAD]
        parameter_sd = _parameter_relative_sd(
            vehicle,
            f_ml,
            spectrum_ml,
            unit,
            gd,
            r * dt,
            speed,
            band,
            contact,
            road_var,
            parameters,
            load_gain_sd,
        )
        errors = posterior_error_draws(
            transfer, gd * unit_psd, r * dt, n, 1.0 / dt, rng, settings.posterior_samples
        )
        samples = road[:, :, None] + errors.transpose(1, 2, 0)  # (nb, 4, draws)
        del errors
        # place on the grid: the block's moving samples, extended grid for the band-pass
        xm = xb[moving]
        keep = np.concatenate([[True], np.diff(xm) > 0])
        xm = xm[keep]
        lo_g = int(np.searchsorted(grid, xm[0] - wheelbase))
        hi_g = int(np.searchsorted(grid, xm[-1], side="right"))
        g = grid[lo_g:hi_g]
        mine = (grid >= row.start_m) & (grid < row.end_m)
        mine_local = mine[lo_g:hi_g]
        # one spline through the estimate and its draws; the rear wheel was at x - wheelbase
        values = np.concatenate([road[:, :, None], samples], axis=2)
        values = values[np.flatnonzero(moving)[keep]]
        del samples
        index = np.arange(xm.size, dtype=float)
        # the front wheels (0, 1) at the grid, the rear wheels (2, 3) a wheelbase behind
        at_front = _spline_at(values[:, :2], np.interp(g, xm, index, left=np.nan, right=np.nan))
        at_rear = _spline_at(
            values[:, 2:], np.interp(g + wheelbase, xm, index, left=np.nan, right=np.nan)
        )
        del values
        for track, (front, rear) in TRACK_WHEELS.items():
            both, var = _fuse(
                at_front[:, front], at_rear[:, rear - 2], road_var[front], road_var[rear]
            )
            ok = np.isfinite(both).all(axis=1)
            first, last = int(np.argmax(ok)), int(ok.size - np.argmax(ok[::-1]))
            span = slice(first, last)
            # the fused estimate, its draws, and the front and rear wheel's own estimates
            rows = np.concatenate([both, at_front[:, front, :1], at_rear[:, rear - 2, :1]], axis=1)[
                span
            ]
            finite = np.isfinite(rows)
            filled = rows.T.copy()
            # a gap inside the span (a stop) or an axle's missing end: bridged linearly
            for j in np.flatnonzero(~finite.all(axis=0)):
                ok_j = finite[:, j]
                filled[j] = (
                    np.interp(g[span], g[span][ok_j], rows[ok_j, j]) if ok_j.sum() >= 2 else 0.0
                )
            limited = band_limit(filled - filled.mean(axis=1, keepdims=True), dx, band, contact)
            limited[-2:][~finite[:, -2:].T] = np.nan
            out_idx = np.arange(lo_g, hi_g)[span][mine_local[span]]
            height[track][out_idx] = limited[0, mine_local[span]]
            sd[track][out_idx] = np.sqrt(var[span][mine_local[span]])
            draws[track][:, out_idx] = limited[1:-2, mine_local[span]]
            in_band = limited[1:-2, mine_local[span]] - limited[0, mine_local[span]]
            axles_d = limited[-2, mine_local[span]] - limited[-1, mine_local[span]]
            axles_d = axles_d[np.isfinite(axles_d)]
            beyond = 0.75 * float(np.mean(axles_d**2)) if axles_d.size else 0.0
            band_sd[track][out_idx] = float(np.sqrt(np.mean(in_band**2) + beyond))
            axle[track][:, out_idx] = limited[-2:, mine_local[span]]
            # one track's grid arrays (its draws) are not kept while the other computes its own
            del both, rows, finite, filled, limited, in_band
        # a long drive's block arrays (draws on the samples and on the grid) are not kept
        # while the next section computes its own
        del at_front, at_rear, xs, road
        section_of[mine] = int(row.section_id)
        fits.append(
            SectionFit(
                int(row.section_id),
                speed,
                gd,
                float(np.sqrt(r)),
                band,
                model,
                z.shape[0],
                parameter_sd,
            )
        )
    return RoadEstimate(grid, section_of, height, sd, draws, fits, lift_off, slow, axle, band_sd)


# ---------------------------------------------------------------------------------- roughness
def _iri_ranges(grid: np.ndarray, h: np.ndarray, starts: np.ndarray, ends: np.ndarray):
    """IRI (m/km) of ``[starts, ends)`` from one Golden Car run over the finite points."""
    ok = np.isfinite(h)
    if ok.sum() < 2:
        return np.full(starts.size, np.nan)
    return iri(grid[ok], np.asarray(h[ok], dtype=float)).iri_in_ranges(starts, ends)


def _iri_both(grid, h, starts, ends, i_starts, i_ends):
    """Sections' and intervals' IRI from one run."""
    values = _iri_ranges(
        grid, h, np.concatenate([starts, i_starts]), np.concatenate([ends, i_ends])
    )
    return values[: starts.size], values[starts.size :]


def linear_detrend(segments: np.ndarray) -> np.ndarray:
    """Each row (last axis) minus its least-squares line: ``scipy.signal.detrend(x, type=
    "linear")`` in closed form (an orthogonal projection on 1 and the centred index; scipy's
    solves one least-squares problem per call, most of the time of a 2000 m section's PSD)."""
    x = np.asarray(segments, dtype=float)
    m = x.shape[-1]
    t = np.arange(m) - 0.5 * (m - 1)
    mean = x.mean(axis=-1, keepdims=True)
    slope = (x @ t)[..., None] / float(t @ t) if m > 1 else 0.0
    return x - mean - slope * t


def iso8608_fit_in_band(h: np.ndarray, interval_m: float, band: Band) -> tuple[float, float]:
    """ISO 8608 ``Gd(n0)`` (m^3) and waviness of a band-limited profile, fitted inside the band.

    The fit band is ``[FIT_BAND_MARGIN / longest, 1 / (FIT_BAND_MARGIN shortest)]`` cycles/m,
    away from the band-pass edges; Welch segments as :func:`pipeline.road.psd.displacement_psd`
    (spanning four times the fit band's longest wave, or the profile). ``h`` may be rows of
    profiles (s, p): then arrays of shape (s,) are returned. Non-finite points (the ends of a
    section the loads did not reach) are left out.
    """
    low = FIT_BAND_MARGIN / band.longest_m
    high = 1.0 / (FIT_BAND_MARGIN * band.shortest_m)
    rows = np.atleast_2d(np.asarray(h, dtype=float))
    rows = rows[:, np.isfinite(rows).all(axis=0)]
    nan = np.full(rows.shape[0], np.nan)
    if rows.shape[1] < 8:
        gd, waviness = nan, nan.copy()
    else:
        nperseg = default_segment_samples(rows.shape[1], interval_m, low)
        n, p = scipy.signal.welch(
            rows, fs=1.0 / interval_m, window="hann", nperseg=nperseg, detrend=linear_detrend
        )
        fits = [fit_iso8608(ProfilePsd(n, row, nperseg * interval_m), (low, high)) for row in p]
        gd = np.array([f.gd_n0_m3 for f in fits])
        waviness = np.array([f.waviness for f in fits])
    if np.ndim(h) == 1:
        return float(gd[0]), float(waviness[0])
    return gd, waviness


def axle_disagreement(iri_front: np.ndarray, iri_rear: np.ndarray) -> np.ndarray:
    """``d = (I_f - I_r) / ((I_f + I_r) / 2)``: the relative disagreement of the front and the
    rear wheel's own estimates of one stretch of road (NaN where either is missing)."""
    f, r = np.asarray(iri_front, dtype=float), np.asarray(iri_rear, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(f + r > 0, (f - r) / (0.5 * (f + r)), np.nan)


def axle_allowance(
    d_section: np.ndarray,
    d_interval: np.ndarray,
    interval_section: np.ndarray,
    floor: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Relative sd of the IRI that the posterior cannot see, per section and per interval.

    Each track's road is estimated twice, by its front wheel and by its rear wheel a
    wheelbase later, through different gauges and axle parameters. With each wheel's relative
    error of variance ``u^2``, independent between the wheels, their disagreement ``d``
    (:func:`axle_disagreement`) has variance ``2 u^2``: ``u^2 = mean(d^2) / 2``. The fused
    estimate keeps half of it, ``u^2 / 2``; what the two axles share (the total mass, a tyre
    model wrong for both, lift-off on both, the estimator's own bias, the speed's scale)
    ``d`` cannot see, and is taken as large as one wheel's own error, ``u^2``, but never below
    ``floor^2``: ``shared^2 = max(u^2, floor^2)``. So per section
    ``sd^2 = u^2 / 2 + shared^2`` with ``u^2`` from the section's two tracks or from every
    section and track of the drive, whichever is larger (two values are few); per interval
    ``sd^2 = u_i^2 / 2 + shared^2``, ``u_i^2`` from the section's intervals and tracks (the
    random error of a short stretch is in it) and ``shared^2`` the section's.

    Parameters
    ----------
    d_section : ndarray, shape (k, 2)
        ``d`` per section and track (left, right).
    d_interval : ndarray, shape (m, 2)
        ``d`` per interval and track.
    interval_section : ndarray of int, shape (m,)
        Row of ``d_section`` of each interval.

    Returns
    -------
    sd_section : ndarray, shape (k,)
    sd_interval : ndarray, shape (m,)
    """
    d_section = np.atleast_2d(np.asarray(d_section, dtype=float))
    d_interval = np.asarray(d_interval, dtype=float).reshape(-1, 2)
    drive = np.nanmean(d_section**2) / 2 if np.isfinite(d_section).any() else np.nan
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        own = np.nanmean(d_section**2, axis=1) / 2
        u2 = np.fmax(own, drive)
        u2 = np.where(np.isfinite(u2), u2, 0.0)
        shared2 = np.fmax(u2, floor**2)
        sd_section = np.sqrt(0.5 * u2 + shared2)
        sd_interval = np.zeros(d_interval.shape[0])
        for j in range(d_section.shape[0]):
            mine = interval_section == j
            if mine.any():
                ui2 = np.nanmean(d_interval[mine] ** 2) / 2
                ui2 = ui2 if np.isfinite(ui2) else 0.0
                sd_interval[mine] = np.sqrt(0.5 * ui2 + shared2[j])
    return sd_section, sd_interval


def _interval(
    value: float, draws: np.ndarray, relative_sd: float
) -> tuple[float, float, float, float]:
    """(low, high) of the 95 % interval and the draws' own (low, high), see
    :func:`section_roughness`."""
    q_low, q_high = (float(q) for q in np.nanquantile(draws, [0.025, 0.975]))
    half = 1.96 * relative_sd * abs(value)
    low = value - float(np.hypot(max(value - q_low, 0.0), half))
    high = value + float(np.hypot(max(q_high - value, 0.0), half))
    return low, high, q_low, q_high


def section_roughness(
    estimate: RoadEstimate,
    sections: pd.DataFrame,
    interval_m: float,
    systematic_floor_relative_sd: float = 0.0,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """IRI and ISO 8608 fit per section and track, IRI per interval, with 95 % intervals.

    Per section: ``iri_m_per_km`` of the estimate (one Golden Car run per track over the whole
    estimated profile, as the roughness stage does); ``iri_posterior_low_m_per_km`` /
    ``iri_posterior_high_m_per_km``, the 2.5 / 97.5 % quantiles over the posterior draws;
    ``iri_low_m_per_km`` / ``iri_high_m_per_km``, the 95 % interval: each side's distance from
    the estimate to the draws' quantile combined in quadrature with ``1.96 s IRI``, the
    allowance for what the posterior cannot see: ``s`` the relative sd estimated from the
    disagreement of the front and the rear wheels' own estimates (:func:`axle_allowance`,
    never below ``systematic_floor_relative_sd``); ``iri_front_m_per_km``,
    ``iri_rear_m_per_km`` are those estimates and ``iri_systematic_relative_sd`` is ``s``. The
    intervals' rows carry their own ``s``. Gd(n0) and waviness fitted inside the band
    (:func:`iso8608_fit_in_band`) with the draws' 2.5 / 97.5 % quantiles of Gd(n0); the class of
    the estimate's Gd(n0). Track ``mean``: the mean of the two tracks (draw by draw for its
    interval). Per interval (``interval_m`` from each section's start, the last one shorter):
    the same IRI columns.

    Returns
    -------
    by_section, by_interval : DataFrame
    """
    grid = estimate.distance_m
    dx = float(grid[1] - grid[0])
    fits = {f.section_id: f for f in estimate.fits}
    rows, interval_rows = [], []
    est_rows = sections[sections["section_id"].isin(list(fits))]
    starts = est_rows["start_m"].to_numpy(dtype=float)
    ends = est_rows["end_m"].to_numpy(dtype=float)
    i_starts, i_ends, i_section = [], [], []
    for sid, a, b in zip(est_rows["section_id"], starts, ends, strict=True):
        k = np.arange(a, b - 1e-9, interval_m)
        i_starts += list(k)
        i_ends += list(np.minimum(k + interval_m, b))
        i_section += [int(sid)] * k.size
    i_starts, i_ends = np.asarray(i_starts), np.asarray(i_ends)
    value, draws_iri, value_i, draws_i = {}, {}, {}, {}
    for track in TRACKS:
        h = estimate.height_m[track]
        value[track], value_i[track] = _iri_both(grid, h, starts, ends, i_starts, i_ends)
        runs = [
            _iri_both(grid, s, starts, ends, i_starts, i_ends) for s in estimate.samples_m[track]
        ]
        draws_iri[track] = np.array([r[0] for r in runs])
        draws_i[track] = np.array([r[1] for r in runs])
    axles = {}
    for track in TRACKS:
        if track in estimate.axle_height_m:
            axles[track] = [
                _iri_both(grid, h, starts, ends, i_starts, i_ends)
                for h in estimate.axle_height_m[track]
            ]
        else:
            nan = (np.full(starts.size, np.nan), np.full(i_starts.size, np.nan))
            axles[track] = [nan, nan]
    row_of = {int(sid): j for j, sid in enumerate(est_rows["section_id"])}
    sd_section, sd_interval = axle_allowance(
        np.column_stack([axle_disagreement(axles[t][0][0], axles[t][1][0]) for t in TRACKS]),
        np.column_stack([axle_disagreement(axles[t][0][1], axles[t][1][1]) for t in TRACKS]),
        np.array([row_of[sid] for sid in i_section], dtype=int),
        systematic_floor_relative_sd,
    )
    axles["mean"] = [
        tuple(0.5 * (axles["left"][k][m] + axles["right"][k][m]) for m in (0, 1)) for k in (0, 1)
    ]
    for table in (value, value_i, draws_iri, draws_i):
        table["mean"] = 0.5 * (table["left"] + table["right"])
    for j, sid in enumerate(est_rows["section_id"]):
        fit = fits[int(sid)]
        inside = estimate.section_id == int(sid)
        gds = {}
        for track in TRACKS:
            gd, waviness = iso8608_fit_in_band(estimate.height_m[track][inside], dx, fit.band)
            draw_gd, _ = iso8608_fit_in_band(estimate.samples_m[track][:, inside], dx, fit.band)
            gds[track] = (gd, waviness, draw_gd)
        gds["mean"] = tuple(0.5 * (gds["left"][i] + gds["right"][i]) for i in range(3))
        for track in (*TRACKS, MEAN_TRACK):
            gd, waviness, draw_gd = gds[track]
            parameter_sd = float(fit.parameter_relative_sd.get(track, 0.0))
            total_sd = float(np.hypot(sd_section[j], parameter_sd))
            low, high, q_low, q_high = _interval(
                float(value[track][j]), draws_iri[track][:, j], total_sd
            )
            low_g, high_g = np.nanquantile(draw_gd, [0.025, 0.975])
            rows.append(
                {
                    SECTION_ID: int(sid),
                    "track": track,
                    "start_m": starts[j],
                    "end_m": ends[j],
                    "iri_m_per_km": float(value[track][j]),
                    "iri_low_m_per_km": low,
                    "iri_high_m_per_km": high,
                    "iri_posterior_low_m_per_km": q_low,
                    "iri_posterior_high_m_per_km": q_high,
                    "iri_front_m_per_km": float(axles[track][0][0][j]),
                    "iri_rear_m_per_km": float(axles[track][1][0][j]),
                    "iri_systematic_relative_sd": total_sd,
                    "iri_axle_relative_sd": float(sd_section[j]),
                    "iri_parameter_relative_sd": parameter_sd,
                    "gd_n0_m3": float(gd),
                    "gd_n0_low_m3": float(low_g),
                    "gd_n0_high_m3": float(high_g),
                    "waviness": float(waviness),
                    "iso8608_class": iso8608_class(gd) if np.isfinite(gd) else None,
                    "band_shortest_m": fit.band.shortest_m,
                    "band_longest_m": fit.band.longest_m,
                    "band_shortest_reason": fit.band.shortest_reason,
                    "band_longest_reason": fit.band.longest_reason,
                    "speed_mps": fit.speed_mps,
                    "prior_gd_n0_m3": fit.gd_n0_m3,
                    "load_noise_sd_N": fit.noise_sd_N,
                }
            )
    for i in range(i_starts.size):
        parameter_sds = fits[i_section[i]].parameter_relative_sd
        for track in (*TRACKS, MEAN_TRACK):
            parameter_sd = float(parameter_sds.get(track, 0.0))
            total_sd = float(np.hypot(sd_interval[i], parameter_sd))
            low, high, q_low, q_high = _interval(
                float(value_i[track][i]), draws_i[track][:, i], total_sd
            )
            interval_rows.append(
                {
                    SECTION_ID: i_section[i],
                    "start_m": i_starts[i],
                    "end_m": i_ends[i],
                    "track": track,
                    "iri_m_per_km": float(value_i[track][i]),
                    "iri_low_m_per_km": low,
                    "iri_high_m_per_km": high,
                    "iri_posterior_low_m_per_km": q_low,
                    "iri_posterior_high_m_per_km": q_high,
                    "iri_systematic_relative_sd": total_sd,
                    "iri_axle_relative_sd": float(sd_interval[i]),
                    "iri_parameter_relative_sd": parameter_sd,
                }
            )
    return pd.DataFrame(rows), pd.DataFrame(interval_rows)
