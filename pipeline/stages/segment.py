"""Stage ``segment``: speed sections and profile alignment -> ``processed/sections``,
``processed/alignment`` and the segment quality table."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.analysis.matched import simulate_matched
from pipeline.config import AlignmentSettings, PipelineConfig
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import read_table, write_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.quality import QualityRow, measured_row, quality_frame
from pipeline.segmentation.alignment import estimate_distance_map
from pipeline.segmentation.sections import split_sections
from pipeline.vehicle.parameters import VehicleParameters

STAGE = "segment"
ALIGNMENT_COLUMNS = (
    "method",
    "offset_m",
    "peak_correlation",
    "at_search_limit",
    "wheel",
    "window_start_m",
    "window_end_m",
    "node_distance_m",
    "window_offset_m",
    "window_correlation",
    "used",
    "distance_scale",
)


def align_profile(
    vehicle: VehicleParameters,
    signals: pd.DataFrame,
    smoothed: pd.DataFrame,
    profile: pd.DataFrame,
    settings: AlignmentSettings,
) -> pd.DataFrame:
    """Offset of the profile's distance axis, from measured vs simulated front-left loads.

    The nominal vehicle is simulated over the profile as given (offset 0); a profile whose
    origin lies ``d`` before the drive's gives simulated loads shifted by ``d``, which the
    cross-correlation of the measured and simulated loads (moving samples only) finds. With
    ``settings.local`` the offset is then refined per window of drive distance
    (:func:`pipeline.segmentation.alignment.estimate_distance_map`): distance integrated from
    speed wanders against the survey's by decimetres over a long drive.

    Returns
    -------
    DataFrame
        One row per window (one row without windows): ``method``, ``offset_m`` (the global
        offset: profile distance = drive distance + offset_m), ``peak_correlation``,
        ``at_search_limit``, ``wheel``, and per window ``window_start_m``, ``window_end_m``,
        ``node_distance_m``, ``window_offset_m``, ``window_correlation`` and ``used`` (a node
        of the distance map, see :func:`pipeline.stages.roughness.matched_distance`), and
        ``distance_scale`` (the scale error found by the scale search, 0 if none was needed:
        the map's slope beyond its end nodes).
    """
    time = signals[schema.TIME].to_numpy()
    distance = signals[schema.DISTANCE].to_numpy()
    x = profile[schema.DISTANCE].to_numpy()
    simulated = simulate_matched(
        vehicle,
        settings.model,
        "point",
        time,
        distance,
        x,
        profile[schema.height("left")].to_numpy(),
        profile[schema.height("right")].to_numpy(),
    )
    moving = signals[schema.SPEED].to_numpy() > settings.min_speed_mps
    moving[1:] &= np.diff(distance) > 0
    measured = smoothed[schema.load("FL")].to_numpy()
    usable = moving & np.isfinite(measured)
    found = estimate_distance_map(
        distance[usable],
        measured[usable],
        distance[usable],
        simulated.load_N[usable, 0],
        max_offset_m=settings.max_offset_m,
        resolution_m=settings.resolution_m,
        window_m=settings.window_m,
        local_search_m=settings.local_search_m,
        min_correlation=settings.min_window_correlation,
    )
    n = found.used.size
    estimate = found.global_offset
    used = found.used if settings.local else np.zeros(n, dtype=bool)
    method = "measured vs simulated FL load cross-correlation" + (
        f", refined per {settings.window_m:g} m window" if settings.local else ""
    )
    return pd.DataFrame(
        {
            "method": [method] * n,
            "offset_m": np.full(n, float(estimate.offset_m)),
            "peak_correlation": np.full(n, float(estimate.peak_correlation)),
            "at_search_limit": np.full(n, bool(estimate.at_search_limit)),
            "wheel": ["FL"] * n,
            "window_start_m": found.window_start_m,
            "window_end_m": found.window_end_m,
            "node_distance_m": found.node_distance_m,
            "window_offset_m": found.window_offset_m,
            "window_correlation": found.window_correlation,
            "used": used,
            "distance_scale": np.full(n, found.scale if settings.local else 0.0),
        }
    )


def no_alignment(reason: str) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "method": [reason],
            "offset_m": [0.0],
            "peak_correlation": [np.nan],
            "at_search_limit": [False],
            "wheel": [""],
            "window_start_m": [np.nan],
            "window_end_m": [np.nan],
            "node_distance_m": [np.nan],
            "window_offset_m": [np.nan],
            "window_correlation": [np.nan],
            "used": [False],
            "distance_scale": [0.0],
        }
    )


def _window_rows(alignment: pd.DataFrame) -> list[QualityRow]:
    """Quality rows of the distance map: how far and how steadily the drive's distance wanders.

    The scale difference is the least-squares slope of the nodes' offsets against drive
    distance: survey distance per drive distance - 1 (e.g. a speed sensor's scale error).
    """
    nodes = alignment[alignment["used"]]
    if nodes.empty:
        return []
    offsets = nodes["window_offset_m"].to_numpy(dtype=float)
    rows = [
        measured_row(
            STAGE,
            "profile offset spread over windows (max - min)",
            schema.DISTANCE,
            float(offsets.max() - offsets.min()),
            f"{len(nodes)} of {len(alignment)} windows used as nodes of the distance map",
        )
    ]
    if len(nodes) >= 3:
        slope = np.polyfit(nodes["node_distance_m"].to_numpy(dtype=float), offsets, 1)[0]
        rows.append(
            measured_row(
                STAGE,
                "distance scale difference (survey / drive - 1)",
                schema.DISTANCE,
                float(slope),
                "slope of the window offsets against drive distance (a speed scale error)",
            )
        )
    return rows


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``segment`` for one drive."""
    meta = read_drive_meta(paths, drive_id)
    signals = read_table(
        paths.table("signals", drive_id), [schema.TIME, schema.DISTANCE, schema.SPEED]
    )
    sections = split_sections(
        signals[schema.TIME].to_numpy(),
        signals[schema.DISTANCE].to_numpy(),
        signals[schema.SPEED].to_numpy(),
        config.segmentation,
    )
    if meta.road.axis_is_time:
        alignment = no_alignment("on-car heights: already in drive coordinates")
    elif not config.alignment.enabled:
        alignment = no_alignment("alignment disabled in params")
    else:
        alignment = align_profile(
            read_vehicle(paths, meta.vehicle_id),
            signals,
            read_table(paths.table("smoothed", drive_id), [schema.load("FL")]),
            read_table(paths.table("profile", drive_id)),
            config.alignment,
        )
    row = alignment.iloc[0]
    quality = quality_frame(
        [
            measured_row(
                STAGE, "profile offset", schema.DISTANCE, row["offset_m"], str(row["method"])
            ),
            measured_row(
                STAGE,
                "alignment peak correlation",
                schema.load("FL"),
                row["peak_correlation"],
                "at search limit" if row["at_search_limit"] else "",
            ),
            *_window_rows(alignment),
        ]
    )
    write_table(paths.table("sections", drive_id), sections)
    write_table(paths.table("alignment", drive_id), alignment)
    write_table(paths.quality(STAGE, drive_id), quality)
