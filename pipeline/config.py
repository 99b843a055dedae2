"""``params.yaml`` -> frozen dataclasses, one per stage section; unknown keys are rejected.

Each section's dataclass lives beside the compute it tunes; this module only maps sections to
classes and checks keys and types, so a typo in ``params.yaml`` is a user error, not a silently
ignored setting. A few settings fields are one key for several sections (:data:`SHARED_KEYS`):
the loader sets them from that key, and a section may not give its own.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline import schema
from pipeline.errors import InputError
from pipeline.ingestion import preprocess
from pipeline.io.yaml import read_yaml
from pipeline.paths import check_id


@dataclass(frozen=True)
class IngestSettings:
    """Validation limits applied when raw drives are read."""

    max_abs_voltage_V: float = 10.5
    max_speed_mps: float = 55.6
    max_abs_height_m: float = 0.5
    max_sample_interval_jitter: float = 0.05
    #: Longest run of missing voltages kept (flagged), s; longer runs are refused.
    max_dropout_s: float = preprocess.MAX_DROPOUT_S
    #: Speed below which the car stands still, m/s, for every stage (:data:`SHARED_KEYS`);
    #: stops inside the drive of at least ``min_stop_s`` (s) are flagged.
    standstill_speed_mps: float = schema.STANDSTILL_SPEED_MPS
    min_stop_s: float = preprocess.MIN_STOP_S
    #: Speed-record gaps longer than ``speed_gap_s`` (s) are flagged, beyond
    #: ``max_speed_gap_s`` (s) refused.
    speed_gap_s: float = preprocess.SPEED_GAP_S
    max_speed_gap_s: float = preprocess.MAX_SPEED_GAP_S
    #: Survey gaps up to this length (m) are filled and flagged, longer ones refused.
    max_profile_gap_m: float = preprocess.MAX_PROFILE_GAP_M
    #: Fractions: of the drive's distance a survey must cover, of the strain time span the
    #: speed record must overlap.
    min_profile_coverage: float = preprocess.MIN_PROFILE_COVERAGE
    min_speed_overlap: float = preprocess.MIN_SPEED_OVERLAP
    #: Plausible strain sample rates (Hz) and median speed-record intervals (s); outside
    #: them a time unit is wrong.
    min_strain_rate_hz: float = 10.0
    max_strain_rate_hz: float = 100_000.0
    min_speed_interval_s: float = preprocess.SPEED_INTERVAL_S[0]
    max_speed_interval_s: float = preprocess.SPEED_INTERVAL_S[1]
    #: Largest relative difference between the static wheel-load sum and the vehicle's weight
    #: (plus drive.yaml's payload_kg), checked in stage loads; beyond it the drive is refused.
    max_static_load_error: float = 0.25
    #: GPS gaps (fixes lost, e.g. in a tunnel) up to this length (s) are bridged by the track
    #: smoother and flagged; longer ones are flagged and listed, their sections not to be used.
    max_gps_gap_s: float = 10.0


@dataclass(frozen=True)
class SmoothingSettings:
    """Kalman smoothing of wheel loads (see :mod:`pipeline.smoothing.channel`)."""

    #: "auto" (chosen per drive and wheel by ``criterion``), "local_level",
    #: "local_linear_trend" or "resonant" (level + body + wheel-hop resonances).
    model: str = "auto"
    criterion: str = "bic"
    #: Candidates closer than this are one spike; also the pre-screen's fit length, s.
    spike_window_s: float = 0.05
    #: Auxiliary-residual threshold (the model's own residual sd).
    spike_threshold: float = 6.0
    #: Pre-screen of gross spikes before the fit (robust sd of a local quadratic fit).
    prescreen_threshold: float = 12.0
    #: Set by the loader from ``ingest.standstill_speed_mps`` (:data:`SHARED_KEYS`).
    standstill_speed_mps: float = schema.STANDSTILL_SPEED_MPS
    #: Left out of the standstill noise estimate at the start / end of each stop, s.
    settle_s: float = 2.0
    leave_s: float = 0.5
    #: PSD band of the moving noise estimate, fractions of the Nyquist frequency.
    noise_band: tuple[float, ...] = (0.7, 0.95)
    #: Moving time the models are fitted on (eight stretches over the drive), s.
    fit_max_s: float = 120.0


@dataclass(frozen=True)
class AlignmentSettings:
    """Alignment of a surveyed profile's distance origin with the drive's."""

    enabled: bool = True
    max_offset_m: float = 100.0
    resolution_m: float = 0.05
    min_speed_mps: float = 5.0
    model: str = "quarter_car"
    #: Refine the offset per window of drive distance (False: one offset for the drive).
    local: bool = True
    window_m: float = 250.0
    local_search_m: float = 1.0
    min_window_correlation: float = 0.5


@dataclass(frozen=True)
class RoughnessSettings:
    """Roughness per section and per fixed interval."""

    interval_m: float = 100.0


@dataclass(frozen=True)
class RoadEstimateSettings:
    """The road profile estimated from the wheel loads (:mod:`pipeline.road_estimate`).

    Lengths in m, speeds in m/s, times in s. ``shortest_wavelength_m`` /
    ``longest_wavelength_m`` bound the recoverable band, which a section may narrow further
    (contact patch, sampling, load noise: :func:`pipeline.road_estimate.estimate.recoverable_band`);
    ``min_snr`` sets the long-wave edge from the load noise. ``posterior_samples`` draws per
    section give the intervals, combined in quadrature with the IRI's uncertainty that the
    posterior cannot see (vehicle parameters, tyre contact, gauge gain, lift-off), estimated
    from the disagreement of the front and rear wheels' own estimates
    (:func:`pipeline.road_estimate.estimate.axle_allowance`); ``iri_systematic_floor_relative_sd``
    is the least relative sd of the part both axles share, which that disagreement cannot see
    (1 %: the RMS IRI error of the method on known-truth drives, 0.84 %, rounded up).
    Loads faster than ``max_sample_rate_hz`` (Hz) are decimated to it or below first.
    """

    grid_interval_m: float = 0.05
    shortest_wavelength_m: float = 0.5
    longest_wavelength_m: float = 80.0
    min_snr: float = 1.0
    min_speed_mps: float = 8.0
    margin_s: float = 4.0
    posterior_samples: int = 24
    interval_m: float = 100.0
    iri_systematic_floor_relative_sd: float = 0.01
    seed: int = 0
    max_sample_rate_hz: float = 250.0


@dataclass(frozen=True)
class SimulationSettings:
    """Matched simulations of the measured drive."""

    models: tuple[str, ...] = ("quarter_car", "full_car")
    tyre_models: tuple[str, ...] = ("point", "line_static", "line_chord", "cam")
    #: Assumed macro-texture for the tyre-dispersion table, m.
    texture_rms_m: float = 0.0005
    #: Cars simulated: ``nominal`` (the vehicle file) and ``identified`` (the identify
    #: stage's car, where it exists).
    vehicles: tuple[str, ...] = ("nominal", "identified")


@dataclass(frozen=True)
class ComparisonSettings:
    """Measured-vs-simulated statistics and load spectra.

    The Miner damage of a wheel load uses the S-N curve ``N(S) = N_ref (S / S_ref)^-m`` with
    ``m = sn_slope``, ``S_ref = sn_reference_range_N`` (a load range, N) and
    ``N_ref = sn_reference_cycles``.
    """

    sn_slope: float = 4.0
    sn_reference_range_N: float = 1000.0
    sn_reference_cycles: float = 2.0e6
    reference_model: str = "full_car"
    reference_tyre_model: str = "point"


@dataclass(frozen=True)
class ReportSettings:
    """What the comparison excludes and the acceptance limits the reports judge against.

    ``min_road_coverage``: smallest share of a section's length the road profile must cover
    for the section to enter any statistic (standstill and partial sections never do).
    ``max_static_mismatch_pct``: largest difference (%) between the measured static sum of
    the four wheels and the vehicle file's weight before the drive page warns at its top.
    The calibration limits, each in % of full scale (FS) except ``max_sensitivity_drift_pct``
    (change of a gauge's sensitivity between consecutive sessions, %) and
    ``max_zero_drift_mV`` (change of its zero between sessions, mV), mark a gauge's session
    as outside its limits in the calibration page.
    """

    min_road_coverage: float = 0.999
    max_static_mismatch_pct: float = 3.0
    max_linearity_pct_fs: float = 1.0
    max_hysteresis_pct_fs: float = 1.0
    max_repeatability_pct_fs: float = 0.5
    max_sensitivity_drift_pct: float = 2.0
    max_zero_drift_mV: float = 5.0


@dataclass(frozen=True)
class FleetSettings:
    """How drives are fanned out (``fleet`` command and every per-drive DVC stage).

    ``workers``: drives worked on at once, each in its own process (1: one after the other in
    the stage's own process; 0: one per usable core). A DVC stage starts no more workers than
    it has drives with work to do, and none when at most one has. ``incremental``: skip a
    drive's stage when the hashes of its inputs, code and params are those of its manifest.
    ``retries``: reruns of a drive whose worker died. None of these change any result.
    """

    workers: int = 1
    incremental: bool = True
    retries: int = 1


@dataclass(frozen=True)
class PipelineConfig:
    """All of ``params.yaml``."""

    drives: tuple[str, ...]
    ingest: IngestSettings = field(default_factory=IngestSettings)
    calibration: Any = None
    loads: Any = None
    smoothing: SmoothingSettings = field(default_factory=SmoothingSettings)
    segmentation: Any = None
    alignment: AlignmentSettings = field(default_factory=AlignmentSettings)
    roughness: RoughnessSettings = field(default_factory=RoughnessSettings)
    road_estimate: RoadEstimateSettings = field(default_factory=RoadEstimateSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    comparison: ComparisonSettings = field(default_factory=ComparisonSettings)
    report: ReportSettings = field(default_factory=ReportSettings)
    identification: Any = None
    fleet: FleetSettings = field(default_factory=FleetSettings)


def _section_classes() -> dict[str, type]:
    from pipeline.calibration.settings import CalibrationSettings, LoadsSettings
    from pipeline.identification.settings import IdentificationSettings
    from pipeline.segmentation.sections import SectionSettings

    return {
        "ingest": IngestSettings,
        "calibration": CalibrationSettings,
        "loads": LoadsSettings,
        "smoothing": SmoothingSettings,
        "segmentation": SectionSettings,
        "alignment": AlignmentSettings,
        "roughness": RoughnessSettings,
        "road_estimate": RoadEstimateSettings,
        "simulation": SimulationSettings,
        "comparison": ComparisonSettings,
        "report": ReportSettings,
        "identification": IdentificationSettings,
        "fleet": FleetSettings,
    }


#: Settings fields that are not keys of their own section but one key for several:
#: ``(section, field) -> "section.key"`` whose value the loader gives them. One standstill
#: threshold for every stage.
SHARED_KEYS: dict[tuple[str, str], str] = {
    ("smoothing", "standstill_speed_mps"): "ingest.standstill_speed_mps",
    ("segmentation", "standstill_speed_mps"): "ingest.standstill_speed_mps",
    ("identification", "standstill_speed_mps"): "ingest.standstill_speed_mps",
}


def shared_keys(section: str) -> tuple[str, ...]:
    """The ``section.key`` entries of other sections that section ``section`` carries."""
    return tuple(sorted({key for (s, _), key in SHARED_KEYS.items() if s == section}))


def section_class(name: str) -> type:
    """The settings class of params.yaml section ``name``."""
    return _section_classes()[name]


def build_section(cls: type, data: Any, source: str, section: str) -> Any:
    """Build the frozen dataclass ``cls`` from a mapping, rejecting unknown keys and bad types."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError(source, f"section {section}", "a mapping of settings", type(data).__name__)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name in data:
        if (section, name) in SHARED_KEYS:
            shared = SHARED_KEYS[section, name]
            raise InputError(
                source,
                f"key {section}.{name}",
                f"the value in {shared} only (one value for every stage)",
                f"a key {section}.{name}",
                f"remove it and set {shared}",
            )
    fields = {n: f for n, f in fields.items() if (section, n) not in SHARED_KEYS}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise InputError(
            source,
            f"key {section}.{unknown[0]}",
            f"one of {', '.join(sorted(fields))}",
            repr(unknown[0]),
        )
    hints = typing.get_type_hints(cls)
    values = {}
    for name, value in data.items():
        values[name] = _coerce(value, hints[name], source, f"{section}.{name}")
    return cls(**values)


def _coerce(value: Any, hint: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], source, key)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise InputError(source, f"key {key}", "a list", repr(value))
        return tuple(_coerce(v, args[0], source, key) for v in value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(source, f"key {key}", "a number", repr(value))
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(source, f"key {key}", "an integer", repr(value))
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise InputError(source, f"key {key}", "true or false", repr(value))
        return value
    if hint is str:
        if not isinstance(value, str):
            raise InputError(source, f"key {key}", "a string", repr(value))
        return value
    return value


def load_config(path: str | Path) -> PipelineConfig:
    """Read ``params.yaml`` into a :class:`PipelineConfig`."""
    return config_from(read_yaml(path), str(path))


def config_from(data: Any, source: str) -> PipelineConfig:
    """The :class:`PipelineConfig` of a params mapping (``{"drives": [...]}``: the defaults);
    ``source`` names it in messages."""
    if not isinstance(data, dict):
        raise InputError(source, "", "a mapping of sections", type(data).__name__)
    classes = _section_classes()
    allowed = {"drives", *classes}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise InputError(
            source, f"key {unknown[0]}", f"one of {', '.join(sorted(allowed))}", repr(unknown[0])
        )
    drives = data.get("drives")
    if not isinstance(drives, list) or not drives:
        raise InputError(source, "key drives", "a non-empty list of drive ids", repr(drives))
    drive_ids = tuple(check_id(str(d), f"{source} drives") for d in drives)
    if len(set(drive_ids)) != len(drive_ids):
        raise InputError(source, "key drives", "unique drive ids", repr(list(drive_ids)))
    sections = {
        name: build_section(cls, data.get(name), source, name) for name, cls in classes.items()
    }
    for (section, name), key in SHARED_KEYS.items():
        owner, _, owner_key = key.partition(".")
        value = getattr(sections[owner], owner_key)
        sections[section] = dataclasses.replace(sections[section], **{name: value})
    return PipelineConfig(drives=drive_ids, **sections)
