"""``export``: the loads tables of a drive (written here) come back from the MDF4 file through
asammdf, from the CSV through pandas and from the Parquet file through pyarrow, with units."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from asammdf import MDF

from pipeline import schema
from pipeline.cli import main
from pipeline.io.parquet import write_table
from pipeline.paths import Paths

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "tests" / "bad_inputs" / "base"


@pytest.fixture()
def repo(tmp_path):
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    shutil.copytree(BASE, tmp_path / "raw" / "drives" / "tiny")
    paths = Paths.at(tmp_path)
    rng = np.random.default_rng(4)
    n = 1000
    time = np.arange(n) * 0.005
    tables = {}
    for name in ("loads", "smoothed"):
        frame = {schema.TIME: time, schema.DISTANCE: time * 11.0}
        for w in schema.WHEELS:
            frame[schema.load(w)] = 3500 + rng.normal(0, 100, n)
            frame[schema.load_sd(w)] = np.full(n, 20.0)
        tables[name] = pd.DataFrame(frame)
        write_table(paths.table(name, "tiny"), tables[name])
    rows = []
    for model in ("quarter_car", "full_car"):
        part = {schema.TIME: time[100:900], schema.DISTANCE: time[100:900] * 11.0}
        part[schema.SECTION_ID] = np.zeros(800, dtype=np.int64)
        part["model"] = model
        part["tyre_model"] = "point"
        for w in schema.WHEELS:
            part[schema.load(w)] = 3400 + rng.normal(0, 90, 800)
            part[f"{w}_airborne"] = np.zeros(800, dtype=bool)
        rows.append(pd.DataFrame(part))
    tables["simulated"] = pd.concat(rows, ignore_index=True)
    write_table(paths.table("simulated", "tiny"), tables["simulated"])
    return paths, tables


def _export(paths, fmt, *extra):
    out = paths.root / f"out.{fmt}"
    argv = ["--root", str(paths.root), "export", "--drive", "tiny", "--format", fmt]
    assert main([*argv, "--output", str(out), *extra]) == 0
    return out


def test_mdf4_reads_back_with_units_and_source(repo):
    paths, tables = repo
    out = _export(paths, "mdf4", "--simulated", "full_car/point")
    mdf = MDF(out)
    signal = mdf.get("FR_smoothed_load_N")
    assert signal.unit == "N"
    np.testing.assert_array_equal(signal.timestamps, tables["loads"][schema.TIME])
    np.testing.assert_array_equal(signal.samples, tables["smoothed"][schema.load("FR")])
    assert mdf.get("distance_m").unit == "m"
    assert "drive tiny, vehicle sample-sedan" in mdf.header.comment
    assert signal.source is not None and "drive-pipeline" in signal.source.name
    sim = mdf.get("RL_full_car_point_load_N").samples
    full = tables["simulated"][tables["simulated"]["model"] == "full_car"]
    np.testing.assert_array_equal(sim[100:900], full[schema.load("RL")])
    assert np.isnan(sim[:100]).all() and np.isnan(sim[900:]).all()
    mdf.close()


def test_csv_and_parquet_read_back(repo):
    paths, tables = repo
    csv = pd.read_csv(_export(paths, "csv"))
    np.testing.assert_allclose(csv[schema.load("FL")], tables["loads"][schema.load("FL")], 1e-9)
    np.testing.assert_allclose(csv["RR_smoothed_load_sd_N"], 20.0)
    parquet = pq.read_table(_export(paths, "parquet"))
    assert parquet.schema.field("FL_smoothed_load_N").metadata[b"unit"] == b"N"
    np.testing.assert_array_equal(
        parquet.column("FL_smoothed_load_N").to_numpy(), tables["smoothed"][schema.load("FL")]
    )


def test_missing_tables_and_unknown_model_are_one_line_errors(repo, capsys):
    paths, _ = repo
    argv = ["--root", str(paths.root), "export", "--drive", "tiny", "--format", "csv"]
    assert main([*argv, "--simulated", "seven_dof/point"]) == 2
    assert "a simulation of that model" in capsys.readouterr().err
    paths.table("smoothed", "tiny").unlink()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "smoothed loads of drive tiny" in err[0]
