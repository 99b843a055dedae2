"""``bench [CASE ...] [--quick] [--repeats N] [--json]``: time the pipeline against baselines.

Cases: ``iri``, ``vehicle``, ``kalman``, ``identify``, ``road_estimate`` and ``end_to_end`` (all by
default); ``profile`` (run only when named) runs every stage for one drive at a time in its own
process and prints per stage and drive the wall, start-up, import, run and CPU time and the
peak RSS; ``repro`` (run only when named) measures end_to_end's ``dvc repro -f`` of the
sample drives against the same graph of bare Python starts alone (minutes, not tens of
minutes). Each case times
our code and its baseline side by side in the same run, repeated, median reported; the results,
the machine facts and each target with met / not met are written to ``reports/bench.json``
after each case (``complete`` is false until the last one has run). ``end_to_end`` copies the
repository at ``--root`` to a temporary folder and takes most of the time (tens of minutes).
"""

from __future__ import annotations

import argparse

from pipeline.bench.runner import CASES, VIEWS, run_benchmarks, target_lines
from pipeline.errors import InputError
from pipeline.paths import Paths


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="benchmark each case against its baseline; write reports/bench.json",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "cases",
        nargs="*",
        metavar="CASE",
        help=f"cases to run (default all: {' '.join(CASES)}; also: {' '.join(VIEWS)})",
    )
    parser.add_argument("--quick", action="store_true", help="small work, for a smoke run")
    parser.add_argument("--repeats", type=int, default=3, help="timed repetitions (median)")
    parser.add_argument("--json", action="store_true", help="print bench.json to stdout")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pipeline.io.atomic import write_json

    names = list(dict.fromkeys(args.cases)) or list(CASES)
    unknown = [name for name in names if name not in CASES + VIEWS]
    if unknown:
        raise InputError("CASE", "", f"one of {', '.join(CASES + VIEWS)}", ", ".join(unknown))
    if args.repeats < 1:
        raise InputError("--repeats", "", "a positive integer", str(args.repeats))
    if "kalman" in names:
        import importlib.util

        if importlib.util.find_spec("filterpy") is None:
            raise InputError(
                "bench kalman",
                "",
                "filterpy installed (the baseline)",
                "no filterpy",
                "pip install -c requirements.lock -e '.[bench]'",
            )
    paths = Paths.at(args.root)
    progress = None if args.json else print
    payload = run_benchmarks(
        names,
        args.repeats,
        args.quick,
        paths.root,
        progress,
        partial=lambda so_far: write_json(paths.bench_json, so_far),
    )
    if args.json:
        print(paths.bench_json.read_text(encoding="utf-8"), end="")
    else:
        for case in payload["cases"].values():
            for line in case.get("table", []) if case.get("status") == "ok" else []:
                print(line)
        for line in target_lines(payload):
            print(line)
        print(f"wrote {paths.bench_json}")
    failed = [name for name, case in payload["cases"].items() if case["status"] == "error"]
    return 1 if failed else 0
