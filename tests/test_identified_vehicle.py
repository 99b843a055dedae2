"""The identified car beside the nominal one: the ``vehicle`` label of simulate, compare, the
fleet and the report, and the simulation on the profile's own axis."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from pipeline import schema
from pipeline.analysis.compare import comparison_table, drive_metrics, vehicle_mask
from pipeline.analysis.fleet import fleet_summary, scan_comparisons
from pipeline.analysis.matched import simulate_matched
from pipeline.analysis.statistics import steady_rows
from pipeline.config import load_config
from pipeline.identification.model import set_values
from pipeline.io.vehicle import read_vehicle_file
from pipeline.paths import Paths
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.synth.road import two_track_profile

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")


# --------------------------------------------------------------------- simulate on the profile
@pytest.mark.parametrize("tyre_model", ["point", "line_chord", "cam"])
def test_profile_axis_simulation_equals_the_aligned_copy(tyre_model):
    """The car placed on the raw profile by ``profile_distance`` gives the loads of the car
    placed on the shifted copy by ``aligned_distance`` (the former route), to rounding."""
    left, right = two_track_profile(300.0, 0.1, "C", seed=3)
    x = 1234.5 + np.arange(left.size) * 0.1  # the survey's own chainage
    time = np.arange(0.0, 10.0, 1 / 200)
    distance = 2.0 + 20.0 * time
    nodes = np.array([20.0, 80.0, 150.0, 200.0])
    dm = DistanceMap(
        method="test",
        offset_m=1240.0,
        window_start_m=nodes - 25,
        window_end_m=nodes + 25,
        node_distance_m=nodes,
        window_offset_m=np.array([1240.0, 1240.3, 1239.8, 1240.1]),
        window_correlation=np.ones(4),
        used=np.ones(4, dtype=bool),
        scale=1e-3,
    )
    raw = simulate_matched(
        NOMINAL, "full_car", tyre_model, time, dm.profile_distance(distance), x, left, right
    ).load_N
    aligned = simulate_matched(
        NOMINAL,
        "full_car",
        tyre_model,
        time,
        dm.aligned_distance(distance),
        x - dm.offset_m,
        left,
        right,
    ).load_N
    assert np.abs(raw - aligned).max() < 1e-9 * np.ptp(aligned)


# --------------------------------------------------------------------- simulate: which cars
def _sandbox_with(tmp_path, identified: bool, vehicles=None) -> tuple[Paths, object]:
    import shutil

    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = ["d"]
    if vehicles is not None:
        params["simulation"]["vehicles"] = vehicles
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    paths = Paths.at(tmp_path)
    if identified:
        path = paths.identification_yaml("d")
        path.parent.mkdir(parents=True)
        mapping = yaml.safe_load((ROOT / "raw" / "vehicles" / "sample-sedan.yaml").read_text())
        mapping["sprung_mass_kg"] = 1400.0
        path.write_text(yaml.safe_dump(mapping))
    return paths, load_config(paths.params)


def test_simulate_takes_the_identified_car_from_the_identify_stage(tmp_path):
    from pipeline.stages.simulate import simulated_vehicles

    paths, config = _sandbox_with(tmp_path, identified=True)
    cars, rows = simulated_vehicles(config, paths, "d", NOMINAL)
    assert [label for label, _ in cars] == ["nominal", "identified"]
    assert cars[0][1] is NOMINAL and cars[1][1].sprung_mass_kg == 1400.0
    assert [r.action for r in rows] == ["measured"]


def test_simulate_without_an_identification_says_so_and_runs_the_nominal_car(tmp_path):
    from pipeline.stages.simulate import simulated_vehicles

    paths, config = _sandbox_with(tmp_path, identified=False)
    cars, rows = simulated_vehicles(config, paths, "d", NOMINAL)
    assert [label for label, _ in cars] == ["nominal"]
    assert rows[0].action == "flagged" and "identify" in rows[0].detail


def test_simulate_refuses_an_unknown_vehicle_label(tmp_path):
    from pipeline.errors import InputError
    from pipeline.stages.simulate import simulated_vehicles

    paths, config = _sandbox_with(tmp_path, identified=True, vehicles=["nominal", "fitted"])
    with pytest.raises(InputError, match=r"simulation\.vehicles"):
        simulated_vehicles(config, paths, "d", NOMINAL)


# --------------------------------------------------------------------- compare and statistics
def _comparison_of_two_cars():
    rng = np.random.default_rng(2)
    n = 6000
    time = np.arange(n) / 200.0
    measured = NOMINAL.static_wheel_load_N * 1.1 + rng.normal(0, 300.0, (n, 4))
    smoothed = pd.DataFrame(
        {schema.TIME: time} | {schema.load(w): measured[:, k] for k, w in enumerate(schema.WHEELS)}
    )
    sections = pd.DataFrame(
        {
            "section_id": [0, 1],
            "start_index": [0, 3000],
            "end_index": [3000, 6000],
            "nominal_speed_kmh": [40.0, 80.0],
            "mean_speed_kmh": [40.0, 80.0],
            "steady": [True, True],
            "regime": ["steady", "steady"],
            "start_m": [0.0, 500.0],
            "end_m": [500.0, 1000.0],
            "length_m": [500.0, 500.0],
        }
    )
    roughness = pd.DataFrame(
        {"section_id": [0, 0, 1, 1], "track": ["left", "right"] * 2, "iri_m_per_km": 2.0}
    )
    heavy = set_values(NOMINAL, {"sprung_mass_kg": NOMINAL.sprung_mass_kg * 1.12})
    tables = []
    for label, car, scale in (("nominal", NOMINAL, 1.0), ("identified", heavy, 1.1)):
        sim = car.static_wheel_load_N + 0.9 * scale * (measured - measured.mean(axis=0))
        frame = pd.DataFrame(
            {schema.load(w): sim[:, k] for k, w in enumerate(schema.WHEELS)}
            | {f"{w}_airborne": False for w in schema.WHEELS}
        )
        tables.append(
            comparison_table(
                smoothed,
                [(("full_car", "point"), frame)],
                sections,
                roughness,
                measured_static_N=dict(
                    zip(schema.WHEELS, NOMINAL.static_wheel_load_N * 1.1, strict=True)
                ),
                simulated_static_N=dict(zip(schema.WHEELS, car.static_wheel_load_N, strict=True)),
                vehicle=label,
                reference_static_N=dict(
                    zip(schema.WHEELS, NOMINAL.static_wheel_load_N, strict=True)
                ),
            )
        )
    return pd.concat(tables, ignore_index=True), heavy


def test_comparison_rows_carry_their_car_and_one_stated_dlc_reference():
    table, heavy = _comparison_of_two_cars()
    assert list(table.columns[:5]) == ["section_id", "wheel", "model", "tyre_model", "vehicle"]
    nominal = table[table["vehicle"] == "nominal"].reset_index(drop=True)
    identified = table[table["vehicle"] == "identified"].reset_index(drop=True)
    # the measured side and the stated reference are the same for both cars
    for column in ("measured_dlc_vehicle_static", "vehicle_static_N", "measured_std_N"):
        np.testing.assert_allclose(identified[column], nominal[column])
    # the simulated DLC over each car's own static load
    static = dict(zip(schema.WHEELS, heavy.static_wheel_load_N, strict=True))
    np.testing.assert_allclose(
        identified["simulated_dlc"],
        identified["simulated_std_N"] / identified["wheel"].map(static),
    )
    # the heavier car removes the static bias the file car has
    assert identified["bias_pct"].abs().max() < 2.0 < nominal["bias_pct"].abs().min()


def test_every_selection_takes_one_car_the_identified_by_default():
    table, _ = _comparison_of_two_cars()
    assert vehicle_mask(table).sum() == len(table) // 2
    assert (table.loc[vehicle_mask(table), "vehicle"] == "identified").all()
    rows = steady_rows(table, "full_car", "point")
    assert len(rows) == 8 and (rows["vehicle"] == "identified").all()
    assert len(steady_rows(table, "full_car", "point", "nominal")) == 8
    metrics = drive_metrics(table, "full_car", "point")
    nominal = drive_metrics(table, "full_car", "point", "nominal")
    assert metrics["vehicle"] == "identified" and nominal["vehicle"] == "nominal"
    assert abs(metrics["speed_classes"]["40_kmh"]["bias_N"]) < abs(
        nominal["speed_classes"]["40_kmh"]["bias_N"]
    )
    # a table of one car without the column: every row
    alone = table[table["vehicle"] == "nominal"].drop(columns="vehicle")
    assert vehicle_mask(alone).all()


def test_the_fleet_takes_each_drives_answer_car(tmp_path):
    table, _ = _comparison_of_two_cars()
    with_both = tmp_path / "a.parquet"
    table.to_parquet(with_both)
    only_nominal = tmp_path / "b.parquet"
    table[table["vehicle"] == "nominal"].to_parquet(only_nominal)
    older = tmp_path / "c.parquet"  # written before the vehicle column
    table[table["vehicle"] == "nominal"].drop(columns="vehicle").to_parquet(older)
    scans = scan_comparisons([with_both, only_nominal, older], ["a", "b", "c"], ["v"] * 3)
    summary = fleet_summary(scans, "full_car", "point")
    counts = summary.groupby("drive_id").size()
    assert counts.to_dict() == {"a": 2, "b": 2, "c": 2}  # two speed classes, no doubles
    by_drive = summary.set_index(["drive_id", "nominal_speed_kmh"])["dlc_simulated"]
    for car, drive in (("identified", "a"), ("nominal", "b"), ("nominal", "c")):
        expected = table[table["vehicle"] == car].groupby("nominal_speed_kmh")
        np.testing.assert_allclose(
            by_drive[drive].to_numpy(),
            expected["simulated_dlc_vehicle_static"].mean().to_numpy(),
        )
    assert not np.allclose(by_drive["a"].to_numpy(), by_drive["b"].to_numpy())
    # the page says whose simulated DLC each row is
    cars = summary.groupby("drive_id")["simulated_car"].unique().to_dict()
    assert {d: list(c) for d, c in cars.items()} == {
        "a": ["identified (a)"],
        "b": ["nominal (v)"],
        "c": ["nominal (v)"],
    }
    from pipeline.report.fleet import build_fleet_report

    page, _ = build_fleet_report(summary, [], "full_car", "point")
    assert "simulated car" in page and "identified (a)" in page and "nominal (v)" in page


# --------------------------------------------------------------------- report
def test_parameter_table_lists_every_key_with_its_interval():
    from pipeline.report.vehicle import parameter_table

    identification = {
        "vehicle": {
            "sprung_mass_kg": {
                "value": 1400.0,
                "sd": 5.0,
                "identifiable": True,
                "nominal": 1250.0,
                "interval_95": [1390.2, 1409.8],
                "source": "static",
                "interval_method": "delta",
                "reason": "",
            },
            "axles": {
                "front": {
                    "tyre_damping_Ns_per_m": {
                        "value": 60.0,
                        "sd": None,
                        "identifiable": False,
                        "nominal": 60.0,
                        "interval_95": None,
                        "source": "file",
                        "interval_method": "",
                        "reason": "relative standard error 0.40 > 0.1",
                    }
                }
            },
        }
    }
    table = parameter_table(identification)
    assert list(table["parameter"]) == ["sprung_mass_kg", "axles.front.tyre_damping_Ns_per_m"]
    first, second = table.iloc[0], table.iloc[1]
    assert (first["nominal"], first["identified"]) == (1250.0, 1400.0)
    assert (first["95 % low"], first["95 % high"]) == (1390.2, 1409.8)
    assert first["identifiable"] == "yes" and second["identifiable"] == "no"
    assert np.isnan(second["95 % low"]) and "relative standard error" in second["interval / reason"]
