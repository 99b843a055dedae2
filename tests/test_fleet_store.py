"""The store layout of a fleet without a shared filesystem (file:// store, no stages run).

The S3 round trip with a dask cluster is in tests/test_fleet_executor.py (slow)."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.errors import InputError
from pipeline.fleet import remote
from pipeline.paths import Paths

FILES = (
    "raw/drives/d1/drive.yaml",
    "raw/drives/d1/strain.csv",
    "raw/drives/d10/drive.yaml",
    "raw/vehicles/car.yaml",
    "processed/calibration/g1.json",
    "processed/signals/d1.parquet",
    "processed/signals/d10.parquet",
    "processed/signals/.manifest/d1.json",
    "processed/quality/ingest/d1.parquet",
    "processed/identification/d1.yaml",
    "processed/identification/d1.json",
    "reports/drives/d1/index.html",
    "reports/drives/d1/figure.png",
    "reports/drives/d10/index.html",
    "reports/drives/.manifest/d1.json",
    "reports/drives/.manifest/d10.json",
)
D1_OUTPUTS = sorted(
    f for f in FILES if not f.startswith(("raw/", "processed/calibration")) and "d10" not in f
)


def _tree(root: Path, files=FILES) -> None:
    for name in files:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(name)


def test_a_drives_outputs_are_found_alike_in_the_store_and_here(tmp_path):
    local = tmp_path / "repo"
    _tree(local)
    assert remote.drive_outputs_local(Paths.at(local), "d1") == D1_OUTPUTS
    fs, root = remote.filesystem((tmp_path / "store").as_uri())
    remote.upload(fs, root, FILES, local)
    assert remote.drive_outputs_remote(fs, root, "d1") == D1_OUTPUTS
    assert remote.raw_size((tmp_path / "store").as_uri(), None, "d1") == len(
        "raw/drives/d1/drive.yaml"
    ) + len("raw/drives/d1/strain.csv")
    assert remote.raw_size((tmp_path / "store").as_uri(), None, "nosuch") == 0


def test_push_then_pull_copies_inputs_up_and_outputs_down_and_drops_stale_ones(tmp_path):
    driver = tmp_path / "driver"
    _tree(driver, [f for f in FILES if f.startswith(("raw/", "processed/calibration"))])
    url = (tmp_path / "store").as_uri()
    remote.push_inputs(Paths.at(driver), url, ["d1"])
    fs, root = remote.filesystem(url)
    stored = sorted(p[len(root) + 1 :] for p in fs.find(root))
    assert stored == sorted(
        f for f in FILES if f.startswith(("raw/drives/d1/", "raw/vehicles", "processed/cal"))
    )
    # a worker's outputs arrive in the store; the driver pulls them and drops what is gone
    worker = tmp_path / "worker"
    _tree(worker, D1_OUTPUTS)
    remote.upload(fs, root, D1_OUTPUTS, worker)
    stale = driver / "processed/roughness/d1.parquet"
    stale.parent.mkdir(parents=True)
    stale.write_text("old")
    remote.pull_outputs(Paths.at(driver), url, ["d1"])
    assert not stale.exists()
    for name in D1_OUTPUTS:
        assert (driver / name).read_text() == name


def test_a_url_without_a_backend_is_one_clear_error():
    with pytest.raises(InputError, match="--store"):
        remote.filesystem("nosuchprotocol://bucket/x")
