"""Benchmark: the same synthetic fleet serially, on 2 local worker processes, on dask.

A temporary repository (the vehicles, calibrations and params of ``root``, with a light
analysis: sections of 50 m, the quarter car with point contact only) gets ``N_DRIVES``
synthetic drives (:func:`pipeline.fleet.synthetic.write_synthetic_fleet`). Each run starts from
the raw inputs alone in its own copy, fits the calibrations (not timed) and times
:func:`pipeline.fleet.executor.run_tasks` over every per-drive stage of every drive (forced):

- ``serial_s``: in this process, one drive after the other;
- ``local_s``: 2 local worker processes (the forkserver started before the calibrations, as
  the ``fleet`` command does);
- ``dask_s``: a ``dask.distributed.LocalCluster`` of 2 worker processes with one thread each,
  started beforehand (``dask_cluster_start_s``, not counted: a cluster outlives a run).

``parallel_efficiency`` = serial_s / (2 local_s), ``dask_parallel_efficiency`` = serial_s /
(2 dask_s); ``byte_identical`` is 1 when every file under processed/ and reports/ of both
parallel runs has the serial run's SHA-256. ``overhead_s_per_drive`` (local) and
``dask_overhead_s_per_drive`` come from ``TINY_DRIVES`` tiny drives through the ingest stage
alone on 2 workers: (2 wall - sum of the tasks' own times) / drives, the worker time per drive
spent outside the stages (process start, shipping the task and its outcome, waiting).

The machine may be shared: each run records the 1-minute load average before and after, and
``contention`` (the drives' summed times in the parallel run / in the serial run; 1 on an
idle machine with a core per worker). ``*_idle_estimate`` = efficiency x contention is the
efficiency expected had each drive taken its serial time, i.e. on an idle machine.
Every run is done once (each takes minutes on a shared machine); ``repeats`` is not used.
``quick``: 2 drives and 4 tiny ones, figures not comparable with the targets.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from pipeline import progress
from pipeline.errors import InputError

N_DRIVES = 6
QUICK_DRIVES = 2
SECTION_M = 150.0  # synthetic speed plan length per speed
TINY_DRIVES = 16
QUICK_TINY_DRIVES = 4
TINY_SECTION_M = 30.0
WORKERS = 2


def _params(source: Path, root: Path, drives: Sequence[str]) -> None:
    params = yaml.safe_load((source / "params.yaml").read_text(encoding="utf-8"))
    params["drives"] = list(drives) or ["none"]
    params["segmentation"]["section_length_m"] = 50.0
    params["simulation"] = {"models": ["quarter_car"], "tyre_models": ["point"]}
    params["comparison"]["reference_model"] = "quarter_car"
    params["fleet"] = {**params.get("fleet", {}), "workers": 1, "incremental": False}
    text = yaml.safe_dump(params, sort_keys=False)
    (root / "params.yaml").write_text(text, encoding="utf-8")


def fleet_repository(source: Path, root: Path, n_drives: int, section_m: float) -> list[str]:
    """A repository at ``root`` with ``source``'s inputs and ``n_drives`` synthetic drives."""
    from pipeline.fleet.synthetic import write_synthetic_fleet
    from pipeline.paths import Paths

    (root / "raw").mkdir(parents=True)
    for folder in ("vehicles", "calibration"):
        shutil.copytree(source / "raw" / folder, root / "raw" / folder)
    _params(source, root, [])
    specs = write_synthetic_fleet(Paths.at(root), n_drives, section_length_m=section_m)
    drives = [s.drive_id for s in specs]
    _params(source, root, drives)
    return drives


def output_hashes(root: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every file under processed/ and reports/."""
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for folder in ("processed", "reports")
        for p in sorted((root / folder).rglob("*"))
        if p.is_file()
    }


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def timed_run(
    base: Path,
    work: Path,
    stages: Sequence[str],
    *,
    workers: int = 1,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Copy ``base`` to ``work``, fit the calibrations, time the drives' ``stages``."""
    from pipeline.config import load_config
    from pipeline.fleet.executor import DriveTask, run_stage, run_tasks, start_workers
    from pipeline.paths import Paths

    shutil.copytree(base, work)
    paths = Paths.at(work)
    config = load_config(paths.params)
    start_workers(workers, scheduler)
    # the stages print what they wrote: not the bench's output
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        run_stage("calibrate", config, paths)
        tasks = [DriveTask(d, tuple(stages), incremental=False) for d in config.drives]
        load_before = _load()
        start = time.perf_counter()
        outcomes = run_tasks(config, paths, tasks, workers=workers, scheduler=scheduler)
        wall = time.perf_counter() - start
    failed = [o.line() for o in outcomes if o.status != "ok"]
    if failed:
        raise RuntimeError("fleet bench: " + "; ".join(failed))
    return {
        "wall_s": wall,
        "tasks_s": sum(o.seconds for o in outcomes),
        "drive_s": {o.drive_id: round(o.seconds, 3) for o in outcomes},
        "load_before": load_before,
        "load_after": _load(),
    }


def lpt_makespan(seconds: Sequence[float], workers: int) -> float:
    """Makespan of longest-first list scheduling of jobs of ``seconds`` on ``workers``."""
    finish = [0.0] * workers
    for job in sorted(seconds, reverse=True):
        finish[finish.index(min(finish))] += job
    return max(finish)


@contextlib.contextmanager
def _dask_cluster(workers: int):
    from distributed import LocalCluster

    start = time.perf_counter()
    with LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
    ) as cluster:
        yield cluster, time.perf_counter() - start


def _overhead(run: dict[str, Any], n: int, workers: int) -> float:
    return (workers * run["wall_s"] - run["tasks_s"]) / n


def run(repeats: int = 3, quick: bool = False, root: Path | str | None = None) -> dict[str, Any]:
    """Measure the fleet executor's parallel efficiency and overhead; a JSON-able summary."""
    from pipeline.registry import PER_DRIVE_STAGES

    source = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    if not (source / "params.yaml").is_file():
        raise InputError(str(source), "", "a repository root with params.yaml (--root)", "none")
    n_drives = QUICK_DRIVES if quick else N_DRIVES
    n_tiny = QUICK_TINY_DRIVES if quick else TINY_DRIVES
    result: dict[str, Any] = {
        "case": "fleet",
        "quick": quick,
        "workers": WORKERS,
        "drives": n_drives,
        "tiny_drives": n_tiny,
        "cpu_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
    }
    runs: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-fleet-") as folder, progress.quiet():
        work = Path(folder)
        fleet_repository(source, work / "base", n_drives, SECTION_M)
        fleet_repository(source, work / "tiny", n_tiny, TINY_SECTION_M)
        runs["serial"] = timed_run(work / "base", work / "serial", PER_DRIVE_STAGES)
        expected = output_hashes(work / "serial")
        runs["local"] = timed_run(work / "base", work / "local", PER_DRIVE_STAGES, workers=WORKERS)
        identical = output_hashes(work / "local") == expected
        runs["tiny_local"] = timed_run(
            work / "tiny", work / "tiny-local", ("ingest",), workers=WORKERS
        )
        try:
            with _dask_cluster(WORKERS) as (cluster, cluster_s):
                address = cluster.scheduler_address
                runs["dask"] = timed_run(
                    work / "base", work / "dask", PER_DRIVE_STAGES, scheduler=address
                )
                runs["tiny_dask"] = timed_run(
                    work / "tiny", work / "tiny-dask", ("ingest",), scheduler=address
                )
            result["dask_cluster_start_s"] = cluster_s
            dask_identical = output_hashes(work / "dask") == expected
        except ImportError:
            result["dask"] = "skipped: dask.distributed not installed"
            dask_identical = True
        result["files_compared"] = len(expected)
    serial = runs["serial"]["wall_s"]
    result["serial_s"] = serial
    result["local_s"] = runs["local"]["wall_s"]
    result["parallel_efficiency"] = serial / (WORKERS * runs["local"]["wall_s"])
    result["contention"] = runs["local"]["tasks_s"] / runs["serial"]["tasks_s"]
    result["parallel_efficiency_idle_estimate"] = (
        result["parallel_efficiency"] * result["contention"]
    )
    result["overhead_s_per_drive"] = _overhead(runs["tiny_local"], n_tiny, WORKERS)
    serial_drives = list(runs["serial"]["drive_s"].values())
    result["schedule_bound_efficiency"] = sum(serial_drives) / (
        WORKERS * lpt_makespan(serial_drives, WORKERS)
    )
    if "dask" in runs:
        result["dask_s"] = runs["dask"]["wall_s"]
        result["dask_parallel_efficiency"] = serial / (WORKERS * runs["dask"]["wall_s"])
        result["dask_contention"] = runs["dask"]["tasks_s"] / runs["serial"]["tasks_s"]
        result["dask_parallel_efficiency_idle_estimate"] = (
            result["dask_parallel_efficiency"] * result["dask_contention"]
        )
        result["dask_overhead_s_per_drive"] = _overhead(runs["tiny_dask"], n_tiny, WORKERS)
    result["local_identical"] = identical
    result["dask_identical"] = dask_identical
    result["byte_identical"] = int(identical and dask_identical)
    result["runs"] = runs
    return result
