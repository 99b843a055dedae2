"""A drive without road input, and the ``source`` column of the roughness table (issue 21).

A drive.yaml without ``road`` (no survey, no on-car sensors) runs end to end: ingest writes a
profile without rows, segment makes sections from the drive's distance and speed alone,
identify, simulate and compare say why they do nothing (no road to identify against; a
simulation over a road estimated from the same loads is circular), the roughness table holds
the estimate (``source`` = estimated) and the report says it is an estimate. Where a survey
exists, the estimated rows stand beside the survey's and no reader mixes them in.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from test_analysis_compare import _tables

from pipeline.analysis.compare import comparison_table
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import read_table
from pipeline.io.raw_writer import write_raw_drive
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.report.drive import speed_class_summary
from pipeline.road.roughness import (
    ESTIMATED,
    SURVEY,
    estimated_rows,
    measured_rows,
    preferred_rows,
)
from pipeline.stages.roughness import combined
from pipeline.synth.drive import DriveSpec, synthesize_drive

ROOT = Path(__file__).resolve().parents[1]
DRIVE = "noroad"


def _repo_without_road(tmp_path: Path) -> Paths:
    """A repository with one synthetic drive (class C, 60 and 80 km/h, 1000 m sections)
    whose road file and ``road`` key are removed."""
    for folder in ("raw/vehicles", "raw/calibration"):
        shutil.copytree(ROOT / folder, tmp_path / folder)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = [DRIVE]
    params["segmentation"]["section_length_m"] = 1000.0
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    paths = Paths.at(tmp_path)
    spec = DriveSpec(
        DRIVE, road_class="C", seed=5, speeds_kmh=(60.0, 80.0), section_length_m=1000.0
    )
    write_raw_drive(paths, synthesize_drive(spec, read_vehicle(paths, "sample-sedan")))
    meta = yaml.safe_load(paths.drive_yaml(DRIVE).read_text())
    paths.drive_file(DRIVE, meta.pop("road")["file"]).unlink()
    paths.drive_yaml(DRIVE).write_text(yaml.safe_dump(meta, sort_keys=False))
    return paths


def test_drive_yaml_without_road_is_valid(tmp_path):
    paths = _repo_without_road(tmp_path)
    meta = read_drive_meta(paths, DRIVE)
    assert meta.road is None
    # a road key that is there must still be complete
    data = yaml.safe_load(paths.drive_yaml(DRIVE).read_text())
    data["road"] = {"file": "road.csv"}
    paths.drive_yaml(DRIVE).write_text(yaml.safe_dump(data))
    from pipeline.errors import InputError

    with pytest.raises(InputError):
        read_drive_meta(paths, DRIVE)


@pytest.mark.slow
def test_drive_without_road_runs_end_to_end(tmp_path, capsys):
    from pipeline.cli import main

    paths = _repo_without_road(tmp_path)
    assert main(["--root", str(tmp_path), "run", "--drive", DRIVE, "--quiet"]) == 0
    profile = read_table(paths.table("profile", DRIVE))
    assert profile.empty and "left_height_m" in profile
    sections = read_table(paths.table("sections", DRIVE))
    assert len(sections) == 3  # from the drive's distance alone
    ident = json.loads(paths.identification_json(DRIVE).read_text())
    assert ident["identified"] is False and "no road input" in ident["reason"]
    assert not paths.identification_yaml(DRIVE).exists()
    # roughness: the estimate's rows only, labelled, with intervals and the band
    rough = read_table(paths.table("roughness", DRIVE))
    assert set(rough["source"]) == {ESTIMATED}
    assert {"iri_low_m_per_km", "iri_high_m_per_km", "band_longest_m"} <= set(rough)
    assert (rough["iri_low_m_per_km"] < rough["iri_m_per_km"]).all()
    assert set(read_table(paths.table("roughness_intervals", DRIVE))["source"]) == {ESTIMATED}
    # the synthetic road is class C: the estimate (with the nominal car) says so
    steady = sections.loc[sections["steady"], "section_id"]
    assert (rough[rough["section_id"].isin(steady)]["iso8608_class"] == "C").all()
    # simulate and compare: nothing, with the reason
    assert read_table(paths.table("simulated", DRIVE)).empty
    assert read_table(paths.table("comparison", DRIVE)).empty
    assert "circular" in json.loads(paths.metrics(DRIVE).read_text())["skipped"]
    quality = read_table(paths.quality("simulate", DRIVE))
    assert quality["check"].tolist() == ["simulation skipped"]
    # the report: the estimate fills the road section and says it is one
    page = (paths.drive_report_dir(DRIVE) / "index.html").read_text()
    assert "no road input" in page and "estimated from the wheel loads" in page
    assert "circular" in page
    for name in ("road_estimate_profile.png", "road_estimate_iri.png", "roughness.png"):
        assert (paths.drive_report_dir(DRIVE) / name).is_file()
    # the fleet page: no comparison to model, and why
    from pipeline.config import load_config
    from pipeline.stages import fleet

    fleet.run(load_config(paths.params), paths)
    assert "circular" in (paths.fleet_report_dir / "index.html").read_text()
    # every stage recorded its manifest: a second run skips them all
    capsys.readouterr()
    assert main(["--root", str(tmp_path), "run", "--drive", DRIVE]) == 0
    out = capsys.readouterr().out
    stage_lines = [line for line in out.splitlines() if "skipped" in line or " s" in line]
    assert stage_lines and all("skipped" in line for line in stage_lines if "calibrate" not in line)


def _roughness_with_estimate(survey: pd.DataFrame) -> pd.DataFrame:
    """The survey's rows and estimated rows for the same sections with IRIs 100 times too
    large (any mixing shows)."""
    estimate = survey.assign(
        iri_m_per_km=100 * survey["iri_m_per_km"],
        iri_low_m_per_km=90 * survey["iri_m_per_km"],
        iri_high_m_per_km=110 * survey["iri_m_per_km"],
    )
    return combined(survey.assign(source=SURVEY), estimate, tuple(survey.columns))


def test_source_column_keeps_estimated_rows_out_of_survey_statistics():
    smoothed, simulated, sections, roughness = _tables(np.random.default_rng(3))
    mixed = _roughness_with_estimate(roughness)
    assert list(mixed["source"]) == [SURVEY] * len(roughness) + [ESTIMATED] * len(roughness)
    assert mixed.columns.get_loc("source") == len(roughness.columns)
    pd.testing.assert_frame_equal(
        measured_rows(mixed)[roughness.columns].reset_index(drop=True), roughness
    )
    assert len(estimated_rows(mixed)) == len(roughness)
    assert (preferred_rows(mixed)["source"] == SURVEY).all()
    assert (preferred_rows(estimated_rows(mixed))["source"] == ESTIMATED).all()
    # a table written before the source column: all measured
    assert len(measured_rows(roughness)) == len(roughness) and estimated_rows(roughness).empty
    # the comparison (and through it the fleet) and the report's summary read the survey
    static = {"simulated_static_N": {"FL": 3500.0, "FR": 3500.0, "RL": 3000.0, "RR": 3000.0}}
    alone = comparison_table(smoothed, simulated, sections, roughness, **static)
    again = comparison_table(smoothed, simulated, sections, mixed, **static)
    pd.testing.assert_frame_equal(alone, again)
    assert set(alone["iri_m_per_km"]) == {2.0, 2.5, 3.0, 3.5}  # the survey's, per track
    pd.testing.assert_frame_equal(
        speed_class_summary(alone, roughness, "full_car", "point"),
        speed_class_summary(alone, mixed, "full_car", "point"),
    )


def _with_estimate(tables):
    """The report fixture's tables with the estimate's rows and profile beside the survey's."""
    import dataclasses

    survey = tables.roughness.assign(source=SURVEY)
    estimated = survey[survey["section_id"] < 2].assign(
        reference_iri_m_per_km=lambda f: f["iri_m_per_km"],
        iri_m_per_km=lambda f: 1.02 * f["iri_m_per_km"],
        iri_low_m_per_km=lambda f: 0.97 * f["iri_m_per_km"],
        iri_high_m_per_km=lambda f: 1.05 * f["iri_m_per_km"],
        iri_front_m_per_km=lambda f: 1.03 * f["iri_m_per_km"],
        iri_rear_m_per_km=lambda f: 1.01 * f["iri_m_per_km"],
        iri_systematic_relative_sd=0.012,
        band_shortest_m=0.5,
        band_longest_m=80.0,
        vehicle_source="nominal",
        iso8608_class="B",
    )
    x = np.arange(0.0, 800.0, 0.05)
    wave = 0.002 * np.sin(2 * np.pi * x / 7.0)
    profile = pd.DataFrame(
        {
            "distance_m": x,
            "section_id": np.where(x < 400, 0, 1),
            "left_height_m": wave,
            "right_height_m": -wave,
            "left_height_sd_m": 0.001,
            "right_height_sd_m": 0.001,
            "reference_left_height_m": 1.01 * wave,
            "reference_right_height_m": -1.01 * wave,
        }
    )
    return dataclasses.replace(
        tables,
        roughness=combined(survey, estimated.drop(columns="source"), tuple(survey.columns)),
        roughness_intervals=combined(
            tables.roughness_intervals.assign(source=SURVEY),
            tables.roughness_intervals.assign(iri_m_per_km=55.5),
            ("start_m", "end_m", "track", "iri_m_per_km"),
        ),
        road_estimate=profile,
    )


def test_report_shows_the_estimate_beside_the_survey_and_stays_byte_identical(monkeypatch):
    import io

    from test_report_drive import _drive_tables

    from pipeline.report import figures
    from pipeline.report import road as road_report
    from pipeline.report.drive import build_drive_report

    tables = _with_estimate(_drive_tables())
    # the estimate's figures rasterised twice give the same bytes ...
    rows = road_report.stretch(tables.road_estimate, 1)
    psds = road_report.profile_psds(tables.road_estimate[tables.road_estimate["section_id"] == 1])
    table = road_report.iri_table(tables.roughness, {0, 1})
    made = [
        lambda: figures.road_estimate_profile_figure(rows, road_report.REFERENCE),
        lambda: figures.road_estimate_psd_figure(psds, 0.5, 80.0),
        lambda: figures.road_estimate_iri_figure(table),
    ]
    for make in made:
        assert figures.png_bytes(make()) == figures.png_bytes(make())
    # ... the page is checked by its data (rasterising every figure takes tens of seconds)
    monkeypatch.setattr(figures, "png_bytes", lambda figure, dpi=150: b"\x89PNG")
    page, files = build_drive_report(tables, "full_car", "point")
    assert 'id="road-estimate"' in page
    for name in ("road_estimate_profile.png", "road_estimate_psd.png", "road_estimate_iri.png"):
        assert name in files
    iri = pd.read_parquet(io.BytesIO(files["data/road_estimate_iri.parquet"]))
    assert set(iri["section_id"]) == {0, 1}
    assert iri["interval_covers_reference"].all()
    assert np.allclose(iri["error_in_band_pct"], 2.0)
    psd = pd.read_parquet(io.BytesIO(files["data/road_estimate_psd.parquet"]))
    peak = psd.loc[psd["estimate_psd_m3"].idxmax(), "frequency_cycles_per_m"]
    assert abs(peak - 1 / 7.0) < 0.01  # the 7 m wave of the fixture
    # the survey's roughness figure and table: the survey's rows, none of the estimate's
    roughness = pd.read_parquet(io.BytesIO(files["data/roughness.parquet"]))
    assert (roughness["iri_m_per_km"] != 55.5).all()
    road = page[page.index(">Road<") : page.index('id="road-estimate"')]
    assert "estimated" not in road
    again, files_again = build_drive_report(tables, "full_car", "point")
    assert again == page and files_again == files
