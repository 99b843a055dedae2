"""Align a road profile's distance axis with the drive's by cross-correlation.

A survey profile's distance origin can differ from the drive's (distance integrated from speed,
starting wherever the record starts). The offset between the two axes is estimated by the
normalised cross-correlation of two signals that see the same road: e.g. the measured wheel
loads against loads simulated from the survey profile, or the car's own height channels
against the survey heights.

Convention
----------
``offset_m`` is such that ``shifted(x + offset_m) ~ reference(x)``: a road feature at distance
``x`` on the reference axis is at ``x + offset_m`` on the shifted axis. Hence
:func:`apply_offset` maps a shifted axis onto the reference axis,
``x_reference = x_shifted - offset_m``.

Method
------
1. Both signals are resampled onto one regular grid ``x_k = k h`` (``h = resolution_m``, the
   same origin for both, so a lag is a whole number of cells) by exact cell averages of their
   piecewise-linear interpolants, ``y_k = (1/h) * integral of y(x) dx over [x_k - h/2,
   x_k + h/2]``. The box average is the anti-alias filter when a signal is sampled more finely
   than ``h``, and it accepts irregular spacing.
2. Each gridded signal has its least-squares line removed, then is band-passed by a zero-phase
   4th-order Butterworth filter (``scipy.signal.sosfiltfilt``) passing wavelengths between
   ``band_wavelength_m = (shortest, longest)``, by default 1 m to 30 m: this drops slow trends
   (grade, drift of a height sensor, the static load) and the short wavelengths that the tyre
   envelops, which would otherwise dominate or decorrelate the two signals.
3. For every lag ``L`` (``|L h| <= max_offset_m``) the Pearson correlation of the overlapping
   samples, ``rho(L) = cov(r_i, s_{i+L}) / (sd(r_i) sd(s_{i+L}))`` with means and deviations
   taken over the overlap only, is computed for all lags at once from six FFT
   cross-correlations (sums, sums of squares and products over the overlap). Lags whose
   overlap is shorter than ``min_overlap_m`` are NaN.
4. The peak lag ``p`` is refined by the parabola through ``rho(p - 1), rho(p), rho(p + 1)``:
   ``delta = (rho_{p-1} - rho_{p+1}) / (2 (rho_{p-1} - 2 rho_p + rho_{p+1}))``,
   ``offset = (p + delta) h``, ``peak = rho_p - (rho_{p-1} - rho_{p+1}) delta / 4``. At the
   edge of the search window no refinement is made and ``at_search_limit`` is set.

A causal filter between road and signal (a wheel-load response) delays the signal; correlate
like with like (measured loads with loads simulated through a model) so that the delays cancel.
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft, signal

from pipeline.errors import InputError
from pipeline.segmentation.distance_map import offset_through_nodes

FloatArray = NDArray[np.float64]

_SOURCE = "profile alignment"
_FILTER_ORDER = 4


@dataclass(frozen=True, eq=False)
class OffsetEstimate:
    """Result of :func:`estimate_offset`.

    Attributes
    ----------
    offset_m : float
        Offset in m with ``shifted(x + offset_m) ~ reference(x)``.
    peak_correlation : float
        Normalised correlation at the (refined) peak, in [-1, 1].
    lags_m : ndarray, shape (m,)
        Candidate offsets in m, ``k * resolution_m`` within ``+-max_offset_m``.
    correlation : ndarray, shape (m,)
        Normalised correlation at each candidate offset, NaN where the overlap is too short.
    at_search_limit : bool
        True if the peak is at the edge of the searched or valid lags (not refined; the true
        offset may lie outside ``max_offset_m``).
    """

    offset_m: float
    peak_correlation: float
    lags_m: FloatArray
    correlation: FloatArray
    at_search_limit: bool


def apply_offset(distance_m: ArrayLike, offset_m: float) -> FloatArray:
    """Map distances on the shifted axis onto the reference axis: ``x - offset_m``.

    Parameters
    ----------
    distance_m : array_like, shape (n,)
        Distances in m on the shifted signal's axis (e.g. the survey profile's).
    offset_m : float
        ``OffsetEstimate.offset_m`` in m.

    Returns
    -------
    ndarray, shape (n,)
        The same points in m on the reference axis (e.g. the drive's distance).
    """
    return np.asarray(distance_m, dtype=np.float64) - float(offset_m)


def estimate_offset(
    reference_distance_m: ArrayLike,
    reference_signal: ArrayLike,
    shifted_distance_m: ArrayLike,
    shifted_signal: ArrayLike,
    *,
    max_offset_m: float,
    resolution_m: float,
    band_wavelength_m: tuple[float, float] = (1.0, 30.0),
    min_overlap_m: float | None = None,
) -> OffsetEstimate:
    """Estimate the distance offset between two signals of the same road.

    See the module docstring for the convention (``shifted(x + offset_m) ~ reference(x)``) and
    the method (cell-average resampling, detrend and band-pass, normalised cross-correlation by
    FFT, parabolic peak refinement).

    Parameters
    ----------
    reference_distance_m, shifted_distance_m : array_like, shapes (n,) and (m,)
        Distances in m, finite and non-decreasing (a repeated distance, e.g. while the car
        stands, carries no weight), spanning more than the filter needs.
    reference_signal, shifted_signal : array_like, shapes (n,) and (m,)
        Finite signal values (any unit, e.g. N or m) at those distances.
    max_offset_m : float
        Largest absolute offset searched, in m.
    resolution_m : float
        Grid spacing h in m; the estimate is refined below it.
    band_wavelength_m : (float, float), optional
        Shortest and longest wavelength in m kept by the band-pass; the shortest must exceed
        ``2 * resolution_m`` and the longest may be ``inf`` (low-pass only). Default (1, 30).
    min_overlap_m : float, optional
        Shortest overlap in m for a lag to count. Default: half the shorter signal's span.

    Returns
    -------
    OffsetEstimate

    Raises
    ------
    InputError
        If an input is malformed, a parameter is impossible, a signal is too short for the
        filter, or no lag within ``max_offset_m`` overlaps by ``min_overlap_m``.
    """
    ref_x, ref_y = _check_signal(reference_distance_m, reference_signal, "reference")
    sft_x, sft_y = _check_signal(shifted_distance_m, shifted_signal, "shifted")
    _check_positive("resolution_m", resolution_m)
    _check_positive("max_offset_m", max_offset_m)
    shortest, longest = (float(w) for w in band_wavelength_m)
    if not (2.0 * resolution_m < shortest < longest) or math.isnan(longest):
        raise InputError(
            _SOURCE,
            "band_wavelength_m",
            f"2 * resolution_m ({2 * resolution_m:g} m) < shortest < longest",
            f"({shortest:g}, {longest:g})",
        )
    if min_overlap_m is None:
        min_overlap_m = 0.5 * min(ref_x[-1] - ref_x[0], sft_x[-1] - sft_x[0])
    _check_positive("min_overlap_m", min_overlap_m)

    ref_k0, ref_grid = grid_average(ref_x, ref_y, resolution_m)
    sft_k0, sft_grid = grid_average(sft_x, sft_y, resolution_m)
    sos = _band_pass(resolution_m, shortest, longest)
    reference = _filter(ref_grid, sos, "reference")
    shifted = _filter(sft_grid, sos, "shifted")

    max_lag = math.floor(max_offset_m / resolution_m + 1e-9)
    lags = np.arange(-max_lag, max_lag + 1)
    # Lag L pairs reference[i] (x = (ref_k0 + i) h) with shifted at x + L h.
    shifts = lags + ref_k0 - sft_k0
    min_overlap = max(math.ceil(min_overlap_m / resolution_m - 1e-9), 3)
    correlation = normalised_correlation(reference, shifted, shifts, min_overlap=min_overlap)
    if not np.any(np.isfinite(correlation)):
        raise InputError(
            _SOURCE,
            "signals",
            f"an overlap of at least {min_overlap_m:g} m within +-{max_offset_m:g} m",
            "none",
        )
    offset_m, peak, at_limit = _refine_peak(correlation, lags, resolution_m)
    return OffsetEstimate(
        offset_m=offset_m,
        peak_correlation=peak,
        lags_m=lags * resolution_m,
        correlation=correlation,
        at_search_limit=at_limit,
    )


def grid_average(
    distance_m: FloatArray, values: FloatArray, resolution_m: float
) -> tuple[int, FloatArray]:
    """Cell averages of a piecewise-linear signal on the grid ``x_k = k h``.

    ``y_k = (1/|c_k|) * integral of y(x) dx over c_k``, with ``c_k = [x_k - h/2, x_k + h/2]``
    clipped to the signal's range, for every ``k`` with ``x_0 <= k h <= x_{n-1}``.

    Parameters
    ----------
    distance_m : ndarray, shape (n,)
        Non-decreasing distances in m with ``x_{n-1} > x_0``.
    values : ndarray, shape (n,)
        Signal values there.
    resolution_m : float
        Grid spacing h in m.

    Returns
    -------
    first_index : int
        Grid index k of the first cell.
    averages : ndarray, shape (K,)
        Cell averages, one per grid point from ``first_index`` on.
    """
    h = float(resolution_m)
    k_first = math.ceil(distance_m[0] / h - 1e-9)
    k_last = math.floor(distance_m[-1] / h + 1e-9)
    centres = np.arange(k_first, k_last + 1) * h
    lower = np.clip(centres - 0.5 * h, distance_m[0], distance_m[-1])
    upper = np.clip(centres + 0.5 * h, distance_m[0], distance_m[-1])
    integral_lower = _running_integral(distance_m, values, lower)
    integral_upper = _running_integral(distance_m, values, upper)
    return k_first, (integral_upper - integral_lower) / (upper - lower)


def _running_integral(x: FloatArray, y: FloatArray, at: FloatArray) -> FloatArray:
    """Exact integral from x[0] to ``at`` of the linear interpolant of (x, y)."""
    width = np.diff(x)
    nodes = np.concatenate(([0.0], np.cumsum(0.5 * width * (y[:-1] + y[1:]))))
    slope = np.divide(np.diff(y), width, out=np.zeros_like(width), where=width > 0)
    j = np.clip(np.searchsorted(x, at, side="right") - 1, 0, x.size - 2)
    u = at - x[j]
    return nodes[j] + y[j] * u + 0.5 * slope[j] * u * u


def _band_pass(resolution_m: float, shortest_m: float, longest_m: float) -> FloatArray:
    # designed once per band (the windowed map asks for the same filter in every window); a
    # copy each time, since scipy's sosfilt wants a writable array
    return _design_band_pass(resolution_m, shortest_m, longest_m).copy()


@functools.lru_cache(maxsize=16)
def _design_band_pass(resolution_m: float, shortest_m: float, longest_m: float) -> FloatArray:
    sampling = 1.0 / resolution_m
    if math.isinf(longest_m):
        return signal.butter(_FILTER_ORDER, 1.0 / shortest_m, "lowpass", fs=sampling, output="sos")
    band = (1.0 / longest_m, 1.0 / shortest_m)
    return signal.butter(_FILTER_ORDER, band, "bandpass", fs=sampling, output="sos")


def _filter(values: FloatArray, sos: FloatArray, which: str) -> FloatArray:
    needed = 3 * (2 * len(sos) + 1)
    if values.size <= needed:
        raise InputError(
            _SOURCE, f"{which} signal", f"more than {needed} grid cells", f"{values.size}"
        )
    return signal.sosfiltfilt(sos, signal.detrend(values, type="linear"))


def normalised_correlation(
    reference: FloatArray, shifted: FloatArray, shifts: NDArray[np.integer], *, min_overlap: int
) -> FloatArray:
    """Pearson correlation over the overlap for each integer shift, by FFT.

    ``rho[j] = corr(reference[i], shifted[i + shifts[j]])`` over all ``i`` with both indices
    inside their arrays, means and deviations taken over that overlap only.

    Parameters
    ----------
    reference : ndarray, shape (n,)
    shifted : ndarray, shape (m,)
    shifts : ndarray of int, shape (q,)
        Index shifts to evaluate.
    min_overlap : int
        Fewest overlapping samples for a finite result; shorter overlaps give NaN.

    Returns
    -------
    ndarray, shape (q,)
        Correlations, NaN where the overlap is too short or a signal is constant on it.
    """
    n, m = reference.size, shifted.size
    size = fft.next_fast_len(n + m - 1, real=True)

    def spectrum(values: FloatArray) -> NDArray[np.complex128]:
        return fft.rfft(values, size)

    def cross(a: NDArray[np.complex128], b: NDArray[np.complex128]) -> FloatArray:
        # z[s] = sum_i a[i] b[i + s]; negative s wrap to the end.
        return fft.irfft(np.conj(a) * b, size)[np.asarray(shifts) % size]

    ones_r, ones_s = spectrum(np.ones(n)), spectrum(np.ones(m))
    r, r2 = spectrum(reference), spectrum(reference * reference)
    s, s2 = spectrum(shifted), spectrum(shifted * shifted)
    count = np.rint(cross(ones_r, ones_s))
    valid = (shifts > -n) & (shifts < m) & (count >= min_overlap)
    count = np.where(valid, count, 1.0)
    sum_r, sum_s = cross(r, ones_s), cross(ones_r, s)
    var_r = cross(r2, ones_s) - sum_r * sum_r / count
    var_s = cross(ones_r, s2) - sum_s * sum_s / count
    cov = cross(r, s) - sum_r * sum_s / count
    scale = np.sqrt(np.clip(var_r, 0.0, None) * np.clip(var_s, 0.0, None))
    tiny = 1e-12 * max(float(np.sum(reference**2)), float(np.sum(shifted**2)), 1e-300)
    valid &= scale > tiny
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where(valid, cov / np.where(valid, scale, 1.0), np.nan)
    return np.clip(rho, -1.0, 1.0)


def _refine_peak(
    correlation: FloatArray, lags: NDArray[np.integer], resolution_m: float
) -> tuple[float, float, bool]:
    p = int(np.nanargmax(correlation))
    peak = float(correlation[p])
    if p == 0 or p == correlation.size - 1:
        return float(lags[p] * resolution_m), peak, True
    before, after = float(correlation[p - 1]), float(correlation[p + 1])
    if not (math.isfinite(before) and math.isfinite(after)):
        return float(lags[p] * resolution_m), peak, True
    curvature = before - 2.0 * peak + after
    delta = 0.0 if curvature >= 0.0 else 0.5 * (before - after) / curvature
    refined_peak = peak - 0.25 * (before - after) * delta
    return float((lags[p] + delta) * resolution_m), float(min(refined_peak, 1.0)), False


def _check_signal(distance_m: ArrayLike, values: ArrayLike, which: str) -> tuple[FloatArray, ...]:
    x = np.asarray(distance_m, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or y.ndim != 1 or x.size != y.size:
        raise InputError(
            _SOURCE,
            f"{which} signal",
            "1-D distance and values of one length",
            f"shapes {x.shape} and {y.shape}",
        )
    if x.size < 2:
        raise InputError(_SOURCE, f"{which} signal", "at least 2 samples", f"{x.size}")
    for name, array in (("distance", x), ("values", y)):
        if not np.all(np.isfinite(array)):
            first = int(np.flatnonzero(~np.isfinite(array))[0])
            raise InputError(_SOURCE, f"{which} {name}, sample {first}", "finite", "NaN/inf")
    if np.any(np.diff(x) < 0.0) or x[-1] <= x[0]:
        raise InputError(
            _SOURCE, f"{which} distance", "non-decreasing distances spanning > 0 m", "not"
        )
    return x, y


def _check_positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(_SOURCE, name, "a finite value > 0", repr(value))
    if not (math.isfinite(value) and value > 0.0):
        raise InputError(_SOURCE, name, "a finite value > 0", repr(value))


@dataclass(frozen=True, eq=False)
class MapEstimate:
    """Offset between the two axes as a function of reference distance.

    ``shifted(x + offset(x)) ~ reference(x)`` with ``offset`` piecewise linear through the
    nodes, continued with slope ``scale`` beyond the end nodes. Distance integrated from speed
    wanders against a survey's (speed scale error, noise integrated over kilometres): a single
    offset that is right at one end of a long drive can be decimetres wrong at the other, which
    decorrelates the short wavelengths that dominate the wheel loads at low speed.

    Attributes
    ----------
    global_offset : OffsetEstimate
        The offset of the whole signals (the search the windows refine).
    window_start_m, window_end_m : ndarray, shape (w,)
        Reference-axis limits of every window, m.
    node_distance_m : ndarray, shape (w,)
        Window centres on the reference axis (mid-point of the window's samples), m.
    window_offset_m : ndarray, shape (w,)
        Each window's own offset, m (NaN where it could not be estimated).
    window_correlation : ndarray, shape (w,)
        Peak correlation of each window (NaN where not estimated).
    used : ndarray of bool, shape (w,)
        Windows that are nodes of the map: correlation at least ``min_correlation`` and peak
        not at the edge of the local search.
    scale : float
        Distance scale error found by the scale search (0 when none was needed): the offset
        grows by ``scale`` m per m of reference distance, included in ``window_offset_m``;
        ``global_offset`` is then the map's offset mid-drive.
    """

    global_offset: OffsetEstimate
    window_start_m: FloatArray
    window_end_m: FloatArray
    node_distance_m: FloatArray
    window_offset_m: FloatArray
    window_correlation: FloatArray
    used: NDArray[np.bool_]
    scale: float = 0.0

    def offset_at(self, reference_distance_m: ArrayLike) -> FloatArray:
        """Offset in m at reference distances (m): the map, or the global offset if no node.

        Beyond the end nodes the offset continues with slope ``scale`` (constant for 0).
        """
        x = np.asarray(reference_distance_m, dtype=np.float64)
        if not self.used.any():
            return np.full(x.shape, self.global_offset.offset_m)
        return offset_through_nodes(
            x, self.node_distance_m[self.used], self.window_offset_m[self.used], self.scale
        )


def estimate_distance_map(
    reference_distance_m: ArrayLike,
    reference_signal: ArrayLike,
    shifted_distance_m: ArrayLike,
    shifted_signal: ArrayLike,
    *,
    max_offset_m: float,
    resolution_m: float,
    window_m: float = 250.0,
    local_search_m: float = 1.0,
    min_correlation: float = 0.5,
    band_wavelength_m: tuple[float, float] = (1.0, 30.0),
    max_scale_error: float = 0.03,
    scale_probe_m: float = 1000.0,
) -> MapEstimate:
    """Offset as a function of distance: one global search, then a local search per window.

    1. :func:`estimate_offset` over the whole signals within ``+-max_offset_m`` gives ``g``.
    2. The reference span is cut into ``w = max(1, floor(span / window_m))`` equal windows. For
       each, :func:`estimate_offset` of the reference's samples in the window against the
       shifted signal around them, within ``c +- local_search_m`` (``c`` rounded to the grid,
       so that the cells of both signals stay aligned), gives the window's offset; first with
       ``c = g`` for every window, then, from the best of those outward in both directions,
       with ``c`` the offset of the nearest usable window already passed (tracking: the offset
       may drift by ``local_search_m`` per window, any amount over the drive).
    3. Windows whose peak correlation is at least ``min_correlation`` and not at the edge of
       the local search are the nodes of the piecewise-linear :class:`MapEstimate`.
    4. If the global peak is below ``min_correlation`` (a distance scale error, e.g. a wheel
       speed sensor 1 % off, smears the correlation of a long drive), the scale ``s`` is
       searched on a ``scale_probe_m`` stretch in the middle of the reference, within
       ``+-max_scale_error`` in steps that move the probe's far end by a quarter metre: the
       reference axis stretched to ``(1 + s) x`` against the shifted one. Steps 1-3 then run
       on the stretched axis, and the map is brought back to ``x``: ``offset(x) = s x +
       offset_stretched((1 + s) x)``. It replaces the unscaled map if it has more nodes.

    Parameters
    ----------
    reference_distance_m, reference_signal, shifted_distance_m, shifted_signal : array_like
        As for :func:`estimate_offset`.
    max_offset_m : float
        Largest absolute global offset searched, m.
    resolution_m : float
        Grid spacing h, m.
    window_m : float
        Nominal window length on the reference axis, m (a window must be long enough for a
        sharp correlation peak: hundreds of metres of road).
    local_search_m : float
        Largest departure of a window's offset from the global one, m.
    min_correlation : float
        Lowest peak correlation for a window to become a node.
    band_wavelength_m : (float, float)
        Band-pass of both signals, m (see :func:`estimate_offset`).
    max_scale_error : float
        Largest distance scale error searched when the unscaled match fails (0: no search).
    scale_probe_m : float
        Length of the stretch of reference used for the scale search, m.

    Returns
    -------
    MapEstimate

    Raises
    ------
    InputError
        As :func:`estimate_offset` for the global search, or for an impossible parameter.
    """
    ref_x, ref_y = _check_signal(reference_distance_m, reference_signal, "reference")
    sft_x, sft_y = _check_signal(shifted_distance_m, shifted_signal, "shifted")
    _check_positive("window_m", window_m)
    _check_positive("local_search_m", local_search_m)
    settings = dict(
        max_offset_m=max_offset_m,
        resolution_m=resolution_m,
        window_m=window_m,
        local_search_m=local_search_m,
        min_correlation=min_correlation,
        band_wavelength_m=band_wavelength_m,
    )
    found = _windowed_map(ref_x, ref_y, sft_x, sft_y, **settings)
    if max_scale_error <= 0 or found.global_offset.peak_correlation >= min_correlation:
        return found
    scale = _search_scale(
        ref_x,
        ref_y,
        sft_x,
        sft_y,
        max_scale_error=max_scale_error,
        probe_m=scale_probe_m,
        max_offset_m=max_offset_m,
        resolution_m=resolution_m,
        min_correlation=min_correlation,
        band_wavelength_m=band_wavelength_m,
    )
    if scale is None:
        return found
    stretched = _windowed_map(ref_x * (1.0 + scale), ref_y, sft_x, sft_y, **settings)
    if np.count_nonzero(stretched.used) <= np.count_nonzero(found.used):
        return found
    return _unstretched(stretched, scale, ref_x)


def _unstretched(found: MapEstimate, scale: float, ref_x: FloatArray) -> MapEstimate:
    """A map found on the axis ``u = (1 + scale) x`` expressed on ``x``."""
    factor = 1.0 + scale
    node = found.node_distance_m / factor
    offset = scale * node + found.window_offset_m
    middle = 0.5 * (ref_x[0] + ref_x[-1])
    stretched_global = found.global_offset
    # the one offset that stands for the map (e.g. for a constant shift): its value mid-drive
    global_offset = OffsetEstimate(
        offset_m=float(scale * middle + stretched_global.offset_m),
        peak_correlation=stretched_global.peak_correlation,
        lags_m=stretched_global.lags_m,
        correlation=stretched_global.correlation,
        at_search_limit=stretched_global.at_search_limit,
    )
    return MapEstimate(
        global_offset=global_offset,
        window_start_m=found.window_start_m / factor,
        window_end_m=found.window_end_m / factor,
        node_distance_m=node,
        window_offset_m=offset,
        window_correlation=found.window_correlation,
        used=found.used,
        scale=scale,
    )


def _search_scale(
    ref_x: FloatArray,
    ref_y: FloatArray,
    sft_x: FloatArray,
    sft_y: FloatArray,
    *,
    max_scale_error: float,
    probe_m: float,
    max_offset_m: float,
    resolution_m: float,
    min_correlation: float,
    band_wavelength_m: tuple[float, float],
) -> float | None:
    """The scale whose stretched probe correlates best with the shifted signal (or None)."""
    middle = 0.5 * (ref_x[0] + ref_x[-1])
    lo = np.searchsorted(ref_x, middle - 0.5 * probe_m)
    hi = np.searchsorted(ref_x, middle + 0.5 * probe_m, "right")
    px, py = ref_x[lo:hi], ref_y[lo:hi]
    if px.size < 2 or px[-1] <= px[0]:
        return None
    step = 0.25 / (px[-1] - px[0])
    count = math.floor(max_scale_error / step)
    best: tuple[float, float] | None = None
    for scale in step * np.arange(-count, count + 1):
        u = px * (1.0 + scale)
        near = slice(
            np.searchsorted(sft_x, u[0] - max_offset_m - band_wavelength_m[0]),
            np.searchsorted(sft_x, u[-1] + max_offset_m + band_wavelength_m[0], "right"),
        )
        try:
            probe = estimate_offset(
                u,
                py,
                sft_x[near],
                sft_y[near],
                max_offset_m=max_offset_m,
                resolution_m=resolution_m,
                band_wavelength_m=band_wavelength_m,
                min_overlap_m=0.9 * (u[-1] - u[0]),
            )
        except InputError:
            continue
        if probe.at_search_limit or probe.peak_correlation < min_correlation:
            continue
        if best is None or probe.peak_correlation > best[1]:
            best = (float(scale), probe.peak_correlation)
    return None if best is None else best[0]


def _windowed_map(
    ref_x: FloatArray,
    ref_y: FloatArray,
    sft_x: FloatArray,
    sft_y: FloatArray,
    *,
    max_offset_m: float,
    resolution_m: float,
    window_m: float,
    local_search_m: float,
    min_correlation: float,
    band_wavelength_m: tuple[float, float],
) -> MapEstimate:
    """Steps 1-3 of :func:`estimate_distance_map` on the given axes."""
    global_estimate = estimate_offset(
        ref_x,
        ref_y,
        sft_x,
        sft_y,
        max_offset_m=max_offset_m,
        resolution_m=resolution_m,
        band_wavelength_m=band_wavelength_m,
    )
    n_windows = max(1, math.floor((ref_x[-1] - ref_x[0]) / window_m + 1e-9))
    edges = np.linspace(ref_x[0], ref_x[-1], n_windows + 1)
    margin = local_search_m + (band_wavelength_m[1] if math.isfinite(band_wavelength_m[1]) else 0)

    def window(k: int, around_m: float) -> tuple[float, float, float, bool]:
        """(node, offset, correlation, usable) of window k searched around ``around_m``."""
        # both axes are non-decreasing: windows are index ranges
        side = "right" if k == n_windows - 1 else "left"
        lo, hi = np.searchsorted(ref_x, edges[k]), np.searchsorted(ref_x, edges[k + 1], side)
        nan = float("nan")
        if hi - lo < 2:
            return nan, nan, nan, False
        wx, wy = ref_x[lo:hi], ref_y[lo:hi]
        node = 0.5 * (wx[0] + wx[-1])
        if wx[-1] - wx[0] < 0.5 * (edges[k + 1] - edges[k]):
            return node, nan, nan, False  # mostly standing or a gap: too little road
        centre = round(around_m / resolution_m) * resolution_m  # keep both grids aligned
        near = slice(
            np.searchsorted(sft_x, wx[0] + centre - margin),
            np.searchsorted(sft_x, wx[-1] + centre + margin, "right"),
        )
        try:
            local = estimate_offset(
                wx,
                wy,
                sft_x[near] - centre,
                sft_y[near],
                max_offset_m=local_search_m,
                resolution_m=resolution_m,
                band_wavelength_m=band_wavelength_m,
            )
        except InputError:
            return node, nan, nan, False  # too little overlap or too short for the filter
        usable = local.peak_correlation >= min_correlation and not local.at_search_limit
        return node, centre + local.offset_m, local.peak_correlation, usable

    # pass 1 around the global offset finds the best window; pass 2 tracks outward from it,
    # each window searched around its neighbour's offset, so that an offset that drifts by
    # more than local_search_m over the drive (a speed scale error) is still followed
    first = [window(k, global_estimate.offset_m) for k in range(n_windows)]
    scores = [c if ok else -np.inf for _, _, c, ok in first]
    results: list[tuple[float, float, float, bool]] = list(first)
    if np.isfinite(max(scores)):
        anchor = int(np.argmax(scores))
        for order in (range(anchor + 1, n_windows), range(anchor - 1, -1, -1)):
            around = first[anchor][1]
            for k in order:
                results[k] = window(k, around)
                if results[k][3]:
                    around = results[k][1]
    node, offset, correlation, used = (np.array(column) for column in zip(*results, strict=True))
    node, offset, correlation = (a.astype(np.float64) for a in (node, offset, correlation))
    used = used.astype(bool)
    return MapEstimate(
        global_offset=global_estimate,
        window_start_m=edges[:-1].copy(),
        window_end_m=edges[1:].copy(),
        node_distance_m=node,
        window_offset_m=offset,
        window_correlation=correlation,
        used=used,
    )
