"""Road estimate on 20 synthetic drives (classes A-D, 40-100 km/h) and through the stages.

The fleet test is slow (about 10 s per 10 km drive): ``pytest -m slow``. It prints the
figures it checks (IRI errors per 2000 m section and per 100 m, interval coverage, ISO class
agreement, coherence over 1-20 m at 60 km/h and above).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from test_road_estimate import MAX_MEAN_HALF_WIDTH, _coherence, _half_width, _summary, _synth_case

from pipeline.config import load_config
from pipeline.fleet.executor import run_stage
from pipeline.fleet.synthetic import vehicle_mapping
from pipeline.io.parquet import read_table
from pipeline.io.raw_writer import write_raw_drive
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.road.roughness import ROUGHNESS_COLUMNS
from pipeline.synth.drive import DriveSpec, synthesize_drive

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_twenty_synthetic_drives_meet_the_goals():
    sections, intervals, coherence = [], [], []
    for k in range(20):
        road_class = "ABCD"[k % 4]
        # the truth synthesised at 400 Hz (as the fast tests), not 1 kHz: about 7 s less per
        # drive; the loads are read at the 200 Hz gauge rate either way
        estimate, by_section, by_interval, limited = _synth_case(
            road_class, 1000 + k, (40.0, 60.0, 80.0, 100.0)
        )
        sections.append(by_section.assign(drive=k, road_class=road_class))
        intervals.append(by_interval.assign(drive=k))
        coherence += _coherence(estimate, limited, estimate.fits, 60 / 3.6 - 0.5)
    import pandas as pd

    by_section, by_interval = pd.concat(sections), pd.concat(intervals)
    err_s, err_i, cover = _summary(by_section, by_interval)
    classes = (by_section["iso8608_class"] == by_section["road_class"]).mean()
    allowance = by_section["iri_systematic_relative_sd"]
    cover_i = (by_interval["iri_low_m_per_km"] <= by_interval["true_iri"]) & (
        by_interval["true_iri"] <= by_interval["iri_high_m_per_km"]
    )
    print(
        f"\nsections {len(by_section)}: max |IRI error| {err_s.max():.4f}, "
        f"mean {err_s.mean():.4f}; 100 m intervals {len(by_interval)}: max {err_i.max():.4f}, "
        f"p95 {err_i.quantile(0.95):.4f}; coverage {cover.mean():.3f} (100 m "
        f"{cover_i.mean():.3f}); allowance sd mean {allowance.mean():.4f} max "
        f"{allowance.max():.4f}; class {classes:.3f}; "
        f"coherence min {min(coherence):.4f}; mean half-width {_half_width(by_section).mean():.4f}"
        f" (100 m {_half_width(by_interval).mean():.4f})"
    )
    assert _half_width(by_section).mean() < MAX_MEAN_HALF_WIDTH
    assert err_s.max() < 0.10
    assert err_i.max() < 0.15
    assert cover.mean() >= 0.9
    assert classes >= 0.9
    assert min(coherence) > 0.9


@pytest.mark.slow
def test_stage_on_a_processed_drive_with_and_without_the_identified_vehicle(tmp_path):
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = ["est"]
    params["segmentation"]["section_length_m"] = 1500.0
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    paths = Paths.at(tmp_path)
    spec = DriveSpec(
        "est",
        road_class="C",
        seed=77,
        speeds_kmh=(60.0, 100.0),
        section_length_m=1500.0,
        survey_offset_m=12.5,
        n_spikes=3,
        n_dropouts=1,
    )
    drive = synthesize_drive(spec, read_vehicle(paths, "sample-sedan"))
    write_raw_drive(paths, drive)
    config = load_config(paths.params)
    for stage in ("ingest", "calibrate", "loads", "smooth", "segment"):
        run_stage(stage, config, paths)
    run_stage("road_estimate", config, paths)
    nominal = read_table(paths.table("road_estimate_roughness", "est"))
    assert set(nominal["vehicle_source"]) == {"nominal"}
    # the truth car as the identified vehicle
    ident = paths.identified_vehicle("est")
    ident.parent.mkdir(parents=True, exist_ok=True)
    ident.write_text(yaml.safe_dump(vehicle_mapping(drive.truth.vehicle), sort_keys=False))
    config = load_config(paths.params)
    run_stage("road_estimate", config, paths)
    table = read_table(paths.table("road_estimate_roughness", "est"))
    intervals = read_table(paths.table("road_estimate_intervals", "est"))
    profile = read_table(paths.table("road_estimate", "est"))
    quality = read_table(paths.quality("road_estimate", "est"))
    assert set(table["vehicle_source"]) == {"identified"}
    assert set(table["source"]) == {"estimated"}
    assert set(table["reference_source"]) == {"survey"}
    first = list(ROUGHNESS_COLUMNS)
    assert list(table.columns[: len(first)]) == first
    for frame in (table, intervals):
        rows = frame[frame["track"] != "mean"]
        error = (rows["iri_m_per_km"] / rows["reference_iri_m_per_km"] - 1).abs()
        assert error.max() < (0.10 if frame is table else 0.15), error.max()
    assert (table["iso8608_class"] == "C").mean() >= 0.9
    assert {"left_height_m", "right_height_sd_m", "section_id"} <= set(profile.columns)
    assert "lift-off" in set(quality["check"])
    print(
        "\n", table[["section_id", "track", "iri_m_per_km", "reference_iri_m_per_km"]].to_string()
    )
    # the nominal car is not the truth car: it is further from the survey than the truth car
    nominal_error = (nominal["iri_m_per_km"] / table["reference_iri_m_per_km"] - 1).abs().mean()
    truth_error = (table["iri_m_per_km"] / table["reference_iri_m_per_km"] - 1).abs().mean()
    print(f"mean |IRI error| nominal car {nominal_error:.4f}, truth car {truth_error:.4f}")
    assert truth_error < nominal_error
    # the gain nuisance alone without an identification report; with one, its parameters'
    # covariance is propagated too (here the front tyre stiffness with a 3 % sd)
    gain_only = table.set_index(["section_id", "track"])["iri_parameter_relative_sd"]
    assert (gain_only > 0).all()
    assert "no identified parameter covariance" in " ".join(quality["detail"])
    name = "axles.front.tyre_stiffness_N_per_m"
    sd = 0.03 * drive.truth.vehicle.front.tyre_stiffness_N_per_m
    paths.identification_json("est").write_text(
        json.dumps(
            {
                "correlation": {"names": [name], "matrix": [[1.0]]},
                "vehicle": {"axles": {"front": {"tyre_stiffness_N_per_m": {"sd": sd}}}},
            }
        )
    )
    run_stage("road_estimate", config, paths)
    with_car = read_table(paths.table("road_estimate_roughness", "est"))
    quality = read_table(paths.quality("road_estimate", "est"))
    both = with_car.set_index(["section_id", "track"])["iri_parameter_relative_sd"]
    assert (both > gain_only).all()
    assert "1 identified parameters" in " ".join(quality["detail"])
    profile = read_table(paths.table("road_estimate", "est"))
    inside = profile[(profile["section_id"] >= 0) & profile["left_height_band_sd_m"].notna()]
    assert len(inside) > 0.9 * (profile["section_id"] >= 0).sum()
    assert (inside["left_height_band_sd_m"] < inside["left_height_sd_m"]).all()
