"""What a drive's manifest hashes: the calibration session valid on its date, the code its
stage imports, the params keys it reads (pipeline/registry.py)."""

from __future__ import annotations

import dataclasses
import datetime as dt
import shutil

from pipeline.config import load_config
from pipeline.fleet import incremental
from pipeline.paths import Paths
from pipeline.registry import PER_DRIVE_STAGES
from pipeline.stages import calibrate


def _fit_all(paths: Paths) -> None:
    calibrate.run(paths, load_config(paths.params).calibration, today=dt.date(2030, 1, 1))


def _records(paths: Paths, drive_id: str) -> dict[str, dict]:
    config = load_config(paths.params)
    return {
        stage: incremental.expected_record(config, paths, stage, drive_id)
        for stage in incremental.STAGE_OUTPUTS
    }


def test_a_session_after_the_drive_changes_no_manifest_one_before_it_does(sandbox):
    paths = Paths.at(sandbox)
    drive = "sample-expressway-b"  # dated 2026-12-01, sessions 2026-06-02 and 2026-11-24
    _fit_all(paths)
    before = _records(paths, drive)
    used = [k for k in before["loads"]["inputs"] if k.startswith("processed/calibration/")]
    assert len(used) == 4 and all(k.endswith("#2026-11-24") for k in used)

    # a new session of every gauge dated after the drive: the gauges' files change (the old
    # session's validity now ends), the sessions the drive uses do not
    gauges = sorted(p for p in paths.raw_calibration.iterdir() if p.is_dir())
    files = {g: (paths.calibration_json(g.name).read_bytes()) for g in gauges}
    for gauge in gauges:
        shutil.copy(gauge / "2026-06-02.csv", gauge / "2026-12-10.csv")
    _fit_all(paths)
    assert all(paths.calibration_json(g.name).read_bytes() != files[g] for g in gauges)
    assert _records(paths, drive) == before

    # one dated between the drive's session and the drive: loads and report see it
    shutil.copy(gauges[0] / "2026-06-02.csv", gauges[0] / "2026-11-30.csv")
    _fit_all(paths)
    after = _records(paths, drive)
    changed = {s for s in after if after[s] != before[s]}
    assert changed == {"loads", "report"}
    assert f"processed/calibration/{gauges[0].name}.json#2026-11-30" in after["loads"]["inputs"]


def test_params_are_hashed_per_key_the_stage_reads(sandbox):
    paths = Paths.at(sandbox)
    config = load_config(paths.params)
    assert set(incremental.params_hashes(config, "loads")) == {
        "loads",
        "ingest.max_static_load_error",
        "ingest.standstill_speed_mps",
    }
    simulate = incremental.params_hashes(config, "simulate")
    assert set(simulate) == {
        "simulation",
        "comparison.reference_model",
        "comparison.reference_tyre_model",
    }
    # a comparison key simulate does not read leaves its params unchanged; one it reads not
    other = dataclasses.replace(
        config, comparison=dataclasses.replace(config.comparison, sn_slope=5.0)
    )
    assert incremental.params_hashes(other, "simulate") == simulate
    assert incremental.params_hashes(other, "compare") != incremental.params_hashes(
        config, "compare"
    )
    moved = dataclasses.replace(
        config, comparison=dataclasses.replace(config.comparison, reference_model="quarter_car")
    )
    assert incremental.params_hashes(moved, "simulate") != simulate
    assert incremental.params_hashes(config, "ingest") == incremental.params_hashes(
        dataclasses.replace(config, fleet=dataclasses.replace(config.fleet, workers=7)), "ingest"
    )


def test_code_hashes_are_the_modules_the_stage_imports():
    assert set(incremental.STAGE_OUTPUTS) == set(PER_DRIVE_STAGES)
    roughness = {name.split("pipeline/", 1)[1] for name in incremental.code_hashes("roughness")}
    assert {"stages/roughness.py", "road/iri.py", "io/parquet.py", "__init__.py"} <= roughness
    assert "segmentation/distance_map.py" in roughness
    # not the estimator of the map, nor the vehicle models, the executor or the config
    assert not any(
        f.startswith(("fleet/", "vehicle/", "commands/")) or f == "segmentation/alignment.py"
        for f in roughness
    )
    assert "config.py" not in roughness and "registry.py" not in roughness
    segment = {name.split("pipeline/", 1)[1] for name in incremental.code_hashes("segment")}
    assert {"segmentation/alignment.py", "analysis/matched.py"} <= segment
