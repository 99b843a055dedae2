"""The distance map of a drive: where on a surveyed profile the car was at each drive distance.

One object end to end: the segment stage builds it from the alignment's estimate
(:meth:`DistanceMap.from_estimate`) and writes it as the ``processed/alignment`` table
(:meth:`DistanceMap.to_table`, one row per window); every reader rebuilds it from that table
(:meth:`DistanceMap.from_table`) and moves distances with it:

- :meth:`DistanceMap.profile_distance`: drive distance -> profile distance,
  ``x + offset(x)``;
- :meth:`DistanceMap.drive_distance`: its inverse;
- :meth:`DistanceMap.aligned_distance`: drive distance -> distance on the profile's axis
  shifted by the global offset (the aligned profile, :meth:`DistanceMap.aligned_profile`).

``offset(x)`` is piecewise linear through the nodes (the windows marked ``used``), continued
with slope ``scale`` beyond the end nodes; without nodes it is the global ``offset_m``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Columns of the alignment table, in order (one row per window; the global values repeated).
ALIGNMENT_COLUMNS: tuple[str, ...] = (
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


def offset_through_nodes(
    x: ArrayLike, node_m: ArrayLike, offset_m: ArrayLike, scale: float = 0.0
) -> FloatArray:
    """Piecewise-linear offset through nodes, continued with slope ``scale`` beyond them.

    Parameters
    ----------
    x : array_like, shape (n,)
        Reference distances, m.
    node_m, offset_m : array_like, shape (k,)
        Increasing node distances and their offsets, m.
    scale : float
        Slope beyond the end nodes (m per m).
    """
    x = np.asarray(x, dtype=np.float64)
    node = np.asarray(node_m, dtype=np.float64)
    offset = np.asarray(offset_m, dtype=np.float64)
    inside = np.interp(x, node, offset)
    return inside + scale * (np.minimum(x - node[0], 0.0) + np.maximum(x - node[-1], 0.0))


def _empty() -> FloatArray:
    return np.empty(0, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class DistanceMap:
    """Profile distance of the car as a function of drive distance, with how it was found.

    Attributes
    ----------
    method : str
        How the map was found (or why there is none).
    offset_m : float
        Global offset, m: profile distance = drive distance + ``offset_m`` without nodes.
    peak_correlation : float
        Peak correlation of the global search (NaN without one).
    at_search_limit : bool
        The global peak lay at the edge of the search.
    wheel : str
        The wheel whose load was correlated ("" without a search).
    window_start_m, window_end_m, node_distance_m, window_offset_m, window_correlation :
        ndarray, shape (w,)
        Every window: drive-distance limits and centre (m), its offset (m) and correlation.
    used : ndarray of bool, shape (w,)
        Windows that are nodes of the map.
    scale : float
        Slope of the offset beyond the end nodes (a distance scale error; 0: constant).
    """

    method: str
    offset_m: float = 0.0
    peak_correlation: float = float("nan")
    at_search_limit: bool = False
    wheel: str = ""
    window_start_m: FloatArray = field(default_factory=_empty)
    window_end_m: FloatArray = field(default_factory=_empty)
    node_distance_m: FloatArray = field(default_factory=_empty)
    window_offset_m: FloatArray = field(default_factory=_empty)
    window_correlation: FloatArray = field(default_factory=_empty)
    used: NDArray[np.bool_] = field(default_factory=lambda: np.empty(0, dtype=bool))
    scale: float = 0.0

    # construction -------------------------------------------------------------------------
    @classmethod
    def none(cls, reason: str) -> DistanceMap:
        """No alignment (``reason`` says why): profile distance = drive distance."""
        return cls(method=reason)

    @classmethod
    def from_estimate(cls, found, *, method: str, local: bool, wheel: str) -> DistanceMap:
        """From :func:`pipeline.segmentation.alignment.estimate_distance_map`'s result.

        Without ``local`` the windows are kept for the record but none is a node, and the
        map is the global offset.
        """
        n = found.used.size
        estimate = found.global_offset
        return cls(
            method=method,
            offset_m=float(estimate.offset_m),
            peak_correlation=float(estimate.peak_correlation),
            at_search_limit=bool(estimate.at_search_limit),
            wheel=wheel,
            window_start_m=found.window_start_m,
            window_end_m=found.window_end_m,
            node_distance_m=found.node_distance_m,
            window_offset_m=found.window_offset_m,
            window_correlation=found.window_correlation,
            used=found.used if local else np.zeros(n, dtype=bool),
            scale=found.scale if local else 0.0,
        )

    @classmethod
    def from_table(cls, alignment: pd.DataFrame) -> DistanceMap:
        """From the alignment table (:meth:`to_table`; missing window columns: no windows)."""
        first = alignment.iloc[0]

        def column(name: str, dtype=np.float64) -> np.ndarray:
            if name not in alignment.columns:
                return np.empty(0, dtype=dtype)
            return alignment[name].to_numpy(dtype=dtype)

        used = column("used", bool)
        windows = {
            name: column(name)
            for name in (
                "window_start_m",
                "window_end_m",
                "node_distance_m",
                "window_offset_m",
                "window_correlation",
            )
        }
        return cls(
            method=str(first["method"]) if "method" in alignment.columns else "",
            offset_m=float(first["offset_m"]),
            peak_correlation=float(first.get("peak_correlation", np.nan)),
            at_search_limit=bool(first.get("at_search_limit", False)),
            wheel=str(first.get("wheel", "")),
            used=used,
            scale=float(first["distance_scale"]) if "distance_scale" in alignment.columns else 0.0,
            **windows,
        )

    def to_table(self) -> pd.DataFrame:
        """The alignment table: one row per window (one row without windows), columns
        :data:`ALIGNMENT_COLUMNS`, the global values repeated on every row."""
        n = max(self.used.size, 1)
        if self.used.size:
            windows = {
                "window_start_m": self.window_start_m,
                "window_end_m": self.window_end_m,
                "node_distance_m": self.node_distance_m,
                "window_offset_m": self.window_offset_m,
                "window_correlation": self.window_correlation,
                "used": self.used,
            }
        else:
            nan = [np.nan]
            windows = {
                "window_start_m": nan,
                "window_end_m": nan,
                "node_distance_m": nan,
                "window_offset_m": nan,
                "window_correlation": nan,
                "used": [False],
            }
        if self.used.size:
            repeated = {
                "method": [self.method] * n,
                "offset_m": np.full(n, self.offset_m),
                "peak_correlation": np.full(n, self.peak_correlation),
                "at_search_limit": np.full(n, self.at_search_limit),
                "wheel": [self.wheel] * n,
            }
        else:
            repeated = {
                "method": [self.method],
                "offset_m": [self.offset_m],
                "peak_correlation": [self.peak_correlation],
                "at_search_limit": [self.at_search_limit],
                "wheel": [self.wheel],
            }
        scale = np.full(n, self.scale) if self.used.size else [self.scale]
        data = {**repeated, **windows, "distance_scale": scale}
        return pd.DataFrame({name: data[name] for name in ALIGNMENT_COLUMNS})

    # the map ------------------------------------------------------------------------------
    @property
    def has_nodes(self) -> bool:
        """True when the map has nodes (else it is the one global offset)."""
        return bool(self.used.any()) if self.used.size else False

    @property
    def nodes(self) -> tuple[FloatArray, FloatArray]:
        """(drive distance, offset) of the nodes, m."""
        return self.node_distance_m[self.used], self.window_offset_m[self.used]

    def offset(self, drive_distance_m: ArrayLike) -> FloatArray:
        """``offset(x)`` in m at drive distances ``x`` (m)."""
        x = np.asarray(drive_distance_m, dtype=np.float64)
        if not self.has_nodes:
            return np.full(x.shape, self.offset_m)
        return offset_through_nodes(x, *self.nodes, self.scale)

    def aligned_distance(self, drive_distance_m: ArrayLike) -> FloatArray:
        """Where the car at drive distance ``x`` (m) was on the :meth:`aligned_profile`'s axis
        (the profile's shifted by ``-offset_m``): ``x + offset(x) - offset_m``, m."""
        x = np.asarray(drive_distance_m, dtype=np.float64)
        if not self.has_nodes:
            return x
        return x + (offset_through_nodes(x, *self.nodes, self.scale) - self.offset_m)

    def profile_distance(self, drive_distance_m: ArrayLike) -> FloatArray:
        """Profile distance (m) where the car was at drive distance ``x`` (m):
        ``x + offset(x)``."""
        return self.aligned_distance(drive_distance_m) + self.offset_m

    def drive_distance(self, profile_distance_m: ArrayLike) -> FloatArray:
        """Drive distance (m) at profile distance ``profile_distance_m`` (m): the inverse of
        :meth:`profile_distance`."""
        x = np.asarray(profile_distance_m, dtype=np.float64)
        if not self.has_nodes:
            return x - self.offset_m
        node, offset = self.nodes
        factor = 1.0 + self.scale  # beyond the end nodes: x_p = node + offset + factor dx
        at_profile = node + offset  # increasing: the offset changes far slower than distance
        inside = np.interp(x, at_profile, node)
        before = node[0] + (x - at_profile[0]) / factor
        after = node[-1] + (x - at_profile[-1]) / factor
        return np.where(x < at_profile[0], before, np.where(x > at_profile[-1], after, inside))

    def aligned_profile(self, profile: pd.DataFrame, distance_column: str) -> pd.DataFrame:
        """The profile with its distance shifted by ``-offset_m`` (drive coordinates to within
        the map's wander)."""
        out = profile.copy()
        out[distance_column] = out[distance_column] - self.offset_m
        return out
