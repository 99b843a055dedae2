"""Roughness per section and per fixed interval: the compute behind the ``roughness`` stage.

Input profile: a DataFrame with ``distance_m`` and one or both of ``left_height_m``,
``right_height_m`` (regular or irregular distance; NaN heights are dropped per track).

Rules:

* IRI: one Golden Car run per track over the whole profile, initialised at its first point
  (11 m rule), 250 mm moving average; a section's IRI is the mean rectified slope of the steps
  whose midpoint lies in ``[start_m, end_m)``. NaN where the section has no profile.
* The other statistics use the profile inside ``[start_m, end_m)`` on the regular grid of the
  run (irregular input is resampled): ``rms_height_m`` and ``correlation_length_m`` (1/e) after a
  linear detrend; ``dominant_wavelength_m`` is the wavelength of the largest FFT amplitude within
  the ISO 8608 fit band (1/2.83 m to 1/0.011 m); ``gd_n0_m3`` and ``waviness`` the ISO 8608 fit
  (0.011-2.83 cycles/m), NaN (class None) when the section is shorter than 1 / 0.011 m = 91 m
  or has too few points, see :func:`pipeline.road.psd.fit_iso8608`. Sections with fewer than
  8 profile points get NaN for every statistic except the IRI.
* Track ``"mean"`` (only when both tracks exist): ``iri_m_per_km`` is the MRI (mean of the two
  tracks' IRI); ``rms_height_m``, ``gd_n0_m3`` and ``waviness`` are the means of the two tracks,
  ``iso8608_class`` the class of that mean Gd(n0); ``dominant_wavelength_m`` and
  ``correlation_length_m`` are NaN.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from pipeline.road.iri import RegularProfile, iri, regular_profile
from pipeline.road.psd import FIT_BAND_CYCLES_PER_M, fit_profile_iso8608, iso8608_class
from pipeline.road.statistics import correlation_function, harmonic_analysis, rms_height
from pipeline.schema import DISTANCE, SECTION_ID, TRACKS, height

if TYPE_CHECKING:
    from pipeline.segmentation.distance_map import DistanceMap

ROUGHNESS_COLUMNS: tuple[str, ...] = (
    SECTION_ID,
    "track",
    "start_m",
    "end_m",
    "iri_m_per_km",
    "rms_height_m",
    "gd_n0_m3",
    "waviness",
    "iso8608_class",
    "dominant_wavelength_m",
    "correlation_length_m",
)
INTERVAL_COLUMNS: tuple[str, ...] = ("start_m", "end_m", "track", "iri_m_per_km")
#: Column of the roughness tables naming where a row's road came from.
SOURCE = "source"
#: ``survey``: a profiler's survey; ``onboard``: height sensors on the car; ``estimated``: the
#: road estimated from the car's own wheel loads (stage ``road_estimate``).
SURVEY, ONBOARD, ESTIMATED = "survey", "onboard", "estimated"
SOURCES: tuple[str, ...] = (SURVEY, ONBOARD, ESTIMATED)
#: The sources that measured the road.
MEASURED_SOURCES: tuple[str, ...] = (SURVEY, ONBOARD)
MEAN_TRACK = "mean"
MIN_STATISTICS_POINTS = 8


def road_source(axis_is_time: bool) -> str:
    """``onboard`` for heights on the car's time axis, else ``survey``."""
    return ONBOARD if axis_is_time else SURVEY


def measured_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of a roughness table whose road was measured (survey or on-car sensors).

    A table without a ``source`` column is all measured (the roughness tables before the
    estimate joined them).
    """
    if SOURCE not in table.columns:
        return table
    return table[table[SOURCE].isin(MEASURED_SOURCES)]


def estimated_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of a roughness table estimated from the wheel loads."""
    if SOURCE not in table.columns:
        return table.head(0)
    return table[table[SOURCE] == ESTIMATED]


def preferred_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The measured rows when there are any, else the estimated ones (a drive without road
    input): one source, never a mix. Check ``source`` to say which it is."""
    measured = measured_rows(table)
    return measured if len(measured) else estimated_rows(table)


def _tracks(profile: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    if DISTANCE not in profile.columns:
        raise ValueError(f"profile needs a {DISTANCE!r} column, has {list(profile.columns)}")
    distance = profile[DISTANCE].to_numpy(dtype=float)
    out = {}
    for track in TRACKS:
        column = height(track)
        if column in profile.columns:
            h = profile[column].to_numpy(dtype=float)
            ok = np.isfinite(h) & np.isfinite(distance)
            if ok.sum() >= 2:
                order = np.argsort(distance[ok], kind="stable")
                out[track] = (distance[ok][order], h[ok][order])
    if not out:
        raise ValueError("profile has no usable left_height_m or right_height_m column")
    return out


def _section_statistics(grid: RegularProfile, start: float, end: float) -> dict[str, object]:
    dx = grid.sample_interval_m
    x = grid.distance_m
    h = grid.height_m[(x >= start) & (x < end)]
    nan = float("nan")
    stats: dict[str, object] = {
        "rms_height_m": nan,
        "gd_n0_m3": nan,
        "waviness": nan,
        "iso8608_class": None,
        "dominant_wavelength_m": nan,
        "correlation_length_m": nan,
    }
    if h.size < MIN_STATISTICS_POINTS:
        return stats
    low, high = FIT_BAND_CYCLES_PER_M
    fit = fit_profile_iso8608(h, dx)
    harmonics = harmonic_analysis(
        h, dx, top_k=1, min_wavelength_m=1 / high, max_wavelength_m=1 / low
    )
    stats.update(
        rms_height_m=rms_height(h),
        gd_n0_m3=fit.gd_n0_m3,
        waviness=fit.waviness,
        iso8608_class=fit.iso8608_class,
        dominant_wavelength_m=harmonics.dominant_wavelength_m,
        correlation_length_m=correlation_function(h, dx).correlation_length_m(),
    )
    return stats


def roughness_by_section(profile: pd.DataFrame, sections: pd.DataFrame) -> pd.DataFrame:
    """Roughness of each section and track (rules in the module docstring).

    Parameters
    ----------
    profile : DataFrame
        ``distance_m``, ``left_height_m`` and/or ``right_height_m`` (m).
    sections : DataFrame
        ``section_id``, ``start_m``, ``end_m``.

    Returns
    -------
    DataFrame
        Columns ``ROUGHNESS_COLUMNS``, one row per section x track (``left``, ``right``,
        ``mean``), sorted by section order then track.
    """
    for column in (SECTION_ID, "start_m", "end_m"):
        if column not in sections.columns:
            raise ValueError(f"sections need a {column!r} column, have {list(sections.columns)}")
    starts = sections["start_m"].to_numpy(dtype=float)
    ends = sections["end_m"].to_numpy(dtype=float)
    ids = sections[SECTION_ID].to_list()
    per_track: dict[str, list[dict[str, object]]] = {}
    for track, (distance, h) in _tracks(profile).items():
        run = iri(distance, h)
        grid = regular_profile(distance, h)
        values = run.iri_in_ranges(starts, ends)
        per_track[track] = [
            {"iri_m_per_km": float(values[i]), **_section_statistics(grid, starts[i], ends[i])}
            for i in range(starts.size)
        ]
    rows = []
    for i, section_id in enumerate(ids):
        base = {SECTION_ID: section_id, "start_m": starts[i], "end_m": ends[i]}
        for track in TRACKS:
            if track in per_track:
                rows.append({**base, "track": track, **per_track[track][i]})
        if len(per_track) == 2:
            left, right = per_track["left"][i], per_track["right"][i]
            mean = {
                key: 0.5 * (left[key] + right[key])
                for key in ("iri_m_per_km", "rms_height_m", "gd_n0_m3", "waviness")
            }
            rows.append(
                {
                    **base,
                    "track": MEAN_TRACK,
                    **mean,
                    "iso8608_class": iso8608_class(mean["gd_n0_m3"]),
                    "dominant_wavelength_m": float("nan"),
                    "correlation_length_m": float("nan"),
                }
            )
    return pd.DataFrame(rows, columns=list(ROUGHNESS_COLUMNS))


def roughness_by_interval(profile: pd.DataFrame, interval_m: float = 100.0) -> pd.DataFrame:
    """IRI per fixed interval from the first profile point, per track (and ``mean`` = MRI).

    Intervals ``[x0 + k L, x0 + (k+1) L)`` cover the profile from its first point x0; the last
    one ends at the profile end. One Golden Car run per track, state carried across intervals.

    Returns
    -------
    DataFrame
        Columns ``start_m, end_m, track, iri_m_per_km``, sorted by start then track.
    """
    if not np.isfinite(interval_m) or interval_m <= 0:
        raise ValueError(f"interval_m must be positive, got {interval_m}")
    tracks = _tracks(profile)
    first = min(d[0] for d, _ in tracks.values())
    last = max(d[-1] for d, _ in tracks.values())
    n = max(int(np.ceil((last - first) / interval_m - 1e-9)), 1)
    starts = first + interval_m * np.arange(n)
    ends = np.minimum(starts + interval_m, last)
    values = {t: iri(d, h).iri_in_ranges(starts, ends) for t, (d, h) in tracks.items()}
    if len(values) == 2:
        values[MEAN_TRACK] = 0.5 * (values["left"] + values["right"])
    order = [t for t in (*TRACKS, MEAN_TRACK) if t in values]
    frame = pd.DataFrame(
        {
            "start_m": np.repeat(starts, len(order)),
            "end_m": np.repeat(ends, len(order)),
            "track": np.tile(np.array(order, dtype=object), n),
            "iri_m_per_km": np.column_stack([values[t] for t in order]).ravel(),
        }
    )
    return frame[list(INTERVAL_COLUMNS)]


def roughness_on_profile_axis(
    profile: pd.DataFrame, sections: pd.DataFrame, distance_map: DistanceMap, interval_m: float
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Roughness per section and per interval of a profile on its own distance axis.

    Roughness is computed on the profile's own axis (its heights per metre of road): each
    section's limits are moved there through ``distance_map`` (drive -> profile distance); the
    tables give distances on the drive's axis (the section's own limits, and the intervals'
    limits moved back through the map).

    Returns
    -------
    (DataFrame, DataFrame)
        :func:`roughness_by_section` and :func:`roughness_by_interval` with ``start_m`` and
        ``end_m`` in drive distance, m.
    """
    on_profile = sections.assign(
        start_m=distance_map.profile_distance(sections["start_m"].to_numpy(dtype=float)),
        end_m=distance_map.profile_distance(sections["end_m"].to_numpy(dtype=float)),
    )
    by_section = roughness_by_section(profile, on_profile)
    for column in ("start_m", "end_m"):
        by_section[column] = by_section[SECTION_ID].map(
            dict(zip(sections[SECTION_ID], sections[column], strict=True))
        )
    intervals = roughness_by_interval(profile, interval_m)
    for column in ("start_m", "end_m"):
        intervals[column] = distance_map.drive_distance(intervals[column].to_numpy())
    return by_section, intervals
