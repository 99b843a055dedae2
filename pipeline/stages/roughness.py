"""Stage ``roughness``: IRI, PSD and ISO 8608 class per section and track, and IRI per interval."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.io.parquet import read_table, write_table
from pipeline.paths import Paths
from pipeline.road.roughness import roughness_by_interval, roughness_by_section
from pipeline.segmentation.alignment import offset_through_nodes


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
    continued with slope ``distance_scale`` beyond them.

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
    nodes = _map_nodes(alignment)
    if nodes is None:
        return np.asarray(distance_m, dtype=float)
    offset = float(alignment["offset_m"].iloc[0])
    return distance_m + (offset_through_nodes(distance_m, *nodes) - offset)


def _map_nodes(alignment: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(node distance m, node offset m, distance scale) of the map; None without a map."""
    if "used" not in alignment.columns or not alignment["used"].any():
        return None
    used = alignment[alignment["used"]]
    scale = (
        float(alignment["distance_scale"].iloc[0]) if "distance_scale" in alignment.columns else 0.0
    )
    return (
        used["node_distance_m"].to_numpy(dtype=float),
        used["window_offset_m"].to_numpy(dtype=float),
        scale,
    )


def profile_distance(distance_m: np.ndarray, alignment: pd.DataFrame) -> np.ndarray:
    """Profile distance (m) where the car was at drive distance ``distance_m`` (m):
    ``x + offset(x)`` through the distance map, ``x + offset_m`` without one."""
    return matched_distance(distance_m, alignment) + float(alignment["offset_m"].iloc[0])


def drive_distance(profile_distance_m: np.ndarray, alignment: pd.DataFrame) -> np.ndarray:
    """Drive distance (m) at profile distance ``profile_distance_m`` (m): the inverse of
    :func:`profile_distance`."""
    x = np.asarray(profile_distance_m, dtype=float)
    nodes = _map_nodes(alignment)
    if nodes is None:
        return x - float(alignment["offset_m"].iloc[0])
    node, offset, scale = nodes
    factor = 1.0 + scale  # beyond the end nodes: x_p = node + offset + factor dx
    at_profile = node + offset  # increasing: the offset changes far slower than distance
    inside = np.interp(x, at_profile, node)
    before = node[0] + (x - at_profile[0]) / factor
    after = node[-1] + (x - at_profile[-1]) / factor
    return np.where(x < at_profile[0], before, np.where(x > at_profile[-1], after, inside))


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``roughness`` for one drive.

    Roughness is computed on the profile's own distance axis (its heights per metre of road),
    each section's limits moved there through the alignment; the tables give distances on the
    drive's axis.
    """
    profile = read_table(paths.table("profile", drive_id))
    alignment = read_table(paths.table("alignment", drive_id))
    sections = read_table(paths.table("sections", drive_id))
    on_profile = sections.assign(
        start_m=profile_distance(sections["start_m"].to_numpy(dtype=float), alignment),
        end_m=profile_distance(sections["end_m"].to_numpy(dtype=float), alignment),
    )
    by_section = roughness_by_section(profile, on_profile)
    for column in ("start_m", "end_m"):
        by_section[column] = by_section[schema.SECTION_ID].map(
            dict(zip(sections[schema.SECTION_ID], sections[column], strict=True))
        )
    intervals = roughness_by_interval(profile, config.roughness.interval_m)
    for column in ("start_m", "end_m"):
        intervals[column] = drive_distance(intervals[column].to_numpy(), alignment)
    write_table(paths.table("roughness", drive_id), by_section)
    write_table(paths.table("roughness_intervals", drive_id), intervals)
