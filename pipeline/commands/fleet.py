"""``fleet``: every drive's per-drive stages in parallel, then the fleet report.

Calibrations are fitted first (in this process); then each drive runs ingest through report
in one worker (local processes by default, a dask.distributed cluster with ``--scheduler``),
skipping stages whose inputs, code and params did not change; then the calibration page and
the fleet report over the drives that succeeded. Results do not depend on ``--workers``.
A drive whose worker died is retried once (``fleet.retries``), then reported failed on one
line (with ``--json``: in the JSON, a user error with its fields); the other drives finish.
With ``--store URL`` (an fsspec URL: ``s3://bucket/prefix``, ``file:///path``) the workers
share no folder with this process: each reads its drive's raw files, vehicle, calibrations and
earlier outputs from the store and writes its outputs there; this process fits and uploads the
calibrations, then downloads the drives' outputs for the fleet page (``--push-raw`` first
uploads the local raw folders of the drives). Progress goes to stderr as each drive's stage
ends (the stage's time, or skipped when unchanged). Exit code 0, 1 when a drive failed, 2 for
a user error.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time

from pipeline import progress
from pipeline.config import load_config
from pipeline.errors import InputError
from pipeline.paths import Paths


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "fleet",
        help="all drives in parallel (local processes or a dask cluster), then the fleet report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="worker processes, 0: one per core (default: fleet.workers)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="dask.distributed scheduler address, e.g. tcp://h:8786",
    )
    parser.add_argument(
        "--drives",
        nargs="+",
        default=None,
        metavar="ID",
        help="drive ids, folders of raw/drives (default: the drives of params.yaml)",
    )
    parser.add_argument(
        "--all", action="store_true", help="every drive folder in raw/drives instead"
    )
    parser.add_argument(
        "--store",
        default=None,
        metavar="URL",
        help="inputs and outputs in this fsspec store (s3://bucket/prefix, file:///path)",
    )
    parser.add_argument(
        "--storage-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an fsspec storage option of --store (e.g. endpoint_url=http://host:9000)",
    )
    parser.add_argument(
        "--push-raw", action="store_true", help="upload the drives' local raw folders to --store"
    )
    parser.add_argument("--force", action="store_true", help="recompute unchanged work too")
    parser.add_argument(
        "--synthesize",
        type=int,
        default=None,
        metavar="N",
        help="first write a synthetic fleet of N drives (fleet-000...) into raw/, then run it",
    )
    parser.add_argument(
        "--section-length-m",
        type=float,
        default=250.0,
        metavar="M",
        help="section length of synthesized drives (default 250 m)",
    )
    parser.add_argument("--json", action="store_true", help="print the outcome as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=run)


def _drive_ids(args: argparse.Namespace, paths: Paths, config) -> list[str]:
    from pipeline.commands._drives import check_drive_folders, check_listed_drives

    if args.all:
        if not paths.raw_drives.is_dir():
            raise InputError(str(paths.raw_drives), "", "a folder of drives", "none")
        drives = sorted(p.name for p in paths.raw_drives.iterdir() if p.is_dir())
    elif args.drives:
        drives = list(dict.fromkeys(args.drives))
    elif args.store and not args.push_raw:
        return list(config.drives)  # in the store, not here: a missing one fails in its task
    else:
        return list(check_listed_drives(config, paths))
    if not args.store or args.push_raw:
        check_drive_folders(paths, drives, "--all" if args.all else "--drives")
    return drives


def _store(args: argparse.Namespace):
    """The ``--store`` as an executor Store (None without it)."""
    if not args.store:
        return None
    from pipeline.fleet.executor import Store

    options = []
    for item in args.storage_option:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError("--storage-option", item, "KEY=VALUE", repr(item))
        options.append((key, value))
    return Store(args.store, tuple(options))


def run(args: argparse.Namespace) -> int:
    paths = Paths.at(args.root)
    config = load_config(paths.params)
    workers = config.fleet.workers if args.workers is None else args.workers
    if workers < 1:  # before any work is done
        raise InputError("--workers", "", "an integer >= 1", str(workers))
    if args.synthesize is not None:
        from pipeline.fleet.synthetic import write_synthetic_fleet

        if args.synthesize < 1 or not args.section_length_m > 0:
            raise InputError(
                "--synthesize",
                "",
                "N >= 1 and a positive --section-length-m",
                f"{args.synthesize} and {args.section_length_m:g}",
            )
        specs = write_synthetic_fleet(
            paths, args.synthesize, section_length_m=args.section_length_m
        )
        if not args.drives and not args.all:
            args.drives = [s.drive_id for s in specs]
    drives = _drive_ids(args, paths, config)
    # with --json, stdout is the JSON alone: the stages' progress lines go to stderr
    with contextlib.ExitStack() as stack:
        if args.json:
            stack.enter_context(contextlib.redirect_stdout(sys.stderr))
        if args.quiet:
            stack.enter_context(progress.quiet())
        outcomes, report, seconds = _work(args, paths, config, drives, workers)
    ok = [o.drive_id for o in outcomes if o.status == "ok"]
    failed = [o for o in outcomes if o.status != "ok"]
    if args.json:
        summary = {
            "workers": workers,
            "backend": "dask" if args.scheduler else ("local" if workers > 1 else "serial"),
            "store": args.store,
            "drives": [_summary(o) for o in outcomes],
            "n_ok": len(ok),
            "n_failed": len(failed),
            "drives_s": seconds[0],
            "total_s": seconds[1],
            "fleet_report": report,
        }
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        for outcome in outcomes:
            if outcome.status == "ok":
                print(outcome.line())
        print(f"{len(ok)} of {len(outcomes)} drives ok in {seconds[1]:.1f} s ({workers} workers)")
    if not args.json:  # with --json the failures are in the JSON, stderr is progress only
        for outcome in failed:
            print(f"error: {outcome.line()}", file=sys.stderr)
    if not failed:
        return 0
    return 2 if all(o.error_kind == "input" for o in failed) else 1


def _summary(outcome) -> dict:
    """A drive's outcome as JSON; a user error also as its fields (``input_error``)."""
    summary = outcome.summary()
    if outcome.input_error is not None:
        summary["input_error"] = InputError(*outcome.input_error).as_dict()
    return summary


def _work(args, paths: Paths, config, drives: list[str], workers: int):
    from pipeline.fleet.executor import DriveTask, run_stage, run_tasks, start_workers
    from pipeline.registry import PER_DRIVE_STAGES

    start = time.perf_counter()
    store = _store(args)
    start_workers(workers, args.scheduler)  # gets ready while the calibrations are fitted
    run_stage("calibrate", config, paths)
    progress.stage_done("all gauges", "calibrate", time.perf_counter() - start)
    if store is not None:
        from pipeline.fleet import remote

        began = time.perf_counter()
        pushed = drives if args.push_raw else ()
        remote.push_inputs(paths, store.url, pushed, store.storage_options())
        progress.stage_done("store", "upload", time.perf_counter() - began)
    tasks = [
        DriveTask(d, PER_DRIVE_STAGES, incremental=config.fleet.incremental and not args.force)
        for d in drives
    ]
    outcomes = run_tasks(
        config,
        paths,
        tasks,
        workers=workers,
        scheduler=args.scheduler,
        retries=config.fleet.retries,
        store=store,
    )
    drives_seconds = time.perf_counter() - start
    ok = [o.drive_id for o in outcomes if o.status == "ok"]
    report = None
    if ok and store is not None:
        began = time.perf_counter()
        remote.pull_outputs(paths, store.url, ok, store.storage_options())
        progress.stage_done("store", "download", time.perf_counter() - began)
    if ok:
        from pipeline.stages import fleet as fleet_stage
        from pipeline.stages import report as report_stage

        began = time.perf_counter()
        report_stage.finish(config, paths)
        progress.stage_done("all drives", "calibration report", time.perf_counter() - began)
        began = time.perf_counter()
        fleet_stage.run(config, paths, ok)
        progress.stage_done("all drives", "fleet", time.perf_counter() - began)
        report = str(paths.fleet_report_dir / "index.html")
        if store is not None:
            remote.push_pages(paths, store.url, store.storage_options())
    return outcomes, report, (drives_seconds, time.perf_counter() - start)
