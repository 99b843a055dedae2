"""Benchmark: the road_estimate stage against the simulate stage on the same drive.

A synthetic drive like the sample drives (class C, 2000 m each at 40, 60, 80 and 100 km/h,
200 Hz gauges, a survey) is written to a temporary repository and taken through ingest,
calibrate, loads, smooth and segment once (not timed). Then the two stages' ``run_drive`` are
timed on it, each ``repeats`` times, median reported, with ``params.yaml`` as in the repository
(simulate: quarter car and full car, four tyre models). Target: ``ratio`` = simulate / road
estimate >= 1 (the estimate costs at most what the simulation costs). Accuracy: the estimate's
IRI per section against the survey's in the same band (``reference_iri_m_per_km``).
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
        ours_s, _ = median_time(
            lambda: road_estimate.run_drive(config, paths, "bench"), max(repeats, 1)
        )
        baseline_s, _ = median_time(
            lambda: simulate.run_drive(config, paths, "bench"), max(repeats, 1)
        )
        table = read_table(paths.table("road_estimate_roughness", "bench"))
        rows = table[table["track"] != "mean"]
        error = (rows["iri_m_per_km"] / rows["reference_iri_m_per_km"] - 1).abs()
    return {
        "case": "road_estimate",
        "n_samples": int(n_samples),
        "length_m": float(length * len(speeds)),
        "repeats": int(repeats),
        "ours_s": ours_s,
        "baseline_s": baseline_s,
        "ratio": baseline_s / ours_s,
        "target_ratio": TARGET_RATIO,
        "max_iri_error_vs_survey": float(np.max(error)),
        "mean_iri_error_vs_survey": float(np.mean(error)),
        "simulate_combinations": int(
            len(config.simulation.models) * len(config.simulation.tyre_models)
        ),
    }
