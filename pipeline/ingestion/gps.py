"""Ground speed of a GPS track: a constant-velocity Kalman filter and RTS smoother on local
east/north, with the fix noise and the acceleration noise estimated from the track itself.

Model, per axis (east and north share it)::

    position_k+1 = position_k + dt velocity_k + w_p,   velocity_k+1 = velocity_k + w_v
    fix_k        = position_k + e_k,                    e_k ~ N(0, r)

with ``(w_p, w_v)`` the integral of white acceleration noise of spectral density ``q``
(m^2/s^3): ``Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``. The fix noise variance ``r`` (m^2) is
concentrated out of the likelihood (its estimate is closed-form given ``q/r``) and ``q/r`` is
found by a bounded search on the exact innovation likelihood, so neither is a tuning knob.

The speed is ``sqrt(max(|v|^2 - s^2, 0))``: the smoothed velocity ``v`` has an error of
variance ``s^2`` on each axis (east and north share it), and the error across the direction
of travel lengthens the plain norm by ``s^2 / 2 |v|`` on average (0.008 m/s at 11 m/s with
1.5 m fixes: a distance 2.6 m short over 8 km when ``tr P_v = 2 s^2`` was removed instead);
subtracting ``s^2`` removes that to second order. The plain norm also reads ``s sqrt(pi/2)``
at a standstill (a Rayleigh mean), which with 1.5 m fixes and a Savitzky-Golay window was the
0.6 m/s that hid every standstill (``s`` is 0.43 m/s here), so standstills are found by a
zero-velocity test on the fixes (:func:`standstill_fixes`) and held at zero by a
zero-velocity observation in the filter (as an inertial navigator's ZUPT); they then read
below 0.1 m/s.

The model's white fix noise is checked on the innovations: their autocorrelation at lags of 1
and 2 fixes (:attr:`GpsSpeed.innovation_autocorrelation`) is near 0 for a white track and
beyond :data:`MAX_INNOVATION_CORRELATION` for a receiver whose errors wander in time, which the
smoother takes partly for motion (the caller flags it).

Missing fixes (NaN latitude/longitude, or rows missing from the record: a tunnel) are gaps:
the smoother predicts through them and its smoothed estimate interpolates the track between
the fixes on either side, on the record's nominal fix interval, so the speed record has no
hole. Each gap is returned with its length for the quality table; the caller decides how long
a gap may be bridged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.ingestion.preprocess import local_enu_m
from pipeline.units import KMH_PER_MPS

#: A step between fixes longer than this many nominal intervals is a gap (fixes missing).
GAP_FACTOR = 1.5
#: Search range of log10(q / r), 1/s^3: from a car that barely accelerates to one that changes
#: speed as fast as its fixes scatter.
LOG_RATIO_RANGE = (-7.0, 5.0)
#: The noise search runs on at most this many blocks of this many fixes, spread evenly over
#: the track (the smoother then runs on all).
FIT_BLOCKS = 4
FIT_BLOCK_FIXES = 2_000
#: Lower limit on the fix noise sd (m): a noiseless (synthetic, rounded) track.
MIN_FIX_NOISE_M = 1e-3
#: Standstill detector: a window of this length (s) around each fix, at least this many fixes,
#: a chi-square(2) level for "no motion" (99 %), and the shortest standstill kept (s).
STILL_WINDOW_S = 4.0
STILL_MIN_FIXES = 10
STILL_CHI2 = 9.21
STILL_MIN_S = 1.0
#: Shortest motion between two standstills (or a standstill and the record's end), s.
MOVE_MIN_S = 2.0
#: Largest |autocorrelation| of the innovations (lags 1, 2) of a track taken as white noise.
MAX_INNOVATION_CORRELATION = 0.1
#: Variance (in units of the fix noise variance, 1/s^2) of a zero-velocity observation.
ZUPT_VARIANCE = 1e-8


@dataclass(frozen=True)
class GpsGap:
    """Fixes missing between two fixes: times (s) of the fixes on either side, the straight
    line between them (m) and the number of nominal fix intervals missing."""

    start_s: float
    stop_s: float
    chord_m: float
    missing_fixes: int

    @property
    def duration_s(self) -> float:
        return self.stop_s - self.start_s


@dataclass(frozen=True)
class GpsSpeed:
    """The smoothed track's speed on a regular time grid, its gaps and the fitted noises.

    ``time_s``: the fix times with the missing fixes inside gaps added at the nominal interval;
    ``speed_mps``: speed at those times; ``record_index``: the input row of the fix at or
    before each time (for errors); ``max_abs_deg``: the largest absolute latitude and
    longitude; ``still``: times found at a standstill (speed held at zero
    by a zero-velocity observation); ``fix_noise_m``: sd of the fix noise (m);
    ``accel_noise``: the acceleration noise density ``q`` (m^2/s^3); ``speed_sd_mps``: the
    smoothed speed's sd at each time (from ``P_v``).
    """

    time_s: np.ndarray
    speed_mps: np.ndarray
    speed_sd_mps: np.ndarray
    gaps: list[GpsGap]
    still: np.ndarray
    record_index: np.ndarray
    max_abs_deg: tuple[float, float]
    fix_noise_m: float
    accel_noise: float
    interval_s: float
    #: Median sd (m) of the smoothed position along each axis: how well the track locates the
    #: car, so how far its integrated distance may wander (it is not a drift, it does not
    #: accumulate, but it varies over a few seconds of driving).
    position_sd_m: float = float("nan")
    #: Autocorrelation of the normalised innovations at lags of 1 and 2 fixes: near 0 when the
    #: fix noise is white as the model assumes; beyond :data:`MAX_INNOVATION_CORRELATION` the
    #: receiver's errors are correlated in time and taken partly for motion.
    innovation_autocorrelation: tuple[float, ...] = (0.0, 0.0)


#: Degrees per radian, and the scale of loggers writing integer degrees (CAN, u-blox: 1e-7 deg).
DEG_PER_RAD = 180.0 / math.pi
INTEGER_DEGREES = 1e7


def _check_degrees(values, name: str, limit: float, source: str, column: str, rows, key: str):
    finite = np.isfinite(values)
    bad = np.flatnonzero(finite & ~(np.abs(values) <= limit))
    if bad.size:
        row = int(rows[bad[0]]) if isinstance(rows, np.ndarray) else int(bad[0]) + rows
        hint = ""
        if np.all(np.abs(values[finite]) <= limit * INTEGER_DEGREES):
            hint = (
                f" (degrees x 1e7, as CAN and u-blox loggers write them? set {key}: "
                f"{{name: {column}, gain: 1.0e-7}})"
            )
        raise InputError(
            source,
            f"row {row}, column {column}",
            f"a {name} in degrees within [-{limit:g}, {limit:g}]",
            f"{values[bad[0]]!r}{hint}",
        )


def check_angle_unit(
    gps: GpsSpeed,
    time_s: np.ndarray,
    latitude: np.ndarray,
    longitude: np.ndarray,
    *,
    classes_kmh: tuple[float, ...],
    tolerance_kmh: float,
    standstill_speed_mps: float,
    source: str,
    columns: tuple[str, str],
    keys: tuple[str, str],
) -> None:
    """Refuse a track in radians read as degrees: every fix within +-pi, and a top speed (95th
    percentile while moving) off the speed plan that the same track in radians puts on a class
    (read as degrees it is some 40-57 times too short, and no survey check catches a short
    drive)."""
    lat_max, lon_max = gps.max_abs_deg
    if not classes_kmh or not (lat_max <= math.pi / 2 and lon_max <= math.pi):
        return
    top_kmh = _top_kmh(gps.speed_mps, standstill_speed_mps)
    if min(classes_kmh) - tolerance_kmh <= top_kmh <= max(classes_kmh) + tolerance_kmh:
        return
    degrees = gps_track_speed(time_s, latitude * DEG_PER_RAD, longitude * DEG_PER_RAD)
    alternative = _top_kmh(degrees.speed_mps, standstill_speed_mps)
    if any(abs(alternative - c) <= tolerance_kmh for c in classes_kmh):
        raise InputError(
            source,
            f"columns {columns[0]}, {columns[1]}",
            f"a GPS track in degrees with a top speed near the speed plan {list(classes_kmh)} "
            "km/h (params.yaml segmentation.speed_classes_kmh)",
            f"{top_kmh:.3g} km/h, every fix within +-pi, {alternative:.3g} km/h in radians "
            f"(latitude and longitude in radians? set {keys[0]} and {keys[1]} gain: "
            f"{DEG_PER_RAD:.10g})",
        )


def _top_kmh(speed_mps: np.ndarray, standstill_speed_mps: float) -> float:
    moving = speed_mps[speed_mps >= standstill_speed_mps]
    return float(np.percentile(moving, 95)) * KMH_PER_MPS if moving.size else 0.0


def _grid(time_s: np.ndarray, valid: np.ndarray, interval: float):
    """Times of the smoother (every record time plus missing fixes inside gaps) and the index
    of each valid fix on it."""
    t = time_s[valid]
    steps = np.diff(t)
    pieces = [t[:1]]
    for k in range(steps.size):
        n = round(steps[k] / interval)
        if steps[k] > GAP_FACTOR * interval and n > 1:
            pieces.append(t[k] + steps[k] * np.arange(1, n) / n)
        pieces.append(t[k + 1 : k + 2])
    grid = np.concatenate(pieces)
    index = np.searchsorted(grid, t)
    return grid, index


def _filter(grid, fix_at, east, north, ratio, *, keep: bool, still=None, innovations=None):
    """Kalman filter in units of r (covariances divided by the fix noise variance).

    Returns the concentrated log-likelihood terms (sum of log F, sum of squared normalised
    innovations, count) and, with ``keep``, the predicted and filtered moments for the RTS pass.
    ``still`` (bool per fix) adds a zero-velocity observation at the fixes of a standstill;
    ``innovations`` (shape (fixes, 2), NaN-filled) receives the normalised innovations.
    """
    zupt = np.zeros(fix_at.size, dtype=bool) if still is None else still
    n = grid.size
    # diffuse start: the first fix fixes the position, the velocity is unknown
    big = 1e8
    pe, ve, pn, vn = 0.0, 0.0, 0.0, 0.0
    p00, p01, p11 = big, 0.0, big
    log_f = 0.0
    quad = 0.0
    count = 0
    if keep:
        xf = np.empty((n, 4))
        xp = np.empty((n, 4))
        pf = np.empty((n, 3))
        pp = np.empty((n, 3))
    fix = -np.ones(n, dtype=np.int64)
    fix[fix_at] = np.arange(fix_at.size)
    prev = grid[0]
    for k in range(n):
        if k:
            dt = grid[k] - prev
            prev = grid[k]
            pe, pn = pe + dt * ve, pn + dt * vn
            q = ratio * dt
            p00, p01, p11 = (
                p00 + 2.0 * dt * p01 + dt * dt * p11 + q * dt * dt / 3.0,
                p01 + dt * p11 + q * dt / 2.0,
                p11 + q,
            )
        if keep:
            xp[k] = (pe, ve, pn, vn)
            pp[k] = (p00, p01, p11)
        j = fix[k]
        if j >= 0:
            f = p00 + 1.0
            k0, k1 = p00 / f, p01 / f
            de, dn = east[j] - pe, north[j] - pn
            if p11 < big / 10:  # innovations after the diffuse start
                log_f += math.log(f)
                quad += (de * de + dn * dn) / f
                count += 1
                if innovations is not None:
                    root = math.sqrt(f)
                    innovations[j, 0], innovations[j, 1] = de / root, dn / root
            pe, ve = pe + k0 * de, ve + k1 * de
            pn, vn = pn + k0 * dn, vn + k1 * dn
            p00, p01, p11 = p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01
            if zupt[j]:
                f = p11 + ZUPT_VARIANCE
                k0, k1 = p01 / f, p11 / f
                pe, ve = pe - k0 * ve, ve - k1 * ve
                pn, vn = pn - k0 * vn, vn - k1 * vn
                p00, p01, p11 = p00 - k0 * p01, p01 - k0 * p11, p11 - k1 * p11
        if keep:
            xf[k] = (pe, ve, pn, vn)
            pf[k] = (p00, p01, p11)
    if keep:
        return log_f, quad, count, (xp, pp, xf, pf)
    return log_f, quad, count, None


def standstill_fixes(t: np.ndarray, east: np.ndarray, north: np.ndarray, r: float) -> np.ndarray:
    """Fixes at a standstill: no motion is found in a straight-line fit to the fixes within
    ``STILL_WINDOW_S`` (or ``STILL_MIN_FIXES`` fix intervals, if longer) around each (a
    zero-velocity test, as for an inertial ZUPT).

    The fitted east and north velocities have variance ``r / sum (t - mean t)^2``; their
    squared norm over that variance is chi-square(2) at a standstill. A fix is still when the
    statistic stays below ``STILL_CHI2`` over at least ``STILL_MIN_FIXES`` fixes, in runs of at
    least ``STILL_MIN_S``; motion shorter than ``MOVE_MIN_S`` between standstills is taken as
    a false alarm of the test. With 1.5 m fixes at 10 Hz the fitted velocity's sd is 0.2 m/s, so
    1 m/s is always motion; a creep below about 0.5 m/s (under the standstill limit) can read 0.
    """
    # a window of at least STILL_MIN_FIXES fixes at the track's own rate (10 s at 1 Hz)
    interval = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    half = max(STILL_WINDOW_S, STILL_MIN_FIXES * interval) / 2
    lo = np.searchsorted(t, t - half, side="left")
    hi = np.searchsorted(t, t + half, side="right")
    tc = t - t[0]

    def cumulative(x):
        return np.concatenate([[0.0], np.cumsum(x)])

    c1, ct, ctt = cumulative(np.ones_like(tc)), cumulative(tc), cumulative(tc * tc)
    n = c1[hi] - c1[lo]
    st, stt = ct[hi] - ct[lo], ctt[hi] - ctt[lo]
    sxx = n * stt - st * st
    stat = np.zeros(t.size)
    for x in (east, north):
        cx, ctx = cumulative(x), cumulative(tc * x)
        sx, stx = cx[hi] - cx[lo], ctx[hi] - ctx[lo]
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (n * stx - st * sx) / sxx
            stat += slope * slope * sxx / (n * r)
    still = (n >= STILL_MIN_FIXES) & (sxx > 0) & (stat < STILL_CHI2)
    for start, stop in _runs(still):
        if t[stop - 1] - t[start] < STILL_MIN_S:
            still[start:stop] = False
    # a car does not move for under a second between stops: a test's false alarm (1 %)
    for start, stop in _runs(~still):
        edged = (start == 0 or still[start - 1]) and (stop == t.size or still[stop])
        if edged and t[min(stop, t.size - 1)] - t[max(start - 1, 0)] < MOVE_MIN_S:
            still[start:stop] = True
    return still


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _profile_loglik(blocks, log_ratio: float) -> float:
    """Concentrated log-likelihood of ``log10(q / r)`` summed over independent blocks."""
    log_f = quad = 0.0
    count = 0
    for grid, fix_at, east, north in blocks:
        terms = _filter(grid, fix_at, east, north, 10.0**log_ratio, keep=False)
        log_f, quad, count = log_f + terms[0], quad + terms[1], count + terms[2]
    if count == 0:
        return -math.inf
    r = quad / (2 * count)  # two axes per fix
    return -0.5 * (2 * log_f + 2 * count * math.log(max(r, 1e-300)) + 2 * count)


def _fit_blocks(grid, fix_at, east, north):
    """Blocks of fixes (grid, fix positions on it, east, north) the noise search runs on."""
    n = fix_at.size
    if n <= FIT_BLOCKS * FIT_BLOCK_FIXES:
        return [(grid, fix_at, east, north)]
    blocks = []
    for start in np.linspace(0, n - FIT_BLOCK_FIXES, FIT_BLOCKS).astype(int):
        stop = start + FIT_BLOCK_FIXES
        g0, g1 = int(fix_at[start]), int(fix_at[stop - 1]) + 1
        blocks.append((grid[g0:g1], fix_at[start:stop] - g0, east[start:stop], north[start:stop]))
    return blocks


def _rts(moments, grid_dt: np.ndarray):
    """RTS smoothed states and covariances (in units of r); ``grid_dt`` the grid's steps."""
    xp, pp, xf, pf = moments
    n = xf.shape[0]
    xs = xf.copy()
    ps = pf.copy()
    for k in range(n - 2, -1, -1):
        dt = grid_dt[k]
        # C = Pf F^T Pp+^-1 with F = [[1, dt], [0, 1]]
        a00, a01, a11 = pf[k]
        b00, b01, b11 = pp[k + 1]
        # Pf F^T
        m00, m01 = a00 + dt * a01, a01
        m10, m11 = a01 + dt * a11, a11
        det = b00 * b11 - b01 * b01
        i00, i01, i11 = b11 / det, -b01 / det, b00 / det
        c00, c01 = m00 * i00 + m01 * i01, m00 * i01 + m01 * i11
        c10, c11 = m10 * i00 + m11 * i01, m10 * i01 + m11 * i11
        for axis in (0, 2):
            dp = xs[k + 1, axis] - xp[k + 1, axis]
            dv = xs[k + 1, axis + 1] - xp[k + 1, axis + 1]
            xs[k, axis] = xf[k, axis] + c00 * dp + c01 * dv
            xs[k, axis + 1] = xf[k, axis + 1] + c10 * dp + c11 * dv
        s00, s01, s11 = ps[k + 1]
        d00, d01, d11 = s00 - b00, s01 - b01, s11 - b11
        # P_s = Pf + C D C^T
        e00 = c00 * (c00 * d00 + c01 * d01) + c01 * (c00 * d01 + c01 * d11)
        e01 = c00 * (c10 * d00 + c11 * d01) + c01 * (c10 * d01 + c11 * d11)
        e11 = c10 * (c10 * d00 + c11 * d01) + c11 * (c10 * d01 + c11 * d11)
        ps[k] = (a00 + e00, a01 + e01, a11 + e11)
    return xs, ps


def gps_track_speed(
    time_s: np.ndarray,
    latitude_deg: np.ndarray,
    longitude_deg: np.ndarray,
    *,
    source: str = "GPS",
    columns: tuple[str, str] = ("latitude", "longitude"),
    rows: int | np.ndarray = 0,
    keys: tuple[str, str] = ("speed.latitude", "speed.longitude"),
) -> GpsSpeed:
    """Speed (m/s) of a GPS track by a constant-velocity RTS smoother on local east/north.

    Parameters
    ----------
    time_s : ndarray, shape (n,)
        Fix times in s, strictly increasing (rows of missing fixes may be left out: a gap).
    latitude_deg, longitude_deg : ndarray, shape (n,)
        WGS84 fixes in degrees; NaN where the receiver had no fix.
    source, columns, rows :
        File, column names and row numbers for errors.

    Returns
    -------
    GpsSpeed
        Speed on the fix times plus the missing fixes of each gap, the gaps, and the fix and
        acceleration noise fitted to the track.
    """
    lat = np.asarray(latitude_deg, dtype=float)
    lon = np.asarray(longitude_deg, dtype=float)
    _check_degrees(lat, "latitude", 90.0, source, columns[0], rows, keys[0])
    _check_degrees(lon, "longitude", 180.0, source, columns[1], rows, keys[1])
    valid = np.isfinite(lat) & np.isfinite(lon)
    if valid.sum() < 3:
        raise InputError(
            source,
            f"columns {columns[0]}, {columns[1]}",
            "at least three GPS fixes",
            f"{int(valid.sum())} fixes with both latitude and longitude",
        )
    interval = float(np.median(np.diff(time_s)))
    east, north = local_enu_m(lat[valid], lon[valid])
    grid, fix_at = _grid(np.asarray(time_s, dtype=float), valid, interval)
    t_fix = grid[fix_at]
    gaps = []
    for k in np.flatnonzero(np.diff(fix_at) > 1):
        gaps.append(
            GpsGap(
                float(t_fix[k]),
                float(t_fix[k + 1]),
                float(math.hypot(east[k + 1] - east[k], north[k + 1] - north[k])),
                int(fix_at[k + 1] - fix_at[k] - 1),
            )
        )
    blocks = _fit_blocks(grid, fix_at, east, north)
    from scipy.optimize import minimize_scalar

    log_ratio = minimize_scalar(
        lambda x: -_profile_loglik(blocks, x),
        bounds=LOG_RATIO_RANGE,
        method="bounded",
        options={"xatol": 0.01},
    ).x
    ratio = 10.0**log_ratio
    innovations = np.full((fix_at.size, 2), np.nan)
    _, quad, count, _ = _filter(
        grid, fix_at, east, north, ratio, keep=False, innovations=innovations
    )
    r = max(quad / (2 * max(count, 1)), MIN_FIX_NOISE_M**2)
    still = standstill_fixes(t_fix, east, north, r)
    _, _, _, moments = _filter(grid, fix_at, east, north, ratio, keep=True, still=still)
    xs, ps = _rts(moments, np.diff(grid))
    speed_sq = xs[:, 1] ** 2 + xs[:, 3] ** 2 - r * ps[:, 2]
    speed = np.sqrt(np.maximum(speed_sq, 0.0))
    return GpsSpeed(
        time_s=grid,
        speed_mps=speed,
        speed_sd_mps=np.sqrt(np.maximum(r * ps[:, 2], 0.0)),
        gaps=gaps,
        still=np.isin(np.arange(grid.size), fix_at[still]),
        record_index=np.flatnonzero(valid)[
            np.searchsorted(fix_at, np.arange(grid.size), side="right") - 1
        ],
        max_abs_deg=(float(np.max(np.abs(lat[valid]))), float(np.max(np.abs(lon[valid])))),
        fix_noise_m=math.sqrt(r),
        accel_noise=ratio * r,
        interval_s=interval,
        innovation_autocorrelation=_autocorrelation(innovations, fix_at, (1, 2)),
        position_sd_m=float(np.median(np.sqrt(np.maximum(r * ps[:, 0], 0.0)))),
    )


def _autocorrelation(innovations: np.ndarray, fix_at: np.ndarray, lags) -> tuple[float, ...]:
    """Autocorrelation of the normalised innovations at fix lags ``lags`` (pairs of fixes
    with no gap between them, both axes pooled); 0 for a white-noise track."""
    out = []
    consecutive = np.diff(fix_at) == 1
    for lag in lags:
        ok = np.ones(max(fix_at.size - lag, 0), dtype=bool)
        for k in range(lag):
            ok &= consecutive[k : k + ok.size]
        a, b = innovations[:-lag][ok], innovations[lag:][ok]
        good = np.isfinite(a) & np.isfinite(b)
        if good.sum() < 10:
            out.append(0.0)
            continue
        a, b = a[good], b[good]
        out.append(float(np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b))))
    return tuple(out)
