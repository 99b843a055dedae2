"""Measurement noise of one load channel, estimated twice: at rest and from the moving signal.

* **Standstill**: the car stands still (speed below a limit for at least a second). The first
  ``settle_s`` of each stop (the body still rocking after braking, the brake released) and the
  last ``leave_s`` (pulling away) are left out. The noise sd is the robust spread of the first
  differences, ``1.4826 MAD(diff z) / sqrt(2)``, pooled over the stops: differences remove the
  stop's level, a slow drift and what is left of the settling oscillation (a 1.5 Hz swing of
  amplitude A contributes ``2 pi 1.5 A / 200`` per sample at 200 Hz); the median ignores spikes.
* **Moving**: the noise floor of the moving signal above the load's bandwidth. The one-sided
  Welch PSD of white noise of sd s is flat at ``2 s^2 / fs``; the median PSD over
  ``[band_low, band_high]`` of the Nyquist frequency (default 0.7-0.95) gives ``s``. Real load
  content in that band (a rough road at high speed, no anti-alias filter) makes this estimate
  too high, which is why it is a cross-check and the standstill estimate is used when there is
  enough of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import welch

from pipeline.smoothing.spikes import MAD_TO_SD

#: Below this many usable standstill differences the moving estimate is used.
MIN_STANDSTILL_DIFFERENCES = 100


@dataclass(frozen=True)
class NoiseEstimate:
    """Both estimates of the measurement-noise sd and the one used (N; NaN = not available).

    Attributes
    ----------
    standstill_sd_N : float
    moving_sd_N : float
    used_sd_N : float
    source : str
        ``"standstill"`` or ``"moving"``.
    n_standstill : int
        Standstill differences used.
    n_moving : int
        Moving samples in the PSD.
    ratio : float
        max/min of the two estimates (NaN if one is missing).
    """

    standstill_sd_N: float
    moving_sd_N: float
    used_sd_N: float
    source: str
    n_standstill: int
    n_moving: int
    ratio: float


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def standstill_noise_sd(
    load_N: np.ndarray,
    standstill: np.ndarray,
    sample_interval_s: float,
    *,
    settle_s: float = 2.0,
    leave_s: float = 0.5,
) -> tuple[float, int]:
    """Robust noise sd from the standstill samples (module docstring); (sd_N, n_differences)."""
    z = np.asarray(load_N, dtype=float)
    settle = round(settle_s / sample_interval_s)
    leave = round(leave_s / sample_interval_s)
    steps = []
    for start, stop in _runs(np.asarray(standstill, dtype=bool)):
        part = z[start + settle : stop - leave]
        if part.size > 2:
            d = np.diff(part)
            steps.append(d[np.isfinite(d)])
    values = np.concatenate(steps) if steps else np.zeros(0)
    if values.size < MIN_STANDSTILL_DIFFERENCES:
        return float("nan"), int(values.size)
    mad = float(np.median(np.abs(values - np.median(values))))
    return MAD_TO_SD * mad / np.sqrt(2.0), int(values.size)


def moving_noise_sd(
    load_N: np.ndarray,
    moving: np.ndarray,
    sample_interval_s: float,
    *,
    band: tuple[float, float] = (0.7, 0.95),
    segment_s: float = 2.56,
) -> tuple[float, int]:
    """Noise sd from the PSD floor of the moving signal (module docstring); (sd_N, n_samples).

    The PSD is averaged over every gap-free moving stretch at least one segment long,
    linearly detrended per segment.
    """
    z = np.asarray(load_N, dtype=float)
    fs = 1.0 / sample_interval_s
    length = max(16, round(segment_s * fs))
    usable = np.asarray(moving, dtype=bool) & np.isfinite(z)
    total, weight, count = None, 0, 0
    frequencies = None
    for start, stop in _runs(usable):
        if stop - start < length:
            continue
        frequencies, psd = welch(z[start:stop], fs=fs, nperseg=length, detrend="linear")
        segments = 1 + (stop - start - length) // (length // 2)
        total = psd * segments if total is None else total + psd * segments
        weight += segments
        count += stop - start
    if total is None:
        return float("nan"), 0
    nyquist = 0.5 * fs
    in_band = (frequencies >= band[0] * nyquist) & (frequencies <= band[1] * nyquist)
    floor = float(np.median(total[in_band] / weight))
    return float(np.sqrt(floor * fs / 2.0)), count


def estimate_noise(
    load_N: np.ndarray,
    standstill: np.ndarray,
    sample_interval_s: float,
    *,
    settle_s: float = 2.0,
    leave_s: float = 0.5,
    band: tuple[float, float] = (0.7, 0.95),
) -> NoiseEstimate:
    """Both estimates and the one used: standstill when there is enough of it, else moving.

    Parameters
    ----------
    load_N : numpy.ndarray, shape (n,)
        Load, N; NaN = missing (spikes should already be NaN, though the standstill estimate
        is robust to a few).
    standstill : numpy.ndarray of bool, shape (n,)
        True while the car stands still.
    sample_interval_s : float
    settle_s, leave_s : float
        Left out at the start and end of each stop, s.
    band : (float, float)
        PSD band of the moving estimate, fractions of the Nyquist frequency.
    """
    rest, n_rest = standstill_noise_sd(
        load_N, standstill, sample_interval_s, settle_s=settle_s, leave_s=leave_s
    )
    moving, n_moving = moving_noise_sd(
        load_N, ~np.asarray(standstill), sample_interval_s, band=band
    )
    if np.isfinite(rest) and rest > 0:
        used, source = rest, "standstill"
    else:
        used, source = moving, "moving"
    both = np.isfinite(rest) and np.isfinite(moving) and min(rest, moving) > 0
    ratio = max(rest, moving) / min(rest, moving) if both else float("nan")
    return NoiseEstimate(float(rest), float(moving), float(used), source, n_rest, n_moving, ratio)
