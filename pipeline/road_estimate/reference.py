"""The drive's own road profile in the estimate's band: the fair reference for the estimate.

The estimate holds no waves outside its recoverable band, so a survey (or on-car) profile is
compared with it only after the same band limit, per section, on the estimate's grid.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.road_estimate.estimate import RoadEstimate, band_limit
from pipeline.segmentation.distance_map import DistanceMap


def reference_height(track: str) -> str:
    """Column of the road_estimate table holding the drive's own profile in the same band."""
    return f"reference_{schema.height(track)}"


def reference_profile(
    profile: pd.DataFrame, alignment: pd.DataFrame, estimate: RoadEstimate
) -> dict[str, np.ndarray]:
    """The drive's own profile per track on the estimate's grid, band-limited per section.

    Survey distances are moved to the drive's axis through the alignment (its distance map
    where there is one); each section's stretch is band-limited with that section's band (no
    contact correction: the profile is the road itself), NaN outside the estimated sections.
    """
    x = DistanceMap.from_table(alignment).drive_distance(
        profile[schema.DISTANCE].to_numpy(dtype=float)
    )
    grid = estimate.distance_m
    dx = float(grid[1] - grid[0])
    out = {}
    for track in schema.TRACKS:
        h = profile[schema.height(track)].to_numpy(dtype=float)
        ok = np.isfinite(h) & np.isfinite(x)
        on_grid = np.interp(grid, x[ok], h[ok], left=np.nan, right=np.nan)
        limited = np.full(grid.size, np.nan)
        for fit in estimate.fits:
            inside = estimate.section_id == fit.section_id
            lo, hi = np.flatnonzero(inside)[[0, -1]]
            pad = round(2 * fit.band.longest_m / dx)
            span = slice(max(lo - pad, 0), min(hi + 1 + pad, grid.size))
            values = on_grid[span]
            good = np.isfinite(values)
            if good.sum() < 2:
                continue
            filled = np.interp(np.arange(values.size), np.flatnonzero(good), values[good])
            limited[span] = np.where(
                inside[span], band_limit(filled - filled.mean(), dx, fit.band), limited[span]
            )
        out[track] = limited
    return out


def reference_iri(
    grid: np.ndarray, heights: dict[str, np.ndarray], starts: np.ndarray, ends: np.ndarray
) -> dict[str, np.ndarray]:
    """IRI (m/km) of each track's band-limited profile per range ``[starts, ends)`` (m) of
    the grid, and their ``mean``; NaN where a track has fewer than three finite points."""
    from pipeline.road.iri import iri

    values = {}
    for track, h in heights.items():
        ok = np.isfinite(h)
        values[track] = (
            iri(grid[ok], h[ok]).iri_in_ranges(starts, ends)
            if ok.sum() > 2
            else np.full(starts.size, np.nan)
        )
    values["mean"] = 0.5 * (values["left"] + values["right"])
    return values
