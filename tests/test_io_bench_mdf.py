"""The bench end-to-end case's one-hour drive format: a synthetic drive rewritten as one MDF4
file (strain 1 kHz, speed 50 Hz, GPS 10 Hz in their own groups), here a 2-minute version, gives
the ingest outputs of the original CSV files."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from asammdf import MDF

from pipeline.bench.case_end_to_end import to_mdf4
from pipeline.cli import main
from pipeline.config import IngestSettings, load_config
from pipeline.ingestion.drive import ingest_drive
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan

ROOT = Path(__file__).resolve().parents[1]
#: The shipped params.yaml's speed plan (the test repositories copy it).
PLAN = speed_plan(load_config(ROOT / "params.yaml"))


def test_two_minute_mdf4_drive_ingests_like_its_csv_files(tmp_path):
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    argv = ["--root", str(tmp_path), "synth", "drive", "d", "--length-scale", "0.2"]
    assert main([*argv, "--strain-rate-hz", "1000", "--seed", "3"]) == 0
    paths = Paths.at(tmp_path)
    original = ingest_drive(paths, "d", IngestSettings(), plan=PLAN)
    info = to_mdf4(tmp_path, "d")
    assert info["format"] == "mdf4"
    mdf = MDF(paths.drive_dir("d") / "drive.mf4")
    rates = {}
    for index, group in enumerate(mdf.groups):
        master = mdf.get_master(index)
        rates[str(group.channel_group.comment)] = 1 / float(np.median(np.diff(master)))
    mdf.close()
    np.testing.assert_allclose([rates["strain"], rates["speed"], rates["gps"]], [1000, 50, 10])
    ours = ingest_drive(paths, "d", IngestSettings(), plan=PLAN)
    duration = ours.signals["time_s"].iloc[-1]
    assert 100 < duration < 200  # about two minutes
    # same strain samples, times and voltages; speed from the 50 Hz linear resampling of the
    # 10 Hz record agrees to the resampling error
    np.testing.assert_array_equal(
        ours.signals["time_s"], original.signals["time_s"][: len(ours.signals)]
    )
    np.testing.assert_array_equal(
        ours.signals["FL_volt_V"], original.signals["FL_volt_V"][: len(ours.signals)]
    )
    end = original.signals["distance_m"].iloc[len(ours.signals) - 1]
    assert abs(ours.signals["distance_m"].iloc[-1] - end) < 1e-3 * end
