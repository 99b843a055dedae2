"""Unit conversion factors, named once. SI inside the pipeline; these convert at the edges.

Each constant is how many of the first unit make one of the second: ``speed_kmh =
speed_mps * KMH_PER_MPS``, ``height_m = height_mm * M_PER_MM``. The tables map the unit names
accepted in ``drive.yaml`` (and the ``iri`` command) to the factor that converts a value in
that unit to SI.
"""

from __future__ import annotations

#: km/h per m/s (3600 s/h / 1000 m/km).
KMH_PER_MPS = 3.6
#: m/s per mile per hour (1609.344 m / 3600 s), exact.
MPS_PER_MPH = 0.44704
#: Metres per millimetre, per centimetre, per kilometre; per foot (exact, international foot),
#: per inch (exact) and per mil (a thousandth of an inch). A slope in m/m times M_PER_KM is in
#: m/km (the IRI's unit).
M_PER_MM = 1e-3
M_PER_CM = 1e-2
M_PER_KM = 1000.0
M_PER_FT = 0.3048
M_PER_IN = 0.0254
M_PER_MIL = 2.54e-5
#: Seconds per millisecond, microsecond and nanosecond.
S_PER_MS = 1e-3
S_PER_US = 1e-6
S_PER_NS = 1e-9
#: Volts per millivolt.
V_PER_MV = 1e-3

#: Unit name -> factor to SI, per quantity (the units ``drive.yaml`` may declare).
VOLTAGE_UNITS: dict[str, float] = {"V": 1.0, "mV": V_PER_MV}
SPEED_UNITS: dict[str, float] = {"m/s": 1.0, "km/h": 1 / KMH_PER_MPS, "mph": MPS_PER_MPH}
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "mm": M_PER_MM, "ft": M_PER_FT, "in": M_PER_IN}
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": S_PER_MS, "us": S_PER_US, "ns": S_PER_NS}
