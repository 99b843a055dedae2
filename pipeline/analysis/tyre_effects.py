"""The tyre-smoothing paper's comparisons for one drive, as one long table (pure).

Four analyses, told apart by the ``analysis`` column:

- ``dispersion``: std and variance of the effective profile under each tyre model, per track,
  and their ratio to point contact, over a central excerpt of the profile resampled at 2.5 mm,
  without and (when ``texture_rms_m > 0``) with synthetic macro-texture superimposed (the
  paper's Table 2). Profilers do not measure texture, so it is an assumed band-limited texture
  of the given RMS (:func:`pipeline.synth.road.texture`, fixed seed);
- ``contact_length``: distribution of the chord and arc contact lengths from the simulated tyre
  deflection of the reference model, per wheel;
- ``response_difference``: std of the difference between the wheel loads of each pair of tyre
  models, per vehicle model and wheel;
- ``contact_zone``: percentiles of the curvature radius and the pitch angle of the profile inside
  the static contact zone, per track.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.synth.road import texture
from pipeline.vehicle.tyre import TyreParameters
from pipeline.vehicle.tyre_stats import (
    contact_length_distribution,
    contact_zone_geometry,
    dispersion_table,
    response_difference_std,
)

#: Fine grid for the contact-zone geometry (second differences need it), m.
CONTACT_ZONE_INTERVAL_M = 0.01
#: Texture grid of the source paper, m.
TEXTURE_INTERVAL_M = 0.0025


def tyre_effects_table(
    profile: pd.DataFrame,
    front_tyre: TyreParameters,
    deflection_m: np.ndarray | Callable[[int], np.ndarray],
    loads_by_model: Mapping[tuple[str, str], np.ndarray],
    *,
    dispersion_models: tuple[str, ...] = ("point", "line_static", "line_chord", "band", "cam"),
    texture_rms_m: float = 0.0,
    excerpt_m: float = 500.0,
) -> pd.DataFrame:
    """All four analyses for one drive.

    Parameters
    ----------
    profile : DataFrame
        ``distance_m``, ``left_height_m``, ``right_height_m`` on a regular grid (m).
    front_tyre : TyreParameters
        Geometry and static deflection of the front tyres.
    deflection_m : ndarray, shape (n, 4), or callable
        Simulated tyre deflection of the reference model per wheel, m; or a function of the
        wheel's column ``k`` (WHEELS order) giving ``deflection_m[:, k]``, so that one
        wheel's record is in memory at a time.
    loads_by_model : mapping
        ``(vehicle model, tyre model)`` -> wheel loads, shape (n, 4), N.
    texture_rms_m : float
        RMS of the assumed macro-texture for the dispersion analysis, m (0: none).
    excerpt_m : float
        Length of the central profile excerpt used for the dispersion analysis, m.
    """
    parts = []
    x = profile[schema.DISTANCE].to_numpy()
    middle = 0.5 * (x[0] + x[-1])
    fine_x = np.arange(
        max(x[0], middle - excerpt_m / 2), min(x[-1], middle + excerpt_m / 2), TEXTURE_INTERVAL_M
    )
    texture_m = (
        texture(
            fine_x[-1] - fine_x[0] + 2 * TEXTURE_INTERVAL_M,
            TEXTURE_INTERVAL_M,
            rms_m=texture_rms_m,
            seed=0,
        )[: fine_x.size]
        if texture_rms_m > 0
        else None
    )
    for track in schema.TRACKS:
        height = profile[schema.height(track)].to_numpy()
        table = dispersion_table(
            fine_x,
            np.interp(fine_x, x, height),
            texture_m=texture_m,
            tyre_radius_m=front_tyre.radius_m,
            static_deflection_m=front_tyre.static_deflection_m,
            tyre_width_m=front_tyre.width_m,
            models=dispersion_models,
        )
        parts.append(table.assign(analysis="dispersion", track=track))
        fine = np.arange(x[0], x[-1], CONTACT_ZONE_INTERVAL_M)
        static_length = 2.0 * np.sqrt(
            2 * front_tyre.radius_m * front_tyre.static_deflection_m
            - front_tyre.static_deflection_m**2
        )
        zone = contact_zone_geometry(fine, np.interp(fine, x, height), static_length)
        parts.append(zone.assign(analysis="contact_zone", track=track))
    for k, wheel in enumerate(schema.WHEELS):
        column = deflection_m(k) if callable(deflection_m) else deflection_m[:, k]
        lengths = contact_length_distribution(column, front_tyre.radius_m)
        del column
        parts.append(lengths.assign(analysis="contact_length", wheel=wheel))
    for vehicle_model in sorted({model for model, _ in loads_by_model}):
        parts += _response_differences(vehicle_model, loads_by_model)
    table = pd.concat(parts, ignore_index=True)
    first = ["analysis", "track", "wheel", "vehicle_model", "model"]
    columns = [c for c in first if c in table] + [c for c in table.columns if c not in first]
    return table[columns]


def _response_differences(
    vehicle_model: str, loads_by_model: Mapping[tuple[str, str], np.ndarray]
) -> list[pd.DataFrame]:
    """The ``response_difference`` rows of one vehicle model, per wheel.

    Accessed by key and local to this call, so that a lazy mapping (the stage's, read from
    disk) holds one vehicle model's responses at a time; a mapping with a ``wheel(key, k)``
    method (column ``k`` of ``mapping[key]``) holds one wheel's at a time.
    """
    tyres = [tyre for model, tyre in loads_by_model if model == vehicle_model]
    if len(tyres) < 2:
        return []
    wheel_of = getattr(loads_by_model, "wheel", None)
    whole = (
        None
        if wheel_of is not None
        else {tyre: loads_by_model[(vehicle_model, tyre)] for tyre in tyres}
    )
    out = []
    for k, wheel in enumerate(schema.WHEELS):
        responses = {
            tyre: wheel_of((vehicle_model, tyre), k) if whole is None else whole[tyre][:, k]
            for tyre in tyres
        }
        out.append(
            response_difference_std(responses).assign(
                analysis="response_difference", vehicle_model=vehicle_model, wheel=wheel
            )
        )
    return out
