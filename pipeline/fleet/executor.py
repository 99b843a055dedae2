"""Run drive tasks serially, on local worker processes, or on a dask.distributed cluster.

A :class:`DriveTask` is one drive and the per-drive stages to run for it, in order, inside one
worker; each stage is skipped when its manifest shows nothing changed
(:mod:`pipeline.fleet.incremental`). Every drive's outputs are its own files, written
atomically, so the result does not depend on the number of workers or on the order in which
drives finish.

Workers:

- ``workers == 1`` and no scheduler: in this process, one drive after the other;
- ``workers > 1``: one fresh process per drive task (forked from a ``forkserver`` that has the
  stage modules imported), at most ``workers`` at a time; memory per worker is that of one
  drive, and returned to the system when its task ends;
- ``scheduler``: tasks submitted to the dask.distributed scheduler at that address (the
  workers must see the same repository path); every worker imports the stage modules once
  when it joins (:class:`pipeline.fleet.dask_plugin.ImportStages`), not inside the first
  drive's task.

Drives are started longest first (by the size of their raw files), so that a long drive does
not start last and leave the other workers idle at the end (longest-processing-time-first
scheduling: a makespan within 4/3 of the best possible).

A worker that dies (killed, out of memory, segfault) while working on a drive: the drive's
outputs of the stage it was in and of every later stage are deleted (temporaries too), and the
drive is retried ``retries`` times, then reported failed; the other drives carry on. A Python
exception inside a stage is not retried (it would fail again): the drive is reported failed.
"""

from __future__ import annotations

import contextlib
import importlib
import multiprocessing
import os
import resource
import sys
import time
import traceback
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from multiprocessing.connection import wait

from pipeline import progress, registry
from pipeline.config import PipelineConfig
from pipeline.errors import InputError
from pipeline.fleet import incremental
from pipeline.paths import Paths


@dataclass(frozen=True)
class DriveTask:
    """One drive and the per-drive stages to run for it, in order."""

    drive_id: str
    stages: tuple[str, ...]
    incremental: bool = True


@dataclass(frozen=True)
class DriveOutcome:
    """What happened to one drive task.

    ``status`` is ``"ok"`` or ``"failed"``; ``error_kind`` is ``""``, ``"input"`` (a user error,
    ``input_error`` holds its fields), ``"exception"`` or ``"worker died"``.
    ``peak_rss_MB`` is the peak resident memory of the worker process that ran the drive.
    """

    drive_id: str
    status: str
    attempts: int = 1
    ran: tuple[str, ...] = ()
    skipped: tuple[str, ...] = ()
    failed_stage: str = ""
    error_kind: str = ""
    error: str = ""
    input_error: tuple[str, ...] | None = None
    traceback: str = ""
    seconds: float = 0.0
    peak_rss_MB: float = float("nan")
    exception: BaseException | None = field(default=None, compare=False, repr=False)

    def line(self) -> str:
        """One line for the terminal."""
        if self.status == "ok":
            return (
                f"{self.drive_id}: ok in {self.seconds:.1f} s, ran {len(self.ran)}, "
                f"skipped {len(self.skipped)} (unchanged), peak {self.peak_rss_MB:.0f} MB"
            )
        where = f" at stage {self.failed_stage}" if self.failed_stage else ""
        tries = f" after {self.attempts} attempts" if self.attempts > 1 else ""
        return f"{self.drive_id}: FAILED{where}{tries}: {self.error_kind}: {self.error}"

    def summary(self) -> dict:
        """A JSON-friendly mapping (no traceback, no exception object)."""
        keys = ("drive_id", "status", "attempts", "ran", "skipped", "failed_stage")
        keys += ("error_kind", "error", "seconds", "peak_rss_MB")
        return {k: (list(v) if isinstance(v := getattr(self, k), tuple) else v) for k in keys}


class FleetFailure(RuntimeError):
    """Some drives failed; the message has one line per failed drive."""

    def __init__(self, outcomes: Sequence[DriveOutcome]):
        self.outcomes = tuple(outcomes)
        super().__init__("\n".join(o.line() for o in outcomes))


def _peak_rss_MB() -> float:
    # ru_maxrss is in KiB on Linux
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_drive_task(
    config: PipelineConfig, paths: Paths, task: DriveTask, in_worker: bool = True
) -> DriveOutcome:
    """Run ``task``'s stages for its drive, skipping fresh ones; never raises.

    Runs in a worker (or in this process when ``in_worker`` is False: then a stage's exception
    object is kept for re-raising with its traceback).
    """
    start = time.perf_counter()
    ran: list[str] = []
    skipped: list[str] = []
    stage = ""
    try:
        for stage in task.stages:
            began = time.perf_counter()
            expected = incremental.expected_record(config, paths, stage, task.drive_id)
            if task.incremental and incremental.is_fresh(paths, stage, task.drive_id, expected):
                skipped.append(stage)
                progress.stage_done(task.drive_id, stage, None)
                continue
            module = importlib.import_module(registry.stage(stage).module)
            before = incremental.drive_files(paths, task.drive_id)
            module.run_drive(config, paths, task.drive_id)
            incremental.write_record(paths, stage, task.drive_id, expected, before)
            ran.append(stage)
            progress.stage_done(task.drive_id, stage, time.perf_counter() - began)
    except InputError as error:
        return DriveOutcome(
            task.drive_id,
            "failed",
            ran=tuple(ran),
            skipped=tuple(skipped),
            failed_stage=stage,
            error_kind="input",
            error=str(error),
            input_error=error.fields(),
            seconds=time.perf_counter() - start,
            peak_rss_MB=_peak_rss_MB(),
            exception=None if in_worker else error,
        )
    except Exception as error:  # reported per drive; the others carry on
        return DriveOutcome(
            task.drive_id,
            "failed",
            ran=tuple(ran),
            skipped=tuple(skipped),
            failed_stage=stage,
            error_kind="exception",
            error=f"{type(error).__name__}: {error}",
            traceback=traceback.format_exc(),
            seconds=time.perf_counter() - start,
            peak_rss_MB=_peak_rss_MB(),
            exception=None if in_worker else error,
        )
    return DriveOutcome(
        task.drive_id,
        "ok",
        ran=tuple(ran),
        skipped=tuple(skipped),
        seconds=time.perf_counter() - start,
        peak_rss_MB=_peak_rss_MB(),
    )


@dataclass(frozen=True)
class Store:
    """Where the drives' inputs and outputs are when the workers share no filesystem: an
    fsspec URL with the repository's layout and its storage options
    (:mod:`pipeline.fleet.remote`)."""

    url: str
    options: tuple[tuple[str, object], ...] = ()
    #: the driver's params.yaml bytes, written into each worker's scratch repository (the
    #: pages' provenance hashes it); filled in by :func:`run_tasks`
    params: bytes = b""
    #: the driver's git commit and uncommitted-changes flag, for the provenance of the pages
    #: the workers make (their scratch folders are no checkout); filled in by :func:`run_tasks`
    git_commit: str = ""
    git_dirty: bool | None = None

    def storage_options(self) -> dict:
        return dict(self.options)


def task_cost(paths: Paths, drive_id: str, store: Store | None = None) -> int:
    """The size in bytes of the drive's raw files: its work's expected cost, for ordering."""
    try:
        if store is not None:
            from pipeline.fleet.remote import raw_size

            return raw_size(store.url, store.storage_options(), drive_id)
        folder = paths.drive_dir(drive_id)
        return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
    except (OSError, InputError):  # a missing or bad drive fails in its task, quickly
        return 0


def longest_first(
    paths: Paths, tasks: Sequence[DriveTask], store: Store | None = None
) -> list[int]:
    """Indices of ``tasks``, the largest drive first (ties: in the given order)."""
    costs = [task_cost(paths, t.drive_id, store) for t in tasks]
    return sorted(range(len(tasks)), key=lambda i: (-costs[i], i))


def work(
    config: PipelineConfig,
    paths: Paths | None,
    store: Store | None,
    task: DriveTask,
    in_worker: bool = True,
) -> DriveOutcome:
    """One task, on the repository at ``paths`` or (``paths`` None) against ``store``."""
    if store is None:
        return run_drive_task(config, paths, task, in_worker=in_worker)
    from pipeline.fleet.remote import run_store_task

    return run_store_task(
        config,
        store.url,
        store.storage_options(),
        task,
        in_worker,
        params=store.params,
        source=(store.git_commit or None, store.git_dirty),
    )


def _died(
    config: PipelineConfig,
    paths: Paths,
    task: DriveTask,
    attempt: int,
    why: str,
    seconds: float,
    store: Store | None = None,
) -> DriveOutcome:
    # with a store the worker's scratch folder went with it, and the store is written only
    # after the drive's stages ended (manifests last): nothing partial to clean
    stage = None
    if store is None:
        stage = incremental.clean_failed_drive(config, paths, task.drive_id, task.stages)
    return DriveOutcome(
        task.drive_id,
        "failed",
        attempts=attempt,
        failed_stage=stage or "",
        error_kind="worker died",
        error=why,
        seconds=seconds,
    )


def run_tasks(
    config: PipelineConfig,
    paths: Paths,
    tasks: Sequence[DriveTask],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    retries: int = 1,
    store: Store | None = None,
    preload: Sequence[str] | None = None,
) -> list[DriveOutcome]:
    """Run every task; return their outcomes in the order of ``tasks``.

    With ``store``, workers read the drives' inputs from it and write their outputs to it
    (:mod:`pipeline.fleet.remote`); ``paths`` is then this process's repository only.
    ``workers`` 0: one per usable core (:func:`usable_cores`). ``preload``: the modules the
    local workers' forkserver imports (default :func:`stage_modules`, every stage's).

    Raises
    ------
    InputError
        When ``workers`` is not an integer >= 0.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise InputError("fleet", "workers", "an integer >= 0 (0: one per core)", repr(workers))
    workers = workers or usable_cores()
    if store is not None and not store.params and paths.params.is_file():
        store = replace(store, params=paths.params.read_bytes())
    if store is not None and not store.git_commit:
        from pipeline.report.provenance import git_state

        commit, dirty = git_state(paths.root)
        if commit:
            store = replace(store, git_commit=commit, git_dirty=dirty)
    if scheduler:
        return _run_dask(config, paths, tasks, scheduler, retries, store)
    if workers == 1 or len(tasks) <= 1:
        local = None if store else paths
        return [work(config, local, store, t, in_worker=False) for t in tasks]
    return _run_local(config, paths, tasks, min(workers, len(tasks)), retries, store, preload)


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity where the system tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


# local processes --------------------------------------------------------------------------
def _child(
    config: PipelineConfig, paths: Paths | None, store: Store | None, task: DriveTask, conn
) -> None:
    # stages print progress; a worker's goes to stderr so that stdout stays the command's
    with contextlib.redirect_stdout(sys.stderr):
        outcome = work(config, paths, store, task)
    conn.send(outcome)
    conn.close()


#: Imported by the stages only when they first read or write a table: preloaded too, so that
#: a fresh worker process per drive does not pay for them again.
LAZY_IMPORTS: tuple[str, ...] = ("pyarrow.dataset", "pyarrow.pandas_compat")


def stage_modules() -> list[str]:
    """Modules a worker imports before its first task: the executor, every per-drive stage
    and the stages' lazy imports (forkserver preload, dask plugin, ``run --drive``'s parent)."""
    stages = [registry.stage(s).module for s in registry.PER_DRIVE_STAGES]
    return ["pipeline.fleet.executor", *stages, *LAZY_IMPORTS]


def _context(preload: Sequence[str] | None = None):
    context = multiprocessing.get_context("forkserver")
    # only before the forkserver starts (once per process) does the preload list count
    context.set_forkserver_preload(list(stage_modules() if preload is None else preload))
    return context


def start_workers(workers: int = 2, scheduler: str | None = None) -> None:
    """Start the local worker machinery now, so that it gets ready while this process works.

    For ``workers > 1`` without a scheduler, the forkserver is started: it imports the stage
    modules (a few seconds) in its own process, e.g. while the calibrations are fitted here.
    Does nothing otherwise.
    """
    if workers > 1 and not scheduler:
        _context()
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _run_local(
    config: PipelineConfig,
    paths: Paths,
    tasks: Sequence[DriveTask],
    workers: int,
    retries: int,
    store: Store | None = None,
    preload: Sequence[str] | None = None,
) -> list[DriveOutcome]:
    context = _context(preload)
    outcomes: dict[int, DriveOutcome] = {}
    pending = deque((i, tasks[i], 1) for i in longest_first(paths, tasks, store))
    local = None if store else paths
    running: dict[int, tuple] = {}  # sentinel -> (process, conn, index, task, attempt, start)
    while pending or running:
        while pending and len(running) < workers:
            index, task, attempt = pending.popleft()
            receiver, sender = context.Pipe(duplex=False)
            process = context.Process(
                target=_child,
                args=(config, local, store, task, sender),
                name=f"drive-{task.drive_id}",
            )
            process.start()
            sender.close()
            running[process.sentinel] = (process, receiver, index, task, attempt, time.time())
        received: dict[int, DriveOutcome] = {}
        ready = wait([*running, *(entry[1] for entry in running.values())])
        for sentinel, (process, receiver, index, task, attempt, start) in list(running.items()):
            if receiver in ready or sentinel in ready:
                if receiver.poll():
                    try:
                        received[sentinel] = receiver.recv()
                    except EOFError:
                        pass
            if sentinel not in ready and sentinel not in received:
                continue
            process.join()
            receiver.close()
            del running[sentinel]
            outcome = received.get(sentinel)
            if outcome is not None:
                outcomes[index] = replace(outcome, attempts=attempt)
                continue
            code = process.exitcode
            why = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            seconds = time.time() - start
            failed = _died(config, paths, task, attempt, f"worker {why}", seconds, store)
            if attempt <= retries:
                pending.append((index, task, attempt + 1))
            else:
                outcomes[index] = failed
    return [outcomes[i] for i in range(len(tasks))]


# dask.distributed -------------------------------------------------------------------------
def _run_dask(
    config: PipelineConfig,
    paths: Paths,
    tasks: Sequence[DriveTask],
    scheduler: str,
    retries: int,
    store: Store | None = None,
) -> list[DriveOutcome]:
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError(
            "--scheduler",
            "",
            "dask.distributed installed (pip install 'dask[distributed]')",
            "no module distributed",
        ) from None
    outcomes: dict[int, DriveOutcome] = {}
    order = longest_first(paths, tasks, store)
    local = None if store else paths  # with a store, no path of this machine is sent
    with Client(scheduler) as client:
        from pipeline.fleet.dask_plugin import ImportStages

        client.register_plugin(ImportStages(stage_modules()), name=ImportStages.name)
        meta = {}
        submitted = []  # holding the futures keeps their results on the cluster
        for rank, index in enumerate(order):
            task = tasks[index]
            # a higher priority runs first: the longest drive gets len(tasks)
            future = client.submit(
                work, config, local, store, task, pure=False, priority=len(tasks) - rank
            )
            meta[future.key] = (index, task, 1, time.time())
            submitted.append(future)
        queue = as_completed(submitted)
        for future in queue:
            index, task, attempt, start = meta[future.key]
            if future.status == "finished":
                outcomes[index] = replace(future.result(), attempts=attempt)
                continue
            error = future.exception()
            why = f"{type(error).__name__}: {error}"
            failed = _died(config, paths, task, attempt, why, time.time() - start, store)
            if attempt <= retries:
                retry = client.submit(
                    work, config, local, store, task, pure=False, priority=len(tasks) + 1
                )
                meta[retry.key] = (index, task, attempt + 1, time.time())
                submitted.append(retry)
                queue.add(retry)
            else:
                outcomes[index] = failed
    return [outcomes[i] for i in range(len(tasks))]


def raise_failures(outcomes: Sequence[DriveOutcome]) -> None:
    """Raise for the failed drives among ``outcomes``: the first drive's exception when it ran
    in this process, an InputError when it was a user error, else :class:`FleetFailure`."""
    failed = [o for o in outcomes if o.status != "ok"]
    if not failed:
        return
    first = failed[0]
    if first.exception is not None:
        raise first.exception
    if first.input_error is not None:
        raise InputError(*first.input_error)
    raise FleetFailure(failed)


# one stage over drives -------------------------------------------------------------------
def _stage_workers(
    name: str, config: PipelineConfig, paths: Paths, tasks: Sequence[DriveTask]
) -> int:
    """Worker processes for one stage's drives: ``fleet.workers`` (0: one per core), but no
    more than the drives with work to do (1, in this process, when at most one has: no
    worker process is started to find a drive unchanged)."""
    workers = config.fleet.workers
    if isinstance(workers, int) and not isinstance(workers, bool) and workers >= 0:
        workers = workers or usable_cores()
    else:
        return workers  # run_tasks refuses it
    if workers <= 1 or len(tasks) <= 1:
        return 1
    stale = 0
    for task in tasks:
        if not task.incremental:
            stale += 1
            continue
        try:
            expected = incremental.expected_record(config, paths, name, task.drive_id)
            stale += not incremental.is_fresh(paths, name, task.drive_id, expected)
        except Exception:  # a broken drive fails in its task, with its own error
            stale += 1
    return max(1, min(workers, stale))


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
    FleetFailure
        When a drive failed otherwise (its exception is re-raised when it ran in this
        process).
    """
    entry = registry.stage(name)
    drives = tuple(drive_ids or config.drives)
    if name == "calibrate":
        # calibrations are per gauge, not per drive: every gauge is fitted
        importlib.import_module(entry.module).run(paths, config.calibration)
    elif entry.per_drive:
        # the stage's module (and its heavy imports) is imported by the first drive that is
        # not fresh (run_drive_task), not before the manifests are checked
        tasks = [DriveTask(d, (name,), incremental=config.fleet.incremental) for d in drives]
        outcomes = run_tasks(
            config,
            paths,
            tasks,
            workers=_stage_workers(name, config, paths, tasks),
            retries=config.fleet.retries,
            preload=["pipeline.fleet.executor", entry.module, *LAZY_IMPORTS],
        )
        if drive_ids is None:
            incremental.prune_stale(paths, name, drives)
        raise_failures(outcomes)
        if entry.finish:
            importlib.import_module(entry.module).finish(config, paths)
    else:
        importlib.import_module(entry.module).run(config, paths, drives)
