r"""Noise in the measured road heights: the input of the fit is measured, not known.

The fit regresses the loads on the road heights under the wheels. A measured profile is the
true one plus noise (survey or sensor noise, and whatever of the surface the samples miss),
``m = h + e``; regressing on ``m`` attenuates the fitted response where the noise is a fair
share of the profile's power (an errors-in-variables bias): at the wheel hop (1 c/m at
40 km/h) the synthetic chain's 0.2-0.3 mm of noise takes 1-2 % off the tyre stiffness.

Regression calibration removes it: the loads are regressed on ``E[h | m]``, the Wiener
estimate of the true profile, for which the residual ``H (h - E[h | m]) + noise`` is
uncorrelated with the regressor, so the fitted response is not attenuated. Per track, with
the measured profile's spectrum ``S_m(n)`` (Welch, wavenumber ``n`` in cycles/m) and a white
noise spectrum ``N`` (m^3, one-sided, ``2 sd^2 dx``)::

    E[h | m] = F^-1 [ G(n) F[m] ],    G(n) = max(S_m(n) - N, 0) / S_m(n)

``N`` is not given by a drive's metadata, and the profile's own high-wavenumber floor does not
separate noise from roughness (nor from the aliasing of a sampled rough road); it is chosen by
the loads' likelihood (:func:`pipeline.identification.core.identify`): the 7-DOF response is
attenuated alike at every speed, the noise at a given frequency is not (a wavenumber ``n`` is
at ``v n`` Hz), so the fits at two speeds tell it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.signal

#: Welch segment length for the profile spectrum, m.
SEGMENT_M = 102.4


def profile_psd(spacing_m: float, heights_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD of a profile, ``(n cycles/m, S m^3)`` (Welch, linear detrend per segment).

    Non-finite heights are linearly interpolated over first.
    """
    h = _finite(np.asarray(heights_m, dtype=float))
    nperseg = int(min(h.size, max(16, round(SEGMENT_M / spacing_m))))
    return scipy.signal.welch(h, fs=1.0 / spacing_m, nperseg=nperseg, detrend="linear")


def wiener_profile(
    spacing_m: float,
    heights_m: np.ndarray,
    noise_psd_m3: float,
    psd: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """``E[h | m]`` of one track (see the module docstring), shape of ``heights_m``, m.

    Parameters
    ----------
    spacing_m : float
        Regular spacing of the profile, m.
    heights_m : ndarray, shape (p,)
        Measured heights, m.
    noise_psd_m3 : float
        One-sided white noise spectrum ``N`` of the heights, m^3 (0: unchanged).
    psd : (n cycles/m, S m^3), optional
        The measured track's PSD (default: :func:`profile_psd` of ``heights_m``): a stretch
        of a long profile is filtered with the spectrum of the whole track.
    """
    h = np.asarray(heights_m, dtype=float)
    if noise_psd_m3 <= 0 or h.size < 16:
        return h
    good = _finite(h)
    n_psd, s_m = profile_psd(spacing_m, good) if psd is None else psd
    # mirrored ends: the FFT's circular continuation would join the two ends with a step
    pad = min(h.size - 1, round(SEGMENT_M / spacing_m))
    padded = np.concatenate([good[pad:0:-1], good, good[-2 : -pad - 2 : -1]])
    spectrum = np.fft.rfft(padded)
    n = np.fft.rfftfreq(padded.size, spacing_m)
    s = np.interp(n, n_psd, s_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(s > 0, np.clip(s - noise_psd_m3, 0.0, None) / s, 1.0)
    gain[0] = 1.0  # the mean is kept
    out = np.fft.irfft(gain * spectrum, n=padded.size)[pad : pad + h.size]
    return np.where(np.isfinite(h), out, h)


#: Profile kept beyond a stretch's used part when it is filtered alone, m (the filter's
#: impulse response is a few metres long; the mirrored ends stay this far away).
WINDOW_MARGIN_M = 100.0


def denoised(data, noise_psd_m3: float, windows=None, psd=None):
    """``data`` (a :class:`~pipeline.identification.core.DriveData`) with both tracks replaced
    by :func:`wiener_profile` (``noise_psd_m3`` <= 0: ``data`` itself).

    ``windows``: ``(lo, hi)`` distance ranges, m; only the profile there is filtered (each
    stretch with :data:`WINDOW_MARGIN_M` beyond it, then cut back), the rest left as
    measured: the cost is that of the stretches, not of the drive. ``psd``: per track
    ``(n, S)`` of the whole profile (default: each stretch's own).
    """
    if noise_psd_m3 <= 0:
        return data
    x = data.profile_distance_m
    spacing = float(np.median(np.diff(x)))
    psd = psd or (None, None)
    if windows is None:
        return replace(
            data,
            left_height_m=wiener_profile(spacing, data.left_height_m, noise_psd_m3, psd[0]),
            right_height_m=wiener_profile(spacing, data.right_height_m, noise_psd_m3, psd[1]),
        )
    tracks = [np.array(data.left_height_m, dtype=float), np.array(data.right_height_m)]
    for lo, hi in windows:
        a = int(np.searchsorted(x, lo - WINDOW_MARGIN_M))
        b = int(np.searchsorted(x, hi + WINDOW_MARGIN_M))
        keep = slice(int(np.searchsorted(x, lo)) - a, int(np.searchsorted(x, hi)) - a)
        for k, measured in enumerate((data.left_height_m, data.right_height_m)):
            filtered = wiener_profile(spacing, measured[a:b], noise_psd_m3, psd[k])
            tracks[k][a:b][keep] = filtered[keep]
    return replace(data, left_height_m=tracks[0], right_height_m=tracks[1])


def section_data(data, lo: float, hi: float):
    """``data`` with its profile cut to ``lo - WINDOW_MARGIN_M .. hi + WINDOW_MARGIN_M``."""
    x = data.profile_distance_m
    a = max(0, int(np.searchsorted(x, lo - WINDOW_MARGIN_M)))
    b = int(np.searchsorted(x, hi + WINDOW_MARGIN_M))
    return replace(
        data,
        profile_distance_m=x[a:b],
        left_height_m=data.left_height_m[a:b],
        right_height_m=data.right_height_m[a:b],
    )


def _finite(h: np.ndarray) -> np.ndarray:
    bad = ~np.isfinite(h)
    if not bad.any() or bad.all():
        return h
    idx = np.arange(h.size)
    out = h.copy()
    out[bad] = np.interp(idx[bad], idx[~bad], h[~bad])
    return out
