"""Benchmark: identification on many synthetic drives through the whole data chain.

Each drive (road class B or C, a survey or an on-car road record, the sample car perturbed as
truth by the generator) is written as raw files to a temporary repository and taken through
``ingest -> calibrate -> loads -> smooth -> segment -> identify`` in this process (the stage
functions, as ``run --drive`` calls them). Its identification is compared with the
generator's truth car, per parameter (the issue's limits: total mass and static wheel loads
1 %, suspension and tyre stiffness 5 %, suspension damping 10 %; the 95 % interval covering
the truth in 90-99 % of the drives) and on the held-out sections (DLC within 5 % of the
measured per speed class and wheel, nRMSE at most half the nominal car's).

The drives are shorter than the sample drives (``section_length_m`` per speed class), so that
two dozen fit in a few minutes; the chain is the same. ``quick``: four drives.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

_ROOT = Path(__file__).resolve().parents[2]

#: The issue's limits: relative error per parameter group.
MASS_LIMIT = 0.01
STIFFNESS_LIMIT = 0.05
DAMPING_LIMIT = 0.10
DLC_LIMIT = 0.05
COVERAGE_RANGE = (0.90, 0.99)
#: Road class and road record of drive ``k`` (cycled).
VARIANTS: tuple[tuple[str, str], ...] = (
    ("B", "survey"),
    ("C", "survey"),
    ("B", "onboard"),
    ("C", "onboard"),
)
STAGES: tuple[str, ...] = ("ingest", "calibrate", "loads", "smooth", "segment")


@dataclass(frozen=True)
class ChainDrive:
    """What one drive's identification got right and wrong (relative errors, fractions).

    ``errors``, ``covered``: per checked parameter (vehicle-file key path, or
    ``static_wheel_load_N.<wheel>`` and ``total_mass_kg``) the relative error of the estimate
    and whether its 95 % interval holds the truth (a parameter reported not identifiable is
    absent). ``dlc_error``: per (speed class km/h, wheel) of the held-out sections the
    identified car's |DLC / measured DLC - 1| (the worst section of that class);
    ``dlc_error_nominal`` and ``dlc_error_truth`` the file car's and the truth car's.
    ``nrmse_*``: mean held-out nRMSE of the identified, the file and the truth car (the last
    is the floor that the measurement's own errors leave).
    """

    drive_id: str
    road_class: str
    road_source: str
    seed: int
    tyre_model: str
    errors: dict[str, float]
    covered: dict[str, bool]
    not_identifiable: tuple[str, ...]
    dlc_error: dict[tuple[float, str], float]
    dlc_error_nominal: dict[tuple[float, str], float]
    dlc_error_truth: dict[tuple[float, str], float]
    nrmse_identified: float
    nrmse_nominal: float
    nrmse_truth: float
    identify_s: float
    chain_s: float
    notes: tuple[str, ...] = field(default_factory=tuple)


def limit_of(name: str) -> float | None:
    """The issue's accuracy limit of a checked parameter (None: coverage only)."""
    if name.startswith("static_wheel_load_N") or name == "total_mass_kg":
        return MASS_LIMIT
    if "stiffness" in name:
        return STIFFNESS_LIMIT
    if "suspension_damping" in name:
        return DAMPING_LIMIT
    return None


def chain_specs(n_drives: int, section_length_m: float, first_seed: int = 101):
    """``n_drives`` :class:`~pipeline.synth.drive.DriveSpec` cycling :data:`VARIANTS`."""
    from pipeline.synth.drive import DriveSpec

    out = []
    for k in range(n_drives):
        road_class, source = VARIANTS[k % len(VARIANTS)]
        out.append(
            DriveSpec(
                drive_id=f"chain{k:02d}",
                road_class=road_class,
                seed=first_seed + k,
                road_source=source,
                survey_offset_m=12.5,
                section_length_m=section_length_m,
            )
        )
    return out


def run_chain_drive(spec, params_overrides: dict | None = None) -> ChainDrive:
    """Synthesise ``spec``, take it through the chain in a temporary repository, identify."""
    from pipeline import progress
    from pipeline.config import load_config
    from pipeline.fleet.executor import run_stage
    from pipeline.identification.core import refined_profile, validate
    from pipeline.identification.model import DYNAMIC_NAMES, get_value
    from pipeline.io.raw_writer import write_raw_drive
    from pipeline.io.vehicle import read_vehicle
    from pipeline.paths import Paths
    from pipeline.schema import WHEELS
    from pipeline.stages.identify import drive_data, identify_drive
    from pipeline.synth.drive import synthesize_drive

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="chain-identify-") as tmp, progress.quiet():
        root = Path(tmp)
        for folder in ("vehicles", "calibration"):
            shutil.copytree(_ROOT / "raw" / folder, root / "raw" / folder)
        params = yaml.safe_load((_ROOT / "params.yaml").read_text(encoding="utf-8"))
        params["drives"] = [spec.drive_id]
        params.setdefault("fleet", {})["incremental"] = False
        params["segmentation"]["section_length_m"] = float(spec.section_length_m)
        for section, values in (params_overrides or {}).items():
            params.setdefault(section, {}).update(values)
        (root / "params.yaml").write_text(yaml.safe_dump(params), encoding="utf-8")
        paths = Paths.at(root)
        drive = synthesize_drive(spec, read_vehicle(paths, spec.vehicle_id))
        write_raw_drive(paths, drive)
        config = load_config(paths.params)
        for stage in STAGES:
            run_stage(stage, config, paths, [spec.drive_id])
        began = time.perf_counter()
        result = identify_drive(config, paths, spec.drive_id)
        identify_s = time.perf_counter() - began
        # the floor of the held-out nRMSE: the truth car itself over the measured data
        data = refined_profile(drive_data(paths, spec.drive_id))
        held = sorted(set(result.validation["section_id"].astype(int)))
        floor = validate(
            data, drive.truth.vehicle, result.vehicle, result.tyre_model, held, result.static
        )
    truth = drive.truth.vehicle
    errors: dict[str, float] = {}
    covered: dict[str, bool] = {}

    def check(name: str, value: float, true: float, interval) -> None:
        errors[name] = value / true - 1.0
        covered[name] = bool(interval[0] <= true <= interval[1])

    z = 1.959963984540054
    static = result.static
    for k, wheel in enumerate(WHEELS):
        value, sd = float(static.wheel_load_N[k]), float(static.wheel_load_sd_N[k])
        check(
            f"static_wheel_load_N.{wheel}",
            value,
            float(drive.truth.static_load_N[k]),
            (value - z * sd, value + z * sd),
        )
    mass, mass_sd = static.total_mass_kg, static.total_mass_sd_kg
    check("total_mass_kg", mass, truth.total_mass_kg, (mass - z * mass_sd, mass + z * mass_sd))
    for name in (*DYNAMIC_NAMES, "sprung_mass_kg", "cg_to_front_axle_m"):
        e = result.estimates[name]
        if e.identifiable and e.interval_95 is not None:
            check(name, e.value, get_value(truth, name), e.interval_95)
    validation = result.validation
    dlc, dlc_nominal, dlc_truth = {}, {}, {}
    for (speed, wheel), group in validation.groupby(["nominal_speed_kmh", "wheel"]):
        dlc[(float(speed), str(wheel))] = float(group["identified_dlc_relative_error"].max())
        dlc_nominal[(float(speed), str(wheel))] = float(group["nominal_dlc_relative_error"].max())
    for (speed, wheel), group in floor.groupby(["nominal_speed_kmh", "wheel"]):
        dlc_truth[(float(speed), str(wheel))] = float(group["nominal_dlc_relative_error"].max())
    return ChainDrive(
        drive_id=spec.drive_id,
        road_class=spec.road_class,
        road_source=spec.road_source,
        seed=spec.seed,
        tyre_model=result.tyre_model,
        errors=errors,
        covered=covered,
        not_identifiable=tuple(
            n
            for n in DYNAMIC_NAMES
            if not result.estimates[n].identifiable and "tyre_damp" not in n
        ),
        dlc_error=dlc,
        dlc_error_nominal=dlc_nominal,
        dlc_error_truth=dlc_truth,
        nrmse_identified=float(validation["identified_nrmse"].mean()),
        nrmse_nominal=float(validation["nominal_nrmse"].mean()),
        nrmse_truth=float(floor["nominal_nrmse"].mean()),
        identify_s=identify_s,
        chain_s=time.perf_counter() - start,
        notes=result.notes,
    )


def summarise(drives: list[ChainDrive]) -> dict:
    """Per parameter: worst |error|, drives within the limit, coverage; the held-out checks."""
    names = sorted({n for d in drives for n in d.errors})
    per_parameter = {}
    for name in names:
        errors = np.array([d.errors[name] for d in drives if name in d.errors])
        covered = np.array([d.covered[name] for d in drives if name in d.covered])
        limit = limit_of(name)
        per_parameter[name] = {
            "n": int(errors.size),
            "max_abs_error": float(np.max(np.abs(errors))),
            "mean_error": float(np.mean(errors)),
            "limit": limit,
            "within_limit": int(np.sum(np.abs(errors) <= limit)) if limit else None,
            "coverage": float(np.mean(covered)),
        }
    coverages = [p["coverage"] for p in per_parameter.values()]
    dlc = [v for d in drives for v in d.dlc_error.values()]
    dlc_nominal = [v for d in drives for v in d.dlc_error_nominal.values()]
    dlc_truth = [v for d in drives for v in d.dlc_error_truth.values()]
    nrmse_ratio = [d.nrmse_identified / d.nrmse_nominal for d in drives]
    nrmse_over_truth = [d.nrmse_identified / d.nrmse_truth for d in drives]
    accuracy_misses = sum(
        p["n"] - p["within_limit"] for p in per_parameter.values() if p["limit"] is not None
    )
    return {
        "n_drives": len(drives),
        "parameters": per_parameter,
        "accuracy_misses": int(accuracy_misses),
        "coverage_overall": float(
            np.mean([c for d in drives for c in d.covered.values()]) if drives else np.nan
        ),
        "coverage_min": float(min(coverages)) if coverages else None,
        "coverage_max": float(max(coverages)) if coverages else None,
        "parameters_outside_coverage_range": sorted(
            n
            for n, p in per_parameter.items()
            if not COVERAGE_RANGE[0] <= p["coverage"] <= COVERAGE_RANGE[1]
        ),
        "heldout_dlc_error_max": float(max(dlc)) if dlc else None,
        "heldout_dlc_error_nominal_max": float(max(dlc_nominal)) if dlc_nominal else None,
        "heldout_dlc_error_truth_car_max": float(max(dlc_truth)) if dlc_truth else None,
        "heldout_dlc_within_5pct": float(np.mean(np.array(dlc) <= DLC_LIMIT)) if dlc else None,
        "heldout_dlc_truth_car_within_5pct": (
            float(np.mean(np.array(dlc_truth) <= DLC_LIMIT)) if dlc_truth else None
        ),
        "nrmse_ratio_max": float(max(nrmse_ratio)) if nrmse_ratio else None,
        "nrmse_ratio_median": float(np.median(nrmse_ratio)) if nrmse_ratio else None,
        "nrmse_over_truth_car_max": float(max(nrmse_over_truth)) if drives else None,
        "not_identifiable": sorted({n for d in drives for n in d.not_identifiable}),
        "tyre_models": sorted({d.tyre_model for d in drives}),
        "identify_s_median": float(np.median([d.identify_s for d in drives])),
        "chain_s_median": float(np.median([d.chain_s for d in drives])),
    }


#: Section length per speed class of the bench drives, m.
SECTION_LENGTH_M = 800.0


def run(repeats: int = 1, quick: bool = False, n_drives: int = 24) -> dict:
    """Run the chain on ``n_drives`` drives (``quick``: 4); ``repeats`` is not used (each
    drive runs once: the figures are errors and coverage, not times)."""
    del repeats
    specs = chain_specs(4 if quick else n_drives, section_length_m=SECTION_LENGTH_M)
    return payload([run_chain_drive(spec) for spec in specs])


def payload(drives: list[ChainDrive]) -> dict:
    """The case's ``bench.json`` entry: :func:`summarise` and one line per drive."""
    out = {"case": "identify_chain", "section_length_m": SECTION_LENGTH_M, **summarise(drives)}
    out["drives"] = [
        {
            "drive_id": d.drive_id,
            "road_class": d.road_class,
            "road_source": d.road_source,
            "seed": d.seed,
            "tyre_model": d.tyre_model,
            "worst": max(d.errors.items(), key=lambda item: abs(item[1]))[0],
            "worst_error": max(d.errors.values(), key=abs),
            "missed": sorted(n for n, c in d.covered.items() if not c),
            "heldout_dlc_error_max": max(d.dlc_error.values()) if d.dlc_error else None,
            "heldout_dlc_error_truth_car_max": (
                max(d.dlc_error_truth.values()) if d.dlc_error_truth else None
            ),
            "nrmse_identified": d.nrmse_identified,
            "nrmse_nominal": d.nrmse_nominal,
            "nrmse_truth_car": d.nrmse_truth,
            "identify_s": d.identify_s,
        }
        for d in drives
    ]
    return out
