"""Column vocabulary: every column name, its unit and its dtype, in one place.

Signals are time-major: one row per sample. Units are in the column names and are also written
into each Parquet field's metadata (key ``unit``).
"""

from __future__ import annotations

WHEELS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
TRACKS: tuple[str, ...] = ("left", "right")
#: Track under each wheel.
WHEEL_TRACK: dict[str, str] = {"FL": "left", "FR": "right", "RL": "left", "RR": "right"}

GRAVITY_MPS2 = 9.80665
#: Speed below which the car stands, m/s: the default of params.yaml
#: ``ingest.standstill_speed_mps``, the one standstill threshold of every stage (stops in the
#: drive, the static loads and drift, the noise at rest, standstill sections, the weighing).
STANDSTILL_SPEED_MPS = 0.3

TIME = "time_s"
DISTANCE = "distance_m"
SPEED = "speed_mps"
SECTION_ID = "section_id"


#: Signals-table metadata key: drive-distance ranges (m) over GPS gaps longer than
#: ``ingest.max_gps_gap_s``, whose distance is not to be used (``"a-b;c-d"``).
GPS_GAPS_KEY = "gps_gaps_left_out_m"


def encode_ranges_m(ranges) -> str:
    """``((a, b), ...)`` (m) -> ``"a-b;..."``, the text of :data:`GPS_GAPS_KEY`."""
    return ";".join(f"{float(a):.6f}-{float(b):.6f}" for a, b in ranges)


def decode_ranges_m(text: str) -> tuple[tuple[float, float], ...]:
    """The ranges (m) of :func:`encode_ranges_m`'s text; ``""`` -> ``()``."""
    ranges = []
    for part in filter(None, text.split(";")):
        start, _, end = part.partition("-")
        ranges.append((float(start), float(end)))
    return tuple(ranges)


def volt(wheel: str) -> str:
    """Gauge voltage column of ``wheel``, in V."""
    return f"{wheel}_volt_V"


def load(wheel: str) -> str:
    """Wheel load column of ``wheel``, in N."""
    return f"{wheel}_load_N"


def load_sd(wheel: str) -> str:
    """Standard uncertainty of the wheel load of ``wheel``, in N."""
    return f"{wheel}_load_sd_N"


def height(track: str) -> str:
    """Road height column of ``track``, in m."""
    return f"{track}_height_m"


def unit_of(column: str) -> str:
    """Unit of a column, read from its name suffix (``FL_load_N`` -> ``N``).

    Columns without a unit suffix (identifiers, labels, flags) return ``""``.
    """
    for suffix, unit in _SUFFIX_UNITS:
        if column.endswith(suffix):
            return unit
    return ""


_SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("_m_per_km", "m/km"),
    ("_m3", "m^3"),
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_kmh", "km/h"),
    ("_hz", "Hz"),
    ("_Hz", "Hz"),
    ("_pct", "%"),
    ("_s", "s"),
    ("_m", "m"),
    ("_N", "N"),
    ("_V", "V"),
    ("_kg", "kg"),
    ("_rad", "rad"),
)

SIGNALS_COLUMNS: tuple[str, ...] = (TIME, SPEED, DISTANCE, *(volt(w) for w in WHEELS))
PROFILE_COLUMNS: tuple[str, ...] = (DISTANCE, *(height(t) for t in TRACKS))
LOADS_COLUMNS: tuple[str, ...] = (
    TIME,
    DISTANCE,
    *(c for w in WHEELS for c in (load(w), load_sd(w))),
)


#: The identifiers of a simulated combination in ``simulated`` (and the tables built from it).
MODEL = "model"
TYRE_MODEL = "tyre_model"


#: Which car a simulated row is of: the drive's vehicle file, or the car identified from the
#: drive (``processed/identification/<drive>.yaml``).
VEHICLE = "vehicle"
NOMINAL_VEHICLE = "nominal"
IDENTIFIED_VEHICLE = "identified"
VEHICLES: tuple[str, ...] = (NOMINAL_VEHICLE, IDENTIFIED_VEHICLE)


def combination_filter(
    model: str, tyre_model: str, vehicle: str | None = None
) -> list[tuple[str, str, str]]:
    """The ``read_table`` filter of one (vehicle model, tyre model) of ``simulated``, and of
    one ``vehicle`` (nominal, identified) when given."""
    out = [(MODEL, "=", model), (TYRE_MODEL, "=", tyre_model)]
    return [*out, (VEHICLE, "=", vehicle)] if vehicle is not None else out


def headline_vehicle(available) -> str:
    """The car a drive's answer is given against: the identified one when it was simulated,
    else the nominal one (``available``: the vehicle labels present)."""
    return IDENTIFIED_VEHICLE if IDENTIFIED_VEHICLE in set(available) else NOMINAL_VEHICLE
