"""Cut a drive into sections: fixed length along the road, or runs at one speed class.

Pure compute: arrays in SI units in, one DataFrame row per section out. Speeds in the section
table are in km/h because they are labels for people (the speed plan is stated in km/h).

Rules (the same in both modes)
------------------------------
Sections partition the samples: section ``k`` holds samples ``start_index <= i < end_index``,
the first section starts at sample 0, ``start_index`` of ``k + 1`` equals ``end_index`` of ``k``
and the last ends at ``n``. In distance and time the sections partition ``[d_0, d_{n-1}]`` and
``[t_0, t_{n-1}]``: ``end_m`` and ``end_s`` of ``k`` equal ``start_m`` and ``start_s`` of
``k + 1``.

Statistics are over the section's samples. The samples are on the strain time base, which is
regular, so a share of samples is a share of time.

- ``nominal_speed_kmh``: the speed class nearest to the median speed, if that median is within
  ``class_tolerance_kmh`` of it; otherwise NaN (standstill, a class never reached, a speed
  between classes when ``class_tolerance_kmh`` is below half the class spacing, or faster than
  every class).
- ``steady_fraction``: share of samples within ``steady_tolerance_kmh`` of the nominal speed
  (NaN when there is no nominal speed). ``steady``: ``steady_fraction >= steady_min_fraction``.
- ``regime``, the first that applies:

  1. ``"standstill"``: median speed below ``standstill_speed_mps`` (stopped more than half
     the time);
  2. ``"steady"``: ``steady`` is true;
  3. ``"accelerating"`` / ``"decelerating"``: the median speed of the last tenth of the samples
     minus that of the first tenth is at least ``trend_min_change_kmh`` (up / down) and at least
     half the section's speed range (max - min), i.e. the speed mostly goes one way;
  4. ``"mixed"``: anything else, e.g. a stop in the middle with the same speed before and after,
     or a constant speed that fits no class.

``"fixed_length"`` mode
    Section edges at ``d_0 + k L`` (``L = section_length_m``). A sample with
    ``d_i >= d_0 + k L`` belongs to section ``k`` or later. ``start_m``/``end_m`` are the
    edges themselves (the first section starts at ``d_0``, the last ends at ``d_{n-1}``), and
    ``start_s``/``end_s`` the times the drive reaches them, interpolated linearly between the two
    samples either side. The last section, shorter than ``L``, is kept with ``partial`` true
    (crumbs below ``1e-9 L`` from rounding are merged into the section before). A stop in the
    middle does not change the number of sections, since the car covers no distance while
    stopped; the section holding the stop is not steady and its regime is ``"mixed"`` (or
    ``"standstill"`` if the stop is longer than the rest of its section). An edge that no sample
    reaches (a jump in distance longer than ``L`` between two samples) is dropped, so the section
    before covers the jump; sections never hold zero samples.

``"speed_class"`` mode
    Each sample is labelled with the class within ``steady_tolerance_kmh`` of its speed (the
    nearest if several), ``standstill`` below ``standstill_speed_mps``, or none. Interruptions
    by unlabelled samples lasting at most ``max_interruption_s`` between two runs of the same
    class are bridged (noise spikes). Class runs shorter than ``min_length_m`` become unlabelled.
    Each remaining class run is a section, and so is each standstill run and each stretch of
    unlabelled samples between them (acceleration, deceleration, speeds outside every class).
    A standstill therefore always breaks a class run. Boundaries are at samples:
    ``start_m = d[start_index]``, ``start_s = t[start_index]``. ``partial`` is always false in
    this mode (sections have no target length).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError
from pipeline.schema import STANDSTILL_SPEED_MPS
from pipeline.units import KMH_PER_MPS

#: Columns of the section table, in order.
SECTION_COLUMNS: tuple[str, ...] = (
    "section_id",
    "start_m",
    "end_m",
    "length_m",
    "start_s",
    "end_s",
    "start_index",
    "end_index",
    "nominal_speed_kmh",
    "median_speed_kmh",
    "mean_speed_kmh",
    "min_speed_kmh",
    "max_speed_kmh",
    "steady_fraction",
    "steady",
    "regime",
    "partial",
)

REGIMES: tuple[str, ...] = ("steady", "accelerating", "decelerating", "mixed", "standstill")

_SETTINGS_SOURCE = "params.yaml"
_SETTINGS_SECTION = "segmentation"
_LABEL_NONE = -1
_LABEL_STANDSTILL = -2
_PARTIAL_REL_TOL = 1e-9
_EDGE_SHARE = 0.1


@dataclass(frozen=True)
class SectionSettings:
    """How to cut a drive into sections (params.yaml section ``segmentation``).

    Parameters
    ----------
    mode : {"fixed_length", "speed_class"}
        Sections of a fixed length along the road, or runs at one speed class.
    section_length_m : float
        Section length in m (fixed_length mode). Default 2000.
    speed_classes_kmh : tuple of float
        Nominal speeds of the speed plan in km/h, sorted on construction. Default 40/60/80/100.
    steady_tolerance_kmh : float
        Half-width in km/h of the band around the nominal speed counted as steady, and of the
        band that labels a sample with a class in speed_class mode. Default 5.
    steady_min_fraction : float
        Share of samples in the band, in (0, 1], for a section to be steady. Default 0.9.
    min_length_m : float
        Shortest class run kept as a class section in speed_class mode, in m. Default 500.
    standstill_speed_mps : float
        Speeds below this (m/s) count as standing still. Not a key of the section: the loader
        sets it from ``ingest.standstill_speed_mps``, the one standstill threshold of every
        stage (default ``schema.STANDSTILL_SPEED_MPS``, 0.3).
    class_tolerance_kmh : float
        Largest distance in km/h between a section's median speed and the nearest class for the
        class to be its nominal speed. Default 10 (half the default class spacing).
    trend_min_change_kmh : float
        Smallest net speed change in km/h across a section to call it accelerating or
        decelerating. Default 5 (a transition between adjacent default classes, from 45 to
        55 km/h, must count).
    max_interruption_s : float
        Longest interruption in s bridged inside a class run (speed_class mode). Default 2.
    """

    mode: Literal["fixed_length", "speed_class"] = "fixed_length"
    section_length_m: float = 2000.0
    speed_classes_kmh: tuple[float, ...] = (40.0, 60.0, 80.0, 100.0)
    steady_tolerance_kmh: float = 5.0
    steady_min_fraction: float = 0.9
    min_length_m: float = 500.0
    standstill_speed_mps: float = STANDSTILL_SPEED_MPS
    class_tolerance_kmh: float = 10.0
    trend_min_change_kmh: float = 5.0
    max_interruption_s: float = 2.0

    def __post_init__(self) -> None:
        if self.mode not in ("fixed_length", "speed_class"):
            self._reject("mode", '"fixed_length" or "speed_class"', repr(self.mode))
        for name in fields(self):
            if name.name in ("mode", "speed_classes_kmh"):
                continue
            value = getattr(self, name.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                self._reject(name.name, "a number", repr(value))
            if not math.isfinite(value):
                self._reject(name.name, "a finite number", repr(value))
            object.__setattr__(self, name.name, float(value))
        for name in ("section_length_m", "steady_tolerance_kmh", "class_tolerance_kmh"):
            if getattr(self, name) <= 0.0:
                self._reject(name, "a value > 0", repr(getattr(self, name)))
        for name in (
            "min_length_m",
            "standstill_speed_mps",
            "trend_min_change_kmh",
            "max_interruption_s",
        ):
            if getattr(self, name) < 0.0:
                self._reject(name, "a value >= 0", repr(getattr(self, name)))
        if not 0.0 < self.steady_min_fraction <= 1.0:
            self._reject("steady_min_fraction", "a share in (0, 1]", repr(self.steady_min_fraction))
        classes = self.speed_classes_kmh
        if isinstance(classes, str) or not hasattr(classes, "__iter__"):
            self._reject("speed_classes_kmh", "a list of speeds in km/h", repr(classes))
        values = list(classes)
        if not values or any(
            isinstance(c, bool) or not isinstance(c, numbers.Real) or not math.isfinite(c) or c <= 0
            for c in values
        ):
            self._reject("speed_classes_kmh", "a non-empty list of speeds > 0 km/h", repr(classes))
        ordered = tuple(sorted(float(c) for c in values))
        if len(set(ordered)) != len(ordered):
            self._reject("speed_classes_kmh", "distinct speeds", repr(classes))
        object.__setattr__(self, "speed_classes_kmh", ordered)

    @staticmethod
    def _reject(name: str, expected: str, found: str) -> None:
        raise InputError(_SETTINGS_SOURCE, f"{_SETTINGS_SECTION}.{name}", expected, found)


def split_sections(
    time_s: ArrayLike,
    distance_m: ArrayLike,
    speed_mps: ArrayLike,
    settings: SectionSettings | None = None,
) -> pd.DataFrame:
    """Cut a drive into sections and describe each one.

    See the module docstring for the rules of both modes, the nominal speed, steadiness and the
    regime labels.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Sample times in s, finite and strictly increasing, ``n >= 1``.
    distance_m : array_like, shape (n,)
        Distance along the drive in m, finite and non-decreasing
        (e.g. :func:`pipeline.segmentation.distance.distance_from_speed`).
    speed_mps : array_like, shape (n,)
        Speed in m/s, finite.
    settings : SectionSettings, optional
        Defaults to ``SectionSettings()`` (2000 m sections, classes 40/60/80/100 km/h).

    Returns
    -------
    pandas.DataFrame
        One row per section, in drive order, with the columns of :data:`SECTION_COLUMNS`:
        ``section_id`` (int, 0..), ``start_m``, ``end_m``, ``length_m`` (m), ``start_s``,
        ``end_s`` (s), ``start_index``, ``end_index`` (int, end exclusive),
        ``nominal_speed_kmh`` (NaN where no class fits), ``median_speed_kmh``,
        ``mean_speed_kmh``, ``min_speed_kmh``, ``max_speed_kmh``, ``steady_fraction`` (0..1 or
        NaN), ``steady`` (bool), ``regime`` (one of :data:`REGIMES`), ``partial`` (bool).

    Raises
    ------
    InputError
        If the arrays are not 1-D of one length ``n >= 1``, a value is not finite, times are not
        strictly increasing or distances decrease.
    """
    settings = SectionSettings() if settings is None else settings
    t, d, v = _check_drive(time_s, distance_m, speed_mps)
    if settings.mode == "fixed_length":
        starts, start_m, start_s, partial = _fixed_length_boundaries(t, d, settings)
    else:
        starts = _speed_class_boundaries(t, d, v, settings)
        start_m, start_s = d[starts], t[starts]
        partial = False
    return _section_table(t, d, v, starts, start_m, start_s, partial, settings)


def _check_drive(
    time_s: ArrayLike, distance_m: ArrayLike, speed_mps: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    source = "drive signals"
    arrays = []
    for name, values in (("time_s", time_s), ("distance_m", distance_m), ("speed_mps", speed_mps)):
        array = np.asarray(values, dtype=np.float64)
        if array.ndim != 1:
            raise InputError(source, f"column {name}", "a 1-D array", f"shape {array.shape}")
        if not np.all(np.isfinite(array)):
            first = int(np.flatnonzero(~np.isfinite(array))[0])
            raise InputError(source, f"column {name}, row {first}", "a finite value", "NaN/inf")
        arrays.append(array)
    t, d, v = arrays
    if not t.size == d.size == v.size:
        raise InputError(
            source,
            "columns",
            "time_s, distance_m, speed_mps of one length",
            f"lengths {t.size}, {d.size}, {v.size}",
        )
    if t.size == 0:
        raise InputError(source, "rows", "at least 1 sample", "0")
    if np.any(np.diff(t) <= 0.0):
        first = int(np.flatnonzero(np.diff(t) <= 0.0)[0]) + 1
        raise InputError(source, f"column time_s, row {first}", "strictly increasing", "not")
    if np.any(np.diff(d) < 0.0):
        first = int(np.flatnonzero(np.diff(d) < 0.0)[0]) + 1
        raise InputError(source, f"column distance_m, row {first}", "non-decreasing", "a decrease")
    return t, d, v


def _fixed_length_boundaries(
    t: NDArray[np.float64], d: NDArray[np.float64], settings: SectionSettings
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], bool]:
    length = settings.section_length_m
    total = d[-1] - d[0]
    n_edges = max(math.ceil(total / length - _PARTIAL_REL_TOL), 1)
    edges = d[0] + length * np.arange(n_edges, dtype=np.float64)
    starts = np.searchsorted(d, edges, side="left")
    starts[0] = 0
    # An edge no sample reaches maps onto the same sample as the next edge: keep the first.
    keep = np.concatenate(([True], np.diff(starts) > 0))
    keep &= starts < d.size
    starts, edges = starts[keep], edges[keep]
    start_s = np.empty_like(edges)
    start_s[0] = t[0]
    i = starts[1:]
    # d[i - 1] < edge <= d[i], so the interpolation never divides by zero.
    fraction = (edges[1:] - d[i - 1]) / (d[i] - d[i - 1])
    start_s[1:] = t[i - 1] + fraction * (t[i] - t[i - 1])
    start_m = edges.copy()
    start_m[0] = d[0]
    last_length = d[-1] - start_m[-1]
    partial = bool(last_length < length * (1.0 - _PARTIAL_REL_TOL))
    return starts, start_m, start_s, partial


def _runs(labels: NDArray[np.int64]) -> tuple[NDArray[np.intp], NDArray[np.int64]]:
    """Start indices and labels of the runs of equal labels."""
    starts = np.concatenate(([0], np.flatnonzero(np.diff(labels)) + 1))
    return starts, labels[starts]


def _speed_class_boundaries(
    t: NDArray[np.float64],
    d: NDArray[np.float64],
    v: NDArray[np.float64],
    settings: SectionSettings,
) -> NDArray[np.intp]:
    n = t.size
    classes = np.asarray(settings.speed_classes_kmh)
    speed_kmh = v * KMH_PER_MPS
    gap = np.abs(speed_kmh[:, None] - classes[None, :])
    nearest = np.argmin(gap, axis=1)
    labels = np.where(
        gap[np.arange(n), nearest] <= settings.steady_tolerance_kmh, nearest, _LABEL_NONE
    ).astype(np.int64)
    labels[v < settings.standstill_speed_mps] = _LABEL_STANDSTILL

    def run_extent(starts: NDArray[np.intp], k: int, axis: NDArray[np.float64]) -> float:
        end = starts[k + 1] if k + 1 < starts.size else n - 1
        return float(axis[end] - axis[starts[k]])

    # Bridge short unlabelled interruptions between two runs of the same class.
    starts, run_labels = _runs(labels)
    for k in range(1, starts.size - 1):
        if (
            run_labels[k] == _LABEL_NONE
            and run_labels[k - 1] >= 0
            and run_labels[k - 1] == run_labels[k + 1]
            and t[starts[k + 1]] - t[starts[k]] <= settings.max_interruption_s
        ):
            labels[starts[k] : starts[k + 1]] = run_labels[k - 1]
    # Demote class runs that are too short.
    starts, run_labels = _runs(labels)
    for k in range(starts.size):
        if run_labels[k] >= 0 and run_extent(starts, k, d) < settings.min_length_m:
            end = starts[k + 1] if k + 1 < starts.size else n
            labels[starts[k] : end] = _LABEL_NONE
    starts, _ = _runs(labels)
    return starts


def _section_table(
    t: NDArray[np.float64],
    d: NDArray[np.float64],
    v: NDArray[np.float64],
    starts: NDArray[np.intp],
    start_m: NDArray[np.float64],
    start_s: NDArray[np.float64],
    partial_last: bool,
    settings: SectionSettings,
) -> pd.DataFrame:
    n = t.size
    count = starts.size
    ends = np.append(starts[1:], n)
    end_m = np.append(start_m[1:], d[-1])
    end_s = np.append(start_s[1:], t[-1])
    classes = np.asarray(settings.speed_classes_kmh)
    speed_kmh = v * KMH_PER_MPS
    stats = np.empty((count, 6))
    regimes: list[str] = []
    steady = np.zeros(count, dtype=bool)
    for k in range(count):
        segment = speed_kmh[starts[k] : ends[k]]
        median = float(np.median(segment))
        nearest = float(classes[np.argmin(np.abs(classes - median))])
        nominal = nearest if abs(median - nearest) <= settings.class_tolerance_kmh else math.nan
        if math.isnan(nominal):
            fraction = math.nan
        else:
            fraction = float(np.mean(np.abs(segment - nominal) <= settings.steady_tolerance_kmh))
        steady[k] = not math.isnan(fraction) and fraction >= settings.steady_min_fraction
        stats[k] = (nominal, median, segment.mean(), segment.min(), segment.max(), fraction)
        regimes.append(_regime(segment, median, bool(steady[k]), settings))
    partial = np.zeros(count, dtype=bool)
    partial[-1] = partial_last
    table = pd.DataFrame(
        {
            "section_id": np.arange(count, dtype=np.int64),
            "start_m": start_m,
            "end_m": end_m,
            "length_m": end_m - start_m,
            "start_s": start_s,
            "end_s": end_s,
            "start_index": starts.astype(np.int64),
            "end_index": ends.astype(np.int64),
            "nominal_speed_kmh": stats[:, 0],
            "median_speed_kmh": stats[:, 1],
            "mean_speed_kmh": stats[:, 2],
            "min_speed_kmh": stats[:, 3],
            "max_speed_kmh": stats[:, 4],
            "steady_fraction": stats[:, 5],
            "steady": steady,
            "regime": regimes,
            "partial": partial,
        }
    )
    return table.loc[:, list(SECTION_COLUMNS)]


def _regime(
    segment_kmh: NDArray[np.float64], median_kmh: float, steady: bool, settings: SectionSettings
) -> str:
    if median_kmh < settings.standstill_speed_mps * KMH_PER_MPS:
        return "standstill"
    if steady:
        return "steady"
    edge = max(1, math.ceil(_EDGE_SHARE * segment_kmh.size))
    change = float(np.median(segment_kmh[-edge:]) - np.median(segment_kmh[:edge]))
    spread = float(segment_kmh.max() - segment_kmh.min())
    if abs(change) >= settings.trend_min_change_kmh and abs(change) >= 0.5 * spread:
        return "accelerating" if change > 0 else "decelerating"
    return "mixed"


#: Columns of :func:`section_inclusion`.
INCLUSION_COLUMNS: tuple[str, ...] = (
    "section_id",
    "road_coverage",
    "included",
    "exclusion_reason",
)


def road_coverage(
    start_m: ArrayLike, end_m: ArrayLike, covered_from_m: float, covered_to_m: float
) -> NDArray[np.float64]:
    """Share of each section ``[start_m, end_m]`` that the road profile covers.

    Parameters
    ----------
    start_m, end_m : array_like, shape (k,)
        Section limits on the profile's distance axis, m (the drive's limits moved through
        the alignment).
    covered_from_m, covered_to_m : float
        First and last distance of the profile, m.

    Returns
    -------
    ndarray, shape (k,)
        Covered length over section length, in [0, 1]; NaN for a section of zero length.
    """
    start = np.asarray(start_m, dtype=np.float64)
    end = np.asarray(end_m, dtype=np.float64)
    length = end - start
    overlap = np.clip(np.minimum(end, covered_to_m) - np.maximum(start, covered_from_m), 0.0, None)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(length > 0.0, overlap / length, np.nan)
    return np.minimum(share, 1.0)


def section_inclusion(
    sections: pd.DataFrame,
    coverage: ArrayLike | None = None,
    min_road_coverage: float = 0.999,
    gps_gaps_m: tuple[tuple[float, float], ...] = (),
) -> pd.DataFrame:
    """Which sections enter statistics, figures and metrics, and why the others do not.

    A section is excluded when any of these holds (all reasons are listed, ``"; "``-joined):

    - ``"standstill"``: its regime is standstill (the car stood more than half the time);
    - ``"zero length"``: it covers no distance;
    - ``"partial: L m of a fixed-length section"``: the short remainder at the end of a
      fixed-length drive (``partial`` true);
    - ``"road profile covers P % of it"``: the profile covers less than
      ``min_road_coverage`` of its length (a matched simulation and its roughness would
      come from part of the section);
    - ``"GPS gap beyond limit at a-b m"``: it overlaps a drive-distance range over which a GPS
      speed source lost its fix for longer than ``ingest.max_gps_gap_s`` (its distance, hence
      its alignment with the road, is not known there).

    Parameters
    ----------
    sections : DataFrame
        The section table of :func:`split_sections` (``section_id``, ``length_m``,
        ``regime``, ``partial``).
    coverage : array_like, shape (k,), optional
        :func:`road_coverage` of each section (default: not checked, NaN in the output).
    min_road_coverage : float
        Smallest covered share of a section, in (0, 1].
    gps_gaps_m : tuple of (float, float)
        Drive-distance ranges (m) of GPS gaps beyond the limit (signals metadata
        :data:`pipeline.schema.GPS_GAPS_KEY`); needs ``start_m`` and ``end_m`` in ``sections``.

    Returns
    -------
    DataFrame
        One row per section with :data:`INCLUSION_COLUMNS`; ``exclusion_reason`` is ``""``
        for an included section.
    """
    if not 0.0 < min_road_coverage <= 1.0:
        raise InputError(
            _SETTINGS_SOURCE,
            "report.min_road_coverage",
            "a share in (0, 1]",
            repr(min_road_coverage),
        )
    count = len(sections)
    cover = np.full(count, np.nan) if coverage is None else np.asarray(coverage, dtype=np.float64)
    if cover.shape != (count,):
        raise ValueError(f"coverage must have shape ({count},), got {cover.shape}")
    # a table without a column has no section of that kind (e.g. hand-made test tables)
    regime = sections["regime"] if "regime" in sections else pd.Series([""] * count)
    lengths = sections["length_m"] if "length_m" in sections else pd.Series([np.inf] * count)
    partial = sections["partial"] if "partial" in sections else pd.Series([False] * count)
    reasons: list[str] = []
    for k in range(count):
        why = []
        if regime.iloc[k] == "standstill":
            why.append("standstill")
        length = float(lengths.iloc[k])
        if not length > 0.0:
            why.append("zero length")
        elif bool(partial.iloc[k]):
            why.append(f"partial: {length:.1f} m, shorter than the section length")
        if length > 0.0 and coverage is not None and not cover[k] >= min_road_coverage:
            share = 0.0 if math.isnan(cover[k]) else 100.0 * cover[k]
            why.append(f"road profile covers {share:.1f} % of it")
        for gap_start, gap_end in gps_gaps_m:
            start, end = float(sections["start_m"].iloc[k]), float(sections["end_m"].iloc[k])
            if gap_start < end and gap_end > start:
                why.append(f"GPS gap beyond limit at {gap_start:.0f}-{gap_end:.0f} m")
        reasons.append("; ".join(why))
    return pd.DataFrame(
        {
            "section_id": sections["section_id"].to_numpy(dtype=np.int64),
            "road_coverage": cover,
            "included": np.array([not r for r in reasons], dtype=bool),
            "exclusion_reason": reasons,
        },
        columns=list(INCLUSION_COLUMNS),
    )
