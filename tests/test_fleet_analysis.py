"""Fleet statistics: lazy scans of per-drive comparison files, OLS against numpy least
squares, MixedLM recovering a known vehicle effect; the synthetic fleet's design."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import pytest

from pipeline.analysis.fleet import (
    dlc_mixed_model,
    dlc_regression,
    fleet_summary,
    regression_rows,
    scan_comparisons,
)
from pipeline.io.vehicle import read_vehicle_file
from pipeline.synth.fleet import VEHICLE_VARIANTS, fleet_specs, fleet_vehicles

ROOT = Path(__file__).resolve().parents[1]

TRUTH = {"Intercept": 0.02, "iri_m_per_km": 0.015, "sqrt_speed": 0.01}
VEHICLE_SD = 0.01


def _write_fleet(folder, rng) -> tuple[list, list, list]:
    files, drives, vehicles = [], [], []
    offsets = {v: rng.normal(0.0, VEHICLE_SD) for v in ("a", "b", "c", "d", "e", "f")}
    for i in range(24):
        vehicle = "abcdef"[i % 6]
        n = 40
        iri = rng.uniform(0.8, 6.0, n)
        speed_kmh = rng.choice([40.0, 60.0, 80.0, 100.0], n)
        dlc = (
            TRUTH["Intercept"]
            + TRUTH["iri_m_per_km"] * iri
            + TRUTH["sqrt_speed"] * np.sqrt(speed_kmh / 3.6)
            + offsets[vehicle]
            + rng.normal(0.0, 0.004, n)
        )
        frame = pd.DataFrame(
            {
                "section_id": np.arange(n),
                "wheel": "FL",
                "model": np.where(np.arange(n) % 5 == 0, "other_model", "full_car"),
                "tyre_model": "point",
                "nominal_speed_kmh": speed_kmh,
                "mean_speed_kmh": speed_kmh + rng.normal(0, 0.5, n),
                "steady": np.arange(n) % 7 != 0,
                "iri_m_per_km": iri,
                "measured_dlc": dlc,
                "simulated_dlc": dlc * 0.9,
                "measured_peak_N": 4000 + 100 * iri,
                "rmse_N": 50.0,
                "correlation": 0.9,
            }
        )
        path = folder / f"d{i:02d}.parquet"
        frame.to_parquet(path)
        files.append(path)
        drives.append(f"d{i:02d}")
        vehicles.append(f"veh-{vehicle}")
    return files, drives, vehicles


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    folder = tmp_path_factory.mktemp("comparisons")
    files, drives, vehicles = _write_fleet(folder, np.random.default_rng(7))
    return scan_comparisons(files, drives, vehicles)


def test_ols_matches_numpy_least_squares(scans):
    rows = regression_rows(scans, "full_car", "point")
    assert len(rows) == 24 * sum(1 for k in range(40) if k % 5 and k % 7)
    design = np.column_stack(
        [np.ones(len(rows)), rows["iri_m_per_km"], np.sqrt(rows["mean_speed_kmh"] / 3.6)]
    )
    expected, *_ = np.linalg.lstsq(design, rows["measured_dlc"].to_numpy(), rcond=None)
    table = dlc_regression(scans, "full_car", "point")
    np.testing.assert_allclose(table["estimate"].to_numpy(), expected, rtol=1e-10, atol=1e-13)
    assert list(table["term"]) == ["Intercept", "iri_m_per_km", "sqrt_speed"]


def test_mixed_model_recovers_the_slopes_and_a_vehicle_variance(scans):
    table, variance = dlc_mixed_model(scans, "full_car", "point", "vehicle_id")
    estimates = dict(zip(table["term"], table["estimate"], strict=True))
    errors = dict(zip(table["term"], table["std_error"], strict=True))
    for term in ("iri_m_per_km", "sqrt_speed"):
        assert abs(estimates[term] - TRUTH[term]) < 4 * errors[term], term
        assert errors[term] < 0.1 * TRUTH[term]
    # six vehicle offsets drawn with sd 0.01: their variance is of that order
    assert 1e-5 < variance < 1e-3
    # one group cannot be fitted
    lone = scans.filter(pl.col("vehicle_id") == "veh-a")
    assert dlc_mixed_model(lone, "full_car", "point", "vehicle_id")[0].empty


def test_summary_is_per_drive_and_speed_class(scans):
    summary = fleet_summary(scans, "full_car", "point")
    assert summary["drive_id"].nunique() == 24
    assert set(summary["nominal_speed_kmh"]) == {40.0, 60.0, 80.0, 100.0}


def test_synthetic_fleet_cycles_vehicles_and_road_classes():
    nominal = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")
    vehicles = fleet_vehicles(nominal, 3)
    assert [v.vehicle_id for v in vehicles] == [f"fleet-{n}" for *_, n in VEHICLE_VARIANTS[:3]]
    assert vehicles[0].sprung_mass_kg == nominal.sprung_mass_kg
    assert vehicles[1].sprung_mass_kg == pytest.approx(1.25 * nominal.sprung_mass_kg)
    specs = fleet_specs(50, [v.vehicle_id for v in vehicles])
    assert len({s.drive_id for s in specs}) == len({s.seed for s in specs}) == 50
    pairs = {(s.vehicle_id, s.road_class) for s in specs}
    assert pairs == {(v.vehicle_id, c) for v in vehicles for c in "ABCD"}
    assert {s.road_source for s in specs} == {"survey", "onboard"}


def _nested_fleet(folder, rng, drives: int) -> pl.LazyFrame:
    """Drives of 6 sections x 4 wheels; a drive effect, a section effect shared by the four
    wheels, and wheel noise; IRI varies between and within drives (made here, not by synth)."""
    folder.mkdir(parents=True, exist_ok=True)
    files, ids = [], []
    for d in range(drives):
        drive_effect = rng.normal(0.0, 0.02)
        base_iri = rng.uniform(1.0, 8.0)
        rows = []
        for s in range(6):
            iri = base_iri + rng.normal(0.0, 0.8)
            speed = [40.0, 60.0, 80.0, 100.0, 60.0, 80.0][s]
            section_effect = rng.normal(0.0, 0.01)
            for wheel in ("FL", "FR", "RL", "RR"):
                rows.append(
                    {
                        "section_id": s,
                        "wheel": wheel,
                        "model": "full_car",
                        "tyre_model": "point",
                        "steady": True,
                        "included": s != 5 or d % 2 == 0,
                        "nominal_speed_kmh": speed,
                        "mean_speed_kmh": speed,
                        "iri_m_per_km": iri,
                        "measured_dlc_vehicle_static": 0.01
                        + 0.012 * iri
                        + 0.02 * np.sqrt(speed / 3.6)
                        + drive_effect
                        + section_effect
                        + rng.normal(0.0, 0.005),
                        "simulated_dlc_vehicle_static": 0.9 * (0.01 + 0.012 * iri),
                    }
                )
        path = folder / f"n{d:02d}.parquet"
        pd.DataFrame(rows).to_parquet(path)
        files.append(path)
        ids.append(f"n{d:02d}")
    return scan_comparisons(files, ids, ["car"] * drives)


def test_cluster_robust_ols_against_a_hand_made_sandwich(tmp_path):
    from scipy import stats

    from pipeline.analysis.fleet import cluster_ols, model_rows

    scans = _nested_fleet(tmp_path, np.random.default_rng(11), drives=12)
    rows = model_rows(scans, "full_car", "point", "measured")
    # excluded sections never enter
    assert len(rows) == 12 * 5 * 4 + 6 * 4
    fitted = cluster_ols(rows, "measured")
    x = np.column_stack([np.ones(len(rows)), rows["iri_m_per_km"], rows["sqrt_speed"]])
    y = rows["dlc"].to_numpy()
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    residual = y - x @ beta
    bread = np.linalg.inv(x.T @ x)
    meat = np.zeros((3, 3))
    for _, index in rows.groupby("drive_id").indices.items():
        score = x[index].T @ residual[index]
        meat += np.outer(score, score)
    g, n = 12, len(rows)
    correction = g / (g - 1) * (n - 1) / (n - 3)
    se = np.sqrt(np.diag(correction * bread @ meat @ bread))
    np.testing.assert_allclose(fitted.table["estimate"], beta, rtol=1e-10)
    np.testing.assert_allclose(fitted.table["std_error"], se, rtol=1e-8)
    assert fitted.df == g - 1
    half = stats.t.ppf(0.975, g - 1) * se
    np.testing.assert_allclose(fitted.table["ci_high"] - fitted.table["estimate"], half, rtol=1e-8)
    assert any("m/km of IRI" in s and "11 degrees of freedom" in s for s in fitted.sentences)


def test_nested_mixed_model_recovers_the_slopes_and_says_why_it_cannot(tmp_path):
    from pipeline.analysis.fleet import cluster_ols, fleet_models, model_rows, nested_mixed_model

    scans = _nested_fleet(tmp_path, np.random.default_rng(12), drives=16)
    fitted = nested_mixed_model(model_rows(scans, "full_car", "point", "measured"), "measured")
    estimate = dict(zip(fitted.table["term"], fitted.table["estimate"], strict=True))
    error = dict(zip(fitted.table["term"], fitted.table["std_error"], strict=True))
    assert abs(estimate["iri_m_per_km"] - 0.012) < 4 * error["iri_m_per_km"]
    assert abs(estimate["sqrt_speed"] - 0.02) < 4 * error["sqrt_speed"]
    assert 1e-5 < fitted.variances["drive"] < 2e-3
    assert set(fitted.variances) == {"drive", "section within drive", "residual"}
    # with two drives the clustered model is refused with its reason
    two = _nested_fleet(tmp_path / "two", np.random.default_rng(13), drives=2)
    models = fleet_models(two, "full_car", "point")
    assert [m.source for m in models] == ["measured", "measured", "simulated", "simulated"]
    refused = cluster_ols(model_rows(two, "full_car", "point", "measured"), "measured")
    assert refused.table.empty and "G = 2 drives" in refused.note
    one = _nested_fleet(tmp_path / "one", np.random.default_rng(14), drives=1)
    lone = nested_mixed_model(model_rows(one, "full_car", "point", "measured"), "measured")
    assert lone.table.empty and "at least two drives" in lone.note
