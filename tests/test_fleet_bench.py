"""The fleet bench's arithmetic and the executor's longest-first order (quick, no fleet run)."""

from __future__ import annotations

import itertools

from pipeline.bench.case_fleet import lpt_makespan
from pipeline.fleet.executor import DriveTask, longest_first
from pipeline.paths import Paths


def _best_makespan(seconds, workers):
    """Brute force over every assignment of jobs to workers."""
    best = float("inf")
    for assignment in itertools.product(range(workers), repeat=len(seconds)):
        loads = [0.0] * workers
        for job, worker in zip(seconds, assignment, strict=True):
            loads[worker] += job
        best = min(best, max(loads))
    return best


def test_lpt_makespan_is_within_graham_bound_of_the_optimum():
    jobs = [7.0, 5.0, 4.0, 4.0, 3.0, 3.0, 2.0]
    assert lpt_makespan(jobs, 1) == sum(jobs)
    for workers in (2, 3):
        best = _best_makespan(jobs, workers)
        assert best <= lpt_makespan(jobs, workers) <= (4 / 3 - 1 / (3 * workers)) * best
    # the classic example where longest-first is not optimal: 3 workers, optimum 9, LPT 11
    assert lpt_makespan([5, 5, 4, 4, 3, 3, 3], 3) == 11
    assert _best_makespan([5, 5, 4, 4, 3, 3, 3], 3) == 9


def test_longest_first_orders_by_raw_bytes_and_keeps_ties_and_missing_drives(tmp_path):
    paths = Paths.at(tmp_path)
    sizes = {"a": 10, "b": 300, "c": 10, "d": 50}
    for drive, size in sizes.items():
        (paths.drive_dir(drive) / "sub").mkdir(parents=True)
        (paths.drive_dir(drive) / "sub" / "strain.csv").write_bytes(b"x" * size)
    tasks = [DriveTask(d, ("ingest",)) for d in [*sizes, "missing"]]
    order = longest_first(paths, tasks)
    assert [tasks[i].drive_id for i in order] == ["b", "d", "a", "c", "missing"]
