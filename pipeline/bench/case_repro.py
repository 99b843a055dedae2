"""Benchmark view: the orchestration ratio alone, ``sample_repro_s / dvc_floor_s``.

The repro and floor parts of :mod:`pipeline.bench.case_end_to_end` without its scaling drives
and its one-hour drive (which take tens of minutes): in a temporary copy of the repository
(unchanged drives not skipped), one untimed ``dvc repro`` fills DVC's cache, then

- ``sample_repro_s``: median wall time of ``dvc repro -f`` of the sample drives;
- ``dvc_floor_s``: median wall time of ``dvc repro -f`` of the same stage graph with every
  command a bare ``python -c pass`` (:func:`~pipeline.bench.case_end_to_end.floor_dvc_yaml`);
- ``repro_floor_ratio``: the two measured in the same run (goal <= 4, the same target as
  ``end_to_end.repro_floor_ratio``), each run with the machine's load average;
- the same three in CPU seconds (``sample_repro_cpu_s``, ``dvc_floor_cpu_s``,
  ``repro_floor_cpu_ratio``): on a shared machine they vary far less than wall times.

``python -m pipeline bench repro`` runs it (only when named); ``--repeats`` is capped at 2,
``--quick`` times each once.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from pipeline.errors import InputError
from pipeline.io.workspace import copy_repository


def run(repeats: int = 3, quick: bool = False, root: Path | str | None = None) -> dict[str, Any]:
    """``sample_repro_s``, ``dvc_floor_s`` and their ratio for the repository at ``root``
    (default this checkout), measured in a temporary copy."""
    from pipeline.bench.case_end_to_end import (
        _disable_incremental,
        _floor,
        _repro,
        _sample_size,
    )
    from pipeline.bench.profile import load_average

    source = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    if not (source / "dvc.yaml").is_file():
        raise InputError(str(source), "", "a repository root with dvc.yaml (--root)", "none")
    times = 1 if quick else min(repeats, 2)
    result: dict[str, Any] = {"case": "repro", "repeats": times, "quick": quick}
    with tempfile.TemporaryDirectory(prefix="bench-repro-") as folder:
        work = copy_repository(source, Path(folder) / "repo")
        _disable_incremental(work)
        result.update(_sample_size(work))
        result["load_average_start"] = load_average()
        result.update(_repro(work, times))
        result.update(_floor(work, times))
    result["repro_floor_ratio"] = result["sample_repro_s"] / result["dvc_floor_s"]
    result["repro_floor_cpu_ratio"] = result["sample_repro_cpu_s"] / result["dvc_floor_cpu_s"]
    result["table"] = [
        f"sample_repro_s {result['sample_repro_s']:.1f} s wall, "
        f"{result['sample_repro_cpu_s']:.1f} s CPU (load {result['repro_load_average']})",
        f"dvc_floor_s    {result['dvc_floor_s']:.1f} s wall, "
        f"{result['dvc_floor_cpu_s']:.1f} s CPU (load {result['dvc_floor_load_average']})",
        f"ratio          {result['repro_floor_ratio']:.2f} wall (goal <= 4), "
        f"{result['repro_floor_cpu_ratio']:.2f} CPU",
    ]
    return result
