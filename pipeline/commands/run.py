"""``run --drive ID``: every stage for one drive of ``params.yaml``, outside DVC.

Calibrations of all gauges are refitted first. Each stage runs in a process of its own
(forked from this one), so that the drive's peak memory is that of its largest stage rather
than the sum of what every stage leaves behind. Each stage process imports its own stage
module: a parent holding every stage's imports (matplotlib, statsmodels, polars: about 70 MB)
would put them into every stage's resident set, the largest one's included. Progress
goes to stderr as each stage ends (the stage's time, or ``skipped (unchanged)`` when its
inputs, code and params are those it last ran with); stdout gets the stage times and the
report's path at the end. A user error in a stage ends the run there, with its one line and
exit code 2, as if the stage had run in this process. Only drives listed in ``params.yaml``
are run: their outputs are the ones DVC tracks.
"""

from __future__ import annotations

import argparse
import importlib
import multiprocessing
import os
import sys
import time
import traceback

from pipeline import registry
from pipeline.config import load_config
from pipeline.fleet.executor import run_stage
from pipeline.paths import Paths
from pipeline.registry import PER_DRIVE_STAGES


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run all stages for one drive of params.yaml outside DVC",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--drive",
        required=True,
        metavar="ID",
        help="drive id: a folder in raw/drives listed in the drives of params.yaml",
    )
    parser.add_argument("--force", action="store_true", help="rerun unchanged stages too")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pipeline import progress
    from pipeline.commands._drives import check_listed_drive

    paths = Paths.at(args.root)
    config = load_config(paths.params)
    drive_id = check_listed_drive(config, paths, args.drive, "--drive")
    before = os.environ.get(progress.ENV)
    if args.quiet:
        os.environ[progress.ENV] = "0"
    try:
        _run(config, paths, drive_id, incremental=config.fleet.incremental and not args.force)
    finally:
        if before is None:
            os.environ.pop(progress.ENV, None)
        else:
            os.environ[progress.ENV] = before
    return 0


class StageProcessDied(RuntimeError):
    """A stage's process ended without a result (killed, out of memory, crashed)."""


def in_child(function, *args, records: list | None = None):
    """``function(*args)`` in a forked child process; its result, or its exception raised here.

    The child inherits this process's imports and state; its memory is returned to the system
    when it ends. An :class:`~pipeline.errors.InputError` comes back as itself (the CLI's one
    line and exit code 2); another exception comes back with the child's traceback as a note.
    The child's progress records (:func:`pipeline.progress.recorded`) are appended to
    ``records``.

    Raises
    ------
    StageProcessDied
        When the child ended without sending its result (killed, out of memory).
    """
    sys.stdout.flush()  # nothing buffered here is written twice, by the child too
    sys.stderr.flush()
    context = multiprocessing.get_context("fork")
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(sender, function, args))
    process.start()
    sender.close()
    try:
        message = receiver.recv()
    except EOFError:
        message = None
    finally:
        receiver.close()
        process.join()
    if message is None:
        code = process.exitcode
        why = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        raise StageProcessDied(f"{getattr(function, '__name__', function)}: process died ({why})")
    status, value, done = message
    if records is not None:
        records.extend(done)
    if status == "ok":
        return value
    raise value


def _child(sender, function, args) -> None:
    from pipeline import progress
    from pipeline.errors import InputError

    progress.recorded(clear=True)
    try:
        message = ("ok", function(*args), progress.recorded())
    except BaseException as error:  # everything goes back to the parent, which raises it
        if not isinstance(error, InputError):
            error.add_note(f"in the stage process:\n{traceback.format_exc()}")
        message = ("error", error, progress.recorded())
    try:
        sender.send(message)
    except Exception as error:  # an exception that cannot be pickled: its text
        text = f"{type(message[1]).__name__}: {message[1]} ({type(error).__name__}: {error})"
        sender.send(("error", RuntimeError(text), message[2]))
    sender.close()


def _drive_stage(config, paths: Paths, drive_id: str, stage: str, incremental: bool) -> None:
    """One stage of the drive (skipped when unchanged); its failure raised as in one process."""
    from pipeline.fleet.executor import DriveTask, raise_failures, run_drive_task

    task = DriveTask(drive_id, (stage,), incremental=incremental)
    raise_failures([run_drive_task(config, paths, task, in_worker=False)])


def _finish(stage: str, config, paths: Paths) -> None:
    """A stage's ``finish(config, paths)``, its module imported in the calling process."""
    importlib.import_module(registry.stage(stage).module).finish(config, paths)


def _preload() -> None:
    """Import here what every forked stage process uses (the executor and pyarrow's lazy
    modules), not the stage modules: each stage process imports only its own."""
    from pipeline.fleet.executor import LAZY_IMPORTS

    for name in ("pipeline.fleet.executor", *LAZY_IMPORTS):
        importlib.import_module(name)


def _run(config, paths: Paths, drive_id: str, incremental: bool) -> None:
    from pipeline import progress
    from pipeline.fleet import incremental as fresh

    _preload()
    records: list = []
    start = time.perf_counter()
    in_child(run_stage, "calibrate", config, paths, records=records)
    seconds = time.perf_counter() - start
    progress.stage_done("all gauges", "calibrate", seconds)
    records.append(("all gauges", "calibrate", seconds))
    # the drive's stages in order, each in its own process, skipped when unchanged
    for index, stage in enumerate(PER_DRIVE_STAGES):
        try:
            in_child(_drive_stage, config, paths, drive_id, stage, incremental, records=records)
        except StageProcessDied:
            # nothing partial or stale of this stage and the later ones remains
            fresh.clean_failed_drive(config, paths, drive_id, PER_DRIVE_STAGES[index:])
            raise
    for name in PER_DRIVE_STAGES:
        if registry.stage(name).finish:  # once after all drives (report: the calibration page)
            in_child(_finish, name, config, paths, records=records)
    for _, name, seconds in records:
        print(f"{name:<10} {'skipped (unchanged)' if seconds is None else f'{seconds:6.2f} s'}")
    print(f"report: {paths.drive_report_dir(drive_id) / 'index.html'}")
