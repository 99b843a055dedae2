"""Benchmark: identifying the car of one 10 km drive against the simulate stage on the same drive.

A synthetic drive (class B road, survey profile, the sample car perturbed as truth; sections of
2000 m at 40, 60, 80 and 100 km/h) is written to a temporary repository and taken through
ingest, calibrate, loads, smooth and segment (untimed). Then the ``simulate`` stage and the
``identify`` stage run on it, alternately, ``repeats`` times in this process; the medians are
``simulate_s`` and ``identify_s`` and ``ratio = identify_s / simulate_s`` (goal: <= 5). The
identified parameters are compared with the generator's truth car (``max_stiffness_error``,
``max_suspension_damping_error``, relative) and the held-out validation is reported.

``quick`` uses sections of 500 m; its figures are not comparable with the goal.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

TARGET_RATIO = 5.0
_ROOT = Path(__file__).resolve().parents[2]


def run(repeats: int = 3, quick: bool = False) -> dict:
    """Time the two stages; return a JSON-able summary."""
    from pipeline.config import load_config
    from pipeline.fleet.executor import run_stage
    from pipeline.identification.model import DYNAMIC_NAMES, get_value
    from pipeline.io.raw_writer import write_raw_drive
    from pipeline.io.vehicle import read_vehicle
    from pipeline.paths import Paths
    from pipeline.stages import identify as identify_stage
    from pipeline.stages import simulate as simulate_stage
    from pipeline.synth.drive import DriveSpec, synthesize_drive

    length = 500.0 if quick else 2000.0
    with tempfile.TemporaryDirectory(prefix="bench-identify-") as tmp:
        root = Path(tmp)
        for folder in ("vehicles", "calibration"):
            shutil.copytree(_ROOT / "raw" / folder, root / "raw" / folder)
        params = yaml.safe_load((_ROOT / "params.yaml").read_text(encoding="utf-8"))
        params["drives"] = ["bench"]
        params.setdefault("fleet", {})["incremental"] = False
        (root / "params.yaml").write_text(yaml.safe_dump(params), encoding="utf-8")
        paths = Paths.at(root)
        spec = DriveSpec(
            drive_id="bench",
            road_class="B",
            seed=2026,
            section_length_m=length,
            survey_offset_m=12.5,
        )
        drive = synthesize_drive(spec, read_vehicle(paths, "sample-sedan"))
        write_raw_drive(paths, drive)
        config = load_config(paths.params)
        for stage in ("ingest", "calibrate", "loads", "smooth", "segment"):
            run_stage(stage, config, paths)
        simulate_times, identify_times = [], []
        result = None
        for _ in range(max(repeats, 1)):
            start = time.perf_counter()
            simulate_stage.run_drive(config, paths, "bench")
            simulate_times.append(time.perf_counter() - start)
            start = time.perf_counter()
            result = identify_stage.identify_drive(config, paths, "bench")
            identify_times.append(time.perf_counter() - start)
        n_samples = len(drive.truth.time_s)
    truth = drive.truth.vehicle
    errors = {
        name: result.estimates[name].value / get_value(truth, name) - 1.0
        for name in DYNAMIC_NAMES
        if result.estimates[name].identifiable
    }
    stiffness = [abs(e) for n, e in errors.items() if "stiffness" in n]
    damping = [abs(e) for n, e in errors.items() if "suspension_damping" in n]
    validation = result.validation
    identify_s = float(np.median(identify_times))
    simulate_s = float(np.median(simulate_times))
    return {
        "case": "identify",
        "n_samples": int(n_samples),
        "length_m": 5 * length,
        "repeats": int(repeats),
        "identify_s": identify_s,
        "simulate_s": simulate_s,
        "ratio": identify_s / simulate_s,
        "target_ratio": TARGET_RATIO,
        "tyre_model": result.tyre_model,
        "max_stiffness_error": max(stiffness) if stiffness else None,
        "max_suspension_damping_error": max(damping) if damping else None,
        "total_mass_error": result.static.total_mass_kg / truth.total_mass_kg - 1.0,
        "not_identifiable": sorted(n for n in DYNAMIC_NAMES if n not in errors),
        "heldout_dlc_error_identified": float(validation["identified_dlc_relative_error"].mean()),
        "heldout_dlc_error_nominal": float(validation["nominal_dlc_relative_error"].mean()),
        "heldout_nrmse_identified": float(validation["identified_nrmse"].mean()),
        "heldout_nrmse_nominal": float(validation["nominal_nrmse"].mean()),
    }
