"""Benchmark: the road_estimate stage against the simulate stage on the same drive.

A synthetic drive like the sample drives (class C, 2000 m each at 40, 60, 80 and 100 km/h,
200 Hz gauges, a survey) is written to a temporary repository and taken through ingest,
calibrate, loads, smooth and segment once (not timed). Then the two stages' ``run_drive`` are
timed on it, each ``repeats`` times, median reported, with ``params.yaml`` as in the repository
(simulate: quarter car and full car, four tyre models), twice: with the nominal car in both
(``nominal_*``: no identification yet), and as the pipeline runs them, after identify (not
timed): road_estimate with the identified car and its covariance, simulate with every car of
``simulation.vehicles`` (both). Target: ``ratio`` = simulate / road estimate >= 1 (the
estimate costs at most what the simulation costs), as the pipeline runs them; the nominal
ratio is reported beside it. Accuracy: the estimate's IRI per section against the survey's in
the same band (``reference_iri_m_per_km``), the intervals' coverage of it and their mean
relative half-width.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
import yaml

from pipeline.bench.timing import median_time

TARGET_RATIO = 1.0


def run(repeats: int = 3, quick: bool = False, root: Path | None = None) -> dict:
    """Time both stages on one synthetic drive (``quick``: 2 x 1000 m)."""
    from pipeline.config import load_config
    from pipeline.fleet.executor import run_stage
    from pipeline.io.parquet import read_table
    from pipeline.io.raw_writer import write_raw_drive
    from pipeline.io.vehicle import read_vehicle
    from pipeline.paths import Paths
    from pipeline.stages import road_estimate, simulate
    from pipeline.synth.drive import DriveSpec, synthesize_drive

    repo = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory(prefix="bench-road-estimate-") as tmp:
        work = Path(tmp)
        shutil.copytree(repo / "raw" / "vehicles", work / "raw" / "vehicles")
        shutil.copytree(repo / "raw" / "calibration", work / "raw" / "calibration")
        params = yaml.safe_load((repo / "params.yaml").read_text())
        params["drives"] = ["bench"]
        (work / "params.yaml").write_text(yaml.safe_dump(params))
        paths = Paths.at(work)
        speeds = (60.0, 100.0) if quick else (40.0, 60.0, 80.0, 100.0)
        length = 1000.0 if quick else 2000.0
        spec = DriveSpec(
            "bench", road_class="C", seed=2027, speeds_kmh=speeds, section_length_m=length
        )
        write_raw_drive(paths, synthesize_drive(spec, read_vehicle(paths, "sample-sedan")))
        config = load_config(paths.params)
        for stage in ("ingest", "calibrate", "loads", "smooth", "segment"):
            run_stage(stage, config, paths)
        n_samples = len(read_table(paths.table("signals", "bench"), columns=["time_s"]))

        def timed() -> tuple[float, float]:
            ours, _ = median_time(
                lambda: road_estimate.run_drive(config, paths, "bench"), max(repeats, 1)
            )
            baseline, _ = median_time(
                lambda: simulate.run_drive(config, paths, "bench"), max(repeats, 1)
            )
            return ours, baseline

        # before identify: the nominal car in both stages
        nominal_ours_s, nominal_baseline_s = timed()
        nominal_cars = len(set(read_table(paths.table("simulated", "bench"))["vehicle"]))
        # as the pipeline runs them: identify first, then road_estimate with the identified
        # car and its covariance, simulate with every car of simulation.vehicles
        run_stage("identify", config, paths)
        ours_s, baseline_s = timed()
        cars = len(set(read_table(paths.table("simulated", "bench"))["vehicle"]))
        table = read_table(paths.table("road_estimate_roughness", "bench"))
        rows = table[table["track"] != "mean"]
        error = (rows["iri_m_per_km"] / rows["reference_iri_m_per_km"] - 1).abs()
        cover = (rows["iri_low_m_per_km"] <= rows["reference_iri_m_per_km"]) & (
            rows["reference_iri_m_per_km"] <= rows["iri_high_m_per_km"]
        )
        half = (rows["iri_high_m_per_km"] - rows["iri_low_m_per_km"]) / (2 * rows["iri_m_per_km"])
        vehicle_source = ",".join(sorted(set(table["vehicle_source"])))
    combos = len(config.simulation.models) * len(config.simulation.tyre_models)
    return {
        "case": "road_estimate",
        "n_samples": int(n_samples),
        "length_m": float(length * len(speeds)),
        "repeats": int(repeats),
        "ours_s": ours_s,
        "baseline_s": baseline_s,
        "ratio": baseline_s / ours_s,
        "target_ratio": TARGET_RATIO,
        "simulate_combinations": int(combos * cars),
        "vehicle_source": vehicle_source,
        "nominal_ours_s": nominal_ours_s,
        "nominal_baseline_s": nominal_baseline_s,
        "nominal_ratio": nominal_baseline_s / nominal_ours_s,
        "nominal_simulate_combinations": int(combos * nominal_cars),
        "max_iri_error_vs_survey": float(np.max(error)),
        "mean_iri_error_vs_survey": float(np.mean(error)),
        "coverage_vs_survey": float(cover.mean()),
        "mean_half_width_relative": float(half.mean()),
    }
