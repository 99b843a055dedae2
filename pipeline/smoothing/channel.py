"""Smoothing policy for one wheel-load channel: noise, model choice, spikes, never worse.

Steps (every number that decides something goes to the quality table, see
:func:`pipeline.smoothing.drive.smooth_loads`):

1. **Measurement noise** R from the standstill samples with their settling transients left out,
   cross-checked against the PSD floor of the moving signal (:mod:`pipeline.smoothing.noise`).
2. **Gross spikes** are pre-screened with a local quadratic fit
   (:func:`pipeline.smoothing.spikes.residual_spike_mask`) only to keep them out of the fit.
3. **Models** fitted by maximum likelihood with R fixed, on gap-free moving stretches spread
   over the drive (:func:`fit_pieces`, ``fit_max_s`` in all): the local level and the local
   linear trend (one process noise each, bounded Brent search) and the level + body +
   wheel-hop model (:mod:`pipeline.smoothing.resonant`; seven parameters, L-BFGS-B on their
   logarithms, started from the PSD peaks and from the local level's solution). The prior of
   each stretch is the steady prior covariance, so its likelihood is exact for that prior and
   is one ``lfilter``
   (:func:`pipeline.smoothing.general.steady_log_likelihood`).
   Each model's log-likelihood of the same pieces gives its AIC/BIC; the smallest wins. The
   chosen model then runs the exact filter/smoother over the whole record, gaps included
   (:func:`pipeline.smoothing.general.kalman_general`).
4. **Spikes**: with the chosen model, samples whose standardised leave-one-out residual
   (auxiliary residual) exceeds ``spike_threshold`` are flagged, the largest of each cluster
   per pass, treated as missing and the smoother rerun, until none is left. The threshold is in
   units of the model's own residual sd: it follows the channel's noise and dynamics, and a
   wheel-hop peak the model predicts is no outlier.
5. **Never worse**: the leave-one-out residuals ``e_k`` of the final pass give, per sample, an
   unbiased estimate ``e_k^2 - R`` of the error of the model's interpolation; with the
   smoother's weight ``w_k`` on it the expected error variance of the smoothed load is
   ``w_k^2 (e_k^2 - R) + (1 - w_k)^2 R``. If its mean is not below R (the raw sample's error),
   the smoother would make the channel worse and the calibrated loads pass through.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.signal import welch

from pipeline.errors import InputError
from pipeline.smoothing.general import (
    GeneralOutput,
    kalman_general,
    steady_log_likelihood_pieces,
)
from pipeline.smoothing.noise import NoiseEstimate, estimate_noise
from pipeline.smoothing.resonant import (
    PARAMETER_NAMES,
    LinearModel,
    ResonantParameters,
    random_walk_model,
    resonant_model,
    stationary_prior,
)
from pipeline.smoothing.spikes import MAD_TO_SD, residual_spike_mask
from pipeline.smoothing.whittle import periodograms, whittle_objective

CANDIDATES: tuple[str, ...] = ("local_level", "local_linear_trend", "resonant")
#: Observed samples left out of every model's log-likelihood (the largest state dimension).
LIKELIHOOD_SKIP = 5
_MAX_SPIKE_PASSES = 10
#: Lowest level noise of the resonant fit, relative to the data's own scale.
LEVEL_FLOOR = 1e-6
#: Window of the auxiliary residual's local spread, s.
LOCAL_SCALE_S = 1.0
#: Samples whose local scale is taken at once (bounded temporaries).
_SCALE_CHUNK = 4096


@dataclass(frozen=True)
class ChannelSettings:
    """What :func:`smooth_channel` needs (a subset of the stage's smoothing settings).

    Attributes
    ----------
    model : str
        ``"auto"`` (chosen by ``criterion``) or one of :data:`CANDIDATES`.
    criterion : str
        ``"bic"`` or ``"aic"``.
    spike_threshold : float
        Auxiliary-residual threshold, model sd.
    spike_window_s : float
        Candidates closer than this are one disturbance (one flag per pass); also the
        pre-screen's fit length.
    prescreen_threshold : float
        Pre-screen threshold (robust residual sd of the local quadratic fit).
    settle_s, leave_s : float
        Left out at the start and end of each stop for the noise estimate, s.
    noise_band : (float, float)
        PSD band of the moving noise estimate, fractions of Nyquist.
    fit_max_s : float
        Longest stretch the models are fitted on, s.
    """

    model: str = "auto"
    criterion: str = "bic"
    spike_threshold: float = 6.0
    spike_window_s: float = 0.05
    prescreen_threshold: float = 12.0
    settle_s: float = 2.0
    leave_s: float = 0.5
    noise_band: tuple[float, float] = (0.7, 0.95)
    fit_max_s: float = 120.0


@dataclass(frozen=True)
class FittedModel:
    """One candidate after its fit: name, parameters, whole-record likelihood and criteria."""

    name: str
    model: LinearModel
    parameters: dict[str, float]
    log_likelihood: float
    n_likelihood: int
    aic: float
    bic: float


@dataclass(frozen=True)
class ChannelResult:
    """Smoothed channel and everything the quality table reports.

    Attributes
    ----------
    smoothed_N, smoothed_sd_N : numpy.ndarray, shape (n,)
        The output (the calibrated load and its noise sd if passed through).
    noise : NoiseEstimate
    fits : list of FittedModel
        Every candidate fitted, the chosen one first.
    chosen : str
    spike_index : numpy.ndarray of int
        Flagged samples.
    spike_size_N : numpy.ndarray
        Their size: the load minus the model's interpolation from the other samples, N.
    spike_score : numpy.ndarray
        Their auxiliary residual, model sd.
    error_ratio : float
        Expected error variance of the smoothed load over R (step 5); < 1 means it helps.
    passed_through : bool
        True if the calibrated loads were passed through (``error_ratio >= 1``).
    prescreened : numpy.ndarray of bool, shape (n,)
        Samples kept out of the fit by the pre-screen.
    """

    smoothed_N: np.ndarray
    smoothed_sd_N: np.ndarray
    noise: NoiseEstimate
    fits: list[FittedModel]
    chosen: str
    spike_index: np.ndarray
    spike_size_N: np.ndarray
    spike_score: np.ndarray
    error_ratio: float
    passed_through: bool
    prescreened: np.ndarray
    output: GeneralOutput | None = field(default=None, repr=False)


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    if edges.size == 0:
        return 0, 0
    lengths = edges[1::2] - edges[::2]
    i = int(np.argmax(lengths))
    return int(edges[2 * i]), int(edges[2 * i + 1])


def _peak_frequency(z: np.ndarray, dt: float, low: float, high: float) -> float:
    fs = 1.0 / dt
    nperseg = min(z.size, round(10.0 * fs))
    f, psd = welch(z - np.mean(z), fs=fs, nperseg=nperseg, detrend="linear")
    band = (f >= low) & (f <= high)
    if not band.any():
        return float(np.sqrt(low * high))
    # PSD times frequency^2 flattens the level's 1/f^2 so that a resonance stands out
    return float(f[band][np.argmax(psd[band] * f[band] ** 2)])


def fit_resonant(
    pieces: list[np.ndarray],
    sample_interval_s: float,
    r: float,
    level_start: float | None = None,
    warm_start: ResonantParameters | None = None,
) -> tuple[ResonantParameters, float]:
    """Parameters of the resonant model on gap-free stretches (R fixed); (params, loglik).

    The parameters maximise the Whittle likelihood of the stretches' differences
    (:mod:`pipeline.smoothing.whittle`; L-BFGS-B on their logarithms), then the level noise
    alone the exact likelihood (bounded Brent search); the log-likelihood returned is the
    exact one, the sum over the stretches, each under the steady prior.

    Bounds: body 0.4-4 Hz, wheel-hop 4 Hz to min(30 Hz, 0.4 fs), damping ratios 0.02-1.5,
    oscillator sd and level noise over eight decades around the data's own scale. Started from
    the PSD peaks; with ``level_start`` (the local level's q) also from a level-dominated
    point (the local level is nearly nested in this model), and with ``warm_start`` (another
    wheel's optimum) from there; the best optimum is kept.
    """
    dt = sample_interval_s
    z = np.concatenate(pieces)
    fs = 1.0 / dt
    hop_high = min(30.0, 0.4 * fs)
    if hop_high <= 4.5:
        raise InputError("smoothing", "sample rate", "at least 25 Hz", f"{fs:g} Hz")
    spread = float(np.std(np.diff(z))) / np.sqrt(2.0) + 1e-9
    total = float(np.std(z)) + spread
    block = max(1, round(1.0 / dt))
    means = np.add.reduceat(z, np.arange(0, z.size, block)) / block
    level_q = max(float(np.var(np.diff(means[:-1]))) if means.size > 3 else 0.0, r) / 1.0
    start = ResonantParameters(
        level_noise_N2_per_s=level_q,
        body_frequency_Hz=_peak_frequency(z, dt, 0.5, 3.0),
        body_damping_ratio=0.3,
        body_sd_N=0.5 * total,
        hop_frequency_Hz=_peak_frequency(z, dt, 6.0, hop_high),
        hop_damping_ratio=0.3,
        hop_sd_N=0.5 * total,
    )
    lower = np.array([level_q * LEVEL_FLOOR, 0.4, 0.02, total * 1e-4, 4.0, 0.02, total * 1e-4])
    upper = np.array([level_q * 1e4, 4.0, 1.5, total * 10.0, hop_high, 1.5, total * 10.0])
    candidates = [start.as_vector()]
    if level_start is not None and level_start > 0:
        alternative = start.as_vector()
        alternative[0] = level_start
        alternative[[3, 6]] = 0.05 * total
        lower[0] = min(lower[0], LEVEL_FLOOR * 1e3 * level_start)
        upper[0] = max(upper[0], 1e3 * level_start)
        candidates.append(alternative)
    if warm_start is not None:
        candidates.append(warm_start.as_vector())
    data = periodograms(pieces)

    def objective(theta: np.ndarray) -> float:
        params = ResonantParameters.from_vector(np.exp(theta))
        value = whittle_objective(params, dt, r, data)
        return value if np.isfinite(value) else 1e3

    best = None
    bounds = list(zip(np.log(lower), np.log(upper), strict=True))
    for vector in candidates:
        theta = np.log(np.clip(vector, lower * 1.0001, upper / 1.0001))
        found = minimize(
            objective,
            theta,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": 200, "ftol": 1e-10},
        )
        if best is None or found.fun < best.fun:
            best = found
    # the Whittle likelihood leaves out frequency 0 and sees the level's random walk only in
    # the stretches' few lowest frequencies: its level noise is refined on the exact likelihood
    vector = np.exp(best.x)

    def exact(log_q: float) -> float:
        vector[0] = np.exp(log_q)
        model = resonant_model(ResonantParameters.from_vector(vector), dt)
        return -steady_log_likelihood_pieces(pieces, model, r, skip=LIKELIHOOD_SKIP)

    found = minimize_scalar(
        exact,
        bounds=(np.log(lower[0]), np.log(upper[0])),
        method="bounded",
        options={"xatol": 1e-3},
    )
    vector[0] = np.exp(found.x)
    return ResonantParameters.from_vector(vector), -float(found.fun)


def fit_random_walk(
    pieces: list[np.ndarray], name: str, sample_interval_s: float, r: float
) -> tuple[float, float]:
    """ML process noise of the local level or trend on the stretches (R fixed); (q, loglik).

    Bounded Brent search on ``log q`` over 25 decades below a moment scale
    (which bounds q from above) of the exact steady-prior likelihood of the stretches, the
    score used for the model choice.
    """
    dt = sample_interval_s
    order = 1 if name == "local_level" else 2
    differences = np.concatenate([np.diff(piece, n=order) for piece in pieces])
    variance = max(float(np.var(differences)) if differences.size > 1 else 1.0, 1e-12)
    # var(diff z) / dt resp. 1.5 var(diff^2 z) / dt^3: more than the differences can carry
    scale = variance / dt if order == 1 else 1.5 * variance / dt**3
    low, high = np.log(scale) - 25.0 * np.log(10.0), np.log(scale) + np.log(10.0)

    def negative(log_q: float) -> float:
        model = random_walk_model(name, dt, float(np.exp(log_q)))
        return -steady_log_likelihood_pieces(pieces, model, r, skip=LIKELIHOOD_SKIP)

    found = minimize_scalar(negative, bounds=(low, high), method="bounded", options={"xatol": 1e-4})
    return float(np.exp(found.x)), -float(found.fun)


def fit_pieces(
    z: np.ndarray, moving: np.ndarray, dt: float, fit_max_s: float, n_pieces: int = 8
) -> list[slice]:
    """Gap-free moving stretches spread over the drive, ``fit_max_s`` in all.

    The record is cut into ``n_pieces`` equal parts and the longest gap-free moving run of each
    (at most ``fit_max_s / n_pieces``, from its middle) is taken, so that the fit sees the
    drive's smooth and rough roads alike (a model fitted to one calm minute is overconfident
    on the rough ones).
    """
    usable = np.asarray(moving, dtype=bool) & np.isfinite(z)
    if np.count_nonzero(usable) < LIKELIHOOD_SKIP + 50:
        usable = np.isfinite(z)
    cap = max(round(fit_max_s / dt / n_pieces), 50)
    bounds = np.linspace(0, z.size, n_pieces + 1).astype(int)
    out = []
    for lo, hi in itertools.pairwise(bounds):
        start, stop = _longest_run(usable[lo:hi])
        if stop - start < LIKELIHOOD_SKIP + 50:
            continue
        length = min(stop - start, cap)
        first = lo + (start + stop) // 2 - length // 2
        out.append(slice(first, first + length))
    if not out:
        start, stop = _longest_run(usable)
        out.append(slice(start, stop))
    return out


def fit_candidates(
    z: np.ndarray,
    sample_interval_s: float,
    r: float,
    parts: list[slice],
    names: tuple[str, ...],
    warm_start: ResonantParameters | None = None,
) -> list[FittedModel]:
    """Fit every model in ``names`` on ``z[parts]`` and score it there (AIC, BIC).

    The score is the steady-prior likelihood of the same pieces for every model
    (:func:`pipeline.smoothing.general.steady_log_likelihood_pieces`); the pieces span the
    drive, and one likelihood of 120 s costs one ``lfilter`` instead of a pass over the record.
    """
    pieces = [z[part] for part in parts]
    fits = []
    level_q = None
    for name in names:
        if name == "resonant":
            params, loglik = fit_resonant(
                pieces, sample_interval_s, r, level_start=level_q, warm_start=warm_start
            )
            model = resonant_model(params, sample_interval_s)
            parameters = {key: float(getattr(params, key)) for key in PARAMETER_NAMES}
        else:
            q, loglik = fit_random_walk(pieces, name, sample_interval_s, r)
            model = random_walk_model(name, sample_interval_s, q)
            if name == "local_level":
                level_q = q
            unit = "N2_per_s" if name == "local_level" else "N2_per_s3"
            parameters = {f"process_noise_{unit}": q}
        n_used = sum(piece.size - LIKELIHOOD_SKIP for piece in pieces)
        k = model.n_parameters
        aic = 2.0 * k - 2.0 * loglik
        bic = k * np.log(n_used) - 2.0 * loglik
        fits.append(FittedModel(name, model, parameters, loglik, n_used, aic, bic))
    return fits


def detect_spikes(
    z: np.ndarray,
    model: LinearModel,
    r: float,
    threshold: float,
    window: int,
    scale_window: int,
    states: bool = True,
    overwrite: bool = False,
) -> tuple[GeneralOutput, np.ndarray, np.ndarray, np.ndarray]:
    """Flag outliers by their auxiliary residual (module docstring, step 4).

    The auxiliary residual is N(0, 1) where the model fits; on a stretch of road rougher than
    the drive's average (the model is fitted to the whole drive) its spread grows, so it is
    divided by its own robust spread over ``scale_window`` samples when that exceeds one.

    Returns the smoother output with the flagged samples missing (with its state means only
    if ``states``), their indices, sizes (N) and scores (model sd). With ``overwrite``, the
    flagged samples are set missing in ``z`` itself (no copy of a long record).
    """
    work = z if overwrite else z.copy()
    prior_sd = 10.0 * (float(np.nanstd(z)) + np.sqrt(r))
    first = float(z[np.isfinite(z)][0])
    x0, p0 = stationary_prior(model, first, prior_sd)
    index, size, score = [], [], []
    cache: dict = {}

    def filtered():
        return kalman_general(
            work,
            model,
            r,
            x0,
            p0,
            skip=LIKELIHOOD_SKIP,
            transient_cache=cache,
            states=states,
            filter_moments=states,
        )

    for _ in range(_MAX_SPIKE_PASSES):
        out = None  # the previous pass's output (~130 bytes per sample) freed before the next
        out = filtered()
        residual, variance = out.leave_one_out(work)
        aux = np.abs(residual) / np.sqrt(variance)
        # the local scale is at least one, so only samples beyond the threshold before the
        # scaling can be beyond it after: the rolling median is taken at those alone
        above = np.flatnonzero(aux > threshold)
        scaled = aux[above] / local_scale(aux, scale_window, above)
        keep = np.isfinite(scaled) & (scaled > threshold)
        found, found_score = above[keep], scaled[keep]
        found_size = residual[found]
        del residual, variance, aux  # a long record's arrays, not kept into the next pass
        if not found.size:
            break
        for members in spike_clusters(found, window):
            # the largest score of each cluster, the first of equal ones
            j = members[int(np.argmax(found_score[members]))]
            index.append(int(found[j]))
            size.append(float(found_size[j]))
            score.append(float(found_score[j]))
            work[found[j]] = np.nan
    else:
        out = None
        out = filtered()
    order = np.argsort(index)
    return (
        out,
        np.asarray(index, dtype=int)[order],
        np.asarray(size)[order],
        np.asarray(score)[order],
    )


def spike_clusters(index: np.ndarray, window: int) -> list[np.ndarray]:
    """Positions in ``index`` (sorted sample indices) grouped into one disturbance each.

    Two candidates belong to one cluster when their windows of ``window`` samples (odd)
    centred on them touch or overlap, i.e. they are at most ``window`` samples apart: the runs
    of ``np.convolve(candidate, np.ones(window), "same") > 0`` over the whole record, found
    from the candidates alone.
    """
    if index.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(index) > window) + 1
    return np.split(np.arange(index.size), breaks)


def local_scale(values: np.ndarray, window: int, at: np.ndarray | None = None) -> np.ndarray:
    """``max(1, 1.4826 * rolling median |values|)`` over a centred window (NaN ignored).

    The window of sample ``i`` is ``[i - window + 1 + (window - 1) // 2, i + (window - 1) // 2]``
    clipped to the record (pandas' centred rolling window with ``min_periods=1``; tested to be
    bit-identical to it). With ``at`` (sample indices), only those samples' values, shape
    ``(at.size,)``: a median over ``window`` samples each, not a pass over the record.
    """
    if at is None:
        import pandas as pd

        spread = pd.Series(np.abs(values)).rolling(window, center=True, min_periods=1).median()
        return np.maximum(MAD_TO_SD * spread.to_numpy(), 1.0)
    from numpy.lib.stride_tricks import sliding_window_view

    at = np.asarray(at, dtype=np.intp)
    out = np.empty(at.size)
    if at.size == 0:
        return out
    after = (window - 1) // 2
    before = window - 1 - after
    magnitude = np.abs(np.asarray(values, dtype=float))
    padded = np.concatenate([np.full(before, np.nan), magnitude, np.full(after, np.nan)])
    rows = sliding_window_view(padded, window)
    for start in range(0, at.size, _SCALE_CHUNK):
        part = at[start : start + _SCALE_CHUNK]
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN window: NaN, as pandas
            spread = np.nanmedian(rows[part], axis=1)
        out[start : start + part.size] = np.maximum(MAD_TO_SD * spread, 1.0)
    return out


def expected_error_ratio(out: GeneralOutput, z: np.ndarray, use: np.ndarray) -> float:
    """Mean expected error variance of the smoothed load over R (module docstring, step 5)."""
    r = out.measurement_variance_N2
    residual, variance = out.leave_one_out(z)
    ok = use & np.isfinite(residual)
    if not ok.any():
        return float("nan")
    # weight^2 (e^2 - R) + (1 - weight)^2 R, in place (the same operations as written out,
    # a few temporaries of a long record instead of a dozen)
    claimed = variance[ok]
    del variance
    claimed -= r  # the model's error variance of its interpolation
    weight = np.add(r, claimed, out=claimed)
    np.divide(r, weight, out=weight)  # the smoother's weight on the interpolation
    error = residual[ok]
    del residual
    np.square(error, out=error)
    error -= r
    error *= np.square(weight)
    np.subtract(1.0, weight, out=weight)
    np.square(weight, out=weight)
    weight *= r
    error += weight
    return float(np.mean(error) / r)


def smooth_channel(
    load_N: np.ndarray,
    sample_interval_s: float,
    standstill: np.ndarray,
    missing: np.ndarray,
    settings: ChannelSettings,
    warm_start: ResonantParameters | None = None,
    keep_output: bool = True,
) -> ChannelResult:
    """Smooth one wheel-load channel (module docstring).

    Parameters
    ----------
    load_N : numpy.ndarray, shape (n,)
        Calibrated load, N (NaN = missing).
    sample_interval_s : float
    standstill : numpy.ndarray of bool, shape (n,)
        True while the car stands still.
    missing : numpy.ndarray of bool, shape (n,)
        Samples already known to be bad (empty, frozen), treated as missing.
    settings : ChannelSettings
    warm_start : ResonantParameters, optional
        An extra start of the resonant model's fit (another wheel's optimum, which shares
        the car and the road).
    keep_output : bool
        False: the result carries no filter/smoother output (``output`` None), and the
        smoother keeps no state means meanwhile (the memory of a long record).

    Raises
    ------
    InputError
        For an unknown model or criterion, or a channel with no usable noise estimate.
    """
    if settings.model != "auto" and settings.model not in CANDIDATES:
        raise InputError(
            "smoothing", "model", "auto or " + ", ".join(CANDIDATES), repr(settings.model)
        )
    if settings.criterion not in ("aic", "bic"):
        raise InputError("smoothing", "criterion", "aic or bic", repr(settings.criterion))
    dt = float(sample_interval_s)
    z = np.where(np.asarray(missing, dtype=bool), np.nan, np.asarray(load_N, dtype=float))
    if np.count_nonzero(np.isfinite(z)) < 100:
        raise InputError(
            "smoothing",
            "load",
            "at least 100 finite samples",
            str(np.count_nonzero(np.isfinite(z))),
        )
    window = max(5, 2 * round(settings.spike_window_s / dt / 2) + 1)
    prescreen = residual_spike_mask(z, window=window, threshold=settings.prescreen_threshold)
    screened = np.where(prescreen, np.nan, z)
    noise = estimate_noise(
        screened,
        standstill,
        dt,
        settle_s=settings.settle_s,
        leave_s=settings.leave_s,
        band=settings.noise_band,
    )
    if not (np.isfinite(noise.used_sd_N) and noise.used_sd_N > 0):
        raise InputError(
            "smoothing",
            "measurement noise",
            "a standstill of a few seconds or a moving stretch of a few seconds",
            "neither",
        )
    r = noise.used_sd_N**2
    names = CANDIDATES if settings.model == "auto" else (settings.model,)
    parts = fit_pieces(screened, ~np.asarray(standstill, dtype=bool), dt, settings.fit_max_s)
    fits = fit_candidates(screened, dt, r, parts, names, warm_start=warm_start)
    del screened
    fits.sort(key=lambda fit: getattr(fit, settings.criterion))
    best = fits[0]
    scale_window = max(window, round(LOCAL_SCALE_S / dt))
    # z is this function's own array: the spike search sets the spikes missing in it
    out, index, size, score = detect_spikes(
        z,
        best.model,
        r,
        settings.spike_threshold,
        window,
        scale_window,
        states=keep_output,
        overwrite=True,
    )
    work = z
    ratio = expected_error_ratio(out, work, ~np.asarray(standstill, dtype=bool))
    passed = not (np.isfinite(ratio) and ratio < 1.0)
    if passed:
        # the raw samples kept; missing ones and spikes bridged by the smoother
        keep = np.isfinite(work)
        smoothed = np.where(keep, work, out.smoothed_load_N)
        sd = np.where(
            keep, noise.used_sd_N, np.sqrt(np.maximum(out.smoothed_load_variance_N2, 0.0))
        )
    else:
        smoothed = out.smoothed_load_N
        sd = np.sqrt(np.maximum(out.smoothed_load_variance_N2, 0.0))
    return ChannelResult(
        smoothed_N=smoothed,
        smoothed_sd_N=sd,
        noise=noise,
        fits=fits,
        chosen=best.name,
        spike_index=index,
        spike_size_N=size,
        spike_score=score,
        error_ratio=ratio,
        passed_through=passed,
        prescreened=prescreen,
        output=out if keep_output else None,
    )


def resonant_parameters(result: ChannelResult) -> ResonantParameters | None:
    """The resonant model's fitted parameters in ``result`` (chosen or not), None if unfitted."""
    for fit in result.fits:
        if fit.name == "resonant":
            return ResonantParameters(**fit.parameters)
    return None
