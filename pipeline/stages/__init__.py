"""One module per DVC stage: read inputs, call compute, write outputs. The only glue.

A per-drive stage module has ``run_drive(config, paths, drive_id)`` (and optionally
``finish(config, paths)``, run once after all drives); ``calibrate`` works per gauge and
``fleet`` across drives, each with its own ``run``. The stages run in the order of
:data:`STAGE_ORDER`, the topological order of ``dvc.yaml``.

Per-drive work fans out through :mod:`pipeline.fleet.executor` (``fleet.workers`` processes)
and is skipped for a drive whose inputs, code and params are unchanged
(:mod:`pipeline.fleet.incremental`, ``fleet.incremental``).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence

from pipeline.config import PipelineConfig
from pipeline.paths import Paths

STAGE_ORDER: tuple[str, ...] = (
    "ingest",
    "calibrate",
    "loads",
    "smooth",
    "segment",
    "identify",
    "roughness",
    "road_estimate",
    "simulate",
    "compare",
    "report",
    "fleet",
)

#: Stages whose work is per drive (the rest work on all gauges or across drives).
PER_DRIVE_STAGES: tuple[str, ...] = (
    "ingest",
    "loads",
    "smooth",
    "segment",
    "identify",
    "roughness",
    "road_estimate",
    "simulate",
    "compare",
    "report",
)


def run_stage(
    name: str, config: PipelineConfig, paths: Paths, drive_ids: Sequence[str] | None = None
) -> None:
    """Run stage ``name`` for ``drive_ids`` (default: every drive in ``config``).

    A per-drive stage runs its drives on ``config.fleet.workers`` processes; every drive is
    attempted even when one fails. Without ``drive_ids`` (the DVC stage) the outputs of drives
    no longer in ``config`` are removed, since ``persist: true`` outs are not emptied by DVC.

    Raises
    ------
    InputError
        The first drive's user error, after all drives were attempted.
    pipeline.fleet.executor.FleetFailure
        When a drive failed otherwise (its exception is re-raised when it ran in this
        process).
    """
    if name not in STAGE_ORDER:
        raise KeyError(name)
    module = importlib.import_module(f"pipeline.stages.{name}")
    drives = tuple(drive_ids or config.drives)
    if name == "calibrate":
        # calibrations are per gauge, not per drive: every gauge is fitted
        module.run(paths, config.calibration)
    elif name in PER_DRIVE_STAGES:
        from pipeline.fleet.executor import DriveTask, raise_failures, run_tasks
        from pipeline.fleet.incremental import prune_stale

        tasks = [DriveTask(d, (name,), incremental=config.fleet.incremental) for d in drives]
        outcomes = run_tasks(
            config, paths, tasks, workers=config.fleet.workers, retries=config.fleet.retries
        )
        if drive_ids is None:
            prune_stale(paths, name, drives)
        raise_failures(outcomes)
        if hasattr(module, "finish"):
            module.finish(config, paths)
    else:
        module.run(config, paths, drives)
