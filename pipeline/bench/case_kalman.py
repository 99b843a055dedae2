"""Benchmark: exact fast Kalman filter + RTS smoother against filterpy on one channel.

One wheel-load channel (random-walk load plus white noise, 1 kHz) with a few gaps, including
one at the very start and one at the very end. Both implementations get the same model, noise,
prior and data; the work timed is the filter plus the smoother (no likelihood search), for ours
including what :func:`pipeline.smoothing.estimate.smooth` takes from it: smoothed and filtered
means, their load variances and the log-likelihood (our covariances are stored per segment; the
full (n, d, d) arrays are built only on request and are not timed).

The second part times the smoothing model the stage chooses on most drives: the level + body +
wheel-hop model (five states, :mod:`pipeline.smoothing.resonant`) through the general exact
engine (:func:`pipeline.smoothing.general.kalman_general`) on a 200 Hz channel with gaps, as
cost per sample (us/sample, filter + smoother + likelihood), against filterpy with the same
F/H/Q/R on the first ``reference_samples`` samples (the same data).

The third part times the smooth stage's model fit of one channel (:func:`run_fit`).
"""

from __future__ import annotations

import numpy as np

from pipeline.bench.timing import median_time
from pipeline.smoothing.fast import kalman_fast
from pipeline.smoothing.general import kalman_general
from pipeline.smoothing.models import default_initial_state, make_model
from pipeline.smoothing.reference import kalman_reference
from pipeline.smoothing.resonant import ResonantParameters, resonant_model, stationary_prior

TARGET_RATIO = 1000.0
TARGET_RELATIVE_DIFF = 1e-9


def _channel(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    dt, q = 1e-3, 5e4
    z = 4000.0 + np.cumsum(rng.normal(0.0, np.sqrt(q * dt), n)) + rng.normal(0.0, 20.0, n)
    for fraction, length in [(0.0, 5), (0.25, 100), (0.6, 1000), (0.8, 20)]:
        start = int(fraction * n)
        z[start : start + min(length, n // 20)] = np.nan
    z[-10:] = np.nan
    return z


def _resonant_channel(n: int, dt: float, seed: int = 2) -> np.ndarray:
    """Level random walk + a 1.3 Hz and a 12 Hz resonance (AR(2) through lfilter) + noise."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    z = 4000.0 + np.cumsum(rng.normal(0.0, np.sqrt(2e4 * dt), n))
    for f_hz, zeta, sd in ((1.3, 0.3, 150.0), (12.0, 0.25, 200.0)):
        pole = np.exp((-zeta + 1j * np.sqrt(1 - zeta**2)) * 2 * np.pi * f_hz * dt)
        a = [1.0, -2.0 * pole.real, abs(pole) ** 2]
        part = lfilter([1.0], a, rng.normal(size=n))
        z += sd * part / part.std()
    z += rng.normal(0.0, 3.0, n)
    for fraction, length in [(0.0, 3), (0.3, 1), (0.5, 60), (0.7, 1), (0.9, 1)]:
        start = int(fraction * n)
        z[start : start + length] = np.nan
    return z


def run_resonant(repeats: int = 3, quick: bool = False) -> dict:
    """Cost per sample of the resonant model, and its agreement with filterpy.

    The quick run still takes 20,000 samples: on fewer the transients after the five gaps
    (about 700 samples each, the plain recursion) dominate the cost per sample.
    """
    n = 20_000 if quick else 200_000
    reference_samples = 5_000
    dt, r = 0.005, 9.0
    model = resonant_model(ResonantParameters(2e4, 1.3, 0.3, 150.0, 12.0, 0.25, 200.0), dt)
    z = _resonant_channel(n, dt)
    x0, p0 = stationary_prior(model, float(np.nanmean(z[:20])), 100.0)
    ours_s, ours = median_time(lambda: kalman_general(z, model, r, x0, p0), repeats)
    head = z[:reference_samples]
    baseline_s, ref = median_time(lambda: kalman_reference(head, model, r, x0, p0), 1)
    short = kalman_general(head, model, r, x0, p0)
    diff = float(np.max(np.abs(short.smoothed_mean - ref.smoothed_mean)))
    signal_range = float(np.nanmax(head) - np.nanmin(head))
    return {
        "resonant_n_samples": n,
        "resonant_n_transient": ours.n_transient,
        "resonant_ours_s": ours_s,
        "resonant_us_per_sample": 1e6 * ours_s / n,
        "resonant_baseline_us_per_sample": 1e6 * baseline_s / reference_samples,
        "resonant_ratio": (baseline_s / reference_samples) / (ours_s / n),
        "resonant_relative_diff": diff / signal_range,
    }


def run_fit(repeats: int = 3, quick: bool = False) -> dict:
    """Cost of fitting the three candidate models of one channel (the smooth stage's fit).

    The stage fits on ``fit_max_s`` (120 s) of moving stretches in eight pieces; here eight
    15 s pieces (quick: 4 s) of the resonant channel at 200 Hz, R known. The resonant model is
    fitted on the Whittle likelihood (:mod:`pipeline.smoothing.whittle`) and scored on the
    exact one; the wheel-hop frequency found is reported against the 12 Hz simulated.
    """
    from pipeline.smoothing.channel import CANDIDATES, fit_candidates

    dt, r = 0.005, 9.0
    piece = round((4.0 if quick else 15.0) / dt)
    z = _resonant_channel(8 * (piece + 100), dt, seed=4)
    z[np.isnan(z)] = 4000.0  # the pieces are gap-free
    parts = [slice(i * (piece + 100), i * (piece + 100) + piece) for i in range(8)]
    fit_s, fits = median_time(lambda: fit_candidates(z, dt, r, parts, CANDIDATES), repeats)
    resonant = next(fit for fit in fits if fit.name == "resonant")
    return {
        "fit_n_samples": 8 * piece,
        "fit_s": fit_s,
        "fit_chosen_by_bic": min(fits, key=lambda fit: fit.bic).name,
        "fit_hop_frequency_Hz": resonant.parameters["hop_frequency_Hz"],
        "fit_simulated_hop_frequency_Hz": 12.0,
    }


def run(repeats: int = 3, quick: bool = False) -> dict:
    """Time ours and filterpy side by side (median of repeats); see the module docstring."""
    n = 5_000 if quick else 200_000
    model_name, dt, q, r = "local_level", 1e-3, 5e4, 400.0
    z = _channel(n)
    model = make_model(model_name, dt, q)
    x0, p0 = default_initial_state(z, model, r)

    def ours_run():
        out = kalman_fast(z, model, r, x0, p0)
        _ = out.smoothed_load_variance, out.filtered_load_variance, out.log_likelihood
        return out

    ours_s, ours = median_time(ours_run, max(repeats, 5))
    baseline_s, ref = median_time(
        lambda: kalman_reference(z, model, r, x0, p0), 1 if not quick else repeats
    )
    signal_range = float(np.nanmax(z) - np.nanmin(z))
    diff_mean = float(np.max(np.abs(ours.smoothed_mean[:, 0] - ref.smoothed_mean[:, 0])))
    diff_sd = float(
        np.max(
            np.abs(np.sqrt(ours.smoothed_load_variance) - np.sqrt(ref.smoothed_covariance[:, 0, 0]))
        )
    )
    diff_filtered = float(np.max(np.abs(ours.filtered_mean[:, 0] - ref.filtered_mean[:, 0])))
    max_abs_diff = max(diff_mean, diff_sd, diff_filtered)
    return {
        "case": "kalman",
        "model": model_name,
        "n_samples": n,
        "n_missing": int(np.count_nonzero(np.isnan(z))),
        "ours_s": ours_s,
        "baseline_s": baseline_s,
        "baseline": "filterpy 2.0 KalmanFilter.batch_filter + rts_smoother",
        "ratio": baseline_s / ours_s,
        "target_ratio": TARGET_RATIO,
        "max_abs_diff": max_abs_diff,
        "max_abs_diff_smoothed_N": diff_mean,
        "max_abs_diff_smoothed_sd_N": diff_sd,
        "max_abs_diff_filtered_N": diff_filtered,
        "signal_range": signal_range,
        "relative_diff": max_abs_diff / signal_range,
        "target_relative_diff": TARGET_RELATIVE_DIFF,
        **run_resonant(repeats=repeats, quick=quick),
        **run_fit(repeats=repeats, quick=quick),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2, sort_keys=True))
