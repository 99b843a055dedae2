"""The tyre models' profile-wide work kept between calls (ProfileWork) changes no bit, and a
``simulated`` table whose combinations end their row groups reads back the same frames.

The profile here is made in the test (a random walk with a bump and a step, on its own grid),
not by pipeline.synth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from pipeline import schema
from pipeline.analysis.matched import simulate_matched
from pipeline.io.parquet import TableWriter, read_table
from pipeline.io.simulated import CombinationRows
from pipeline.io.vehicle import read_vehicle_file
from pipeline.vehicle.tyre import ProfileWork, effective_road_input, wheel_inputs

ROOT = Path(__file__).resolve().parents[1]


def _profile(seed: int, n: int = 6000, dx: float = 0.04):
    rng = np.random.default_rng(seed)
    x = -15.0 + dx * np.arange(n)
    h = np.cumsum(rng.normal(0.0, 4e-4, n))  # a rough random walk
    h += 0.02 * np.exp(-(((x - 60.0) / 0.3) ** 2))  # a bump
    h[x > 150.0] += 0.01  # a step
    return x, h


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("model", ["point", "line_static", "line_chord", "line_arc", "cam"])
def test_kept_profile_work_gives_the_same_bits_as_fresh_calls(model):
    x, h = _profile(1)
    rng = np.random.default_rng(2)
    work = ProfileWork()
    for radius in (0.31, 0.33):  # a second tyre on the same profile: its own cam envelope
        for lo in (0.0, 40.0, 90.0):  # chunks of a drive
            q = np.sort(rng.uniform(lo, lo + 60.0, 900))
            deflection = rng.uniform(0.005, 0.03, q.size)
            kwargs = dict(
                tyre_radius_m=radius,
                model=model,
                static_deflection_m=0.015,
                deflection_m=deflection,
                query_distance_m=q,
            )
            kept = effective_road_input(x, h, work=work, **kwargs)
            fresh = effective_road_input(x, h, **kwargs)
            for name in ("height_m", "slope", "contact_length_m"):
                assert _same_bits(getattr(kept, name), getattr(fresh, name)), name


def test_a_new_profile_array_is_not_answered_from_the_memo():
    x, h = _profile(3)
    other = h[::-1].copy()  # same grid and shape, other heights
    q = np.linspace(0.0, 200.0, 500)
    work = ProfileWork()
    for model in ("point", "line_static", "cam"):
        kwargs = dict(tyre_radius_m=0.31, model=model, static_deflection_m=0.015)
        first = effective_road_input(x, h, query_distance_m=q, work=work, **kwargs)
        second = effective_road_input(x, other, query_distance_m=q, work=work, **kwargs)
        fresh = effective_road_input(x, other, query_distance_m=q, **kwargs)
        assert _same_bits(second.height_m, fresh.height_m)
        assert not np.allclose(second.height_m, first.height_m)


def test_texture_is_never_kept():
    x, h = _profile(4)
    q = np.linspace(0.0, 200.0, 400)
    texture = np.random.default_rng(5).normal(0.0, 1e-3, h.size)
    work = ProfileWork()
    kwargs = dict(tyre_radius_m=0.31, model="line_static", static_deflection_m=0.015)
    plain = effective_road_input(x, h, query_distance_m=q, work=work, **kwargs)
    textured = effective_road_input(
        x, h, query_distance_m=q, work=work, texture_m=texture, **kwargs
    )
    assert not np.allclose(plain.height_m, textured.height_m)
    again = effective_road_input(x, h, query_distance_m=q, work=work, **kwargs)
    assert _same_bits(again.height_m, plain.height_m)


def test_wheel_inputs_and_matched_simulation_with_one_work_for_every_combination():
    vehicle = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")
    x, left = _profile(6)
    _, right = _profile(7)
    time = np.arange(0.0, 6.0, 1 / 400)
    distance = 5.0 + 26.0 * time
    work = ProfileWork()
    for model in ("quarter_car", "full_car"):
        for tyre in ("point", "line_chord", "cam"):
            args = (vehicle, model, tyre, time, distance, x, left, right)
            kept = simulate_matched(*args, chunk_samples=700, work=work)
            fresh = simulate_matched(*args, chunk_samples=700)
            assert _same_bits(kept.load_N, fresh.load_N), (model, tyre)
            assert _same_bits(kept.effective_height_m, fresh.effective_height_m)
            np.testing.assert_array_equal(kept.airborne, fresh.airborne)
    # wheel_inputs passes it through to every wheel
    from pipeline.analysis.matched import tyre_parameters

    tyres = tyre_parameters(vehicle)
    kwargs = dict(front_tyre=tyres["front"], rear_tyre=tyres["rear"], model="cam")
    kept = wheel_inputs(x, left, right, distance, 2.7, work=work, **kwargs)
    fresh = wheel_inputs(x, left, right, distance, 2.7, **kwargs)
    assert _same_bits(kept.height_m, fresh.height_m) and _same_bits(kept.slope, fresh.slope)


def test_combinations_that_end_their_row_groups_read_back_as_before(tmp_path, monkeypatch):
    import pipeline.io.parquet as parquet

    monkeypatch.setattr(parquet, "ROW_GROUP_ROWS", 1000)
    keys = [("full_car", "point", "nominal"), ("full_car", "cam", "nominal"), ("q", "p", "x")]
    sizes = [2300, 700, 1500]
    frames = []
    rng = np.random.default_rng(8)
    for (model, tyre, car), n in zip(keys, sizes, strict=True):
        frames.append(
            pd.DataFrame(
                {
                    schema.TIME: np.arange(n) * 1e-3,
                    schema.MODEL: model,
                    schema.TYRE_MODEL: tyre,
                    schema.VEHICLE: car,
                    "FL_load_N": rng.normal(4000.0, 300.0, n),
                }
            )
        )
    whole = tmp_path / "whole.parquet"
    split = tmp_path / "split.parquet"
    with TableWriter(whole) as writer:
        for frame in frames:
            writer.write(frame)
    with TableWriter(split) as writer:
        for frame in frames:
            writer.write(frame)
            writer.end_row_group()
    groups = [pq.ParquetFile(split).metadata.row_group(g).num_rows for g in range(5)]
    assert groups == [1000, 1000, 300, 700, 1000] and pq.ParquetFile(split).num_row_groups == 6
    assert read_table(whole).equals(read_table(split))
    rows = CombinationRows(split)
    # the runs from the row groups' statistics are those from decoding every group
    import pipeline.io.simulated as simulated

    monkeypatch.setattr(simulated, "_constant_key", lambda *args: None)
    assert CombinationRows(split)._runs == rows._runs == CombinationRows(whole)._runs
    monkeypatch.undo()
    for (model, tyre, car), frame in zip(keys, frames, strict=True):
        got = rows.read(["FL_load_N"], model, tyre, car)
        filtered = read_table(
            whole, ["FL_load_N"], filters=schema.combination_filter(model, tyre, car)
        )
        pd.testing.assert_frame_equal(got, filtered)
        np.testing.assert_array_equal(got["FL_load_N"].to_numpy(), frame["FL_load_N"].to_numpy())


def test_contact_zone_geometry_one_array_at_a_time_is_the_direct_formula():
    from pipeline.vehicle.tyre_stats import contact_zone_geometry

    x, h = _profile(9, n=20_000, dx=0.01)
    h[5000:5100] = 0.0  # a flat stretch: infinite radii
    length = 0.137
    table = contact_zone_geometry(x, h, length)
    dx = x[1] - x[0]
    half = int(np.floor(0.5 * length / dx + 1e-9))
    with np.errstate(divide="ignore"):
        radius = 1.0 / np.abs((h[2:] - 2.0 * h[1:-1] + h[:-2]) / dx**2)
    slope = np.arctan(np.diff(h) / dx)
    n = x.size
    window = np.array([radius[i : i + 2 * half + 1].min() for i in range(radius.size - 2 * half)])
    pitch = np.arctan((h[2 * half + 1 : n - 1] - h[1 : n - 2 * half - 1]) / (2 * half * dx))
    p = list(table["percentile"])
    expected = {
        "curvature_radius_m": np.percentile(radius, p, method="nearest"),
        "min_curvature_radius_in_contact_m": np.percentile(window, p, method="nearest"),
        "slope_angle_rad": np.percentile(slope[1 : n - 2], p),
        "contact_pitch_angle_rad": np.percentile(pitch, p),
    }
    for name, values in expected.items():
        assert _same_bits(table[name].to_numpy(), values), name


def test_tyre_effects_from_one_wheel_at_a_time_equal_those_from_the_whole_record():
    from pipeline.analysis.matched import (
        tyre_deflection_m,
        tyre_parameters,
        wheel_tyre_deflection_m,
    )
    from pipeline.analysis.tyre_effects import tyre_effects_table

    vehicle = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")
    x, left = _profile(10)
    _, right = _profile(11)
    profile = pd.DataFrame({schema.DISTANCE: x, "left_height_m": left, "right_height_m": right})
    rng = np.random.default_rng(12)
    loads = {
        ("full_car", tyre): vehicle.static_wheel_load_N + rng.normal(0, 900.0, (3000, 4))
        for tyre in ("point", "cam")
    }
    reference = loads[("full_car", "point")]
    whole = tyre_deflection_m(vehicle, reference)
    for k in range(4):
        assert _same_bits(wheel_tyre_deflection_m(vehicle, reference[:, k].copy(), k), whole[:, k])
    front = tyre_parameters(vehicle)["front"]
    a = tyre_effects_table(profile, front, whole, loads, excerpt_m=50.0)
    b = tyre_effects_table(
        profile,
        front,
        lambda k: wheel_tyre_deflection_m(vehicle, reference[:, k].copy(), k),
        loads,
        excerpt_m=50.0,
    )
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_simulated_write_options_change_the_encoding_not_the_values(tmp_path):
    from pipeline.analysis.matched import simulated_columns
    from pipeline.io.simulated import write_options

    rng = np.random.default_rng(13)
    n = 5000
    frame = pd.DataFrame(
        {
            schema.TIME: np.arange(n) * 1e-3,
            schema.DISTANCE: np.cumsum(rng.uniform(0.0, 0.03, n)),
            schema.SECTION_ID: np.repeat(np.arange(5), n // 5),
            schema.MODEL: "full_car",
            schema.TYRE_MODEL: "cam",
            schema.VEHICLE: "nominal",
            **{schema.load(w): rng.normal(4000.0, 500.0, n) for w in schema.WHEELS},
            **{f"{w}_airborne": rng.random(n) < 0.01 for w in schema.WHEELS},
        },
        columns=simulated_columns(),
    )
    plain, encoded = tmp_path / "plain.parquet", tmp_path / "encoded.parquet"
    with TableWriter(plain) as writer:
        writer.write(frame)
    with TableWriter(encoded, options=write_options(simulated_columns())) as writer:
        writer.write(frame)
    assert read_table(plain).equals(read_table(encoded))
    assert pq.read_schema(plain).equals(pq.read_schema(encoded), check_metadata=True)
    group = pq.ParquetFile(encoded).metadata.row_group(0)
    encodings = {group.column(i).path_in_schema: group.column(i).encodings for i in range(14)}
    assert "BYTE_STREAM_SPLIT" in encodings["FL_load_N"]
    assert "RLE_DICTIONARY" in encodings[schema.MODEL]
    assert "RLE_DICTIONARY" not in encodings["FL_load_N"]
    # the filtered read (report, export) and the run reader (compare) see the same rows
    filtered = read_table(
        encoded, ["FL_load_N"], filters=schema.combination_filter("full_car", "cam", "nominal")
    )
    runs = CombinationRows(encoded).read(["FL_load_N"], "full_car", "cam", "nominal")
    pd.testing.assert_frame_equal(filtered, runs)
