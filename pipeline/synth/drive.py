"""Synthetic drives with known truth, in the raw format of the pipeline.

A drive is built in five steps, each seeded from one ``numpy.random.SeedSequence``:

1. road: left and right tracks of an ISO 8608 class (correlated), on a fine grid;
2. speed: the reference speed plan (:mod:`pipeline.synth.speed`) with standstills at both ends
   and a GPS-like speed record at its own rate;
3. truth loads: a "truth" vehicle -- the nominal vehicle with every mass, inertia, stiffness
   and damping perturbed -- driven over the road as a 7-DOF full car with tyre enveloping
   (static contact length) and lift-off, at ``truth_rate_hz``; so that a matched simulation with
   the nominal vehicle is not circular;
4. gauges: each load through its gauge's true curve (nonlinear, hysteresis, drift, noise,
   converter limit) at ``strain_rate_hz``; a few dropouts (empty cells) and spikes if asked;
5. road heights as the raw input: a profiler survey on its own distance axis whose origin lies
   ``survey_offset_m`` before the drive's start (survey distance = drive distance +
   survey_offset_m), or height sensors on the car sampled on the drive's time axis.

The truth (true speed, distance, loads, airborne flags, gauge curves, profile) is returned in
:class:`SyntheticDrive` and regenerated from the seed by tests; it is never written to raw/.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pipeline.schema import TRACKS, WHEELS
from pipeline.synth.gauge import GaugeCurve, calibration_session, drive_voltage, random_gauge_curve
from pipeline.synth.road import two_track_profile
from pipeline.synth.speed import SpeedTrace, gps_speed, integrate_plan, reference_plan
from pipeline.units import KMH_PER_MPS
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.integrate import simulate_inputs
from pipeline.vehicle.parameters import VehicleParameters
from pipeline.vehicle.tyre import TyreParameters, static_deflection_m, wheel_inputs

DEFAULT_GAUGES: dict[str, str] = {w: f"G-{w}-01" for w in WHEELS}

#: True gauge model orders and hysteresis of the sample gauges (a mix, so that model choice
#: has something to find).
SAMPLE_GAUGE_DESIGN: dict[str, tuple[int, bool]] = {
    "FL": (2, True),
    "FR": (1, False),
    "RL": (3, True),
    "RR": (2, False),
}

#: Calibration session dates of the sample gauges; the latest is valid for the sample drives.
SAMPLE_SESSION_DATES: tuple[dt.date, ...] = (dt.date(2026, 6, 2), dt.date(2026, 11, 24))


@dataclass(frozen=True)
class DriveSpec:
    """What to synthesise. Lengths in m, rates in Hz, speeds in km/h (plan labels)."""

    drive_id: str
    road_class: str = "B"
    seed: int = 0
    date: dt.date = dt.date(2026, 12, 1)
    road_name: str = "Synthetic test road"
    vehicle_id: str = "sample-sedan"
    speeds_kmh: tuple[float, ...] = (40.0, 60.0, 80.0, 100.0)
    section_length_m: float = 2000.0
    standstill_s: float = 5.0
    strain_rate_hz: float = 200.0
    truth_rate_hz: float = 1000.0
    gps_rate_hz: float = 10.0
    road_source: str = "survey"  # or "onboard"
    survey_offset_m: float = 0.0
    survey_interval_m: float = 0.1
    survey_noise_m: float = 0.2e-3
    onboard_noise_m: float = 0.3e-3
    road_interval_m: float = 0.05
    truth_relative_sd: float = 0.08
    tyre_model: str = "line_static"
    drift_V: float = 0.01
    n_dropouts: int = 0
    n_spikes: int = 0
    strain_format: str = "csv"
    gauges: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_GAUGES))


@dataclass(frozen=True)
class DriveTruth:
    """What the generator knows and the pipeline has to find."""

    time_s: np.ndarray  # strain time base (n,)
    speed_mps: np.ndarray  # (n,)
    distance_m: np.ndarray  # (n,)
    load_N: np.ndarray  # (n, 4) WHEELS order
    airborne: np.ndarray  # (n, 4)
    static_load_N: np.ndarray  # (4,) of the truth vehicle
    vehicle: VehicleParameters
    profile_distance_m: np.ndarray  # drive coordinates
    profile_m: dict[str, np.ndarray]  # per track
    speed_trace: SpeedTrace
    survey_offset_m: float
    dropout_index: np.ndarray  # strain rows with an empty cell (any wheel)
    spike_index: np.ndarray


@dataclass(frozen=True)
class SyntheticDrive:
    """Raw tables, the drive.yaml mapping and the truth."""

    spec: DriveSpec
    strain: pd.DataFrame
    speed: pd.DataFrame
    road: pd.DataFrame
    drive_yaml: dict
    truth: DriveTruth


def sample_gauge_curves(
    seed: int = 2026, gauges: dict[str, str] | None = None
) -> dict[str, dict[dt.date, GaugeCurve]]:
    """The true curves of the sample gauges, per gauge id and session date.

    Each later session's curve is the earlier one aged slightly (a small change of offset and
    sensitivity), so that choosing the valid session matters.
    """
    gauges = gauges or DEFAULT_GAUGES
    out: dict[str, dict[dt.date, GaugeCurve]] = {}
    root = np.random.SeedSequence(seed)
    for (wheel, gauge_id), child in zip(gauges.items(), root.spawn(len(gauges)), strict=True):
        rng = np.random.default_rng(child)
        order, hysteresis = SAMPLE_GAUGE_DESIGN.get(wheel, (2, True))
        curve = random_gauge_curve(rng, order=order, hysteresis=hysteresis)
        curves = {}
        for date in SAMPLE_SESSION_DATES:
            curves[date] = curve
            coefficients = list(curve.coefficients_V)
            coefficients[0] += rng.normal(0.0, 0.02)
            coefficients[1] *= 1.0 + rng.normal(0.0, 0.01)
            curve = GaugeCurve(
                tuple(coefficients),
                curve.hysteresis_V,
                curve.noise_sd_V,
                curve.full_scale_N,
                curve.saturation_V,
            )
        out[gauge_id] = curves
    return out


def sample_calibration_sessions(seed: int = 2026) -> dict[str, dict[dt.date, pd.DataFrame]]:
    """Static calibration sessions of the sample gauges (load steps up and down, 3 cycles)."""
    sessions: dict[str, dict[dt.date, pd.DataFrame]] = {}
    curves = sample_gauge_curves(seed)
    root = np.random.SeedSequence(seed + 1)
    children = iter(root.spawn(sum(len(v) for v in curves.values())))
    for gauge_id, by_date in curves.items():
        sessions[gauge_id] = {
            date: calibration_session(curve, np.random.default_rng(next(children)))
            for date, curve in by_date.items()
        }
    return sessions


def _valid_curve(curves: dict[dt.date, GaugeCurve], date: dt.date) -> GaugeCurve:
    valid = [d for d in curves if d <= date]
    return curves[max(valid)]


def synthesize_drive(
    spec: DriveSpec,
    nominal_vehicle: VehicleParameters,
    gauge_curves: dict[str, dict[dt.date, GaugeCurve]] | None = None,
) -> SyntheticDrive:
    """Build one synthetic drive. Deterministic given ``spec.seed``."""
    seeds = np.random.SeedSequence(spec.seed).spawn(6)
    rng_road, rng_speed, rng_truth, rng_gauge, rng_defects, rng_heights = (
        np.random.default_rng(s) for s in seeds
    )
    gauge_curves = gauge_curves or sample_gauge_curves()

    plan = reference_plan(spec.section_length_m, spec.speeds_kmh)
    trace = _with_standstills(integrate_plan(plan, rng_speed), spec.standstill_s)
    gps_time, gps = gps_speed(trace, rng_speed, rate_hz=spec.gps_rate_hz)

    truth_vehicle = nominal_vehicle.perturbed(rng_truth, spec.truth_relative_sd)
    margin = 30.0 + abs(spec.survey_offset_m)
    road_length = trace.distance_m[-1] + 2 * margin
    left, right = two_track_profile(
        road_length,
        spec.road_interval_m,
        road_class=spec.road_class,
        track_width_m=2 * nominal_vehicle.axle("front").half_track_m,
        seed=rng_road,
    )
    tracks = {"left": left, "right": right}
    profile_x = np.arange(tracks["left"].size) * spec.road_interval_m - margin

    truth_time = np.arange(0.0, trace.time_s[-1], 1.0 / spec.truth_rate_hz)
    truth_x = np.interp(truth_time, trace.time_s, trace.distance_m)
    static = truth_vehicle.static_wheel_load_N
    tyres = {
        axle: TyreParameters(
            radius_m=truth_vehicle.axle(axle).tyre_radius_m,
            width_m=truth_vehicle.axle(axle).tyre_width_m,
            static_deflection_m=static_deflection_m(
                float(static[0 if axle == "front" else 2]),
                truth_vehicle.axle(axle).tyre_stiffness_N_per_m,
            ),
        )
        for axle in ("front", "rear")
    }
    inputs = wheel_inputs(
        profile_x,
        tracks["left"],
        tracks["right"],
        truth_x,
        truth_vehicle.wheelbase_m,
        front_tyre=tyres["front"],
        rear_tyre=tyres["rear"],
        model=spec.tyre_model,
    )
    dt_truth = 1.0 / spec.truth_rate_hz
    rate = np.gradient(inputs.height_m, dt_truth, axis=0)
    response = simulate_inputs(full_car_model(truth_vehicle), dt_truth, inputs.height_m, rate)

    step = round(spec.truth_rate_hz / spec.strain_rate_hz)
    time_s = truth_time[::step]
    load = response.contact_force_N[::step]
    airborne = response.airborne[::step]
    speed = np.interp(time_s, trace.time_s, trace.speed_mps)
    distance = np.interp(time_s, trace.time_s, trace.distance_m)

    strain = {"time_s": np.round(time_s, 6)}
    for k, wheel in enumerate(WHEELS):
        curve = _valid_curve(gauge_curves[spec.gauges[wheel]], spec.date)
        child = np.random.default_rng(rng_gauge.integers(2**63))
        strain[f"{wheel}_V"] = drive_voltage(curve, load[:, k], time_s, child, drift_V=spec.drift_V)
    strain_frame = pd.DataFrame(strain)
    dropout_index, spike_index = _inject_defects(strain_frame, rng_defects, spec)

    speed_frame = pd.DataFrame(
        {"time_s": np.round(gps_time, 3), "speed_kmh": np.round(gps * KMH_PER_MPS, 3)}
    )
    road_frame = _road_frame(spec, profile_x, tracks, time_s, distance, rng_heights)

    truth = DriveTruth(
        time_s=time_s,
        speed_mps=speed,
        distance_m=distance,
        load_N=load,
        airborne=airborne,
        static_load_N=static,
        vehicle=truth_vehicle,
        profile_distance_m=profile_x,
        profile_m=tracks,
        speed_trace=trace,
        survey_offset_m=spec.survey_offset_m,
        dropout_index=dropout_index,
        spike_index=spike_index,
    )
    return SyntheticDrive(spec, strain_frame, speed_frame, road_frame, _drive_yaml(spec), truth)


def _with_standstills(trace: SpeedTrace, standstill_s: float) -> SpeedTrace:
    """Add ``standstill_s`` at rest before the start and after the stop."""
    dt_s = float(trace.time_s[1] - trace.time_s[0])
    n_rest = round(standstill_s / dt_s)
    rest = np.arange(1, n_rest + 1) * dt_s
    time = np.concatenate(
        [[0.0], rest, trace.time_s[1:] + standstill_s, trace.time_s[-1] + standstill_s + rest]
    )
    speed = np.concatenate([np.zeros(n_rest + 1), trace.speed_mps[1:], np.zeros(n_rest)])
    distance = np.concatenate(
        [np.zeros(n_rest + 1), trace.distance_m[1:], np.full(n_rest, trace.distance_m[-1])]
    )
    return SpeedTrace(time, speed, distance, trace.phase_start_s + standstill_s)


def _inject_defects(
    strain: pd.DataFrame, rng: np.random.Generator, spec: DriveSpec
) -> tuple[np.ndarray, np.ndarray]:
    """Blank short runs (dropouts) and add single-sample spikes, while driving."""
    n = len(strain)
    columns = [f"{w}_V" for w in WHEELS]
    lo, hi = int(0.1 * n), int(0.9 * n)
    dropped: list[int] = []
    for _ in range(spec.n_dropouts):
        start = int(rng.integers(lo, hi))
        length = int(rng.integers(3, 40))
        column = columns[int(rng.integers(4))]
        strain.loc[start : start + length - 1, column] = np.nan
        dropped.extend(range(start, start + length))
    spikes = np.sort(rng.choice(np.arange(lo, hi), size=spec.n_spikes, replace=False))
    for index in spikes:
        column = columns[int(rng.integers(4))]
        strain.loc[index, column] = strain.loc[index, column] + rng.choice([-1, 1]) * 2.0
    return np.unique(np.asarray(dropped, dtype=int)), spikes.astype(int)


def _road_frame(spec, profile_x, tracks, time_s, distance, rng) -> pd.DataFrame:
    if spec.road_source == "survey":
        step = round(spec.survey_interval_m / spec.road_interval_m)
        x = profile_x[::step]
        keep = x >= profile_x[0] + 1.0
        frame = {"distance_m": np.round(x[keep] + spec.survey_offset_m, 4)}
        for track in TRACKS:
            heights = tracks[track][::step][keep] + spec.survey_noise_m * rng.standard_normal(
                keep.sum()
            )
            frame[f"{track}_mm"] = np.round(heights * 1e3, 3)
        return pd.DataFrame(frame)
    if spec.road_source == "onboard":
        frame = {"time_s": np.round(time_s, 6)}
        for track in TRACKS:
            heights = np.interp(distance, profile_x, tracks[track])
            heights = heights + spec.onboard_noise_m * rng.standard_normal(time_s.size)
            frame[f"{track}_mm"] = np.round(heights * 1e3, 3)
        return pd.DataFrame(frame)
    raise ValueError(f"road_source must be 'survey' or 'onboard', not {spec.road_source!r}")


def _drive_yaml(spec: DriveSpec) -> dict:
    strain_file = "strain.parquet" if spec.strain_format == "parquet" else "strain.csv"
    road = (
        {
            "file": "road.csv",
            "axis": "distance_m",
            "axis_unit": "m",
            "unit": "mm",
            "tracks": {"left": "left_mm", "right": "right_mm"},
        }
        if spec.road_source == "survey"
        else {
            "file": "heights.csv",
            "axis": "time_s",
            "axis_unit": "s",
            "unit": "mm",
            "tracks": {"left": "left_mm", "right": "right_mm"},
        }
    )
    return {
        "drive_id": spec.drive_id,
        "vehicle": spec.vehicle_id,
        "date": spec.date.isoformat(),
        "road_name": spec.road_name,
        "strain": {
            "file": strain_file,
            "time": "time_s",
            "time_unit": "s",
            "unit": "V",
            "channels": {w: f"{w}_V" for w in WHEELS},
            "gauges": dict(spec.gauges),
        },
        "speed": {
            "file": "speed.csv",
            "time": "time_s",
            "time_unit": "s",
            "column": "speed_kmh",
            "unit": "km/h",
        },
        "road": road,
    }
