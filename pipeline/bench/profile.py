"""Per-stage, per-drive profile of the analysis: wall, CPU, start-up and peak memory.

Each stage runs for one drive in a fresh Python process, as ``dvc repro`` runs it (one process
per stage): the child imports what ``python -m pipeline stage NAME`` imports, then runs the
stage for that drive alone (no skipping of unchanged drives) and reports

- ``import_s``: importing the command line, the ``stage`` command and the stage module;
- ``run_s``: the stage's work for the drive (reads, compute, writes);
- ``cpu_s``: user + system CPU time of the process (start-up included), and
  ``startup_cpu_s`` that of the interpreter start and the imports: on a shared machine CPU
  times vary far less than wall times;
- ``peak_rss_mb``: the process's peak resident memory (MiB);

and the parent adds ``wall_s`` (the process from start to exit) and ``startup_s`` (``wall_s``
minus ``run_s``: interpreter, imports, config, exit). ``python_start_s`` is a bare
``python -c pass`` in the same run. ``calibrate`` (per gauge) and ``fleet`` (across drives)
are profiled once, as drive ``*``.

``python -m pipeline bench profile`` runs it on a temporary copy of the repository over the
drives of ``params.yaml`` (``--quick``: the first one only).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: The child: argv = [stage, drive or "*"]; prints one JSON line.
_CHILD = r"""
import json, resource, sys, time
start = time.perf_counter()
import pipeline.cli, pipeline.commands.stage
from pipeline import registry
import importlib
importlib.import_module(registry.stage(sys.argv[1]).module)
imported = time.perf_counter()
at_import = resource.getrusage(resource.RUSAGE_SELF)
from pipeline.config import load_config
from pipeline.fleet.executor import run_stage
from pipeline.paths import Paths
paths = Paths.at(".")
config = load_config(paths.params)
began = time.perf_counter()
drives = None if sys.argv[2] == "*" else [sys.argv[2]]
run_stage(sys.argv[1], config, paths, drives)
done = time.perf_counter()
usage = resource.getrusage(resource.RUSAGE_SELF)
scale = 1 if sys.platform == "darwin" else 1024
print(json.dumps({"import_s": imported - start, "config_s": began - imported,
                  "run_s": done - began, "cpu_s": usage.ru_utime + usage.ru_stime,
                  "startup_cpu_s": at_import.ru_utime + at_import.ru_stime,
                  "peak_rss_mb": usage.ru_maxrss * scale / 2**20}))
"""


def load_average() -> float | None:
    """The 1-minute load average of the machine, or None where it is not known."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:  # pragma: no cover - not on this platform
        return None


def _child_env() -> dict[str, str]:
    from pipeline.bench.case_end_to_end import child_env

    return {**child_env(), "PIPELINE_PROGRESS": "0"}


def python_start_s(repeats: int = 5) -> float:
    """Median wall time of a bare ``python -c pass`` (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def profile_stage(work: Path, stage: str, drive: str) -> dict[str, Any]:
    """Run ``stage`` for ``drive`` (``*``: all drives) in a fresh process in ``work``."""
    load = load_average()
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, stage, drive],
        cwd=work,
        env=_child_env(),
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"profiling {stage} for {drive} failed: {done.stderr[-2000:]}")
    measured = json.loads(done.stdout.strip().splitlines()[-1])
    return {
        "stage": stage,
        "drive": drive,
        "wall_s": wall,
        "startup_s": wall - measured["run_s"],
        **measured,
        "load_average": load,
    }


def profile_drives(work: Path, drives: Sequence[str]) -> list[dict[str, Any]]:
    """Every stage of :mod:`pipeline.registry` in order, per drive (in ``work``)."""
    from pipeline import registry

    rows = [profile_stage(work, "calibrate", "*")]
    for drive in drives:
        for stage in registry.PER_DRIVE_STAGES:
            rows.append(profile_stage(work, stage, drive))
    rows.append(profile_stage(work, "fleet", "*"))
    return rows


def totals(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per stage: the sums over its drives of wall, start-up, import, run and CPU time, and the
    largest peak RSS."""
    out: dict[str, dict[str, float]] = {}
    for row in rows:
        total = out.setdefault(
            row["stage"],
            dict.fromkeys(
                ("wall_s", "startup_s", "import_s", "run_s", "cpu_s", "startup_cpu_s"), 0.0
            ),
        )
        for key in ("wall_s", "startup_s", "import_s", "run_s", "cpu_s", "startup_cpu_s"):
            total[key] += row[key]
        total["peak_rss_mb"] = max(total.get("peak_rss_mb", 0.0), row["peak_rss_mb"])
    return out


def table(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The profile as aligned text lines, one per stage and drive."""
    head = (
        f"{'stage':<14} {'drive':<22} {'wall s':>7} {'start s':>7} {'import s':>8} "
        f"{'run s':>7} {'cpu s':>7} {'st cpu':>7} {'peak MB':>8} {'load':>5}"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"{r['stage']:<14} {r['drive']:<22} {r['wall_s']:7.2f} {r['startup_s']:7.2f} "
            f"{r['import_s']:8.2f} {r['run_s']:7.2f} {r['cpu_s']:7.2f} {r['startup_cpu_s']:7.2f} "
            f"{r['peak_rss_mb']:8.0f} "
            f"{r['load_average'] if r['load_average'] is not None else '-':>5}"
        )
    return lines
