"""ingest -> calibrate -> loads -> smooth on a synthetic drive, against the generator's truth."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from pipeline.calibration.select import select_fit
from pipeline.config import load_config
from pipeline.fleet.executor import run_stage
from pipeline.io.calibration import read_gauge_fits
from pipeline.io.parquet import read_table
from pipeline.io.raw_writer import write_raw_drive
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.synth.drive import DriveSpec, synthesize_drive

ROOT = Path(__file__).resolve().parents[1]
WHEELS = ("FL", "FR", "RL", "RR")


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    root = tmp_path_factory.mktemp("truth")
    shutil.copytree(ROOT / "raw" / "vehicles", root / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", root / "raw" / "calibration")
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = ["truth"]
    (root / "params.yaml").write_text(yaml.safe_dump(params))
    paths = Paths.at(root)
    spec = DriveSpec(
        drive_id="truth", road_class="C", seed=31, section_length_m=400.0, n_spikes=5, n_dropouts=2
    )
    drive = synthesize_drive(spec, read_vehicle(paths, "sample-sedan"))
    write_raw_drive(paths, drive)
    config = load_config(paths.params)
    for stage in ("ingest", "calibrate", "loads", "smooth"):
        run_stage(stage, config, paths)
    return paths, drive


def test_calibrated_loads_match_the_truth(chain):
    paths, drive = chain
    loads = read_table(paths.table("loads", "truth"))
    n = len(loads)
    for k, wheel in enumerate(WHEELS):
        measured = loads[f"{wheel}_load_N"].to_numpy()
        truth = drive.truth.load_N[:n, k]
        ok = np.isfinite(measured) & (np.abs(measured - truth) < 1000)  # spikes excluded
        error = measured[ok] - truth[ok]
        fit = select_fit(
            read_gauge_fits(paths.calibration_json(f"G-{wheel}-01")),
            drive.spec.date,
            gauge_id=f"G-{wheel}-01",
            drive_id="truth",
        )
        static = drive.truth.static_load_N[k]
        slope = np.polynomial.polynomial.polyval(
            static, np.polynomial.polynomial.polyder(fit.coefficients)
        )
        half_gap = abs(fit.hysteresis_V) / 2 / slope if fit.hysteresis else 0.0
        # drive data sit on one branch or the other while the inverse uses the mean branch:
        # half the branch gap, plus calibration, noise and drift removal (0.5 % of the load)
        bound = 1.25 * np.hypot(half_gap, 0.005 * static)
        assert np.sqrt(np.mean(error**2)) < bound, wheel
        # the final stop sits on one branch: up to half the gap is taken for drift, removed
        # linearly over the drive, so the mean error may reach a quarter of the gap
        assert abs(error.mean()) < 0.005 * static + half_gap / 2, wheel
        # the stated uncertainty covers the error
        sd = loads[f"{wheel}_load_sd_N"].to_numpy()[ok]
        assert np.mean(np.abs(error) <= 1.96 * sd) > 0.9, wheel


def test_smoother_flags_exactly_the_injected_spikes(chain):
    paths, drive = chain
    quality = read_table(paths.quality("smooth", "truth"))
    spikes = quality[quality["check"] == "spike"]
    assert int(spikes["n_affected"].sum()) == len(drive.truth.spike_index)


def test_smoothed_loads_are_closer_to_the_truth_than_the_raw_loads(chain):
    paths, drive = chain
    loads = read_table(paths.table("loads", "truth"))
    smoothed = read_table(paths.table("smoothed", "truth"))
    n = len(loads)
    for k, wheel in enumerate(WHEELS):
        truth = drive.truth.load_N[:n, k]
        raw = loads[f"{wheel}_load_N"].to_numpy()
        smooth = smoothed[f"{wheel}_load_N"].to_numpy()
        assert np.all(np.isfinite(smooth))  # dropouts and spikes bridged
        ok = np.isfinite(raw)
        raw_error = np.sqrt(np.mean((raw[ok] - truth[ok]) ** 2))
        smooth_error = np.sqrt(np.mean((smooth[ok] - truth[ok]) ** 2))
        assert smooth_error < raw_error, wheel


def test_static_sum_is_checked_against_the_vehicle_weight(chain):
    paths, drive = chain
    quality = read_table(paths.quality("loads", "truth"))
    row = quality[quality["check"] == "static sum minus vehicle weight"].iloc[0]
    nominal = read_vehicle(paths, "sample-sedan").total_weight_N
    truth_sum = float(np.sum(drive.truth.static_load_N))
    # the truth car is heavier or lighter than its file: the check reports that difference
    assert row["value"] == pytest.approx(truth_sum - nominal, abs=0.01 * nominal)
    assert isinstance(row["detail"], str) and "%" in row["detail"]
    assert pd.notna(row["value"])
