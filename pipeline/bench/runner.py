"""Run benchmark cases, check them against their targets, describe the machine.

Each case is a module ``pipeline.bench.case_<name>`` with ``run(repeats=3, quick=False) ->
dict`` (``case_end_to_end.run`` also takes the repository ``root``). A case times our code and
its baseline side by side in the same process, repeats each and reports the median; the runner
adds what it needs to judge the result: the machine facts (CPU count, versions, BLAS thread
settings) and, per target, the measured value and whether it was met. Targets are goals, not
tests: a missed target is reported, not raised.
"""

from __future__ import annotations

import importlib
import inspect
import operator
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Cases in the order they run (the cheap ones first).
CASES: tuple[str, ...] = (
    "iri",
    "vehicle",
    "kalman",
    "identify",
    "identify_chain",
    "road_estimate",
    "end_to_end",
    "fleet",
)

#: Cases run only when named (``bench profile``): views that explain others (``profile``,
#: without targets) or measure part of one (``repro``: end_to_end's repro / floor ratio alone).
VIEWS: tuple[str, ...] = ("profile", "repro")

#: Environment variables that set the BLAS / OpenMP thread counts.
THREAD_VARIABLES: tuple[str, ...] = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
)


@dataclass(frozen=True)
class Target:
    """A goal for one figure of one case: ``result[key] <op> value``."""

    case: str
    key: str
    op: str  # ">=" or "<="
    value: float
    description: str

    def check(self, result: dict[str, Any]) -> dict[str, Any]:
        """The target with the measured value and ``met`` (None when not measured)."""
        measured = result.get(self.key)
        compare: Callable[[float, float], bool] = {">=": operator.ge, "<=": operator.le}[self.op]
        numeric = isinstance(measured, int | float) and not isinstance(measured, bool)
        met = bool(compare(float(measured), self.value)) if numeric else None
        return {
            "case": self.case,
            "key": self.key,
            "op": self.op,
            "target": self.value,
            "measured": measured if numeric else None,
            "met": met,
            "description": self.description,
        }


TARGETS: tuple[Target, ...] = (
    Target("kalman", "ratio", ">=", 1000.0, "Kalman smoother vs filterpy batch_filter + RTS"),
    Target("kalman", "resonant_us_per_sample", "<=", 20.0, "resonant-model smoother, us/sample"),
    Target("vehicle", "ratio", ">=", 500.0, "7-DOF full car vs solve_ivp RK45 (rtol 1e-6)"),
    Target(
        "vehicle", "liftoff_cost_ratio", "<=", 1.5, "7-DOF with / without lift-off, >= 2 % airborne"
    ),
    Target("iri", "ratio", ">=", 20.0, "IRI vs a plain Python loop of the same algorithm"),
    Target("road_estimate", "ratio", ">=", 1.0, "simulate stage / road_estimate stage, one drive"),
    Target("end_to_end", "scaling_exponent", "<=", 1.1, "run --drive time ~ length^k"),
    Target(
        "end_to_end",
        "one_hour_peak_rss_bytes",
        "<=",
        2e9,
        "peak RSS of run --drive, one-hour drive at 1 kHz, 4 channels (2 GB)",
    ),
    Target("end_to_end", "ours_s", "<=", 60.0, "dvc repro -f of the sample drives, s (2 cores)"),
    Target(
        "end_to_end",
        "repro_floor_ratio",
        "<=",
        4.0,
        "dvc repro -f of the samples / of the same graph with bare Python starts (same run)",
    ),
    Target(
        "repro",
        "repro_floor_ratio",
        "<=",
        4.0,
        "dvc repro -f of the samples / of the same graph with bare Python starts (same run)",
    ),
    Target(
        "end_to_end",
        "one_hour_read_ratio",
        "<=",
        10.0,
        "run --drive of the one-hour MDF4 drive / reading its raw files into memory",
    ),
    Target(
        "end_to_end",
        "one_hour_peak_rss_mb",
        "<=",
        1024.0,
        "peak RSS of run --drive, one-hour drive at 1 kHz from one MDF4 file, MiB",
    ),
    Target("identify", "ratio", "<=", 5.0, "identify vs the simulate stage, one 10 km drive"),
    Target(
        "identify_chain",
        "accuracy_misses",
        "<=",
        0,
        "24 synthetic drives through the chain: parameters beyond the issue's limits",
    ),
    Target(
        "identify_chain",
        "coverage_min",
        ">=",
        0.9,
        "24 drives through the chain: least 95 % interval coverage of any parameter",
    ),
    Target(
        "identify_chain",
        "heldout_dlc_within_5pct",
        ">=",
        1.0,
        "24 drives: share of held-out (speed class, wheel) DLC within 5 % of the measured",
    ),
    Target("fleet", "parallel_efficiency", ">=", 0.85, "fleet on 2 local workers vs serial"),
    Target("fleet", "dask_parallel_efficiency", ">=", 0.8, "fleet on a 2-worker dask cluster"),
    Target("fleet", "byte_identical", ">=", 1, "parallel fleet outputs = serial bytes (1 = yes)"),
)


def machine_facts() -> dict[str, Any]:
    """CPU count, Python and library versions, BLAS thread settings of this process."""
    import numpy as np
    import scipy

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    return {
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "system": platform.system(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "thread_env": {name: os.environ.get(name) for name in THREAD_VARIABLES},
    }


def case_module(name: str) -> Any | None:
    """The module of case ``name``, or None when it does not exist (yet)."""
    module_name = f"pipeline.bench.case_{name}"
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        if error.name == module_name:
            return None
        raise


def run_case(name: str, repeats: int, quick: bool, root: Path) -> dict[str, Any]:
    """Run one case; a missing case or a failing one is recorded, not raised."""
    module = case_module(name)
    if module is None:
        return {"case": name, "status": "missing", "error": f"no pipeline.bench.case_{name}"}
    kwargs: dict[str, Any] = {"repeats": repeats, "quick": quick}
    if "root" in inspect.signature(module.run).parameters:
        kwargs["root"] = root
    start = time.perf_counter()
    try:
        result = dict(module.run(**kwargs))
    except Exception as error:  # a benchmark reports a broken case and goes on
        return {
            "case": name,
            "status": "error",
            "error": f"{type(error).__name__}: {error}",
            "elapsed_s": time.perf_counter() - start,
        }
    result.setdefault("case", name)
    result["status"] = "ok"
    result["elapsed_s"] = time.perf_counter() - start
    return result


def run_benchmarks(
    names: Sequence[str],
    repeats: int = 3,
    quick: bool = False,
    root: Path | None = None,
    progress: Callable[[str], None] | None = None,
    partial: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run the named cases and return the ``bench.json`` payload.

    Parameters
    ----------
    names : sequence of str
        Case names from :data:`CASES`.
    repeats : int
        Timed repetitions per measurement (the median is reported).
    quick : bool
        Smaller work, for a smoke run; the figures are then not comparable with the targets.
    root : Path, optional
        Repository root (for the end-to-end case); default the current folder.
    progress : callable, optional
        Called with one line per case as it finishes.
    partial : callable, optional
        Called with the payload so far after each case (a long run leaves its results early).
    """
    root = Path(root or ".").resolve()
    cases: dict[str, dict[str, Any]] = {}
    payload: dict[str, Any] = {}
    for name in names:
        cases[name] = run_case(name, repeats, quick, root)
        if progress is not None:
            progress(summary_line(cases[name]))
        payload = {
            "quick": bool(quick),
            "repeats": int(repeats),
            "complete": len(cases) == len(names),
            "machine": machine_facts(),
            "cases": cases,
            "targets": [t.check(cases[t.case]) for t in TARGETS if t.case in cases],
        }
        if partial is not None:
            partial(payload)
    return payload


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def summary_line(result: dict[str, Any]) -> str:
    """One line per case: ours, baseline, ratio and accuracy, or why there are none."""
    name = result.get("case", "?")
    if result.get("status") != "ok":
        return f"{name:<11} {result.get('status')}: {result.get('error')}"
    parts = [f"{name:<11}"]
    for key in ("ours_s", "baseline_s", "ratio", "max_abs_diff", "scaling_exponent"):
        if result.get(key) is not None:
            parts.append(f"{key}={_format(result[key])}")
    return " ".join(parts)


def target_lines(payload: dict[str, Any]) -> list[str]:
    """One line per target: measured, goal and met / not met / not measured."""
    lines = []
    for target in payload["targets"]:
        state = {True: "met", False: "NOT met", None: "not measured"}[target["met"]]
        measured = _format(target["measured"]) if target["measured"] is not None else "-"
        lines.append(
            f"{target['case']}.{target['key']} = {measured} (goal {target['op']} "
            f"{_format(target['target'])}): {state}"
        )
    return lines
