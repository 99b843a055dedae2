"""Unit conversion factors, named once. SI inside the pipeline; these convert at the edges.

Each constant is how many of the first unit make one of the second: ``speed_kmh =
speed_mps * KMH_PER_MPS``, ``height_m = height_mm * M_PER_MM``.
"""

from __future__ import annotations

#: km/h per m/s (3600 s/h / 1000 m/km).
KMH_PER_MPS = 3.6
#: m/s per mile per hour (1609.344 m / 3600 s), exact.
MPS_PER_MPH = 0.44704
#: Metres per millimetre, per foot (exact, international foot) and per inch (exact).
M_PER_MM = 1e-3
M_PER_FT = 0.3048
M_PER_IN = 0.0254
