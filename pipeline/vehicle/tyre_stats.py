"""Comparisons of tyre contact models (the tyre-smoothing paper's tables), as DataFrames.

Pure compute: arrays in (SI units), DataFrames out; the stage writes them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd
import scipy.signal

from pipeline.errors import InputError
from pipeline.vehicle.tyre import MODELS, CamParameters, contact_length_m, effective_road_input

DEFAULT_PERCENTILES: tuple[float, ...] = (1.0, 5.0, 25.0, 50.0, 75.0, 95.0, 99.0)
_SOURCE = "tyre comparison"


def contact_length_distribution(
    deflection_m: np.ndarray,
    tyre_radius_m: float,
    *,
    static_deflection_m: float | None = None,
    percentiles: Sequence[float] = DEFAULT_PERCENTILES,
) -> pd.DataFrame:
    """Distribution of the contact length over a drive, chord and arc variants.

    Parameters
    ----------
    deflection_m : ndarray, shape (n,)
        Tyre deflection time series, m (``<= 0``: wheel off the road, length 0).
    tyre_radius_m : float
        Unloaded radius, m.
    static_deflection_m : float, optional
        Static deflection, m, for the ``static_m`` column (NaN when None).
    percentiles : sequence of float
        Percentiles (0-100) to report.

    Returns
    -------
    DataFrame
        One row per kind (``chord``, ``arc``): ``kind``, ``n_samples``, ``contact_fraction``
        (share of samples in contact), ``static_m``, ``mean_m``, ``std_m``, ``min_m``,
        ``p<q>_m`` for each percentile, ``max_m``.
    """
    d = np.asarray(deflection_m, dtype=float).ravel()
    if d.size == 0:
        raise InputError(_SOURCE, "deflection_m", "at least one sample", "none")
    rows = []
    for kind in ("chord", "arc"):
        length = contact_length_m(d, tyre_radius_m, kind)
        static = (
            float(contact_length_m(static_deflection_m, tyre_radius_m, kind))
            if static_deflection_m is not None
            else float("nan")
        )
        row: dict[str, Any] = {
            "kind": kind,
            "n_samples": int(d.size),
            "contact_fraction": float(np.mean(d > 0)),
            "static_m": static,
            "mean_m": float(np.mean(length)),
            "std_m": float(np.std(length)),
            "min_m": float(np.min(length)),
        }
        for p, v in zip(percentiles, np.percentile(length, percentiles), strict=True):
            row[_pct_name(p, "m")] = float(v)
        row["max_m"] = float(np.max(length))
        rows.append(row)
    return pd.DataFrame(rows)


def dispersion_table(
    distance_m: np.ndarray,
    height_m: np.ndarray,
    *,
    tyre_radius_m: float,
    static_deflection_m: float,
    tyre_width_m: float,
    models: Sequence[str] = MODELS,
    texture_m: np.ndarray | None = None,
    texture_lateral_m: np.ndarray | None = None,
    deflection_m: np.ndarray | None = None,
    query_distance_m: np.ndarray | None = None,
    cam: CamParameters = CamParameters(),  # noqa: B008
    detrend: bool = True,
) -> pd.DataFrame:
    """Dispersion of the effective profile per tyre model, without and with texture.

    Parameters
    ----------
    distance_m, height_m : ndarray, shape (n,)
        Profile of one track, m (regular grid).
    tyre_radius_m, static_deflection_m, tyre_width_m : float
        Tyre geometry, m.
    models : sequence of str
        Models to compare; ``point`` is always computed for the ratios.
    texture_m : ndarray, shape (n,) or (n, k), optional
        Texture on the profile grid, m; when given, every model is also run with it.
    texture_lateral_m : ndarray, shape (k,), optional
        Lateral offsets of the texture lines, m.
    deflection_m : ndarray, optional
        Deflection per output point for the variable-length models, m.
    query_distance_m : ndarray, optional
        Output points, m. By default the grid points at least ``a + L`` (cam half-length plus
        static contact length) from either end, so no window reaches past the profile.
    cam : CamParameters
    detrend : bool
        Remove a least-squares line from each effective profile before its variance (a
        measured elevation is dominated by the road's grade, which every model passes).

    Returns
    -------
    DataFrame
        Rows model x texture (``texture`` False/True): ``model``, ``texture``, ``n_points``,
        ``std_m``, ``variance_m2``, ``std_ratio_to_point``, ``variance_ratio_to_point`` (point
        contact with the same texture setting).
    """
    x = np.asarray(distance_m, dtype=float)
    if query_distance_m is None:
        margin = cam.ellips_length * tyre_radius_m + float(
            contact_length_m(static_deflection_m, tyre_radius_m, "arc")
        )
        query_distance_m = x[(x >= x[0] + margin) & (x <= x[-1] - margin)]
        if query_distance_m.size < 2:
            raise InputError(
                _SOURCE, "distance_m", f"a profile longer than {2 * margin} m", f"{x[-1] - x[0]} m"
            )
    settings = [False] if texture_m is None else [False, True]
    ordered = ["point", *[m for m in models if m != "point"]]
    rows = []
    for with_texture in settings:
        point_var = None
        for model in ordered:
            result = effective_road_input(
                x,
                height_m,
                tyre_radius_m=tyre_radius_m,
                model=model,
                static_deflection_m=static_deflection_m,
                deflection_m=deflection_m,
                query_distance_m=query_distance_m,
                tyre_width_m=tyre_width_m,
                texture_m=texture_m if with_texture else None,
                texture_lateral_m=texture_lateral_m if with_texture else None,
                cam=cam,
            )
            heights = result.height_m
            if detrend:
                heights = scipy.signal.detrend(heights, type="linear")
            var = float(np.var(heights))
            if model == "point":
                point_var = var
            ratio = var / point_var if point_var else float("nan")
            if model == "point" and "point" not in models:
                continue
            rows.append(
                {
                    "model": model,
                    "texture": with_texture,
                    "n_points": int(result.height_m.size),
                    "std_m": float(np.sqrt(var)),
                    "variance_m2": var,
                    "std_ratio_to_point": float(np.sqrt(ratio)),
                    "variance_ratio_to_point": ratio,
                }
            )
    return pd.DataFrame(rows)


def response_difference_std(
    responses: Mapping[str, np.ndarray], *, unit: str = "N"
) -> pd.DataFrame:
    """Standard deviation of the difference between each pair of models' wheel responses.

    Parameters
    ----------
    responses : mapping of str to ndarray, each shape (n,) or (n, w)
        Response of each model (e.g. wheel load in N) on the same samples.
    unit : str
        Unit of the responses, used in the column names.

    Returns
    -------
    DataFrame
        One row per pair (and column, when 2-D: ``column`` index): ``model_a``, ``model_b``,
        ``column``, ``std_difference_<unit>``, ``rms_difference_<unit>``, ``std_a_<unit>``,
        ``std_b_<unit>``, ``relative_std_difference`` (over ``std_a``).
    """
    names = list(responses)
    arrays = {k: np.asarray(v, dtype=float) for k, v in responses.items()}
    shapes = {v.shape for v in arrays.values()}
    if len(shapes) != 1:
        raise InputError(_SOURCE, "responses", "arrays of one shape", str(sorted(shapes)))
    rows = []
    for a, b in combinations(names, 2):
        ra, rb = arrays[a], arrays[b]
        ra2 = ra.reshape(ra.shape[0], -1)
        rb2 = rb.reshape(rb.shape[0], -1)
        for col in range(ra2.shape[1]):
            diff = ra2[:, col] - rb2[:, col]
            std_a = float(np.std(ra2[:, col]))
            rows.append(
                {
                    "model_a": a,
                    "model_b": b,
                    "column": col,
                    f"std_difference_{unit}": float(np.std(diff)),
                    f"rms_difference_{unit}": float(np.sqrt(np.mean(diff * diff))),
                    f"std_a_{unit}": std_a,
                    f"std_b_{unit}": float(np.std(rb2[:, col])),
                    "relative_std_difference": float(np.std(diff)) / std_a
                    if std_a > 0
                    else float("nan"),
                }
            )
    return pd.DataFrame(rows)


def contact_zone_geometry(
    distance_m: np.ndarray,
    height_m: np.ndarray,
    contact_length_m: float,
    *,
    percentiles: Sequence[float] = DEFAULT_PERCENTILES,
) -> pd.DataFrame:
    """Curvature-radius and pitch-angle distributions of the profile in the contact zone.

    Curvature radius at a profile point: ``rho_i = 1 / |h''_i|`` with
    ``h''_i = (h_{i+1} - 2 h_i + h_{i-1}) / dx^2`` (inf where ``h'' = 0``). For each tyre
    position (grid point whose contact zone ``[x - L/2, x + L/2]`` lies inside the profile):
    the smallest radius inside the zone (the sharpest feature the tyre must envelope), the
    profile slope angles inside the zone (``arctan`` of first differences) and the pitch
    angle of the contact chord ``arctan((h(x + L/2) - h(x - L/2)) / L)``. ``L/2`` is rounded
    down to whole samples. Radius percentiles use the nearest rank (radii may be inf).

    Parameters
    ----------
    distance_m, height_m : ndarray, shape (n,)
        Profile on a regular grid, m.
    contact_length_m : float
        Contact length L, m (e.g. the static chord length).
    percentiles : sequence of float
        Percentiles (0-100).

    Returns
    -------
    DataFrame
        One row per percentile: ``percentile``, ``curvature_radius_m`` (points in contact
        zones), ``min_curvature_radius_in_contact_m`` (per tyre position),
        ``slope_angle_rad`` (points in contact zones), ``contact_pitch_angle_rad`` (per
        position).
    """
    x = np.asarray(distance_m, dtype=float)
    h = np.asarray(height_m, dtype=float)
    if x.ndim != 1 or x.shape != h.shape or x.size < 3:
        raise InputError(
            _SOURCE,
            "distance_m/height_m",
            "equal 1-D arrays of >= 3 points",
            f"{x.shape} and {h.shape}",
        )
    dx = float(x[1] - x[0])
    half = int(np.floor(0.5 * contact_length_m / dx + 1e-9))
    if half < 1 or 2 * half + 1 > x.size - 2:
        raise InputError(
            _SOURCE,
            "contact_length_m",
            f"between {2 * dx} m and the profile length",
            f"{contact_length_m} m",
        )
    # one profile-long array at a time beside the profile (tens of km on a 1 cm grid): each
    # distribution is taken, and its array let go, before the next is made
    p = list(percentiles)
    n = x.size
    radius = h[2:] - 2.0 * h[1:-1]  # curvature at points 1..n-2, in place:
    radius += h[:-2]
    radius /= dx**2
    np.abs(radius, out=radius)
    with np.errstate(divide="ignore"):
        np.divide(1.0, radius, out=radius)
    # tyre positions i = half+1 .. n-half-2: curvature points i-half..i+half must exist
    # (1 <= i-half, i+half <= n-2); slices rather than index arrays
    window = np.lib.stride_tricks.sliding_window_view(radius, 2 * half + 1)
    min_radius = window.min(axis=1)  # one row per tyre position
    del window
    # "nearest": radii may be inf (straight segments), which interpolation turns to NaN;
    # curvature points 1..n-2 all lie in some contact zone
    curvature = np.percentile(radius, p, method="nearest")
    del radius
    min_curvature = np.percentile(min_radius, p, method="nearest")
    del min_radius
    slope_angle = np.diff(h)
    slope_angle /= dx
    np.arctan(slope_angle, out=slope_angle)
    slope = np.percentile(slope_angle[1 : n - 2], p)
    del slope_angle
    pitch = h[2 * half + 1 : n - 1] - h[1 : n - 2 * half - 1]
    pitch /= 2 * half * dx
    np.arctan(pitch, out=pitch)
    return pd.DataFrame(
        {
            "percentile": p,
            "curvature_radius_m": curvature,
            "min_curvature_radius_in_contact_m": min_curvature,
            "slope_angle_rad": slope,
            "contact_pitch_angle_rad": np.percentile(pitch, p),
        }
    )


def _pct_name(p: float, unit: str) -> str:
    label = f"{p:g}".replace(".", "_")
    return f"p{label}_{unit}"
