"""Stage ``roughness``: IRI, PSD and ISO 8608 class per section and track, and IRI per interval."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.io.parquet import read_table, write_table
from pipeline.paths import Paths
from pipeline.road.roughness import roughness_by_interval, roughness_by_section


def aligned_profile(profile: pd.DataFrame, alignment: pd.DataFrame) -> pd.DataFrame:
    """The profile in drive coordinates: drive distance = profile distance - offset_m."""
    offset = float(alignment["offset_m"].iloc[0])
    out = profile.copy()
    out[schema.DISTANCE] = out[schema.DISTANCE] - offset
    return out


def matched_distance(distance_m: np.ndarray, alignment: pd.DataFrame) -> np.ndarray:
    """Drive distances moved to where the car was on the :func:`aligned_profile`'s axis.

    The aligned profile is shifted by the one global ``offset_m``; where the alignment has a
    distance map (rows with ``used``), the car at drive distance ``x`` was on the profile at
    ``x + offset(x)``, i.e. at ``x + offset(x) - offset_m`` on the aligned axis, ``offset``
    piecewise linear through the used windows' ``node_distance_m`` / ``window_offset_m`` and
    constant beyond them.

    Parameters
    ----------
    distance_m : ndarray, shape (n,)
        Drive distance, m.
    alignment : DataFrame
        The segment stage's alignment table.

    Returns
    -------
    ndarray, shape (n,)
        Distance on the aligned profile's axis, m (``distance_m`` itself without a map).
    """
    used = alignment[alignment["used"]] if "used" in alignment.columns else alignment.iloc[:0]
    if used.empty:
        return np.asarray(distance_m, dtype=float)
    offset = float(alignment["offset_m"].iloc[0])
    local = np.interp(
        distance_m,
        used["node_distance_m"].to_numpy(dtype=float),
        used["window_offset_m"].to_numpy(dtype=float),
    )
    return distance_m + (local - offset)


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``roughness`` for one drive."""
    profile = aligned_profile(
        read_table(paths.table("profile", drive_id)),
        read_table(paths.table("alignment", drive_id)),
    )
    sections = read_table(paths.table("sections", drive_id))
    write_table(paths.table("roughness", drive_id), roughness_by_section(profile, sections))
    write_table(
        paths.table("roughness_intervals", drive_id),
        roughness_by_interval(profile, config.roughness.interval_m),
    )
