"""The store layout of a fleet without a shared filesystem (file:// store, no stages run).

The S3 round trip with a dask cluster is in tests/test_fleet_executor.py (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipeline.errors import InputError
from pipeline.fleet import remote
from pipeline.paths import Paths

INPUTS = (
    "raw/drives/d1/drive.yaml",
    "raw/drives/d1/strain.csv",
    "raw/drives/d10/drive.yaml",
    "raw/vehicles/car.yaml",
    "raw/calibration/g1/2026-01-01.csv",
    "processed/calibration/g1.json",
)
#: per drive: (stage, the outputs its manifest records)
OUTPUTS = {
    "ingest": ("processed/signals/{d}.parquet", "processed/quality/ingest/{d}.parquet"),
    "identify": ("processed/identification/{d}.yaml", "processed/identification/{d}.json"),
    "report": ("reports/drives/{d}/index.html", "reports/drives/{d}/figures/a.png"),
}


def _drive(root: Path, drive: str) -> list[str]:
    """The drive's outputs and manifests below ``root``; their relative paths."""
    paths = Paths.at(root)
    names = []
    for stage, outputs in OUTPUTS.items():
        recorded = [o.format(d=drive) for o in outputs]
        for name in recorded:
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_text(name)
        manifest = paths.manifest(stage, drive)
        manifest.parent.mkdir(parents=True, exist_ok=True)
        manifest.write_text(json.dumps({"outputs": dict.fromkeys(recorded, "hash")}))
        names += [*recorded, manifest.relative_to(root).as_posix()]
    return sorted(names)


def _inputs(root: Path) -> None:
    for name in INPUTS:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(name)


def test_a_drives_outputs_are_found_by_its_manifests_alike_in_the_store_and_here(tmp_path):
    local = tmp_path / "repo"
    _inputs(local)
    mine, other = _drive(local, "d1"), _drive(local, "d10")
    (local / "processed/signals/d1.unrecorded.parquet").write_text("x")
    assert remote.drive_outputs_local(Paths.at(local), "d1") == mine
    url = (tmp_path / "store").as_uri()
    fs, root = remote.filesystem(url)
    remote.upload(fs, root, [*INPUTS, *mine, *other], local)
    assert remote.drive_outputs_remote(fs, root, "d1") == mine
    assert remote.drive_outputs_remote(fs, root, "nosuch") == []
    raw = len("raw/drives/d1/drive.yaml") + len("raw/drives/d1/strain.csv")
    assert remote.raw_size(url, None, "d1") == raw
    assert remote.raw_size(url, None, "nosuch") == 0


def test_push_then_pull_copies_inputs_up_and_outputs_down_and_drops_stale_ones(tmp_path):
    driver = tmp_path / "driver"
    _inputs(driver)
    url = (tmp_path / "store").as_uri()
    remote.push_inputs(Paths.at(driver), url, ["d1"])
    fs, root = remote.filesystem(url)
    stored = sorted(p[len(root) + 1 :] for p in fs.find(root))
    assert stored == sorted(f for f in INPUTS if not f.startswith("raw/drives/d10"))
    # a worker's outputs arrive in the store; the driver pulls them and drops what is gone
    mine = _drive(tmp_path / "worker", "d1")
    remote.upload(fs, root, mine, tmp_path / "worker")
    stale = Paths.at(driver).manifest("simulate", "d1")
    stale.parent.mkdir(parents=True)
    stale.write_text(json.dumps({"outputs": {"processed/simulated/d1.parquet": "h"}}))
    (driver / "processed/simulated/d1.parquet").write_text("old")
    remote.pull_outputs(Paths.at(driver), url, ["d1"])
    assert not stale.exists() and not (driver / "processed/simulated/d1.parquet").exists()
    for name in mine:
        assert (driver / name).read_bytes() == (tmp_path / "worker" / name).read_bytes()


def test_a_url_without_a_backend_is_one_clear_error():
    with pytest.raises(InputError, match="--store"):
        remote.filesystem("nosuchprotocol://bucket/x")


def test_a_store_task_names_the_given_commit_and_only_inside_its_own_thread(tmp_path, monkeypatch):
    """The scratch folder is no checkout: the pages' provenance names the commit the driver
    passed, for that task only (two threads of one worker keep theirs)."""
    import threading

    from pipeline.fleet import executor
    from pipeline.fleet.executor import DriveOutcome, DriveTask
    from pipeline.report import provenance

    url = (tmp_path / "store").as_uri()
    fs, root = remote.filesystem(url)
    fs.makedirs(f"{root}/raw/drives/d1", exist_ok=True)
    seen: dict[str, tuple] = {}
    started = threading.Barrier(2, timeout=10)

    def fake_run(config, paths, task, in_worker=True):
        started.wait()  # both tasks inside their block at once
        made = provenance.collect(paths.root, paths.params, [])
        seen[task.drive_id] = (made.git_commit, made.git_dirty, paths.root.name)
        return DriveOutcome(task.drive_id, "ok")

    monkeypatch.setattr(executor, "run_drive_task", fake_run)
    sources = {"d1": ("a" * 40, False), "d2": ("b" * 40, True)}
    threads = [
        threading.Thread(
            target=remote.run_store_task,
            args=(None, url, None, DriveTask(d, ()), True),
            kwargs={"source": source},
        )
        for d, source in sources.items()
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert {d: v[:2] for d, v in seen.items()} == sources
    assert all(v[2].startswith(f"fleet-{d}-") for d, v in seen.items())  # scratch folders
    # outside a task: the folder's own state, here none
    assert provenance.collect(tmp_path, tmp_path / "params.yaml", []).git_commit == (
        "not a git checkout"
    )
