"""Distance along the drive, speed sections, and alignment of a road profile with the drive.

Pure compute (arrays in SI units in; arrays, DataFrames or result dataclasses out):

- :mod:`.distance`: :func:`resample_speed`, :func:`distance_from_speed`;
- :mod:`.sections`: :class:`SectionSettings`, :func:`split_sections`;
- :mod:`.alignment`: :func:`estimate_offset` (returns :class:`OffsetEstimate`),
  :func:`apply_offset`, :func:`estimate_distance_map` (returns :class:`DistanceMap`).
"""

from pipeline.segmentation.alignment import OffsetEstimate, apply_offset, estimate_offset
from pipeline.segmentation.distance import distance_from_speed, resample_speed
from pipeline.segmentation.sections import (
    REGIMES,
    SECTION_COLUMNS,
    SectionSettings,
    split_sections,
)

__all__ = [
    "REGIMES",
    "SECTION_COLUMNS",
    "OffsetEstimate",
    "SectionSettings",
    "apply_offset",
    "distance_from_speed",
    "estimate_offset",
    "resample_speed",
    "split_sections",
]
