"""How many worker processes a DVC stage starts: ``fleet.workers`` (0: one per core), never
more than the drives with work to do, none to find drives unchanged."""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.config import config_from
from pipeline.errors import InputError
from pipeline.fleet import executor, incremental
from pipeline.fleet.executor import DriveTask
from pipeline.paths import Paths

DRIVES = ("d-a", "d-b", "d-c")


def _config(workers: int):
    config = config_from({"drives": list(DRIVES)}, "test")
    return dataclasses.replace(config, fleet=dataclasses.replace(config.fleet, workers=workers))


@pytest.fixture
def fresh(monkeypatch):
    """Drive -> whether its manifest is fresh (the test sets it)."""
    state = dict.fromkeys(DRIVES, True)
    monkeypatch.setattr(incremental, "expected_record", lambda config, paths, s, d: {"d": d})
    monkeypatch.setattr(incremental, "is_fresh", lambda paths, s, d, expected: state[d])
    return state


@pytest.mark.parametrize(
    ("workers", "stale", "cores", "expected"),
    [
        (2, (), 2, 1),  # nothing to do: no worker process
        (2, ("d-b",), 2, 1),  # one drive: in the stage's own process
        (2, ("d-a", "d-c"), 2, 2),
        (2, DRIVES, 2, 2),
        (8, DRIVES, 2, 3),  # no more workers than drives with work
        (0, DRIVES, 2, 2),  # 0: one per usable core
        (0, DRIVES, 1, 1),
        (1, DRIVES, 4, 1),
    ],
)
def test_a_stage_starts_workers_only_for_drives_with_work(
    fresh, monkeypatch, tmp_path, workers, stale, cores, expected
):
    monkeypatch.setattr(executor, "usable_cores", lambda: cores)
    for drive in stale:
        fresh[drive] = False
    tasks = [DriveTask(d, ("roughness",)) for d in DRIVES]
    paths = Paths.at(tmp_path)
    assert executor._stage_workers("roughness", _config(workers), paths, tasks) == expected
    # a forced run (incremental off) has work for every drive
    forced = [dataclasses.replace(t, incremental=False) for t in tasks]
    assert executor._stage_workers("roughness", _config(workers), paths, forced) == min(
        workers or cores, len(DRIVES)
    )


def test_unchanged_drives_start_no_worker_and_import_no_stage(fresh, monkeypatch, tmp_path):
    import sys

    def no_workers(*args, **kwargs):
        raise AssertionError("a worker process was started for unchanged drives")

    monkeypatch.setattr(executor, "_run_local", no_workers)
    monkeypatch.delitem(sys.modules, "pipeline.stages.roughness", raising=False)
    executor.run_stage("roughness", _config(2), Paths.at(tmp_path), list(DRIVES))
    assert "pipeline.stages.roughness" not in sys.modules


@pytest.mark.parametrize("workers", [-1, True, 1.5, "2"])
def test_workers_must_be_a_count_or_zero(workers, tmp_path):
    with pytest.raises(InputError, match="0: one per core"):
        executor.run_tasks(_config(1), Paths.at(tmp_path), [], workers=workers)


def test_usable_cores_is_at_least_one():
    assert executor.usable_cores() >= 1
