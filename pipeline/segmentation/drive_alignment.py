"""The distance map of a drive: a survey profile aligned with the drive through its loads.

The nominal vehicle is simulated over the profile as given (offset 0); a profile whose origin
lies ``d`` before the drive's gives simulated loads shifted by ``d``, which the
cross-correlation of the measured and simulated front-left loads (moving samples only) finds.
With ``settings.local`` the offset is then refined per window of drive distance
(:func:`pipeline.segmentation.alignment.estimate_distance_map`): distance integrated from speed
wanders against the survey's by decimetres over a long drive.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.analysis.matched import iter_matched
from pipeline.config import AlignmentSettings
from pipeline.quality import QualityRow, measured_row
from pipeline.segmentation.alignment import estimate_distance_map
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.vehicle.parameters import VehicleParameters

STAGE = "segment"
#: The wheel whose measured load is correlated, and the tyre contact of the simulation.
WHEEL = "FL"
TYRE_MODEL = "point"


def align_profile(
    vehicle: VehicleParameters,
    signals: pd.DataFrame,
    smoothed: pd.DataFrame,
    profile: pd.DataFrame,
    settings: AlignmentSettings,
) -> DistanceMap:
    """The distance map of the profile against the drive (see the module docstring).

    Parameters
    ----------
    vehicle : VehicleParameters
        The nominal vehicle.
    signals : DataFrame
        ``time_s``, ``distance_m``, ``speed_mps`` on the strain time base.
    smoothed : DataFrame
        The smoothed load of :data:`WHEEL`, same rows as ``signals``.
    profile : DataFrame
        The survey on its own distance axis (``distance_m``, left and right heights, m).
    settings : AlignmentSettings

    Returns
    -------
    DistanceMap
        Profile distance = drive distance + offset; its windows' nodes used only with
        ``settings.local``.
    """
    time = signals[schema.TIME].to_numpy()
    distance = signals[schema.DISTANCE].to_numpy()
    x = profile[schema.DISTANCE].to_numpy()
    # only the correlated wheel's load is kept (a one-hour drive's full result is ~0.5 GB)
    column = schema.WHEELS.index(WHEEL)
    simulated_load = np.empty(distance.size)
    for chunk in iter_matched(
        vehicle,
        settings.model,
        TYRE_MODEL,
        time,
        distance,
        x,
        profile[schema.height("left")].to_numpy(),
        profile[schema.height("right")].to_numpy(),
    ):
        simulated_load[chunk.start : chunk.stop] = chunk.load_N[:, column]
    moving = signals[schema.SPEED].to_numpy() > settings.min_speed_mps
    moving[1:] &= np.diff(distance) > 0
    measured = smoothed[schema.load(WHEEL)].to_numpy()
    usable = moving & np.isfinite(measured)
    found = estimate_distance_map(
        distance[usable],
        measured[usable],
        distance[usable],
        simulated_load[usable],
        max_offset_m=settings.max_offset_m,
        resolution_m=settings.resolution_m,
        window_m=settings.window_m,
        local_search_m=settings.local_search_m,
        min_correlation=settings.min_window_correlation,
    )
    method = f"measured vs simulated {WHEEL} load cross-correlation" + (
        f", refined per {settings.window_m:g} m window" if settings.local else ""
    )
    return DistanceMap.from_estimate(found, method=method, local=settings.local, wheel=WHEEL)


def alignment_quality(found: DistanceMap) -> list[QualityRow]:
    """Quality rows of the alignment: the offset, its peak correlation, and how far and how
    steadily the drive's distance wanders against the map's nodes.

    The scale difference is the least-squares slope of the nodes' offsets against drive
    distance: survey distance per drive distance - 1 (e.g. a speed sensor's scale error).
    """
    rows = [
        measured_row(STAGE, "profile offset", schema.DISTANCE, found.offset_m, found.method),
        measured_row(
            STAGE,
            "alignment peak correlation",
            schema.load(WHEEL),
            found.peak_correlation,
            "at search limit" if found.at_search_limit else "",
        ),
    ]
    if not found.has_nodes:
        return rows
    node, offsets = found.nodes
    rows.append(
        measured_row(
            STAGE,
            "profile offset spread over windows (max - min)",
            schema.DISTANCE,
            float(offsets.max() - offsets.min()),
            f"{node.size} of {found.used.size} windows used as nodes of the distance map",
        )
    )
    if node.size >= 3:
        slope = np.polyfit(node, offsets, 1)[0]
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
