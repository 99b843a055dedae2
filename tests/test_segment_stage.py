"""The segment stage's profile alignment recovers the generator's survey offset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline import schema
from pipeline.commands.synth import SAMPLE_SPECS
from pipeline.config import AlignmentSettings, load_config
from pipeline.fleet.executor import run_stage
from pipeline.io.parquet import read_table
from pipeline.io.vehicle import read_vehicle, read_vehicle_file
from pipeline.paths import Paths
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.segmentation.drive_alignment import align_profile, alignment_quality
from pipeline.synth.drive import DriveSpec, synthesize_drive

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("offset_m", [37.5, -12.3])
def test_survey_offset_is_recovered_within_one_profile_sample(offset_m):
    nominal = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")
    spec = DriveSpec(
        drive_id="t", road_class="C", seed=8, section_length_m=600.0, survey_offset_m=offset_m
    )
    drive = synthesize_drive(spec, nominal)
    truth = drive.truth
    signals = pd.DataFrame(
        {
            schema.TIME: truth.time_s,
            schema.DISTANCE: truth.distance_m,
            schema.SPEED: truth.speed_mps,
        }
    )
    measured = pd.DataFrame(
        {schema.load(w): truth.load_N[:, k] for k, w in enumerate(schema.WHEELS)}
    )
    profile = pd.DataFrame(
        {
            schema.DISTANCE: drive.road["distance_m"],
            schema.height("left"): drive.road["left_mm"] * 1e-3,
            schema.height("right"): drive.road["right_mm"] * 1e-3,
        }
    )
    result = align_profile(nominal, signals, measured, profile, AlignmentSettings()).to_table()
    row = result.iloc[0]
    # the truth vehicle differs from the nominal one and envelops the road; the survey is at
    # 0.1 m spacing: the offset must still come out within one survey sample
    assert abs(row["offset_m"] - offset_m) < spec.survey_interval_m
    assert row["peak_correlation"] > 0.7
    assert not row["at_search_limit"]


def test_distance_map_follows_the_drive_distance_wander_of_the_sample_drive(sandbox):
    # ingest integrates the GPS speed (10 Hz, with noise) into the drive distance, which wanders
    # against the true distance; the survey is at true distance + 37.5 m. The generator knows
    # the offset at every sample: true distance + survey offset - ingested distance.
    paths = Paths.at(sandbox)
    config = load_config(paths.params)
    run_stage("ingest", config, paths, ["sample-expressway-b"])
    nominal = read_vehicle(paths, "sample-sedan")
    spec = next(s for s in SAMPLE_SPECS if s.drive_id == "sample-expressway-b")
    truth = synthesize_drive(spec, nominal).truth
    signals = read_table(paths.table("signals", spec.drive_id))
    n = len(signals)
    measured = pd.DataFrame({schema.load("FL"): truth.load_N[:n, 0]})
    profile = read_table(paths.table("profile", spec.drive_id))
    table = align_profile(nominal, signals, measured, profile, AlignmentSettings()).to_table()

    drive_x = signals[schema.DISTANCE].to_numpy()
    true_offset = truth.distance_m[:n] + spec.survey_offset_m - drive_x
    moving = signals[schema.SPEED].to_numpy() > 5.0
    assert table["used"].all() and len(table) == 39  # 9.98 km of moving drive in 250 m windows
    window_error = []
    for _, row in table.iterrows():
        inside = moving & (drive_x >= row["window_start_m"]) & (drive_x < row["window_end_m"])
        # the window's estimate against the true offset averaged over the window
        window_error.append(row["window_offset_m"] - true_offset[inside].mean())
    assert np.sqrt(np.mean(np.square(window_error))) < 0.025
    assert np.max(np.abs(window_error)) < 0.07
    corrected = DistanceMap.from_table(table).aligned_distance(drive_x)
    error_map = corrected - (truth.distance_m[:n] + spec.survey_offset_m - table["offset_m"][0])
    error_global = true_offset - table["offset_m"][0]
    # one offset leaves 0.19 m RMS (0.4 m at the end); the map follows the wander down to the
    # part faster than one window (3 cm RMS measured)
    assert np.sqrt(np.mean(error_global[moving] ** 2)) > 0.15
    assert np.sqrt(np.mean(error_map[moving] ** 2)) < 0.045
    assert np.max(np.abs(error_map[moving])) < 0.12

    # the same drive with a wheel-speed-like 1 % scale error on the drive's distance: the
    # offset now drifts by 100 m over the drive; the scale search finds it and the map
    # follows it as closely as without the error
    stretched = signals.assign(
        **{schema.DISTANCE: 1.01 * drive_x, schema.SPEED: 1.01 * signals[schema.SPEED]}
    )
    table = align_profile(nominal, stretched, measured, profile, AlignmentSettings()).to_table()
    assert table["used"].mean() > 0.9
    where = DistanceMap.from_table(table).profile_distance(1.01 * drive_x)
    error = where - (truth.distance_m[:n] + spec.survey_offset_m)
    assert np.sqrt(np.mean(error[moving] ** 2)) < 0.045


def test_quality_rows_give_the_spread_and_the_distance_scale_of_the_map():
    nodes = np.array([125.0, 375.0, 625.0, 875.0])
    table = pd.DataFrame(
        {
            "node_distance_m": nodes,
            "window_offset_m": 5.0 + 1e-3 * nodes + np.array([0.0, 0.0, 9.0, 0.0]),
            "used": [True, True, False, True],  # the outlier is not a node
            "offset_m": 5.0,
        }
    )
    _, _, spread, scale = alignment_quality(DistanceMap.from_table(table))
    assert spread.value == pytest.approx(0.75) and "3 of 4 windows" in spread.detail
    assert scale.value == pytest.approx(1e-3, rel=1e-9)
    assert len(alignment_quality(DistanceMap.from_table(table.assign(used=False)))) == 2


def test_profile_and_drive_distance_are_inverse_through_the_map():
    def profile_distance(x, table):
        return DistanceMap.from_table(table).profile_distance(x)

    def drive_distance(x, table):
        return DistanceMap.from_table(table).drive_distance(x)

    nodes = np.array([125.0, 375.0, 625.0])
    mapped = pd.DataFrame(
        {
            "offset_m": 37.0,
            "node_distance_m": nodes,
            "window_offset_m": 37.0 - 0.01 * nodes,  # a 1 % scale difference
            "used": True,
        }
    )
    constant = pd.DataFrame({"offset_m": [37.0], "used": [False]})
    scaled = mapped.assign(distance_scale=-0.01)  # as found by the scale search
    x = np.linspace(-50.0, 900.0, 4001)
    for table in (mapped, constant, scaled):
        np.testing.assert_allclose(drive_distance(profile_distance(x, table), table), x, atol=1e-9)
    # between nodes the map is the interpolated offset, beyond them the end offsets
    np.testing.assert_allclose(profile_distance(np.array([250.0]), mapped), 250.0 + 34.5)
    np.testing.assert_allclose(profile_distance(np.array([900.0]), mapped), 900.0 + 30.75)
    np.testing.assert_allclose(profile_distance(x, constant), x + 37.0)
    # with the scale the offset keeps its slope beyond the end nodes: here one line throughout
    np.testing.assert_allclose(profile_distance(x, scaled), x + 37.0 - 0.01 * x, atol=1e-9)
