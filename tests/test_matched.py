"""Matched simulation over a profile: tyre models side by side, variable contact length."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.analysis.matched import simulate_matched, tyre_deflection_m, tyre_parameters
from pipeline.io.vehicle import read_vehicle_file
from pipeline.synth.road import two_track_profile
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.integrate import simulate_inputs
from pipeline.vehicle.tyre import wheel_inputs

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def case():
    vehicle = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")
    left, right = two_track_profile(400.0, 0.05, "C", seed=1)
    x = np.arange(left.size) * 0.05 - 20.0
    time = np.arange(0.0, 12.0, 1 / 200)
    distance = 20.0 * time  # 72 km/h
    return vehicle, x, left, right, time, distance


@pytest.mark.parametrize("tyre_model", ["point", "line_static", "line_chord", "band", "cam"])
def test_every_tyre_model_runs_and_keeps_the_static_load(case, tyre_model):
    vehicle, x, left, right, time, distance = case
    result = simulate_matched(vehicle, "full_car", tyre_model, time, distance, x, left, right)
    assert result.load_N.shape == (time.size, 4)
    # the mean wheel load over a long stretch is the static load (the road has zero mean)
    np.testing.assert_allclose(result.load_N.mean(axis=0), vehicle.static_wheel_load_N, rtol=0.02)
    assert not result.outside_profile.any()


def test_enveloping_smooths_the_dynamic_load(case):
    vehicle, x, left, right, time, distance = case
    point = simulate_matched(vehicle, "full_car", "point", time, distance, x, left, right)
    line = simulate_matched(vehicle, "full_car", "line_static", time, distance, x, left, right)
    assert np.all(line.load_N.std(axis=0) < point.load_N.std(axis=0))


def test_variable_contact_length_fixed_point_has_converged(case):
    vehicle, x, left, right, time, distance = case
    once = simulate_matched(vehicle, "full_car", "line_chord", time, distance, x, left, right)
    # one more pass of the fixed point, by hand
    tyres = tyre_parameters(vehicle)
    inputs = wheel_inputs(
        x,
        left,
        right,
        distance,
        vehicle.wheelbase_m,
        front_tyre=tyres["front"],
        rear_tyre=tyres["rear"],
        model="line_chord",
        deflection_m=tyre_deflection_m(vehicle, once.load_N),
    )
    rate = np.gradient(inputs.height_m, time[1] - time[0], axis=0)
    twice = simulate_inputs(full_car_model(vehicle), time[1] - time[0], inputs.height_m, rate)
    dynamic = once.load_N.std(axis=0)
    change = np.sqrt(np.mean((twice.contact_force_N - once.load_N) ** 2, axis=0))
    assert np.all(change < 0.01 * dynamic), change / dynamic


def test_tyre_effects_table_holds_the_four_analyses(case):
    import pandas as pd

    from pipeline.analysis.tyre_effects import tyre_effects_table

    vehicle, x, left, right, time, distance = case
    loads = {}
    for tyre_model in ("point", "line_static"):
        result = simulate_matched(vehicle, "full_car", tyre_model, time, distance, x, left, right)
        loads[("full_car", tyre_model)] = result.load_N
    profile = pd.DataFrame({"distance_m": x, "left_height_m": left, "right_height_m": right})
    table = tyre_effects_table(
        profile, tyre_parameters(vehicle)["front"], result.tyre_deflection_m, loads
    )
    assert set(table["analysis"]) == {
        "dispersion",
        "contact_length",
        "contact_zone",
        "response_difference",
    }
    dispersion = table[table["analysis"] == "dispersion"]
    point = dispersion[dispersion["model"] == "point"]
    np.testing.assert_allclose(point["std_ratio_to_point"], 1.0, rtol=1e-12)
    # averaging over the contact patch never increases the dispersion
    assert np.all(dispersion["std_ratio_to_point"] <= 1.0 + 1e-12)
    difference = table[table["analysis"] == "response_difference"]
    assert len(difference) == 4 and np.all(difference["std_difference_N"] > 0)


@pytest.mark.parametrize(
    "tyre_model", ["point", "line_static", "line_chord", "line_arc", "band", "cam"]
)
def test_chunked_simulation_equals_one_pass_over_the_drive(tyre_model):
    # a rough road at speed, so that wheels lift off and touch down across chunk boundaries
    vehicle = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")
    left, right = two_track_profile(400.0, 0.05, "E", seed=4)
    x = np.arange(left.size) * 0.05 - 20.0
    time = np.arange(0.0, 12.0, 1 / 500)
    distance = 28.0 * time
    args = (vehicle, "full_car", tyre_model, time, distance, x, left, right)
    whole = simulate_matched(*args, chunk_samples=time.size)
    chunked = simulate_matched(*args, chunk_samples=257)
    assert whole.airborne.any()
    scale = np.ptp(whole.load_N)
    np.testing.assert_allclose(chunked.load_N, whole.load_N, rtol=0, atol=1e-9 * scale)
    np.testing.assert_array_equal(chunked.airborne, whole.airborne)
    # the variable-length models' inputs follow the loads' rounding differences
    np.testing.assert_allclose(chunked.effective_height_m, whole.effective_height_m, atol=1e-14)
    np.testing.assert_allclose(chunked.contact_length_m, whole.contact_length_m, atol=1e-12)
