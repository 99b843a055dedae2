"""Accounting: every raw sample of the sample drives is in the outputs or counted as dropped
with its reason in the drive's quality table, and the counts add up."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pipeline.config import load_config
from pipeline.ingestion.drive import ingest_drive
from pipeline.io.drive import read_drive_meta
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan

ROOT = Path(__file__).resolve().parents[1]


def _raw_rows(path: Path) -> int:
    """Data rows of a raw CSV or Parquet file, counted independently of the pipeline."""
    if path.suffix == ".parquet":
        return pq.read_metadata(path).num_rows
    with open(path, "rb") as handle:
        return sum(1 for line in handle if line.strip()) - 1


def _dropped(quality, checks: set[str]) -> int:
    rows = quality[quality["check"].isin(checks)]
    assert set(rows["action"]) <= {"dropped", "passed"}
    return int(rows["n_affected"].sum())


@pytest.mark.parametrize("drive_id", ["sample-expressway-b", "sample-rural-c"])
def test_every_raw_sample_is_kept_or_counted(drive_id):
    paths = Paths.at(ROOT)
    meta = read_drive_meta(paths, drive_id)
    config = load_config(paths.params)
    result = ingest_drive(paths, drive_id, config.ingest, plan=speed_plan(config))
    quality = result.quality
    strain_in = _raw_rows(meta.strain.file)
    dropped = quality[quality["action"] == "dropped"]
    strain_checks = {"outside speed record"}
    # every dropping check is accounted for below, as strain or as profile
    profile_checks = {"missing height", "outside drive time", "not advancing"}
    assert set(dropped["check"]) <= strain_checks | profile_checks
    assert strain_in == len(result.signals) + _dropped(quality, strain_checks)
    assert (quality.loc[quality["check"] == "outside speed record", "n_total"] == strain_in).all()
    # the flagged checks keep their samples: counted against the rows actually written
    flagged = quality[quality["action"] == "flagged"]
    assert (flagged["n_affected"] <= flagged["n_total"]).all()
    profile_in = _raw_rows(meta.road.file)
    if meta.road.axis_is_time:
        used = quality.loc[quality["check"] == "height samples used", "value"]
        assert len(used) == 1
        assert profile_in == int(used.iloc[0]) + _dropped(quality, profile_checks)
        assert len(result.profile) > 2
    else:
        filled = quality.loc[quality["check"] == "profile gap filled", "n_affected"].sum()
        assert profile_in == len(result.profile) - filled + _dropped(quality, profile_checks)
