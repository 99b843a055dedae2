"""Bounded memory for long drives: the streaming writer and the filtered reader give exactly
the frames and files of the in-memory path (no memory is measured here; see the report of
issue 10 for the peak RSS of a one-hour 1 kHz drive)."""

from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.compare import comparison_table
from pipeline.io import parquet
from pipeline.io.parquet import TableWriter, distinct_rows, read_table, write_table
from pipeline.stages.compare import simulated_combinations
from pipeline.stages.simulate import SimulatedLoads, simulated_columns

WHEELS = ("FL", "FR", "RL", "RR")
COMBINATIONS = [(m, t) for m in ("quarter_car", "full_car") for t in ("point", "cam", "band")]


def _part(rng, model: str, tyre_model: str, n: int) -> pd.DataFrame:
    """One combination of a ``simulated`` table, ``n`` samples."""
    time = np.arange(n) / 200.0
    part = {
        "time_s": time,
        "distance_m": time * 20.0,
        "section_id": np.arange(n) // 1500,
        "model": model,
        "tyre_model": tyre_model,
        "vehicle": "nominal",
    }
    for wheel in WHEELS:
        part[f"{wheel}_load_N"] = 3000.0 + rng.normal(0.0, 300.0, n)
    for wheel in WHEELS:
        part[f"{wheel}_airborne"] = rng.random(n) < 0.05
    return pd.DataFrame(part, columns=simulated_columns())


@pytest.fixture
def parts() -> list[pd.DataFrame]:
    rng = np.random.default_rng(10)
    # lengths that do not divide the (shrunken) row group: pieces end mid-group and across it
    return [
        _part(rng, m, t, n)
        for (m, t), n in zip(COMBINATIONS, (3000, 2501, 700, 4100, 1, 2999), strict=True)
    ]


@pytest.fixture
def small_row_groups(monkeypatch) -> int:
    # several row groups per combination at test size; write_table uses the same constant
    monkeypatch.setattr(parquet, "ROW_GROUP_ROWS", 1000)
    return 1000


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_streamed_file_is_write_table_of_the_concatenation(tmp_path, parts, small_row_groups):
    whole = pd.concat(parts, ignore_index=True)
    write_table(tmp_path / "memory.parquet", whole)
    with TableWriter(tmp_path / "streamed.parquet") as writer:
        for part in parts:
            writer.write(part)
    assert writer.n_rows == len(whole)
    assert _sha(tmp_path / "streamed.parquet") == _sha(tmp_path / "memory.parquet")
    pd.testing.assert_frame_equal(read_table(tmp_path / "streamed.parquet"), whole)
    assert read_table(tmp_path / "streamed.parquet")["model"].dtype == whole["model"].dtype


def test_streamed_file_at_the_default_row_group_size(tmp_path):
    # more than one real row group (1 Mi rows), in three frames
    n = parquet.ROW_GROUP_ROWS + 50_000
    frame = pd.DataFrame({"time_s": np.arange(n) * 1e-3, "model": "full_car"})
    frame["FL_airborne"] = np.arange(n) % 7 == 0
    write_table(tmp_path / "memory.parquet", frame)
    with TableWriter(tmp_path / "streamed.parquet") as writer:
        for lo, hi in ((0, 400_000), (400_000, 1_048_577), (1_048_577, n)):
            writer.write(frame.iloc[lo:hi])
    assert _sha(tmp_path / "streamed.parquet") == _sha(tmp_path / "memory.parquet")


@pytest.mark.parametrize("n", [0, 1, 999, 1000, 3501])
def test_arrays_streamed_are_write_table_of_their_frame(tmp_path, small_row_groups, n):
    # the smooth stage writes its columns without a frame: the same bytes, NaN as null
    rng = np.random.default_rng(n)
    arrays = {
        "time_s": np.arange(n) / 1000.0,
        "distance_m": np.cumsum(rng.random(n)),
        "FL_load_N": rng.normal(3000.0, 300.0, n),
    }
    arrays["FL_load_N"][rng.random(n) < 0.01] = np.nan
    write_table(tmp_path / "whole.parquet", pd.DataFrame(arrays))
    with TableWriter(tmp_path / "frame.parquet") as writer:
        writer.write(pd.DataFrame(arrays))
    with TableWriter(tmp_path / "arrays.parquet") as writer:
        writer.write_arrays(arrays)
    assert writer.n_rows == n
    assert _sha(tmp_path / "arrays.parquet") == _sha(tmp_path / "frame.parquet")
    if n:  # (an empty stream has no row group, write_table writes an empty one)
        assert _sha(tmp_path / "arrays.parquet") == _sha(tmp_path / "whole.parquet")


def test_failed_stream_leaves_the_target_untouched(tmp_path, parts):
    target = tmp_path / "t.parquet"
    write_table(target, parts[0])
    before = _sha(target)
    with pytest.raises(RuntimeError), TableWriter(target) as writer:
        writer.write(parts[1])
        raise RuntimeError("killed")
    assert _sha(target) == before
    assert list(tmp_path.iterdir()) == [target]  # no temporary left
    with pytest.raises(ValueError, match="no frame"), TableWriter(tmp_path / "empty.parquet"):
        pass
    assert not (tmp_path / "empty.parquet").exists()


def test_filtered_read_is_the_in_memory_selection(tmp_path, parts, small_row_groups):
    whole = pd.concat(parts, ignore_index=True)
    with TableWriter(tmp_path / "s.parquet") as writer:
        for part in parts:
            writer.write(part)
    assert distinct_rows(tmp_path / "s.parquet", ["model", "tyre_model"]) == sorted(COMBINATIONS)
    columns = ["RL_load_N", "time_s", "FL_airborne"]
    for model, tyre_model in COMBINATIONS:
        chosen = whole[(whole["model"] == model) & (whole["tyre_model"] == tyre_model)]
        got = read_table(
            tmp_path / "s.parquet",
            columns=columns,
            filters=[("model", "=", model), ("tyre_model", "=", tyre_model)],
        )
        pd.testing.assert_frame_equal(got, chosen[columns].reset_index(drop=True))
    # read back as the tyre-effects table gets them: (n, 4) in WHEELS order, C order
    loads = SimulatedLoads(tmp_path / "s.parquet", COMBINATIONS)
    assert list(loads) == COMBINATIONS and len(loads) == len(COMBINATIONS)
    for key, part in zip(COMBINATIONS, parts, strict=True):
        array = loads[key]
        assert array.flags["C_CONTIGUOUS"] and array.dtype == np.float64
        np.testing.assert_array_equal(array, part[[f"{w}_load_N" for w in WHEELS]].to_numpy())
        for k in range(len(WHEELS)):  # one wheel alone (the tyre effects, one at a time)
            np.testing.assert_array_equal(loads.wheel(key, k), array[:, k])
    with pytest.raises(KeyError):
        loads[("full_car", "line_arc")]
    with pytest.raises(KeyError):
        loads.wheel(("full_car", "line_arc"), 0)


def test_response_differences_read_a_wheel_at_a_time_equal_those_in_memory(
    tmp_path, small_row_groups
):
    from pipeline.analysis.tyre_effects import _response_differences

    rng = np.random.default_rng(12)
    with TableWriter(tmp_path / "s.parquet") as writer:
        for model, tyre_model in COMBINATIONS:
            writer.write(_part(rng, model, tyre_model, 2500))
    loads = SimulatedLoads(tmp_path / "s.parquet", COMBINATIONS)
    in_memory = {key: loads[key] for key in COMBINATIONS}
    for model in ("quarter_car", "full_car"):
        lazy = pd.concat(_response_differences(model, loads), ignore_index=True)
        whole = pd.concat(_response_differences(model, in_memory), ignore_index=True)
        assert len(lazy) == 4 * 3  # four wheels x three pairs of tyre models
        pd.testing.assert_frame_equal(lazy, whole, check_exact=True)


def test_comparison_from_streamed_combinations_equals_the_long_table(tmp_path, small_row_groups):
    rng = np.random.default_rng(4)
    n = 3000
    parts = [_part(rng, m, t, n) for m, t in COMBINATIONS[:4]]
    time = np.arange(n) / 200.0
    smoothed = pd.DataFrame({"time_s": time})
    for wheel in WHEELS:
        smoothed[f"{wheel}_load_N"] = 3100.0 + rng.normal(0.0, 250.0, n)
    sections = pd.DataFrame(
        {
            "section_id": [0, 1],
            "start_index": [0, 1500],
            "end_index": [1500, 3000],
            "nominal_speed_kmh": [60.0, 80.0],
            "mean_speed_kmh": [59.0, 81.0],
            "steady": [True, False],
        }
    )
    roughness = pd.DataFrame(
        {
            "section_id": [0, 0, 1, 1],
            "track": ["left", "right", "left", "right"],
            "iri_m_per_km": [2.0, 2.5, 3.0, 3.5],
        }
    )
    with TableWriter(tmp_path / "s.parquet") as writer:
        for part in parts:  # not in sorted order: the reader sorts as groupby does
            writer.write(part)
    kwargs = {"measured_static_N": {"FL": 3500.0}, "simulated_static_N": {"RR": 2900.0}}
    expected = comparison_table(
        smoothed, pd.concat(parts, ignore_index=True), sections, roughness, **kwargs
    )
    got = comparison_table(
        smoothed, simulated_combinations(tmp_path / "s.parquet"), sections, roughness, **kwargs
    )
    assert len(got) == 4 * 2 * 4
    pd.testing.assert_frame_equal(got, expected, check_exact=True)


def test_combination_rows_read_what_the_filtered_read_reads(tmp_path, small_row_groups):
    from pipeline.io.simulated import CombinationRows

    rng = np.random.default_rng(13)
    parts = []
    for vehicle in ("nominal", "identified"):
        for (model, tyre_model), n in zip(
            COMBINATIONS, (1500, 999, 1, 2300, 700, 1000), strict=True
        ):
            parts.append(_part(rng, model, tyre_model, n).assign(vehicle=vehicle))
    # one combination in two runs of rows: read by the filter
    parts.append(_part(rng, "full_car", "point", 300).assign(vehicle="nominal"))
    with TableWriter(tmp_path / "s.parquet") as writer:
        for part in parts:
            writer.write(part)
    rows = CombinationRows(tmp_path / "s.parquet")
    assert rows.has_vehicle and rows.vehicles() == ["identified", "nominal"]
    path = tmp_path / "s.parquet"
    assert rows.combinations() == distinct_rows(path, ["model", "tyre_model"])
    columns = ["FL_load_N", "RR_airborne", "time_s"]
    for vehicle in ("nominal", "identified", None):
        assert rows.combinations(vehicle) == sorted(COMBINATIONS)
        for model, tyre_model in COMBINATIONS:
            filters = [("model", "=", model), ("tyre_model", "=", tyre_model)]
            if vehicle is not None:
                filters.append(("vehicle", "=", vehicle))
            expected = read_table(path, columns=columns, filters=filters)
            got = rows.read(columns, model, tyre_model, vehicle)
            pd.testing.assert_frame_equal(got, expected, check_exact=True)
