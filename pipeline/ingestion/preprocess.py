"""Raw arrays -> the SI signals and profile tables (pure; ingest's compute).

Time-major: one row per strain sample. The strain time base is the pipeline's time base; speed
at its own rate is interpolated onto it, and distance is its trapezoidal integral.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.errors import InputError
from pipeline.quality import QualityRow, measured_row, quality_row
from pipeline.segmentation.distance import distance_from_speed, resample_speed
from pipeline.units import KMH_PER_MPS

STAGE = "ingest"

#: Rows named in errors: an int added to a 0-based sample index, or one row number per sample.
Rows = int | np.ndarray


def _row(rows: Rows, index: int) -> int:
    if isinstance(rows, np.ndarray):
        return int(rows[index])
    return int(index) + rows


#: Longest run of missing voltages (a dropout) kept and flagged, in s; longer runs are refused.
MAX_DROPOUT_S = 1.0
#: The shortest stop (speed below ``schema.STANDSTILL_SPEED_MPS``) flagged inside a drive, s.
MIN_STOP_S = 2.0
#: Speed-record gaps longer than this (s) are flagged (speed interpolated across them), and
#: refused beyond the second limit.
SPEED_GAP_S = 1.0
MAX_SPEED_GAP_S = 10.0
#: Gaps in a surveyed profile (missing points) up to this length in m are filled by linear
#: interpolation at the survey's interval and flagged; a longer gap is refused.
MAX_PROFILE_GAP_M = 1.0
#: A surveyed profile must cover at least this fraction of the drive's distance.
MIN_PROFILE_COVERAGE = 0.5
#: The strain record must overlap the speed record over at least this fraction of its span.
MIN_SPEED_OVERLAP = 0.5
#: Sample intervals (s) a strain record can have (10 Hz to 100 kHz) and a speed record's median
#: interval (s); outside them the time unit is wrong.
STRAIN_INTERVAL_S = (1e-5, 0.1)
SPEED_INTERVAL_S = (1e-4, 2.0)
#: A survey covering less than this fraction of the drive's distance is flagged (the uncovered
#: distance is recorded); below ``MIN_PROFILE_COVERAGE`` it is refused.
FULL_PROFILE_COVERAGE = 0.999


@dataclass(frozen=True)
class SpeedPlan:
    """The speed classes a drive was driven at and the tolerance around them, km/h (params.yaml
    ``segmentation.speed_classes_kmh`` and ``segmentation.class_tolerance_kmh``), against which
    :func:`check_speed_plan` tests the declared speed unit."""

    classes_kmh: tuple[float, ...]
    tolerance_kmh: float


@dataclass(frozen=True)
class IntervalCheck:
    """Plausible sample intervals of a time axis, for :func:`check_time_axis`.

    ``low_s``/``high_s``: the plausible range (s); ``unit_key``: the drive.yaml key of the time
    unit, ``declared``: its value, ``units``: unit name -> s, to say which unit would fit.
    """

    low_s: float
    high_s: float
    what: str
    unit_key: str
    declared: str
    units: dict[str, float]


def check_time_axis(
    time_s: np.ndarray,
    *,
    source: str,
    column: str,
    row_offset: Rows,
    max_jitter: float | None,
    quantity: str = "time",
    unit: str = "s",
    intervals: IntervalCheck | None = None,
) -> float:
    """Check that a time axis has no missing value and strictly increases at a steady rate;
    return its median interval.

    Parameters
    ----------
    time_s : ndarray, shape (n,)
        Sample times in s.
    source, column : str
        File and column named in errors.
    row_offset : int or ndarray
        Added to the 0-based sample index to give the row named in errors (2 for a CSV whose
        header is line 1), or the row number of each sample.
    max_jitter : float or None
        Largest allowed relative deviation of any interval from the median interval; ``None``
        skips the rate check (speed records may be irregular).
    quantity, unit : str
        What the axis holds, for messages (``"distance"``, ``"m"`` for a survey).
    intervals : IntervalCheck, optional
        Refuse a median interval outside the plausible range, naming the time unit that fits.
    """
    missing = np.flatnonzero(np.isnan(time_s))
    if missing.size:
        raise InputError(
            source,
            f"row {_row(row_offset, int(missing[0]))}, column {column}",
            f"a {quantity}",
            "a missing value (an empty cell or NaN)",
        )
    if time_s.size < 2:
        raise InputError(source, f"column {column}", "at least two samples", f"{time_s.size}")
    steps = np.diff(time_s)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        kind = f"a repeated {quantity}" if steps[bad[0]] == 0 else f"{quantity} going backwards"
        raise InputError(
            source,
            f"row {_row(row_offset, i)}, column {column}",
            f"{quantity} increasing past {time_s[i - 1]:.6g} {unit}",
            f"{kind} ({time_s[i]:.6g} {unit})",
        )
    interval = float(np.median(steps))
    if intervals is not None:
        _check_interval(interval, intervals, source, column)
    if max_jitter is not None:
        off = np.flatnonzero(np.abs(steps - interval) > max_jitter * interval)
        if off.size:
            i = int(off[0]) + 1
            raise InputError(
                source,
                f"row {_row(row_offset, i)}, column {column}",
                f"a steady sample interval of {interval:.6g} s",
                f"an interval of {steps[off[0]]:.6g} s (a sample-rate jump or gap)",
            )
    return interval


def _check_interval(interval: float, check: IntervalCheck, source: str, column: str) -> None:
    if check.low_s <= interval <= check.high_s:
        return
    raw = interval / check.units[check.declared]
    fits = [
        name
        for name, scale in check.units.items()
        if name != check.declared and check.low_s <= raw * scale <= check.high_s
    ]
    if fits:
        hint = f"times in {fits[0]} declared as {check.declared}? set {check.unit_key}: {fits[0]}"
    else:
        hint = f"is {check.unit_key} right?"
    raise InputError(
        source,
        f"column {column}",
        f"a {check.what} sample interval within [{check.low_s:g}, {check.high_s:g}] s "
        f"(drive.yaml key {check.unit_key}: {check.declared})",
        f"a median interval of {interval:.6g} s ({hint})",
    )


def check_range(
    values: np.ndarray,
    limit: float,
    *,
    source: str,
    column: str,
    row_offset: Rows,
    what: str,
    lower: float | None = None,
) -> None:
    """Raise when any finite value lies outside ``[lower, limit]`` (``lower`` default -limit)."""
    low = -limit if lower is None else lower
    bad = np.flatnonzero(np.isfinite(values) & ((values > limit) | (values < low)))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            source,
            f"row {_row(row_offset, i)}, column {column}",
            f"{what} within [{low:g}, {limit:g}]",
            f"{values[i]:.6g}",
        )


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` index pairs (stop exclusive) of the runs of True in ``mask``."""
    padded = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def check_dropouts(
    values: np.ndarray,
    time_s: np.ndarray,
    *,
    source: str,
    column: str,
    row_offset: Rows,
    max_dropout_s: float = MAX_DROPOUT_S,
) -> None:
    """Refuse a run of missing values (NaN) longer than ``max_dropout_s`` (s).

    A run of ``k`` missing samples lasts ``k`` sample intervals; shorter runs stay usable (the
    smoother bridges them) and are flagged by :func:`build_signals`.
    """
    interval = float(np.median(np.diff(time_s))) if time_s.size > 1 else 0.0
    for start, stop in _runs(np.isnan(values)):
        duration = (stop - start) * interval
        if duration > max_dropout_s or stop - start == values.size:
            raise InputError(
                source,
                f"rows {_row(row_offset, start)}-{_row(row_offset, stop - 1)}, column {column}",
                f"dropouts (missing values) of at most {max_dropout_s:g} s",
                f"{stop - start} missing samples ({duration:.3g} s)",
            )


def check_speed_record(
    speed_time_s: np.ndarray,
    speed_mps: np.ndarray,
    strain_time_s: np.ndarray,
    *,
    source: str,
    time_column: str,
    speed_column: str,
    row_offset: Rows,
    min_overlap: float = MIN_SPEED_OVERLAP,
    max_gap_s: float = MAX_SPEED_GAP_S,
    standstill_speed_mps: float = schema.STANDSTILL_SPEED_MPS,
) -> None:
    """Refuse a speed record that cannot give the drive's distance.

    It must overlap the strain record over at least ``min_overlap`` (a fraction) of the strain
    time span (else the time units disagree), have no gap longer than ``max_gap_s`` (s), and
    reach ``standstill_speed_mps`` (m/s) somewhere: the car must move.
    """
    start = max(speed_time_s[0], strain_time_s[0])
    stop = min(speed_time_s[-1], strain_time_s[-1])
    span = strain_time_s[-1] - strain_time_s[0]
    if span > 0 and max(stop - start, 0.0) < min_overlap * span:
        raise InputError(
            source,
            f"column {time_column}",
            f"times overlapping the strain record [{strain_time_s[0]:.6g}, "
            f"{strain_time_s[-1]:.6g}] s",
            f"[{speed_time_s[0]:.6g}, {speed_time_s[-1]:.6g}] s (a time-unit mismatch?)",
        )
    steps = np.diff(speed_time_s)
    long = np.flatnonzero(steps > max_gap_s)
    if long.size:
        i = int(long[0]) + 1
        raise InputError(
            source,
            f"row {_row(row_offset, i)}, column {time_column}",
            f"speed samples at most {max_gap_s:g} s apart",
            f"a gap of {steps[long[0]]:.6g} s",
        )
    if not np.any(speed_mps >= standstill_speed_mps):
        raise InputError(
            source,
            f"column {speed_column}",
            f"a drive that moves (a speed of at least {standstill_speed_mps:g} m/s)",
            f"at most {np.max(speed_mps):.3g} m/s throughout",
        )


def stops_inside(
    time_s: np.ndarray,
    speed_mps: np.ndarray,
    min_stop_s: float,
    standstill_speed_mps: float = schema.STANDSTILL_SPEED_MPS,
) -> np.ndarray:
    """Mask of samples in stops of at least ``min_stop_s`` (s) between the first and last
    motion, the car standing below ``standstill_speed_mps`` (m/s).

    The standstills at the two ends of a drive are expected (they give the zero loads); a stop
    in the middle is flagged so that the report shows it.
    """
    slow = speed_mps < standstill_speed_mps
    moving = np.flatnonzero(~slow)
    mask = np.zeros(time_s.size, dtype=bool)
    if moving.size == 0:
        return mask
    for start, stop in _runs(slow):
        inside = start > moving[0] and stop <= moving[-1]
        if inside and time_s[stop - 1] - time_s[start] >= min_stop_s:
            mask[start:stop] = True
    return mask


def speed_gap_mask(
    speed_time_s: np.ndarray, target_time_s: np.ndarray, gap_s: float = SPEED_GAP_S
) -> np.ndarray:
    """Mask of target times inside speed-record gaps longer than ``gap_s`` (interpolated)."""
    mask = np.zeros(target_time_s.size, dtype=bool)
    steps = np.diff(speed_time_s)
    for k in np.flatnonzero(steps > gap_s):
        mask |= (target_time_s > speed_time_s[k]) & (target_time_s < speed_time_s[k + 1])
    return mask


@dataclass(frozen=True)
class SignalsResult:
    """The signals table and its quality rows."""

    signals: pd.DataFrame
    quality: list[QualityRow]


def build_signals(
    strain_time_s: np.ndarray,
    volts_V: dict[str, np.ndarray],
    speed_time_s: np.ndarray,
    speed_mps: np.ndarray,
    *,
    speed_gap_s: float = SPEED_GAP_S,
    min_stop_s: float = MIN_STOP_S,
    standstill_speed_mps: float = schema.STANDSTILL_SPEED_MPS,
    invalid_V: dict[str, np.ndarray] | None = None,
) -> SignalsResult:
    """Put voltages and speed on the strain time base and integrate distance.

    Strain samples outside the time span of the speed record have no speed: they are dropped and
    counted. Missing voltages (NaN) are kept as NaN and counted as flagged dropouts, those an
    MDF file marks invalid (``invalid_V``, a mask per wheel with any) apart. Samples in
    speed gaps longer than ``speed_gap_s`` (s) and in stops of at least ``min_stop_s`` (s) below
    ``standstill_speed_mps`` (m/s) inside the drive are flagged.

    Returns
    -------
    SignalsResult
        ``signals`` has columns ``time_s, speed_mps, distance_m, FL_volt_V ... RR_volt_V``.
    """
    speed_on_strain = resample_speed(speed_time_s, speed_mps, strain_time_s)
    no_speed = ~np.isfinite(speed_on_strain)
    rows = [
        quality_row(
            STAGE,
            "outside speed record",
            schema.SPEED,
            no_speed,
            "dropped",
            "strain samples before the first or after the last speed sample",
        ),
    ]
    keep = ~no_speed
    time_s = strain_time_s[keep]
    speed = speed_on_strain[keep]
    rows.append(
        quality_row(
            STAGE,
            "speed record gap",
            schema.SPEED,
            speed_gap_mask(speed_time_s, time_s, speed_gap_s),
            "flagged",
            f"strain samples in speed gaps longer than {speed_gap_s:g} s (speed interpolated)",
        )
    )
    rows.append(
        quality_row(
            STAGE,
            "standstill inside the drive",
            schema.SPEED,
            stops_inside(time_s, speed, min_stop_s, standstill_speed_mps),
            "flagged",
            f"strain samples in stops of at least {min_stop_s:g} s between the first and last "
            f"motion (speed below {standstill_speed_mps:g} m/s)",
        )
    )
    frame = {
        schema.TIME: time_s,
        schema.SPEED: speed,
        schema.DISTANCE: distance_from_speed(time_s, speed),
    }
    for wheel in schema.WHEELS:
        values = volts_V[wheel][keep]
        invalid = (invalid_V or {}).get(wheel)
        invalid = np.zeros(values.size, dtype=bool) if invalid is None else invalid[keep]
        rows.append(
            quality_row(
                STAGE,
                "missing voltage",
                schema.volt(wheel),
                np.isnan(values) & ~invalid,
                "flagged",
                "empty cells, treated as missing downstream",
            )
        )
        if invalid.any():
            rows.append(
                quality_row(
                    STAGE,
                    "invalid voltage",
                    schema.volt(wheel),
                    invalid,
                    "flagged",
                    "samples the MDF file marks invalid (invalidation bits), treated as missing "
                    "downstream (the smoother bridges them)",
                )
            )
        frame[schema.volt(wheel)] = values
    return SignalsResult(pd.DataFrame(frame, columns=list(schema.SIGNALS_COLUMNS)), rows)


def check_profile_coverage(
    profile_distance_m: np.ndarray,
    drive_distance_m: float,
    *,
    source: str,
    column: str,
    min_coverage: float = MIN_PROFILE_COVERAGE,
) -> None:
    """Refuse a survey covering less than ``min_coverage`` (a fraction) of ``[0, drive]``.

    A drive much longer than its profile means a unit disagrees (km/h read as m/s gives 3.6
    times the distance; a distance axis in mm read as m a profile 1000 times too long still
    covers it, but its heights then fail the range check).
    """
    if drive_distance_m <= 0:
        return
    low, high = float(profile_distance_m[0]), float(profile_distance_m[-1])
    covered = max(min(high, drive_distance_m) - max(low, 0.0), 0.0)
    if covered < min_coverage * drive_distance_m:
        raise InputError(
            source,
            f"column {column}",
            f"a profile covering at least {min_coverage:.0%} of the drive's "
            f"{drive_distance_m:.6g} m (integrated speed)",
            f"[{low:.6g}, {high:.6g}] m (a speed or distance unit mismatch?)",
        )


@dataclass(frozen=True)
class ProfileResult:
    """The profile table and its quality rows."""

    profile: pd.DataFrame
    quality: list[QualityRow]


def profile_from_distance_axis(
    distance_m: np.ndarray,
    heights_m: dict[str, np.ndarray],
    *,
    source: str = "road profile",
    column: str = "distance",
    row_offset: Rows = 0,
    max_gap_m: float = MAX_PROFILE_GAP_M,
) -> ProfileResult:
    """A surveyed profile on its own distance axis (already validated increasing).

    Points with a missing height on either track are dropped and counted. Gaps (a step longer
    than 1.5 survey intervals, the median step, e.g. rows missing from the file or dropped
    points) up to ``max_gap_m`` are filled at the survey interval by linear interpolation, and
    the inserted points counted; a longer gap raises InputError naming the row after it.
    """
    missing = np.zeros(distance_m.size, dtype=bool)
    per_track = []
    for track in schema.TRACKS:
        gap = np.isnan(heights_m[track])
        per_track.append(f"{track} {int(gap.sum())}")
        missing |= gap
    # one row per dropped point (not per track) so that the counts add up
    rows = [
        quality_row(
            STAGE,
            "missing height",
            "height",
            missing,
            "dropped",
            f"profile points without a height on either track ({', '.join(per_track)})",
        )
    ]
    kept = np.flatnonzero(~missing)
    if kept.size < 2:
        raise InputError(source, "", "at least two profile points with heights", f"{kept.size}")
    x = distance_m[kept]
    interval = float(np.median(np.diff(distance_m)))
    steps = np.diff(x)
    too_long = np.flatnonzero((steps > max_gap_m) & (steps > 1.5 * interval))
    if too_long.size:
        k = int(too_long[0])
        raise InputError(
            source,
            f"row {_row(row_offset, int(kept[k + 1]))}, column {column}",
            f"profile points at most {max_gap_m:g} m apart (survey interval {interval:.4g} m)",
            f"a gap of {steps[k]:.4g} m after {x[k]:.6g} m",
        )
    inserted = []
    for k in np.flatnonzero(steps > 1.5 * interval):
        n = int(np.rint(steps[k] / interval)) - 1
        inserted.append(x[k] + steps[k] * np.arange(1, n + 1) / (n + 1))
    new = np.concatenate(inserted) if inserted else np.zeros(0)
    grid = np.concatenate([x, new])
    order = np.argsort(grid, kind="stable")
    grid = grid[order]
    rows.append(
        quality_row(
            STAGE,
            "profile gap filled",
            "height",
            (np.arange(grid.size) >= x.size)[order],
            "flagged",
            f"points inserted by linear interpolation in gaps of at most {max_gap_m:g} m",
        )
    )
    frame = {schema.DISTANCE: grid}
    for track in schema.TRACKS:
        frame[schema.height(track)] = np.interp(grid, x, heights_m[track][kept])
    return ProfileResult(pd.DataFrame(frame, columns=list(schema.PROFILE_COLUMNS)), rows)


def profile_from_time_axis(
    height_time_s: np.ndarray,
    heights_m: dict[str, np.ndarray],
    signals: pd.DataFrame,
    *,
    sample_interval_m: float,
    max_gap_m: float = MAX_PROFILE_GAP_M,
) -> ProfileResult:
    """Heights measured on the car (time axis) -> a profile on a regular distance grid.

    Each height sample is placed at the drive distance at its time (interpolated from the
    signals table's integrated speed). Samples while the car does not advance (standstill) and
    samples outside the drive's time span are dropped and counted; the rest are interpolated onto
    ``0, sample_interval_m, 2 sample_interval_m, ...`` within the covered distance by a cubic
    spline on their own (time) axis, evaluated at the time the car reaches each grid point.
    Linear interpolation between samples would damp the wheel-hop band: a 12 Hz component
    sampled at 200 Hz loses sinc^2(12/200) - 1 = -1.2 % of its amplitude, which the
    identification reads as a 1-2 % too stiff tyre.
    """
    time_s = signals[schema.TIME].to_numpy()
    distance_of_time = signals[schema.DISTANCE].to_numpy()
    outside = (height_time_s < time_s[0]) | (height_time_s > time_s[-1])
    distance = np.interp(height_time_s, time_s, distance_of_time)
    advancing = np.ones(distance.size, dtype=bool)
    # keep the first sample of each distance; later samples at the same distance add nothing
    advancing[1:] = np.diff(distance) > 1e-9
    missing = np.zeros(distance.size, dtype=bool)
    for track in schema.TRACKS:
        missing |= np.isnan(heights_m[track])
    rows = [
        quality_row(
            STAGE,
            "outside drive time",
            "height",
            outside,
            "dropped",
            "height samples outside the strain time span",
        ),
        quality_row(
            STAGE,
            "not advancing",
            "height",
            ~advancing & ~outside,
            "dropped",
            "height samples while the car stands still",
        ),
        quality_row(
            STAGE,
            "missing height",
            "height",
            missing & advancing & ~outside,
            "dropped",
            "height samples without a value",
        ),
    ]
    keep = advancing & ~outside & ~missing
    rows.append(
        measured_row(
            STAGE,
            "height samples used",
            "height",
            int(keep.sum()),
            f"samples kept and interpolated onto a {sample_interval_m:g} m distance grid",
        )
    )
    if keep.sum() < 2:
        raise InputError(
            "road heights", "", "at least two samples while driving", f"{int(keep.sum())}"
        )
    x = distance[keep]
    steps = np.diff(x)
    too_long = np.flatnonzero(steps > max_gap_m)
    if too_long.size:
        k = int(too_long[0])
        raise InputError(
            "road heights",
            f"time {height_time_s[keep][k + 1]:.6g} s",
            f"height samples at most {max_gap_m:g} m of travel apart",
            f"a gap of {steps[k]:.4g} m after {x[k]:.6g} m",
        )
    grid = np.arange(np.ceil(x[0] / sample_interval_m), np.floor(x[-1] / sample_interval_m) + 1)
    grid = grid * sample_interval_m
    from scipy.interpolate import make_interp_spline

    kept_time_s = height_time_s[keep]
    grid_time_s = np.interp(grid, x, kept_time_s)
    degree = min(3, kept_time_s.size - 1)
    frame = {schema.DISTANCE: grid}
    for track in schema.TRACKS:
        spline = make_interp_spline(kept_time_s, heights_m[track][keep], k=degree)
        frame[schema.height(track)] = spline(grid_time_s)
    return ProfileResult(pd.DataFrame(frame, columns=list(schema.PROFILE_COLUMNS)), rows)


#: WGS84 ellipsoid: semi-major axis (m) and first eccentricity squared.
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


def local_enu_m(latitude_deg: np.ndarray, longitude_deg: np.ndarray) -> tuple[np.ndarray, ...]:
    """East and north (m) of GPS fixes in the tangent plane at the first fix (WGS84, height 0).

    Geodetic -> ECEF -> local ENU; over the tens of km of a drive the plane's scale error is
    below 1e-5.
    """
    lat = np.radians(latitude_deg)
    lon = np.radians(longitude_deg)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    x = n * np.cos(lat) * np.cos(lon)
    y = n * np.cos(lat) * np.sin(lon)
    z = n * (1.0 - WGS84_E2) * np.sin(lat)
    lat0, lon0 = lat[0], lon[0]
    dx, dy, dz = x - x[0], y - y[0], z - z[0]
    east = -np.sin(lon0) * dx + np.cos(lon0) * dy
    north = -np.sin(lat0) * np.cos(lon0) * dx - np.sin(lat0) * np.sin(lon0) * dy + np.cos(lat0) * dz
    return east, north


def check_speed_plan(
    speed_mps: np.ndarray,
    *,
    source: str,
    column: str,
    unit_key: str,
    declared: str,
    units: dict[str, float],
    classes_kmh: tuple[float, ...],
    tolerance_kmh: float,
    standstill_speed_mps: float = schema.STANDSTILL_SPEED_MPS,
) -> None:
    """Refuse a speed record outside the speed plan that another speed unit would fit.

    The drive's top speed (95th percentile while moving) must lie within the plan's classes
    widened by ``tolerance_kmh``, or else no other unit may bring it onto a class: m/s read as
    km/h shrinks a 40 km/h drive to 11 km/h and its distance 3.6 times, which every later
    check would accept.
    """
    moving = speed_mps[speed_mps >= standstill_speed_mps]
    if not classes_kmh or moving.size == 0:
        return
    top_kmh = float(np.percentile(moving, 95)) * KMH_PER_MPS
    low, high = min(classes_kmh) - tolerance_kmh, max(classes_kmh) + tolerance_kmh
    if low <= top_kmh <= high:
        return
    for name, scale in units.items():
        if name == declared:
            continue
        alternative = top_kmh * scale / units[declared]
        if any(abs(alternative - c) <= tolerance_kmh for c in classes_kmh):
            raise InputError(
                source,
                f"column {column}",
                f"a top speed near the speed plan {list(classes_kmh)} km/h "
                f"(params.yaml segmentation.speed_classes_kmh)",
                f"{top_kmh:.3g} km/h with drive.yaml key {unit_key}: {declared}, "
                f"{alternative:.3g} km/h as {name} (speed in {name} declared as {declared}? "
                f"set {unit_key}: {name}; for a drive this slow, its own speed plan in "
                "segmentation.speed_classes_kmh)",
            )


def check_drive_length(
    profile_distance_m: np.ndarray,
    drive_distance_m: float,
    *,
    source: str,
    column: str,
    unit_key: str,
    declared: str,
    units: dict[str, float],
    tolerance: float = 0.1,
) -> None:
    """Refuse a drive much shorter than its survey when another speed unit makes them agree.

    A drive may cover only part of a surveyed road, so a short drive alone is no error; one
    whose length another speed unit would bring within ``tolerance`` of the survey's is.
    """
    length = float(profile_distance_m[-1] - profile_distance_m[0])
    if drive_distance_m <= 0 or drive_distance_m >= 0.5 * length:
        return
    for name, scale in units.items():
        if name == declared or scale <= units[declared]:
            continue
        alternative = drive_distance_m * scale / units[declared]
        if abs(alternative / length - 1.0) <= tolerance:
            raise InputError(
                source,
                f"column {column}",
                f"a drive of about the survey's {length:.6g} m",
                f"{drive_distance_m:.6g} m integrated from speed with drive.yaml key {unit_key}: "
                f"{declared}, {alternative:.6g} m as {name} (speed in {name} declared as "
                f"{declared}? set {unit_key}: {name})",
            )


def profile_coverage_rows(
    profile_distance_m: np.ndarray, drive_distance_m: np.ndarray
) -> list[QualityRow]:
    """Quality rows saying which drive distance the survey covers (before alignment).

    ``survey covers from`` / ``survey covers to`` (measured, m of drive distance) and
    ``outside survey`` (flagged: strain samples whose drive distance lies outside the survey's
    distance range; the alignment may move the range by up to its largest offset).
    """
    low, high = float(profile_distance_m[0]), float(profile_distance_m[-1])
    total = float(drive_distance_m[-1]) if drive_distance_m.size else 0.0
    covered = max(min(high, total) - max(low, 0.0), 0.0)
    fraction = covered / total if total > 0 else 1.0
    outside = (drive_distance_m < low) | (drive_distance_m > high)
    return [
        measured_row(
            STAGE, "survey covers from", schema.DISTANCE, max(low, 0.0), "m of drive distance"
        ),
        measured_row(
            STAGE, "survey covers to", schema.DISTANCE, min(high, total), "m of drive distance"
        ),
        measured_row(
            STAGE,
            "survey coverage",
            schema.DISTANCE,
            fraction,
            f"fraction of the drive's {total:.6g} m inside the survey [{low:.6g}, {high:.6g}] m",
        ),
        quality_row(
            STAGE,
            "outside survey",
            schema.DISTANCE,
            outside if fraction < FULL_PROFILE_COVERAGE else np.zeros(outside.size, dtype=bool),
            "flagged",
            f"strain samples beyond the survey's [{low:.6g}, {high:.6g}] m; sections there are "
            "not covered in full",
        ),
    ]
